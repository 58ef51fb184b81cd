// A flat JSON report (ordered keys, numbers, strings, booleans) that every tool writes through,
// so that reports share one format. Written to a temporary file and renamed into place
// (rba/atomic_file.h), so a failed run never leaves a half-written report.
#ifndef TOOLS_JSON_REPORT_H_
#define TOOLS_JSON_REPORT_H_

#include <string>
#include <utility>
#include <vector>

namespace rba {

class JsonReport {
 public:
  void Set(const std::string& key, double value);
  void Set(const std::string& key, int value) { Set(key, static_cast<long long>(value)); }
  void Set(const std::string& key, long long value);
  void Set(const std::string& key, size_t value) { Set(key, static_cast<long long>(value)); }
  void Set(const std::string& key, bool value);
  void Set(const std::string& key, const std::string& value);
  void Set(const std::string& key, const char* value) { Set(key, std::string(value)); }
  // An array of numbers (null for a non-finite one).
  void Set(const std::string& key, const std::vector<double>& values);
  // An array of flat objects, each on one line.
  void Set(const std::string& key, const std::vector<JsonReport>& objects);
  void SetNull(const std::string& key);

  std::string ToString() const;
  // The object on one line: {"key": value, ...}.
  std::string ToLine() const;
  // The keys in order, each with its value as JSON text (a string quoted and escaped).
  const std::vector<std::pair<std::string, std::string>>& entries() const { return entries_; }
  // False with a message naming the path if it cannot be written.
  bool Write(const std::string& path, std::string* error) const;

 private:
  void SetRaw(const std::string& key, std::string json_value);
  std::vector<std::pair<std::string, std::string>> entries_;
};

}  // namespace rba

#endif  // TOOLS_JSON_REPORT_H_
