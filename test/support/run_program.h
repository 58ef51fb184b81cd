// Runs a program as a user runs it, from a test: its exit status and what it printed.
#ifndef TEST_SUPPORT_RUN_PROGRAM_H_
#define TEST_SUPPORT_RUN_PROGRAM_H_

#include <sys/wait.h>

#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

namespace rba {
namespace test {

struct ProgramResult {
  int exit_status = -1;  // -1 when it did not exit normally (or could not be started).
  std::string output;    // stdout and stderr.
};

// `program` with `arguments` through the shell, stderr merged into stdout.
inline ProgramResult RunProgram(const std::string& program, const std::string& arguments) {
  ProgramResult result;
  FILE* pipe = popen((program + " " + arguments + " 2>&1").c_str(), "r");
  if (pipe == nullptr) return result;
  char buffer[4096];
  size_t n;
  while ((n = std::fread(buffer, 1, sizeof(buffer), pipe)) > 0) result.output.append(buffer, n);
  const int status = pclose(pipe);
  result.exit_status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return result;
}

// A whole text file ("" when it cannot be read).
inline std::string ReadFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

}  // namespace test
}  // namespace rba

#endif  // TEST_SUPPORT_RUN_PROGRAM_H_
