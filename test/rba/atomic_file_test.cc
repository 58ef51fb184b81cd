#include "rba/atomic_file.h"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "test/support/temp_dir_test.h"

namespace rba {
namespace {

class AtomicFileTest : public test::TempDirTest {
 protected:
  std::vector<std::string> Files() const {
    std::vector<std::string> names;
    for (const auto& entry : std::filesystem::directory_iterator(dir_)) {
      names.push_back(entry.path().filename().string());
    }
    std::sort(names.begin(), names.end());
    return names;
  }
  std::string Read(const std::string& name) const {
    std::ifstream in(TempPath(name), std::ios::binary);
    std::stringstream text;
    text << in.rdbuf();
    return text.str();
  }
};

TEST_F(AtomicFileTest, ReplacesTheTargetAndLeavesNoTemporary) {
  WriteText("out.txt", "old\n");
  std::string error;
  ASSERT_TRUE(WriteFileAtomically(TempPath("out.txt"), "new\n", &error)) << error;
  EXPECT_EQ(Read("out.txt"), "new\n");
  EXPECT_EQ(Files(), std::vector<std::string>{"out.txt"});
}

// Two writers of the same target at once each have a temporary of their own (a fixed
// "<path>.tmp" name, as the four helpers before this one had, would be shared), and the
// target holds one of the two complete contents at every moment.
TEST_F(AtomicFileTest, TwoPendingWritesOfOneTargetHaveTheirOwnTemporaries) {
  const std::string path = TempPath("out.txt");
  AtomicFile first, second;
  std::string error;
  ASSERT_TRUE(first.Write(path, "first\n", 6, &error)) << error;
  ASSERT_TRUE(second.Write(path, "second\n", 7, &error)) << error;
  EXPECT_NE(first.temporary_path(), second.temporary_path());
  EXPECT_EQ(first.temporary_path().rfind(path + ".tmp.", 0), 0u) << first.temporary_path();
  EXPECT_FALSE(std::filesystem::exists(path));  // Nothing is in place before a commit.
  ASSERT_TRUE(second.Commit(&error)) << error;
  EXPECT_EQ(Read("out.txt"), "second\n");
  ASSERT_TRUE(first.Commit(&error)) << error;
  EXPECT_EQ(Read("out.txt"), "first\n");
  EXPECT_EQ(Files(), std::vector<std::string>{"out.txt"});
}

TEST_F(AtomicFileTest, AnUncommittedTemporaryIsRemoved) {
  {
    AtomicFile file;
    std::string error;
    ASSERT_TRUE(file.Write(TempPath("out.txt"), "x", 1, &error)) << error;
    EXPECT_EQ(Files().size(), 1u);
  }
  EXPECT_TRUE(Files().empty());
}

// The errors name the path and give the system's reason; the target is left as it was.
TEST_F(AtomicFileTest, FailuresNameThePathAndTheReason) {
  std::filesystem::create_directories(TempPath("folder"));
  std::string error;
  EXPECT_FALSE(WriteFileAtomically(TempPath("folder"), "x", &error));
  EXPECT_EQ(error, "cannot write " + TempPath("folder") + ": Is a directory");
  EXPECT_TRUE(std::filesystem::is_directory(TempPath("folder")));

  EXPECT_FALSE(WriteFileAtomically(TempPath("missing/out.txt"), "x", &error));
  EXPECT_EQ(error, "cannot write " + TempPath("missing/out.txt") + ": No such file or directory");

  EXPECT_FALSE(WriteFileAtomically("/proc/rba_atomic_file_test.txt", "x", &error));
  EXPECT_EQ(error.rfind("cannot write /proc/rba_atomic_file_test.txt: ", 0), 0u) << error;
  EXPECT_EQ(Files(), std::vector<std::string>{"folder"});
}

// An output is created with the mode any file of the user's gets (0666 less the umask), not
// mkstemp's 0600.
TEST_F(AtomicFileTest, TheFileHasTheUsersDefaultMode) {
  const mode_t previous = umask(022);
  std::string error;
  const bool written = WriteFileAtomically(TempPath("out.txt"), "x", &error);
  umask(previous);
  ASSERT_TRUE(written) << error;
  struct stat info;
  ASSERT_EQ(stat(TempPath("out.txt").c_str(), &info), 0);
  EXPECT_EQ(info.st_mode & 0777, 0644u);
}

}  // namespace
}  // namespace rba
