#include "tools/csv_table.h"

#include <limits>
#include <set>

#include "rba/text_io.h"

namespace rba {
namespace {

std::vector<std::string> SplitFields(const std::string& line) {
  std::vector<std::string> fields(1);
  for (char c : line) {
    if (c == ',') {
      fields.emplace_back();
    } else if (c != ' ' && c != '\t' && c != '\r') {
      fields.back() += c;
    }
  }
  return fields;
}

}  // namespace

int CsvTable::Find(const std::string& name) const {
  for (size_t c = 0; c < names.size(); ++c) {
    if (names[c] == name) return static_cast<int>(c);
  }
  return -1;
}

bool ReadCsvTable(const std::string& path, CsvTable* table, std::string* error) {
  *table = CsvTable();
  std::vector<std::string> lines;
  if (!ReadTextLines(path, &lines, error)) return false;
  size_t header = 0;
  while (header < lines.size() && lines[header].find_first_not_of(" \t\r") == std::string::npos) {
    ++header;
  }
  if (header == lines.size()) {
    *error = path + ": no header line";
    return false;
  }
  table->names = SplitFields(lines[header]);
  std::set<std::string> seen;
  for (const std::string& name : table->names) {
    if (name.empty() || !seen.insert(name).second) {
      *error = path + ":" + std::to_string(header + 1) + ": " +
               (name.empty() ? std::string("empty column name")
                             : "duplicate column " + QuoteToken(name));
      return false;
    }
  }
  table->columns.assign(table->names.size(), {});
  for (size_t i = header + 1; i < lines.size(); ++i) {
    if (lines[i].find_first_not_of(" \t\r") == std::string::npos) continue;
    const std::vector<std::string> fields = SplitFields(lines[i]);
    const std::string where = path + ":" + std::to_string(i + 1) + ": ";
    if (fields.size() != table->names.size()) {
      *error = where + std::to_string(fields.size()) + " fields, the header has " +
               std::to_string(table->names.size());
      return false;
    }
    for (size_t c = 0; c < fields.size(); ++c) {
      double value = std::numeric_limits<double>::quiet_NaN();
      if (!fields[c].empty() && fields[c] != "nan" && !ParseDouble(fields[c], &value)) {
        *error = where + "column " + table->names[c] + ": not a number: " + QuoteToken(fields[c]);
        return false;
      }
      table->columns[c].push_back(value);
    }
  }
  return true;
}

}  // namespace rba
