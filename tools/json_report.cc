#include "tools/json_report.h"

#include <cmath>
#include <cstdio>
#include <sstream>

#include "rba/atomic_file.h"

namespace rba {
namespace {

std::string Quote(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\t':
        out += "\\t";
        break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          char buffer[8];
          std::snprintf(buffer, sizeof(buffer), "\\u%04x", c);
          out += buffer;
        } else {
          out += c;
        }
    }
  }
  return out + "\"";
}

}  // namespace

void JsonReport::SetRaw(const std::string& key, std::string json_value) {
  for (auto& entry : entries_) {
    if (entry.first == key) {
      entry.second = std::move(json_value);
      return;
    }
  }
  entries_.emplace_back(key, std::move(json_value));
}

void JsonReport::Set(const std::string& key, double value) {
  if (!std::isfinite(value)) {
    SetRaw(key, "null");  // JSON has no NaN or infinity.
    return;
  }
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.17g", value);
  SetRaw(key, buffer);
}

void JsonReport::Set(const std::string& key, const std::vector<double>& values) {
  std::string array = "[";
  char buffer[32];
  for (size_t i = 0; i < values.size(); ++i) {
    if (i > 0) array += ", ";
    if (std::isfinite(values[i])) {
      std::snprintf(buffer, sizeof(buffer), "%.17g", values[i]);
      array += buffer;
    } else {
      array += "null";
    }
  }
  SetRaw(key, array + "]");
}

void JsonReport::Set(const std::string& key, const std::vector<JsonReport>& objects) {
  std::string array = "[";
  for (size_t i = 0; i < objects.size(); ++i) {
    array += (i > 0 ? ",\n    " : "\n    ") + objects[i].ToLine();
  }
  SetRaw(key, array + (objects.empty() ? "]" : "\n  ]"));
}

void JsonReport::SetNull(const std::string& key) { SetRaw(key, "null"); }

void JsonReport::Set(const std::string& key, long long value) {
  SetRaw(key, std::to_string(value));
}

void JsonReport::Set(const std::string& key, bool value) { SetRaw(key, value ? "true" : "false"); }

void JsonReport::Set(const std::string& key, const std::string& value) {
  SetRaw(key, Quote(value));
}

std::string JsonReport::ToString() const {
  std::ostringstream out;
  out << "{\n";
  for (size_t i = 0; i < entries_.size(); ++i) {
    out << "  " << Quote(entries_[i].first) << ": " << entries_[i].second
        << (i + 1 < entries_.size() ? ",\n" : "\n");
  }
  out << "}\n";
  return out.str();
}

std::string JsonReport::ToLine() const {
  std::string out = "{";
  for (size_t i = 0; i < entries_.size(); ++i) {
    out += (i > 0 ? ", " : "") + Quote(entries_[i].first) + ": " + entries_[i].second;
  }
  return out + "}";
}

bool JsonReport::Write(const std::string& path, std::string* error) const {
  return WriteFileAtomically(path, ToString(), error);
}

}  // namespace rba
