#include "tools/html_report.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

namespace rba {
namespace {

size_t Count(const std::string& text, const std::string& what) {
  size_t n = 0;
  for (size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

// The text between the first `open` after `from` and the next `close`.
std::string Between(const std::string& text, const std::string& open, const std::string& close,
                    size_t from = 0) {
  const size_t start = text.find(open, from);
  if (start == std::string::npos) return "";
  const size_t end = text.find(close, start + open.size());
  return text.substr(start + open.size(), end - start - open.size());
}

TEST(HtmlPageTest, TableShowsEveryFieldReadably) {
  JsonReport report;
  report.Set("frames", 300);
  report.Set("ate_rmse_m", 0.1);
  report.Set("message", "tracked \"all\" <frames>");
  report.Set("interrupted", false);
  HtmlPage page("a <title>");
  page.AddTable("Report", report);
  const std::string html = page.ToHtml();
  EXPECT_EQ(html.rfind("<!DOCTYPE html>", 0), 0u);
  EXPECT_NE(html.find("<title>a &lt;title&gt;</title>"), std::string::npos);
  EXPECT_EQ(Count(html, "<tr>"), 4u);
  EXPECT_NE(html.find("<tr><td>frames</td><td>300</td></tr>"), std::string::npos);
  // %.17g would give 0.10000000000000001.
  EXPECT_NE(html.find("<tr><td>ate_rmse_m</td><td>0.1</td></tr>"), std::string::npos);
  EXPECT_NE(html.find("<td>tracked &quot;all&quot; &lt;frames&gt;</td>"), std::string::npos);
  EXPECT_NE(html.find("<td>false</td>"), std::string::npos);
}

// Nothing comes from outside the file: no src, no link, no URL; the page's script is inline.
TEST(HtmlPageTest, IsSelfContained) {
  HtmlPage page("plots");
  SvgPlot plot("t", "x");
  plot.AddPanel("y").AddSeries("s", {0, 1}, {1, 2}, SeriesColor(0));
  page.AddPlot("A plot", "its caption", plot);
  page.AddSvg("Gathered", "", "<?xml version=\"1.0\"?>\n<svg id=\"given\"></svg>\n");
  const std::string html = page.ToHtml();
  EXPECT_EQ(html.find(" src="), std::string::npos);
  EXPECT_EQ(html.find("<link"), std::string::npos);
  EXPECT_EQ(html.find("url("), std::string::npos);
  EXPECT_EQ(html.find("https:"), std::string::npos);
  // The only address is the SVG namespace's name, which nothing loads.
  EXPECT_EQ(Count(html, "http:"), Count(html, "xmlns=\"http://www.w3.org/2000/svg\""));
  EXPECT_EQ(html.find("<?xml"), std::string::npos);  // Dropped from the gathered SVG.
  EXPECT_NE(html.find("<svg id=\"given\"></svg>"), std::string::npos);
  EXPECT_EQ(Count(html, "<svg"), 2u);
  EXPECT_EQ(Count(html, "<script>"), 2u);  // The error recorder and the legend toggles.
  EXPECT_NE(html.find("<p class=\"caption\">its caption</p>"), std::string::npos);
}

TEST(ReprojectionDueTest, DenseFirstThenSparse) {
  size_t due = 0;
  for (size_t k = 1; k <= 5000; ++k) due += ReprojectionDue(k) ? 1 : 0;
  EXPECT_EQ(due, 100u + 90u + 40u);
  EXPECT_TRUE(ReprojectionDue(100));
  EXPECT_FALSE(ReprojectionDue(101));
  EXPECT_TRUE(ReprojectionDue(110));
  EXPECT_FALSE(ReprojectionDue(1010));
  EXPECT_TRUE(ReprojectionDue(1100));
}

TEST(TopViewAxesTest, DropsTheAxisOfLeastSpread) {
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < 10; ++i) points.emplace_back(i, 0.01 * i, -3.0 * i);
  EXPECT_EQ(TopViewAxes(points), (std::pair<int, int>{0, 2}));
  for (Eigen::Vector3d& p : points) p = Eigen::Vector3d(p.z(), p.x(), 0.1 * p.y());
  EXPECT_EQ(TopViewAxes(points), (std::pair<int, int>{0, 1}));
  for (Eigen::Vector3d& p : points) p = Eigen::Vector3d(p.z(), p.x(), p.y());
  EXPECT_EQ(TopViewAxes(points), (std::pair<int, int>{1, 2}));
  EXPECT_EQ(TopViewAxes({}), (std::pair<int, int>{0, 1}));
}

ReconstructionRecord CircleRecord() {
  ReconstructionRecord record;
  record.title = "circle";
  for (int i = 0; i < 40; ++i) {
    const double a = 0.15 * i;
    StampedPose truth;
    truth.timestamp = 0.1 * i;
    truth.T_world_camera.t =
        Eigen::Vector3d(2 * std::cos(a), 0.05 * std::sin(3 * a), 2 * std::sin(a));
    record.ground_truth.push_back(truth);
    StampedPose estimate = truth;
    estimate.T_world_camera.t = 0.25 * truth.T_world_camera.t;  // A quarter of the scale.
    record.trajectory.push_back(estimate);
    FrameRecord frame;
    frame.index = i;
    frame.tracked = i != 20;
    frame.lost = i == 20;
    frame.keyframe = i % 10 == 0;
    frame.found = 100 + i;
    frame.attempted = 200;
    frame.tracking_ms = 5;
    record.frames.push_back(frame);
  }
  record.keyframe_centres = {Eigen::Vector3d(0.5, 0, 0), Eigen::Vector3d(0, 0, 0.5)};
  return record;
}

// The estimate, a quarter of the ground truth's size, lies on it after the alignment: both
// are drawn through the same pixels (the ground truth after the last tracked frame left out).
TEST(ReconstructionPageTest, AlignedTrajectoryLiesOnTheGroundTruth) {
  ReconstructionRecord record = CircleRecord();
  record.has_alignment = true;
  record.alignment.scale = 4.0;
  StampedPose later;
  later.timestamp = 100.0;
  later.T_world_camera.t = Eigen::Vector3d(50, 0, 50);
  record.ground_truth.push_back(later);
  const std::string html = ReconstructionPage(record, JsonReport());
  EXPECT_EQ(Count(html, "<svg"), 6u);
  const size_t trajectory = html.find("Trajectory from above");
  ASSERT_NE(trajectory, std::string::npos);
  const std::string truth = Between(html, "points=\"", "\"", trajectory);
  const size_t second = html.find("points=\"", html.find("points=\"", trajectory) + 1);
  const std::string estimate = Between(html, "points=\"", "\"", second);
  EXPECT_FALSE(truth.empty());
  EXPECT_EQ(truth, estimate);
  EXPECT_NE(html.find(">ground truth<"), std::string::npos);
  EXPECT_NE(html.find(">estimate (aligned)<"), std::string::npos);
  EXPECT_NE(html.find("x (m)"), std::string::npos);
  EXPECT_NE(html.find("z (m)"), std::string::npos);
  EXPECT_NE(html.find(">lost<"), std::string::npos);  // Frame 20 was lost.
  EXPECT_EQ(html.find("nan"), std::string::npos);
}

TEST(ReconstructionPageTest, WithoutGroundTruthTheMapsOwnUnits) {
  ReconstructionRecord record = CircleRecord();
  record.ground_truth.clear();
  record.reprojection_note = "no reprojection here";
  const std::string html = ReconstructionPage(record, JsonReport());
  EXPECT_EQ(html.find(">ground truth<"), std::string::npos);
  EXPECT_NE(html.find(">estimate<"), std::string::npos);
  EXPECT_NE(html.find("x (map units)"), std::string::npos);
  EXPECT_NE(html.find("no reprojection here"), std::string::npos);
}

// A large cloud is thinned to 20000 points, and far outliers are left out (and counted).
TEST(ReconstructionPageTest, MapCloudIsBoundedAndOutliersLeftOut) {
  ReconstructionRecord record = CircleRecord();
  for (int i = 0; i < 30000; ++i) {
    record.map_points.emplace_back(std::fmod(i * 0.618, 4.0) - 2.0, 0.0, (i % 400) * 0.01 - 2.0);
  }
  record.map_points.emplace_back(1e6, 0.0, 0.0);
  const std::string html = ReconstructionPage(record, JsonReport());
  EXPECT_NE(html.find("30001 landmarks and 2 keyframe centres"), std::string::npos);
  const size_t map = html.find("Map from above");
  ASSERT_NE(map, std::string::npos);
  const std::string cloud = Between(html, "<path fill=\"#7f7f7f\" d=\"", "\"", map);
  const size_t squares = Count(cloud, "z");
  EXPECT_EQ(squares, 20000u);
  const size_t dropped_at = html.find("far landmarks");
  ASSERT_NE(dropped_at, std::string::npos);
  EXPECT_EQ(html.find("1000000"), std::string::npos);  // The outlier set no axis range.
}

}  // namespace
}  // namespace rba
