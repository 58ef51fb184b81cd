// report.html as a browser shows it: the pages that rba_reconstruct and rba_bench write are
// loaded in headless Chromium (Debian's chromium), whose DOM after loading must hold the plots,
// the table's rows and the page script's mark that it ran without an error; a screenshot is
// taken as well (kept in the test's folder, for a look while debugging). Skipped with a message
// when chromium is not installed, unless CI is set (.ci/run installs it): then that fails.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "test/support/data_dir.h"
#include "test/support/run_program.h"
#include "test/support/temp_dir_test.h"

namespace rba {
namespace {

size_t Count(const std::string& text, const std::string& what) {
  size_t n = 0;
  for (size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

// The chromium on PATH ("" when there is none).
std::string FindChromium() {
  const test::ProgramResult which = test::RunProgram("command -v", "chromium");
  if (which.exit_status != 0 || which.output.empty()) return "";
  return which.output.substr(0, which.output.find('\n'));
}

class ReportRenderTest : public test::TempDirTest {
 protected:
  void SetUp() override {
    TempDirTest::SetUp();
    chromium_ = FindChromium();
    if (chromium_.empty()) {
      if (std::getenv("CI") != nullptr) {
        FAIL() << "chromium is not installed, and CI is set (.ci/run installs it through "
                  "scripts/setup_debian.sh)";
      }
      GTEST_SKIP() << "chromium is not installed (apt-get install chromium): report.html is "
                      "not rendered";
    }
  }

  // Chromium's arguments for a headless run as root in a container, with a profile of its own.
  std::string Headless() const {
    return "--headless --disable-gpu --no-sandbox --hide-scrollbars --user-data-dir=" +
           TempPath("chromium_profile");
  }
  // The page's DOM after it loaded (its scripts run).
  std::string DumpDom(const std::string& page) const {
    const test::ProgramResult result = test::RunProgram(
        "timeout 120 " + chromium_, Headless() + " --dump-dom file://" + page + " 2>/dev/null");
    EXPECT_EQ(result.exit_status, 0) << result.output.substr(0, 2000);
    return result.output;
  }
  // A PNG of the page; its size in bytes (0 if none was written).
  size_t Screenshot(const std::string& page, const std::string& png) const {
    const test::ProgramResult result = test::RunProgram(
        "timeout 120 " + chromium_, Headless() + " --window-size=1200,4200 " +
                                        "--screenshot=" + png + " file://" + page + " 2>/dev/null");
    EXPECT_EQ(result.exit_status, 0) << result.output.substr(0, 2000);
    std::error_code ec;
    const auto size = std::filesystem::file_size(png, ec);
    return ec ? 0 : static_cast<size_t>(size);
  }
  // The error the page's script recorded ("" if none).
  static std::string ScriptError(const std::string& dom) {
    const size_t at = dom.find("data-script-error=\"");
    return at == std::string::npos ? "" : dom.substr(at, dom.find('"', at + 19) - at + 1);
  }
  // The keys of a report.json (one per line, two spaces in).
  static size_t ReportKeys(const std::string& report) { return Count(report, "\n  \""); }

  std::string chromium_;
};

// The reconstruction's page: six plots, the report's every field but "complete" (added as the
// set is committed, after the page is written), the script ran and raised nothing.
TEST_F(ReportRenderTest, ReconstructionPageRendersWithEveryPart) {
  RBA_REQUIRE_DATA_FILE(test::DataPath("vamr/desk_checkerboard_736/rgb.txt"));
  const test::ProgramResult run = test::RunProgram(
      RBA_RECONSTRUCT_PATH, "--dataset=tum --path=" + test::DataPath("vamr/desk_checkerboard_736") +
                                " --last_frame=99 --progress=false --out=" + TempPath("out"));
  ASSERT_EQ(run.exit_status, 0) << run.output;
  const std::string page = TempPath("out/report.html");
  const std::string dom = DumpDom(page);
  EXPECT_NE(dom.find("data-script=\"ran\""), std::string::npos) << dom.substr(0, 3000);
  EXPECT_EQ(ScriptError(dom), "");
  EXPECT_EQ(Count(dom, "<svg"), 6u);
  for (const char* heading : {">Trajectory<", ">Map<", ">Tracking and mapping time<",
                              ">Adjustment time<", ">Found landmarks<", ">Reprojection error<"}) {
    EXPECT_NE(dom.find(heading), std::string::npos) << heading;
  }
  // The desk has ground truth: it is drawn beside the aligned estimate.
  EXPECT_NE(dom.find(">ground truth<"), std::string::npos);
  EXPECT_NE(dom.find(">estimate (aligned)<"), std::string::npos);
  EXPECT_GE(Count(dom, "<polyline"), 6u);
  const std::string report = test::ReadFile(TempPath("out/report.json"));
  EXPECT_EQ(Count(dom, "<tr>"), ReportKeys(report) - 1) << report;
  EXPECT_NE(dom.find("<td>frames_tracked</td>"), std::string::npos);
  EXPECT_GT(Screenshot(page, TempPath("reconstruction.png")), 50000u);
}

// rba_bench's page: its four plots and its summary.
TEST_F(ReportRenderTest, BenchPageRendersWithEveryPart) {
  const test::ProgramResult run =
      test::RunProgram(RBA_BENCH_PATH, "--synthetic=loop --keyframes=12 --mode=incremental --out=" +
                                           TempPath("bench") + " > /dev/null");
  ASSERT_EQ(run.exit_status, 0) << run.output;
  const std::string dom = DumpDom(TempPath("bench/report.html"));
  EXPECT_NE(dom.find("data-script=\"ran\""), std::string::npos) << dom.substr(0, 3000);
  EXPECT_EQ(ScriptError(dom), "");
  EXPECT_EQ(Count(dom, "<svg"), 4u);
  const std::string report = test::ReadFile(TempPath("bench/summary.json"));
  EXPECT_EQ(Count(dom, "<tr>"), ReportKeys(report) - 1) << report;
}

}  // namespace
}  // namespace rba
