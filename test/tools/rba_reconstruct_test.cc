// End-to-end checks of the rba_reconstruct command line: the program is run as a user runs it
// (its path comes from the build, RBA_RECONSTRUCT_PATH) and its exit status, messages and
// report are read back.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <utility>

#include "test/support/data_dir.h"
#include "test/support/temp_dir_test.h"

namespace rba {
namespace {

struct Result {
  int exit_status = -1;
  std::string output;  // stdout and stderr.
};

Result RunReconstruct(const std::string& arguments) {
  Result result;
  const std::string command = std::string(RBA_RECONSTRUCT_PATH) + " " + arguments + " 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return result;
  char buffer[4096];
  size_t n;
  while ((n = std::fread(buffer, 1, sizeof(buffer), pipe)) > 0) result.output.append(buffer, n);
  const int status = pclose(pipe);
  result.exit_status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return result;
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

class RbaReconstructTest : public test::TempDirTest {
 protected:
  std::string DeskArguments() const {
    return "--dataset=tum --path=" + test::DataPath("vamr/desk_checkerboard_736") +
           " --last_frame=99 --progress=false --out=" + TempPath("out");
  }
};

// SCISM on the first 100 desk frames, sequential (small local maps and a deep tree, so that
// bulk adjustments run): the report names the strategy and has its statistics beside the cost
// before and after the final complete adjustment.
TEST_F(RbaReconstructTest, ScismRunReportsTheMappingStatistics) {
  RBA_REQUIRE_DATA_FILE(test::DataPath("vamr/desk_checkerboard_736/rgb.txt"));
  const Result result = RunReconstruct(
      DeskArguments() +
      " --mapping=scism --local_min_keyframes=4 --local_max_keyframes=8 --max_children=2");
  ASSERT_EQ(result.exit_status, 0) << result.output;
  const std::string report = ReadFile(TempPath("out/report.json"));
  EXPECT_NE(report.find("\"mapping\": \"scism\""), std::string::npos) << report;
  for (const char* key :
       {"local_ba_ms_median", "local_ba_ms_p95", "local_ba_ms_max", "bulk_ba_count", "limbo_count",
        "excluded_measurements", "total_reprojection_error", "full_ba_reprojection_error"}) {
    EXPECT_NE(report.find("\"" + std::string(key) + "\": "), std::string::npos)
        << key << " missing from\n"
        << report;
  }
  EXPECT_EQ(report.find("\"bulk_ba_count\": 0,"), std::string::npos) << "no bulk adjustment ran:\n"
                                                                     << report;
}

// A complete adjustment after every keyframe: "full", and no bulk adjustments.
TEST_F(RbaReconstructTest, FullRunReportsTheMapping) {
  RBA_REQUIRE_DATA_FILE(test::DataPath("vamr/desk_checkerboard_736/rgb.txt"));
  const Result result = RunReconstruct(DeskArguments() + " --mapping=full");
  ASSERT_EQ(result.exit_status, 0) << result.output;
  const std::string report = ReadFile(TempPath("out/report.json"));
  EXPECT_NE(report.find("\"mapping\": \"full\""), std::string::npos) << report;
  EXPECT_NE(report.find("\"bulk_ba_count\": 0,"), std::string::npos) << report;
}

// Bad mapping flags are refused with a message naming the value and exit status 1, before the
// dataset is opened or anything is written.
TEST_F(RbaReconstructTest, BadMappingFlagsFailBeforeAnythingIsWritten) {
  const std::string arguments =
      "--path=" + TempPath("no_such_dataset") + " --progress=false --out=" + TempPath("out");
  Result result = RunReconstruct(arguments + " --mapping=bogus");
  EXPECT_EQ(result.exit_status, 1);
  EXPECT_EQ(result.output,
            "rba_reconstruct: --mapping must be ptam, full, scism or submap, got 'bogus'\n");
  result = RunReconstruct(arguments + " --mapping=scism --local_max_keyframes=3");
  EXPECT_EQ(result.exit_status, 1);
  EXPECT_EQ(result.output,
            "rba_reconstruct: --local_max_keyframes must be >= --local_min_keyframes (14), got "
            "3\n");
  EXPECT_FALSE(std::filesystem::exists(TempPath("out")));
}

// Each flag that issue 12 found accepted without a check is refused before the dataset is
// opened, with exit status 1, a message naming the value, and no output folder.
TEST_F(RbaReconstructTest, OutOfRangeFlagValuesAreRefused) {
  const std::string arguments =
      "--path=" + TempPath("no_such_dataset") + " --progress=false --out=" + TempPath("out");
  const std::pair<const char*, const char*> cases[] = {
      {"--fine_radius=-5 --coarse_radius=-5",
       "coarse_radius_px and fine_radius_px must be >= 0 (0: adaptive) and finite"},
      {"--keyframe_search_budget=-5",
       "keyframe_search_budget must be >= 0 (0: only the landmarks tracked), got -5"},
      {"--keyframe_translation=inf", "keyframe_translation_ratio must be finite and > 0"},
      {"--max_dt=-1", "--max_dt must be finite and >= 0, got -1.000000"},
      {"--loss_scale=inf", "loss_scale must be finite and > 0, got inf"},
      {"--lost_fraction=nan", "need 0 <= lost_fraction < good_fraction <= 1"},
  };
  for (const auto& [flags, message] : cases) {
    const Result result = RunReconstruct(arguments + " " + flags);
    EXPECT_EQ(result.exit_status, 1) << flags;
    EXPECT_EQ(result.output, std::string("rba_reconstruct: ") + message + "\n") << flags;
  }
  EXPECT_FALSE(std::filesystem::exists(TempPath("out")));
}

}  // namespace
}  // namespace rba
