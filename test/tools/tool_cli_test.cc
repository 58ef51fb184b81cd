// The command lines of the tools as a user meets them: --help shows the tool's own flags with
// their defaults, --helpfull everything, --version the versions; rba_eval refuses an
// association of two clocks that disagree and says what to give instead.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>
#include <string>

#include "test/support/run_program.h"
#include "test/support/temp_dir_test.h"

namespace rba {
namespace {

using test::RunProgram;

TEST(ToolHelpTest, HelpShowsTheToolsOwnFlagsGroupedWithDefaults) {
  const test::ProgramResult help = RunProgram(RBA_SOLVE_PATH, "--help");
  EXPECT_EQ(help.exit_status, 0) << help.output;
  EXPECT_EQ(help.output.rfind("rba_solve 0.", 0), 0u) << help.output;
  EXPECT_NE(help.output.find("rba_solve options:\n"), std::string::npos) << help.output;
  EXPECT_NE(help.output.find("Problem input (BAL file or synthetic scene):\n  --bal=\"\"\n"),
            std::string::npos)
      << help.output;
  EXPECT_NE(help.output.find("Solver options (shared by"), std::string::npos);
  EXPECT_NE(help.output.find("  --max_iterations="), std::string::npos);
  EXPECT_EQ(help.output.find("logtostderr"), std::string::npos);  // glog's flags: --helpfull.
  EXPECT_EQ(help.output.find("flagfile"), std::string::npos);     // gflags' own.
  EXPECT_EQ(RunProgram(RBA_SOLVE_PATH, "-h").output, help.output);
  EXPECT_EQ(RunProgram(RBA_SOLVE_PATH, "--helpshort").output, help.output);

  const test::ProgramResult full = RunProgram(RBA_EVAL_PATH, "--helpfull");
  EXPECT_NE(full.output.find("logtostderr"), std::string::npos);

  const test::ProgramResult eval = RunProgram(RBA_EVAL_PATH, "--help");
  EXPECT_EQ(eval.exit_status, 0);
  EXPECT_NE(eval.output.find("  --associate=\"time\"\n"), std::string::npos) << eval.output;
  EXPECT_EQ(eval.output.find("--max_iterations"), std::string::npos);  // Not rba_eval's.
}

TEST(ToolHelpTest, VersionNamesTheLibraries) {
  const test::ProgramResult version = RunProgram(RBA_EVAL_PATH, "--version");
  EXPECT_EQ(version.exit_status, 0);
  EXPECT_NE(version.output.find("0.1.0 (Ceres 2."), std::string::npos) << version.output;
  EXPECT_NE(version.output.find(", Eigen 3."), std::string::npos) << version.output;
  EXPECT_NE(version.output.find(", OpenCV 4."), std::string::npos) << version.output;
}

class RbaEvalTest : public test::TempDirTest {
 protected:
  // A trajectory in TUM format: pose k at time k * dt, at (k, sin k, 0) * scale, a little noise.
  std::string Write(const std::string& name, int n, double dt, double scale, double noise) {
    std::ofstream out(TempPath(name));
    for (int k = 0; k < n; ++k) {
      out << k * dt << " " << scale * k * 0.1 << " " << scale * std::sin(0.3 * k) << " "
          << (k % 2 ? noise : -noise) << " 0 0 0 1\n";
    }
    return TempPath(name);
  }
};

// A video run stamped k/30 s against ground truth numbered by frame.
TEST_F(RbaEvalTest, DisagreeingClocksAreRefusedAndTimeScaleOrIndexPairs) {
  const std::string gt = Write("gt.txt", 90, 1.0, 1.0, 0.0);
  const std::string est = Write("est.txt", 90, 1.0 / 30.0, 3.0, 0.03);
  const std::string args = "--estimate=" + est + " --groundtruth=" + gt;

  const test::ProgramResult refused = RunProgram(RBA_EVAL_PATH, args);
  EXPECT_EQ(refused.exit_status, 1);
  EXPECT_NE(refused.output.find("rba_eval: ATE: only 3 of 90 estimated poses have a ground truth "
                                "pose within 0.02 s"),
            std::string::npos)
      << refused.output;
  EXPECT_NE(refused.output.find("give --time_scale and --time_offset, or --associate=index"),
            std::string::npos);

  const std::string aligned = TempPath("aligned.txt");
  for (const std::string& option :
       {std::string("--time_scale=30"), std::string("--associate=index")}) {
    const test::ProgramResult ok =
        RunProgram(RBA_EVAL_PATH, args + " " + option + " --aligned=" + aligned);
    EXPECT_EQ(ok.exit_status, 0) << ok.output;
    EXPECT_NE(ok.output.find("matched: 90\n"), std::string::npos) << option << ok.output;
    EXPECT_NE(ok.output.find("scale: 0.333"), std::string::npos) << option << ok.output;
    const size_t at = ok.output.find("ate_rmse_m: ");
    ASSERT_NE(at, std::string::npos) << ok.output;
    EXPECT_NEAR(std::stod(ok.output.substr(at + 12)), 0.01, 5e-4) << option;
  }
  // The aligned estimate is in the ground truth's frame and units: pose 30 near (3, sin 9, 0).
  std::ifstream in(aligned);
  std::string line;
  for (int k = 0; k <= 30;) {
    ASSERT_TRUE(std::getline(in, line));
    if (line[0] != '#') ++k;
  }
  double t, x, y, z;
  std::istringstream(line) >> t >> x >> y >> z;
  EXPECT_NEAR(t, 1.0, 1e-9);  // The estimate's own timestamps.
  EXPECT_NEAR(x, 3.0, 0.03);
  EXPECT_NEAR(y, std::sin(9.0), 0.03);

  // SE(3) on a monocular estimate: a note that the scale is what it measures.
  const test::ProgramResult se3 =
      RunProgram(RBA_EVAL_PATH, args + " --time_scale=30 --alignment=se3");
  EXPECT_EQ(se3.exit_status, 0);
  EXPECT_NE(se3.output.find("rba_eval: note: the estimate's scale is 3 of the ground truth's"),
            std::string::npos)
      << se3.output;
}

// rba_plot draws TUM trajectories from above (the ground truth and rba_eval's aligned estimate).
TEST_F(RbaEvalTest, PlotDrawsTrajectoriesFromAbove) {
  const std::string gt = Write("gt.txt", 30, 1.0, 1.0, 0.0);
  const std::string est = Write("est.txt", 30, 1.0, 1.0, 0.05);
  const std::string svg = TempPath("path.svg");
  const test::ProgramResult plot =
      RunProgram(RBA_PLOT_PATH,
                 "--trajectories=truth:" + gt + ",estimate:" + est + " --plane=xy --out=" + svg);
  ASSERT_EQ(plot.exit_status, 0) << plot.output;
  const std::string text = test::ReadFile(svg);
  EXPECT_EQ(text.rfind("<svg", 0), 0u);
  EXPECT_NE(text.find(">truth</text>"), std::string::npos) << text.substr(0, 2000);
  EXPECT_NE(text.find(">estimate</text>"), std::string::npos);
  EXPECT_NE(text.find(">x (m)</text>"), std::string::npos);

  const test::ProgramResult missing =
      RunProgram(RBA_PLOT_PATH, "--trajectories=truth:" + TempPath("none.txt") + " --out=" + svg);
  EXPECT_EQ(missing.exit_status, 1);
  EXPECT_NE(missing.output.find(TempPath("none.txt")), std::string::npos) << missing.output;
  const test::ProgramResult plane =
      RunProgram(RBA_PLOT_PATH, "--trajectories=truth:" + gt + " --plane=xx --out=" + svg);
  EXPECT_EQ(plane.exit_status, 1);
  EXPECT_NE(plane.output.find("--plane must be two of x, y, z"), std::string::npos);
}

}  // namespace
}  // namespace rba
