#include "tools/tool_flags.h"

#include <ceres/version.h>
#include <gflags/gflags.h>

#include <Eigen/Core>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <sstream>
#include <vector>

namespace rba {
namespace {

// The group of a flag's defining file, and its order in the help.
std::pair<int, std::string> Group(const std::string& file, const std::string& tool) {
  const std::string base = file.substr(file.find_last_of('/') + 1);
  if (base == tool + ".cc") return {0, tool + " options"};
  if (base == "input_flags.cc") return {1, "Problem input (BAL file or synthetic scene)"};
  if (base == "solver_flags.cc")
    return {2, "Solver options (shared by rba_solve, rba_bench, rba_reconstruct)"};
  return {3, "Other options (" + base + ")"};
}

// `text` wrapped to lines of at most `width` characters, each after `indent` spaces.
std::string Wrap(const std::string& text, size_t indent, size_t width) {
  std::istringstream words(text);
  std::string word, line, out;
  while (words >> word) {
    if (!line.empty() && indent + line.size() + 1 + word.size() > width) {
      out += std::string(indent, ' ') + line + "\n";
      line.clear();
    }
    line += (line.empty() ? "" : " ") + word;
  }
  if (!line.empty()) out += std::string(indent, ' ') + line + "\n";
  return out;
}

}  // namespace

std::string VersionString(const std::string& extra_versions) {
  std::ostringstream out;
  out << RBA_VERSION << " (Ceres " << CERES_VERSION_STRING << ", Eigen " << EIGEN_WORLD_VERSION
      << "." << EIGEN_MAJOR_VERSION << "." << EIGEN_MINOR_VERSION;
  if (!extra_versions.empty()) out << ", " << extra_versions;
  out << ")";
  return out.str();
}

std::string ToolHelp(const ToolInfo& info) {
  std::vector<gflags::CommandLineFlagInfo> flags;
  gflags::GetAllFlags(&flags);  // Sorted by file, then name.
  std::map<std::pair<int, std::string>, std::vector<const gflags::CommandLineFlagInfo*>> groups;
  for (const gflags::CommandLineFlagInfo& flag : flags) {
    if (flag.filename.find("tools/") == std::string::npos) continue;  // glog's, gflags' own.
    groups[Group(flag.filename, info.name)].push_back(&flag);
  }
  std::ostringstream out;
  out << info.name << " " << VersionString(info.extra_versions) << "\n\n" << info.usage << "\n";
  for (const auto& [group, members] : groups) {
    out << "\n" << group.second << ":\n";
    for (const gflags::CommandLineFlagInfo* flag : members) {
      std::string value = flag->default_value;
      if (flag->type == "string") value = "\"" + value + "\"";
      out << "  --" << flag->name << "=" << value << "\n" << Wrap(flag->description, 6, 100);
    }
  }
  out << "\n--helpfull lists every flag (glog's and gflags' included); --version the versions.\n";
  return out.str();
}

void ParseToolFlags(const ToolInfo& info, int* argc, char*** argv) {
  gflags::SetUsageMessage(info.usage);
  gflags::SetVersionString(VersionString(info.extra_versions));
  for (int i = 1; i < *argc; ++i) {
    const char* a = (*argv)[i];
    if (std::strcmp(a, "--") == 0) break;
    if (std::strcmp(a, "--help") == 0 || std::strcmp(a, "-help") == 0 ||
        std::strcmp(a, "-h") == 0 || std::strcmp(a, "--helpshort") == 0 ||
        std::strcmp(a, "-helpshort") == 0) {
      std::fputs(ToolHelp(info).c_str(), stdout);
      std::exit(0);
    }
  }
  gflags::ParseCommandLineFlags(argc, argv, /*remove_flags=*/true);
}

}  // namespace rba
