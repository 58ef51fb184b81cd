#include "tools/output_set.h"

#include <fnmatch.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <sstream>
#include <utility>

namespace rba {
namespace {

// "a/b/c" -> ("a/b", "c"); "c" -> ("", "c").
std::pair<std::string, std::string> SplitName(const std::string& name) {
  const size_t slash = name.rfind('/');
  if (slash == std::string::npos) return {"", name};
  return {name.substr(0, slash), name.substr(slash + 1)};
}

std::string SystemError(const std::string& what, const std::string& path) {
  return "cannot " + what + " " + path + ": " + std::strerror(errno);
}

}  // namespace

bool MakeDirectories(const std::string& path, std::string* error) {
  std::string partial;
  std::stringstream parts(path);
  std::string part;
  if (!path.empty() && path[0] == '/') partial = "/";
  while (std::getline(parts, part, '/')) {
    if (part.empty()) continue;
    partial += part + "/";
    if (mkdir(partial.c_str(), 0777) != 0 && errno != EEXIST) {
      *error = SystemError("create directory", partial);
      return false;
    }
  }
  struct stat info;
  if (stat(path.c_str(), &info) != 0 || !S_ISDIR(info.st_mode)) {
    *error = path + " is not a directory";
    return false;
  }
  return true;
}

OutputSet::OutputSet(std::string directory, std::vector<std::string> known_outputs)
    : directory_(std::move(directory)), known_outputs_(std::move(known_outputs)) {}

std::string OutputSet::PathOf(const std::string& name) const {
  return directory_.empty() ? name : directory_ + "/" + name;
}

bool OutputSet::CheckWritable(std::string* error) const {
  // Without a folder, each output's own folder is probed beside it (the target untouched).
  std::vector<std::string> probes = known_outputs_;
  if (!directory_.empty()) {
    if (!MakeDirectories(directory_, error)) {
      *error = "output directory " + directory_ + " cannot be used: " + *error;
      return false;
    }
    probes = {PathOf(".write_check")};
  }
  for (const std::string& probe : probes) {
    AtomicFile file;
    std::string reason;
    if (!file.Write(probe, "", 0, &reason)) {
      *error = directory_.empty()
                   ? reason
                   : "output directory " + directory_ + " is not writable (" + reason + ")";
      return false;
    }
  }
  return true;
}

bool OutputSet::Add(const std::string& name, const std::string& contents, std::string* error) {
  const std::string path = PathOf(name);
  const std::string folder = SplitName(name).first;
  if (!directory_.empty() && !folder.empty() && !MakeDirectories(PathOf(folder), error)) {
    return false;
  }
  pending_.erase(std::remove_if(pending_.begin(), pending_.end(),
                                [&path](const AtomicFile& file) { return file.path() == path; }),
                 pending_.end());
  AtomicFile file;
  if (!file.Write(path, contents.data(), contents.size(), error)) return false;
  pending_.push_back(std::move(file));
  if (std::find(names_.begin(), names_.end(), name) == names_.end()) names_.push_back(name);
  return true;
}

bool OutputSet::RemoveStale(const std::vector<std::string>& written, const std::string& keep,
                            std::string* error) const {
  for (const std::string& pattern : known_outputs_) {
    const auto [folder, file_pattern] = SplitName(pattern);
    const std::string temporary_pattern = file_pattern + ".tmp.??????";
    std::error_code ec;
    std::filesystem::directory_iterator entries(PathOf(folder.empty() ? "." : folder), ec);
    if (ec) continue;  // No such folder: nothing of an earlier run there.
    for (const auto& entry : entries) {
      const std::string file = entry.path().filename().string();
      const std::string path = PathOf(folder.empty() ? file : folder + "/" + file);
      const bool output = fnmatch(file_pattern.c_str(), file.c_str(), 0) == 0;
      const bool temporary = fnmatch(temporary_pattern.c_str(), file.c_str(), 0) == 0;
      if ((!output && !temporary) || path == keep || entry.is_directory(ec)) continue;
      if (std::find(written.begin(), written.end(), path) != written.end()) continue;
      if (::unlink(path.c_str()) != 0 && errno != ENOENT) {
        *error = SystemError("remove the earlier run's", path);
        return false;
      }
    }
  }
  return true;
}

bool OutputSet::Commit(const std::string& report_name, JsonReport report, std::string* error) {
  const std::string report_path = report_name.empty() ? "" : PathOf(report_name);
  AtomicFile report_file;
  if (!report_path.empty()) {
    report.Set("complete", true);
    const std::string text = report.ToString();
    if (!report_file.Write(report_path, text.data(), text.size(), error)) {
      Discard();
      return false;
    }
    // The earlier report goes first: from here until the new one is renamed in, no report
    // claims the folder.
    if (::unlink(report_path.c_str()) != 0 && errno != ENOENT) {
      *error = SystemError("remove the earlier report", report_path);
      Discard();
      return false;
    }
  }
  std::vector<std::string> written = {report_path};
  std::string failure;
  for (AtomicFile& file : pending_) {
    written.push_back(file.path());
    if (!file.Commit(&failure)) break;
  }
  Discard();  // What a failed rename left.
  if (failure.empty() && !directory_.empty()) {
    RemoveStale(written, report_file.temporary_path(), &failure);
  }
  if (failure.empty() && !report_path.empty()) report_file.Commit(&failure);
  if (failure.empty()) return true;

  report_file.Discard();
  *error = failure;
  if (!report_path.empty()) {
    report.Set("complete", false);
    report.Set("error", failure);
    std::string ignored;
    if (WriteFileAtomically(report_path, report.ToString(), &ignored)) {
      *error += " (" + report_path + " says \"complete\": false)";
    }
  }
  return false;
}

}  // namespace rba
