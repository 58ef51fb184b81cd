// A test fixture with a temporary directory of its own, removed after the test, and a helper
// that writes text files into it (broken copies of inputs, small datasets).
#ifndef TEST_SUPPORT_TEMP_DIR_TEST_H_
#define TEST_SUPPORT_TEMP_DIR_TEST_H_

#include <gtest/gtest.h>
#include <stdlib.h>

#include <filesystem>
#include <fstream>
#include <string>

namespace rba {
namespace test {

class TempDirTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string pattern = ::testing::TempDir() + "/rba_test.XXXXXX";
    ASSERT_NE(mkdtemp(pattern.data()), nullptr)
        << "cannot create a directory in " << ::testing::TempDir();
    dir_ = pattern;
  }
  void TearDown() override {
    std::error_code ignored;
    if (!dir_.empty()) std::filesystem::remove_all(dir_, ignored);
  }

  std::string TempPath(const std::string& name) const { return dir_ + "/" + name; }

  // Writes `text` to TempPath(name), creating its directories; returns the path.
  std::string WriteText(const std::string& name, const std::string& text) const {
    const std::string path = TempPath(name);
    std::filesystem::create_directories(std::filesystem::path(path).parent_path());
    std::ofstream out(path, std::ios::binary);
    out << text;
    EXPECT_TRUE(out.good()) << path;
    return path;
  }

  std::string dir_;
};

}  // namespace test
}  // namespace rba

#endif  // TEST_SUPPORT_TEMP_DIR_TEST_H_
