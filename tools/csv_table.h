// A numeric CSV table as the tools write them (rba_bench, rba_reconstruct's adjustment logs):
// a header line of column names, then one row of numbers per line, comma-separated. Empty
// fields and "nan" read as NaN. For the plots of benchmarks/ (rba_plot).
#ifndef TOOLS_CSV_TABLE_H_
#define TOOLS_CSV_TABLE_H_

#include <string>
#include <vector>

namespace rba {

struct CsvTable {
  std::vector<std::string> names;
  std::vector<std::vector<double>> columns;  // columns[c][row].

  // Index of the named column, or -1.
  int Find(const std::string& name) const;
  size_t rows() const { return columns.empty() ? 0 : columns[0].size(); }
};

// False with a message naming the file and line at fault: unreadable file, no header, a
// duplicate or empty column name, a row with the wrong number of fields, a field that is not
// a number.
bool ReadCsvTable(const std::string& path, CsvTable* table, std::string* error);

}  // namespace rba

#endif  // TOOLS_CSV_TABLE_H_
