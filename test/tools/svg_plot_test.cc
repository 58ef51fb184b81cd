#include "tools/svg_plot.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <set>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

namespace rba {
namespace {

bool StartsWith(const std::string& s, const std::string& prefix) {
  return s.compare(0, prefix.size(), prefix) == 0;
}

bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() &&
         s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

size_t Count(const std::string& s, const std::string& what) {
  size_t n = 0;
  for (size_t at = s.find(what); at != std::string::npos; at = s.find(what, at + 1)) ++n;
  return n;
}

// Every '<' opens a tag that closes with '>' before the next '<', and the tag names balance.
void ExpectWellFormed(const std::string& svg) {
  EXPECT_TRUE(StartsWith(svg, "<svg")) << svg.substr(0, 40);
  EXPECT_TRUE(EndsWith(svg, "</svg>\n"));
  std::vector<std::string> open;
  for (size_t at = svg.find('<'); at != std::string::npos; at = svg.find('<', at + 1)) {
    const size_t end = svg.find('>', at);
    ASSERT_NE(end, std::string::npos);
    ASSERT_EQ(svg.find('<', at + 1) < end, false) << "'<' inside a tag at " << at;
    const std::string tag = svg.substr(at + 1, end - at - 1);
    if (tag[0] == '/') {
      ASSERT_FALSE(open.empty()) << tag;
      EXPECT_EQ(open.back(), tag.substr(1));
      open.pop_back();
    } else if (tag.back() != '/') {
      open.push_back(tag.substr(0, tag.find(' ')));
    }
  }
  EXPECT_TRUE(open.empty());
  EXPECT_EQ(svg.find("nan"), std::string::npos);
  EXPECT_EQ(svg.find("inf"), std::string::npos);
}

TEST(NiceTicksTest, ExactValues) {
  EXPECT_EQ(NiceTicks(0, 9.3), (std::vector<double>{0, 2, 4, 6, 8, 10}));
  EXPECT_EQ(NiceTicks(0, 1), (std::vector<double>{0, 0.2, 0.4, 0.6, 0.8, 1.0}));
  EXPECT_EQ(NiceTicks(3, 60, 8), (std::vector<double>{0, 10, 20, 30, 40, 50, 60}));
  EXPECT_EQ(NiceTicks(-0.013, 0.021), (std::vector<double>{-0.02, -0.01, 0, 0.01, 0.02, 0.03}));
  EXPECT_EQ(NiceTicks(-0.013, 0.021, 10),
            (std::vector<double>{-0.015, -0.01, -0.005, 0, 0.005, 0.01, 0.015, 0.02, 0.025}));
  EXPECT_EQ(NiceTicks(1200, 48000), (std::vector<double>{0, 10000, 20000, 30000, 40000, 50000}));
  // Inverted input is swapped.
  EXPECT_EQ(NiceTicks(9.3, 0), NiceTicks(0, 9.3));
}

TEST(NiceTicksTest, DegenerateRanges) {
  // A single value is widened by 10% on either side; zero by 1.
  EXPECT_EQ(NiceTicks(5, 5), (std::vector<double>{4.4, 4.6, 4.8, 5.0, 5.2, 5.4, 5.6}));
  EXPECT_EQ(NiceTicks(0, 0), (std::vector<double>{-1, -0.5, 0, 0.5, 1}));
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(NiceTicks(nan, 1), (std::vector<double>{0, 1}));
  EXPECT_EQ(NiceTicks(0, std::numeric_limits<double>::infinity()), (std::vector<double>{0, 1}));
}

TEST(NiceTicksTest, CoversRangeWithFewTicks) {
  for (double hi : {1e-7, 0.37, 1.0, 42.0, 999.0, 1e5, 3.3e9}) {
    const std::vector<double> ticks = NiceTicks(-0.25 * hi, hi);
    ASSERT_GE(ticks.size(), 2u);
    EXPECT_LE(ticks.front(), -0.25 * hi);
    EXPECT_GE(ticks.back(), hi);
    EXPECT_LE(ticks.size(), 12u) << hi;
  }
}

TEST(FormatTickTest, Decimals) {
  EXPECT_EQ(FormatTick(4, 2), "4");
  EXPECT_EQ(FormatTick(0.6, 0.2), "0.6");
  EXPECT_EQ(FormatTick(-0.015, 0.005), "-0.015");
  EXPECT_EQ(FormatTick(-1e-17, 0.005), "0.000");
  EXPECT_EQ(FormatTick(2e6, 5e5), "2e+06");
  EXPECT_EQ(FormatTick(3e-7, 1e-7), "3e-07");
  EXPECT_EQ(FormatTick(2.5e6, 5e5), "2.5e+06");
  // Large values a small step apart keep the digits that tell them apart.
  EXPECT_EQ(FormatTick(13344.32912, 2e-5), "13344.32912");
  EXPECT_EQ(FormatTick(13344.32914, 2e-5), "13344.32914");
}

TEST(EscapeXmlTest, SpecialCharacters) {
  EXPECT_EQ(EscapeXml("a < b & c > \"d\" 'e'"),
            "a &lt; b &amp; c &gt; &quot;d&quot; &apos;e&apos;");
}

TEST(SvgPlotTest, ContainsTitleSeriesAndPanels) {
  SvgPlot plot("Reprojection error", "keyframes");
  SvgPanel& top = plot.AddPanel("final cost");
  top.AddSeries("global", {3, 4, 5, 6}, {10, 12, 15, 19}, "#d62728");
  top.AddSeries("relative", {3, 4, 5, 6}, {10.5, 12.1, 15.2, 19.4}, "#1f77b4");
  plot.AddPanel("global - relative")
      .AddSeries("difference", {3, 4, 5, 6}, {-0.5, -0.1, -0.2, -0.4}, "#333333", /*markers=*/true);
  const std::string svg = plot.ToSvg();
  ExpectWellFormed(svg);
  EXPECT_NE(svg.find("Reprojection error"), std::string::npos);
  EXPECT_NE(svg.find(">global<"), std::string::npos);
  EXPECT_NE(svg.find(">relative<"), std::string::npos);
  EXPECT_NE(svg.find(">difference<"), std::string::npos);
  EXPECT_NE(svg.find(">keyframes<"), std::string::npos);
  EXPECT_NE(svg.find("final cost"), std::string::npos);
  EXPECT_EQ(Count(svg, "<polyline"), 3u);
  EXPECT_EQ(Count(svg, "<circle"), 4u);  // Markers on the difference series only.
}

TEST(SvgPlotTest, EmptyAndSinglePointSeriesAreFinite) {
  SvgPlot empty("nothing", "x");
  ExpectWellFormed(empty.ToSvg());  // No panel at all.

  SvgPlot plot("single", "x");
  SvgPanel& panel = plot.AddPanel("y");
  panel.AddSeries("empty", {}, {}, "red");
  panel.AddSeries("one", {49}, {12345.6}, "blue");
  const std::string svg = plot.ToSvg();
  ExpectWellFormed(svg);
  EXPECT_EQ(Count(svg, "<circle"), 1u);  // A single point gets a marker.
  EXPECT_EQ(Count(svg, "<polyline"), 0u);
}

TEST(SvgPlotTest, NonFinitePointsAreSkipped) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  SvgPlot plot("gaps", "x");
  plot.AddPanel("y").AddSeries("gappy", {1, 2, 3, 4, 5, 6}, {1, nan, 3, 4, inf, 6}, "green");
  const std::string svg = plot.ToSvg();
  ExpectWellFormed(svg);
  EXPECT_EQ(Count(svg, "<polyline"), 1u);  // Points 3-4; 1 and 6 are isolated dots.
  EXPECT_EQ(Count(svg, "<circle"), 2u);
}

TEST(SvgPlotTest, EscapesLabels) {
  SvgPlot plot("cost < 5 & falling", "n <keyframes>");
  plot.AddPanel("a&b").AddSeries("x<y", {0, 1}, {0, 1}, "#000");
  const std::string svg = plot.ToSvg();
  ExpectWellFormed(svg);
  EXPECT_NE(svg.find("cost &lt; 5 &amp; falling"), std::string::npos);
  EXPECT_NE(svg.find("n &lt;keyframes&gt;"), std::string::npos);
  EXPECT_NE(svg.find("a&amp;b"), std::string::npos);
  EXPECT_NE(svg.find("x&lt;y"), std::string::npos);
  EXPECT_EQ(svg.find("x<y"), std::string::npos);
}

}  // namespace
}  // namespace rba

namespace rba {
namespace {

// The polyline's points, in pixels.
std::vector<std::pair<double, double>> PolylinePoints(const std::string& svg) {
  std::vector<std::pair<double, double>> points;
  const size_t at = svg.find("<polyline");
  const size_t begin = svg.find("points=\"", at) + 8;
  std::istringstream in(svg.substr(begin, svg.find('"', begin) - begin));
  std::string pair;
  while (in >> pair) {
    const size_t comma = pair.find(',');
    points.emplace_back(std::stod(pair.substr(0, comma)), std::stod(pair.substr(comma + 1)));
  }
  return points;
}

TEST(SvgPlotTest, EqualAspectGivesBothAxesTheSameScale) {
  SvgPlot plot("path from above", "x (m)");
  plot.set_equal_aspect(true);
  plot.AddPanel("z (m)").AddSeries("path", {0, 10, 10}, {0, 0, 1}, SeriesColor(0));
  const auto points = PolylinePoints(plot.ToSvg());
  ASSERT_EQ(points.size(), 3u);
  const double x_scale = (points[1].first - points[0].first) / 10.0;  // Pixels per unit.
  const double y_scale = (points[1].second - points[2].second) / 1.0;
  EXPECT_GT(x_scale, 0.0);
  EXPECT_NEAR(y_scale, x_scale, 0.01 * x_scale);
  // Without it, the one-unit rise fills the panel's height.
  SvgPlot free("path", "x");
  free.AddPanel("z").AddSeries("path", {0, 10, 10}, {0, 0, 1}, SeriesColor(0));
  const auto stretched = PolylinePoints(free.ToSvg());
  EXPECT_GT(stretched[1].second - stretched[2].second,
            2 * (stretched[1].first - stretched[0].first) / 10.0);
}

// The x of the legend's box (the white, translucent rect).
double LegendX(const std::string& svg) {
  const size_t at = svg.find("fill-opacity=\"0.85\"");
  const size_t rect = svg.rfind("<rect x=\"", at);
  return std::stod(svg.substr(rect + 9));
}

// The legend goes to the corner with the fewest points: top left unless the data fill it.
TEST(SvgPlotTest, LegendAvoidsTheData) {
  SvgPlot rising("rising", "x");
  rising.AddPanel("y").AddSeries("line", {0, 5, 10}, {0, 5, 10}, SeriesColor(0));
  SvgPlot falling("falling", "x");
  falling.AddPanel("y").AddSeries("line", {0, 5, 10}, {10, 5, 0}, SeriesColor(0));
  const double top_left = LegendX(rising.ToSvg());
  const double top_right = LegendX(falling.ToSvg());
  EXPECT_LT(top_left, 100.0);
  EXPECT_GT(top_right, 500.0);  // The plot is 760 px wide; the box is narrow.
}

// A cloud: no line, one path of small squares.
TEST(SvgPlotTest, CloudIsOnePathOfSquares) {
  SvgPlot plot("cloud", "x");
  SvgSeries& cloud = plot.AddPanel("y").AddSeries("points", {0, 1, 2, 3}, {3, 1, 2, 0}, "#777777");
  cloud.line = false;
  cloud.marker_radius = 1.0;
  const std::string svg = plot.ToSvg();
  EXPECT_EQ(Count(svg, "<polyline"), 0u);
  EXPECT_EQ(Count(svg, "<circle"), 0u);
  EXPECT_EQ(Count(svg, "<path fill=\"#777777\""), 1u);
  EXPECT_EQ(Count(svg, "h2.00v2.00h-2.00z"), 4u);
  EXPECT_EQ(Count(svg, "<g class=\"series\" data-series=\"0\">"), 1u);
  EXPECT_EQ(Count(svg, "<g class=\"legend\" data-series=\"0\">"), 1u);
}

TEST(SvgPlotTest, SeriesColorsAreAllDifferent) {
  std::set<std::string> seen;
  for (size_t i = 0; i < 200; ++i) {
    const std::string color = SeriesColor(i);
    EXPECT_EQ(color.size(), 7u) << color;
    EXPECT_TRUE(seen.insert(color).second) << "colour " << i << " repeats: " << color;
  }
}

}  // namespace
}  // namespace rba
