// The outputs of rba_solve, rba_render and rba_bench, run as a user runs them (their paths come
// from the build): each writes its files as one set (tools/output_set.h) and refuses an output
// it cannot write before it starts.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "test/support/data_dir.h"
#include "test/support/run_program.h"
#include "test/support/temp_dir_test.h"

namespace rba {
namespace {

using Result = test::ProgramResult;
using test::ReadFile;

Result RunTool(const std::string& program, const std::string& arguments) {
  return test::RunProgram(program, arguments);
}

class ToolOutputsTest : public test::TempDirTest {
 protected:
  std::vector<std::string> Files(const std::string& folder) const {
    std::vector<std::string> names;
    for (const auto& entry : std::filesystem::recursive_directory_iterator(TempPath(folder))) {
      if (!entry.is_regular_file()) continue;
      names.push_back(std::filesystem::relative(entry.path(), TempPath(folder)).string());
    }
    std::sort(names.begin(), names.end());
    return names;
  }
};

// An output that cannot be written fails the run before the solve, and no report of a
// successful solve is left (the report used to be written first, then the output failed).
TEST_F(ToolOutputsTest, SolveWithAnUnwritableOutputLeavesNoReport) {
  const std::string bal = test::DataPath("bal/dubrovnik_subsets/dubrovnik-3-7-pre.txt");
  RBA_REQUIRE_DATA_FILE(bal);
  const Result result =
      RunTool(RBA_SOLVE_PATH, "--bal=" + bal + " --report=" + TempPath("report.json") +
                                  " --output=/proc/rba_tool_outputs_test.txt");
  EXPECT_EQ(result.exit_status, 1);
  EXPECT_EQ(result.output,
            "rba_solve: cannot write /proc/rba_tool_outputs_test.txt: No such file or directory\n");
  EXPECT_FALSE(std::filesystem::exists(TempPath("report.json")));
}

// Every output of a solve, the report last with "complete": true.
TEST_F(ToolOutputsTest, SolveWritesEveryOutputAndACompleteReport) {
  const std::string bal = test::DataPath("bal/dubrovnik_subsets/dubrovnik-3-7-pre.txt");
  RBA_REQUIRE_DATA_FILE(bal);
  std::filesystem::create_directories(TempPath("out"));
  const Result result =
      RunTool(RBA_SOLVE_PATH, "--bal=" + bal + " --report=" + TempPath("out/report.json") +
                                  " --output=" + TempPath("out/solved.txt") +
                                  " --iterations_csv=" + TempPath("out/iterations.csv") +
                                  " --colmap=" + TempPath("out/colmap"));
  ASSERT_EQ(result.exit_status, 0) << result.output;
  EXPECT_EQ(Files("out"), (std::vector<std::string>{"colmap/cameras.txt", "colmap/images.txt",
                                                    "colmap/points3D.txt", "iterations.csv",
                                                    "report.json", "solved.txt"}));
  EXPECT_NE(ReadFile(TempPath("out/colmap/cameras.txt")).find("\n1 RADIAL "), std::string::npos);
  const std::string report = ReadFile(TempPath("out/report.json"));
  EXPECT_NE(report.find("\"complete\": true\n}"), std::string::npos) << report;
}

// A render into the folder of an earlier, longer one leaves only its own frames (the earlier
// rgb/000002.png would otherwise sit beside a two-frame rgb.txt), the user's files, and a
// report with "complete": true.
TEST_F(ToolOutputsTest, RenderRemovesTheEarlierRunsOtherFrames) {
  const std::string arguments =
      "--scenario=explore --width=64 --height=48 --supersample=1 --out=" + TempPath("out");
  ASSERT_EQ(RunTool(RBA_RENDER_PATH, arguments + " --frames=3").exit_status, 0);
  EXPECT_TRUE(std::filesystem::exists(TempPath("out/rgb/000002.png")));
  WriteText("out/rgb/notes.txt", "the user's\n");
  const Result result = RunTool(RBA_RENDER_PATH, arguments + " --frames=2");
  ASSERT_EQ(result.exit_status, 0) << result.output;
  EXPECT_EQ(Files("out"), (std::vector<std::string>{"calibration.yaml", "groundtruth.txt",
                                                    "report.json", "rgb.txt", "rgb/000000.png",
                                                    "rgb/000001.png", "rgb/notes.txt"}));
  const std::string report = ReadFile(TempPath("out/report.json"));
  EXPECT_NE(report.find("\"frames\": 2,"), std::string::npos) << report;
  EXPECT_NE(report.find("\"complete\": true\n}"), std::string::npos) << report;
}

// An --out that cannot be written is refused at the start, by name.
TEST_F(ToolOutputsTest, UnwritableOutIsRefusedAtTheStart) {
  Result result = RunTool(RBA_RENDER_PATH, "--frames=2 --width=64 --height=48 --out=/proc");
  EXPECT_EQ(result.exit_status, 1);
  EXPECT_EQ(result.output.rfind("rba_render: --out: output directory /proc is not writable", 0), 0u)
      << result.output;
  result = RunTool(RBA_BENCH_PATH, "--synthetic=loop --keyframes=10 --out=/proc");
  EXPECT_EQ(result.exit_status, 1);
  EXPECT_EQ(result.output.rfind("rba_bench: --out: output directory /proc is not writable", 0), 0u)
      << result.output;
}

}  // namespace
}  // namespace rba
