#include "tools/output_set.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "test/support/temp_dir_test.h"

namespace rba {
namespace {

class OutputSetTest : public test::TempDirTest {
 protected:
  // The outputs of a tool that writes a trajectory, a map and a report.
  OutputSet MakeSet() const {
    return OutputSet(TempPath("out"), {"trajectory.txt", "map.ply", "checkpoints.csv",
                                       "rgb/[0-9][0-9].png", "report.json"});
  }
  // Every file under out/, relative to it, sorted.
  std::vector<std::string> Files() const {
    std::vector<std::string> names;
    for (const auto& entry : std::filesystem::recursive_directory_iterator(TempPath("out"))) {
      if (entry.is_regular_file()) {
        names.push_back(std::filesystem::relative(entry.path(), TempPath("out")).string());
      }
    }
    std::sort(names.begin(), names.end());
    return names;
  }
  std::string Read(const std::string& name) const {
    std::ifstream in(TempPath("out/" + name), std::ios::binary);
    std::stringstream text;
    text << in.rdbuf();
    return text.str();
  }
  // The outputs of an earlier run, beside a file of the user's.
  void WriteEarlierRun() const {
    for (const char* name : {"trajectory.txt", "map.ply", "checkpoints.csv", "rgb/00.png",
                             "rgb/01.png", "report.json"}) {
      WriteText(std::string("out/") + name, "earlier\n");
    }
    WriteText("out/notes.txt", "the user's\n");
  }
  static JsonReport Report() {
    JsonReport report;
    report.Set("frames", 2);
    return report;
  }
};

// The earlier run's outputs that this run does not write go; the user's file stays; the report
// comes with "complete": true; no temporary is left.
TEST_F(OutputSetTest, CommitReplacesTheEarlierSet) {
  WriteEarlierRun();
  WriteText("out/map.ply.tmp.AbC123", "a killed run's temporary\n");
  OutputSet set = MakeSet();
  std::string error;
  ASSERT_TRUE(set.CheckWritable(&error)) << error;
  ASSERT_TRUE(set.Add("trajectory.txt", "new\n", &error)) << error;
  ASSERT_TRUE(set.Add("rgb/00.png", "new\n", &error)) << error;
  ASSERT_TRUE(set.Commit("report.json", Report(), &error)) << error;
  EXPECT_EQ(Files(),
            (std::vector<std::string>{"notes.txt", "report.json", "rgb/00.png", "trajectory.txt"}));
  EXPECT_EQ(Read("trajectory.txt"), "new\n");
  EXPECT_EQ(Read("report.json"), "{\n  \"frames\": 2,\n  \"complete\": true\n}\n");
  EXPECT_EQ(Read("notes.txt"), "the user's\n");
}

// A file that cannot be written (its target is a folder) is found before anything is renamed:
// the earlier set stays as it was, complete, and no temporary is left.
TEST_F(OutputSetTest, AFailedAddLeavesTheEarlierSet) {
  WriteEarlierRun();
  std::filesystem::remove(TempPath("out/map.ply"));
  std::filesystem::create_directories(TempPath("out/map.ply"));
  OutputSet set = MakeSet();
  std::string error;
  ASSERT_TRUE(set.Add("trajectory.txt", "new\n", &error)) << error;
  EXPECT_FALSE(set.Add("map.ply", "new\n", &error));
  EXPECT_EQ(error, "cannot write " + TempPath("out/map.ply") + ": Is a directory");
  set.Discard();
  EXPECT_EQ(Files(), (std::vector<std::string>{"checkpoints.csv", "notes.txt", "report.json",
                                               "rgb/00.png", "rgb/01.png", "trajectory.txt"}));
  EXPECT_EQ(Read("trajectory.txt"), "earlier\n");
  EXPECT_EQ(Read("report.json"), "earlier\n");
}

// A rename refused during the commit (the target became a folder after its file was written):
// the report says "complete": false with the error, never true beside a mixed set.
TEST_F(OutputSetTest, AFailedRenameLeavesAReportOfAnIncompleteSet) {
  WriteEarlierRun();
  OutputSet set = MakeSet();
  std::string error;
  ASSERT_TRUE(set.Add("trajectory.txt", "new\n", &error)) << error;
  ASSERT_TRUE(set.Add("map.ply", "new\n", &error)) << error;
  std::filesystem::remove(TempPath("out/map.ply"));
  std::filesystem::create_directories(TempPath("out/map.ply/inside"));
  EXPECT_FALSE(set.Commit("report.json", Report(), &error));
  EXPECT_EQ(error.rfind("cannot write " + TempPath("out/map.ply") + ": ", 0), 0u) << error;
  EXPECT_NE(error.find("report.json says \"complete\": false"), std::string::npos) << error;
  const std::string report = Read("report.json");
  EXPECT_NE(report.find("\"complete\": false"), std::string::npos) << report;
  EXPECT_NE(report.find("\"error\": \"cannot write " + TempPath("out/map.ply")), std::string::npos)
      << report;
  for (const std::string& name : Files()) {
    EXPECT_EQ(name.find(".tmp."), std::string::npos) << name;
  }
}

// An output folder that cannot be made or written is refused, by name, before any work.
TEST_F(OutputSetTest, AnUnwritableFolderIsRefused) {
  WriteText("file", "x");
  std::string error;
  EXPECT_FALSE(OutputSet(TempPath("file/out"), {}).CheckWritable(&error));
  const std::string prefix =
      "output directory " + TempPath("file/out") + " cannot be used: cannot create directory ";
  const std::string suffix = "/file/out/: Not a directory";
  EXPECT_EQ(error.rfind(prefix, 0), 0u) << error;
  EXPECT_EQ(error.substr(error.size() - std::min(error.size(), suffix.size())), suffix) << error;
  EXPECT_FALSE(OutputSet("/proc", {}).CheckWritable(&error));
  EXPECT_EQ(error.rfind("output directory /proc is not writable (cannot write /proc/", 0), 0u)
      << error;
  // Without a folder, each output's path is probed; nothing is created.
  EXPECT_FALSE(OutputSet("", {TempPath("report.json"), "/proc/x.txt"}).CheckWritable(&error));
  EXPECT_EQ(error.rfind("cannot write /proc/x.txt: ", 0), 0u) << error;
  EXPECT_FALSE(std::filesystem::exists(TempPath("report.json")));
  ASSERT_TRUE(OutputSet(TempPath("new/out"), {}).CheckWritable(&error)) << error;
  EXPECT_TRUE(std::filesystem::is_empty(TempPath("new/out")));
}

}  // namespace
}  // namespace rba
