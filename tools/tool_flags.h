// The command line of every tool: gflags parsing with help that shows the tool's own flags.
//
//   --help, -h, --helpshort  the tool's usage and its flags (those defined under tools/), grouped
//                            by the file that defines them, each with its default; exit 0
//   --helpfull               gflags' list of every flag, glog's and gflags' own included
//   --version                the project's version and the Ceres, Eigen (and OpenCV) versions
#ifndef TOOLS_TOOL_FLAGS_H_
#define TOOLS_TOOL_FLAGS_H_

#include <string>

namespace rba {

struct ToolInfo {
  std::string name;   // "rba_eval".
  std::string usage;  // What it does and an example or two; printed first by --help.
  // Versions of libraries only this tool links, e.g. "OpenCV 4.6.0" (empty: none).
  std::string extra_versions;
};

// "0.1.0 (Ceres 2.1.0, Eigen 3.4.0[, extra])".
std::string VersionString(const std::string& extra_versions);

// The grouped help text of the flags compiled into this program that are defined under tools/.
std::string ToolHelp(const ToolInfo& info);

// Parses and removes the flags (gflags::ParseCommandLineFlags with remove_flags), after
// handling --help and its aliases (prints ToolHelp to stdout, exits 0).
void ParseToolFlags(const ToolInfo& info, int* argc, char*** argv);

}  // namespace rba

#endif  // TOOLS_TOOL_FLAGS_H_
