// Locating the shared real data (../shared/data beside the project) from tests.
//
// The directory is $RBA_DATA_DIR when set, else the compile definition RBA_DEFAULT_DATA_DIR
// (set by rba_test() in test/CMakeLists.txt), else "../shared/data". A test that needs a file
// starts with
//   const std::string path = rba::test::DataPath("bal/ladybug/problem-49-7776-pre.txt");
//   RBA_REQUIRE_DATA_FILE(path);
// which skips the test when the file is missing, or fails it when RBA_REQUIRE_DATA=1 (for CI
// runs that must not pass by skipping).
#ifndef RBA_TEST_SUPPORT_DATA_DIR_H_
#define RBA_TEST_SUPPORT_DATA_DIR_H_

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <string>

namespace rba {
namespace test {

inline std::string DataDir() {
  const char* env = std::getenv("RBA_DATA_DIR");
  if (env != nullptr && env[0] != '\0') return env;
#ifdef RBA_DEFAULT_DATA_DIR
  return RBA_DEFAULT_DATA_DIR;
#else
  return "../shared/data";
#endif
}

// A file of the data directory, by its path relative to it.
inline std::string DataPath(const std::string& relative) { return DataDir() + "/" + relative; }

// True when RBA_REQUIRE_DATA=1: a missing data file fails the test instead of skipping it.
inline bool DataRequired() {
  const char* env = std::getenv("RBA_REQUIRE_DATA");
  return env != nullptr && std::strcmp(env, "1") == 0;
}

// True if `path` is a readable regular file. Otherwise records a skip (or a fatal failure when
// DataRequired()) naming the path and returns false; the caller must then return, which
// RBA_REQUIRE_DATA_FILE does.
inline bool RequireDataFile(const std::string& path) {
  struct stat info;
  if (::stat(path.c_str(), &info) == 0 && S_ISREG(info.st_mode) &&
      ::access(path.c_str(), R_OK) == 0) {
    return true;
  }
  const std::string message = "data file '" + path +
                              "' is missing (set RBA_DATA_DIR to the directory holding the "
                              "shared data; data directory now: '" +
                              DataDir() + "')";
  // GTEST_SKIP and FAIL return from the enclosing function, hence the lambdas.
  if (DataRequired()) {
    [&] { FAIL() << message << "; RBA_REQUIRE_DATA=1 makes this an error"; }();
  } else {
    [&] { GTEST_SKIP() << message; }();
  }
  return false;
}

}  // namespace test
}  // namespace rba

// Skips (or, with RBA_REQUIRE_DATA=1, fails) the current test when the data file is missing.
#define RBA_REQUIRE_DATA_FILE(path)                  \
  do {                                               \
    if (!::rba::test::RequireDataFile(path)) return; \
  } while (0)

#endif  // RBA_TEST_SUPPORT_DATA_DIR_H_
