#include "tools/html_report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>

namespace rba {
namespace {

// The page's style and script. The script records its own errors on <body> (data-script-error)
// and says it ran to the end (data-script="ran"), so that a test in a headless browser can tell.
constexpr char kHead[] = R"(<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<style>
body { font-family: sans-serif; margin: 1.5em auto; max-width: 1100px; padding: 0 1em; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.15em; margin-top: 1.8em; }
p.caption { color: #555; margin: 0.2em 0 0.6em; }
svg { max-width: 100%; height: auto; border: 1px solid #ddd; }
svg .legend { cursor: pointer; }
table.report { border-collapse: collapse; font-size: 0.92em; }
table.report td { border-bottom: 1px solid #e4e4e4; padding: 0.2em 1em 0.2em 0.3em; }
table.report td:first-child { font-family: monospace; }
</style>
<script>
window.addEventListener('error', function (e) {
  document.body.setAttribute('data-script-error', String(e.message));
});
</script>
)";

constexpr char kScript[] = R"(<script>
// A click on a legend entry hides or shows its series.
document.querySelectorAll('svg g.legend').forEach(function (entry) {
  entry.addEventListener('click', function () {
    var panel = entry.closest('g.panel');
    var series = panel.querySelector('g.series[data-series="' + entry.dataset.series + '"]');
    if (!series) return;
    var hidden = series.style.display === 'none';
    series.style.display = hidden ? '' : 'none';
    entry.style.opacity = hidden ? '1' : '0.35';
  });
});
document.body.setAttribute('data-script', 'ran');
</script>
)";

std::string Escape(const std::string& text) { return EscapeXml(text); }

// A JSON value for the table: a string unquoted and unescaped, a number shortened.
std::string DisplayValue(const std::string& json) {
  if (json.size() >= 2 && json.front() == '"' && json.back() == '"') {
    std::string out;
    for (size_t i = 1; i + 1 < json.size(); ++i) {
      if (json[i] == '\\' && i + 2 < json.size()) {
        const char c = json[++i];
        out += c == 'n' ? '\n' : c == 't' ? '\t' : c;
      } else {
        out += json[i];
      }
    }
    return out;
  }
  char* end = nullptr;
  const double value = std::strtod(json.c_str(), &end);
  if (!json.empty() && end == json.c_str() + json.size() &&
      json.find_first_of(".eE") != json.npos) {
    char buffer[32];
    std::snprintf(buffer, sizeof(buffer), "%.6g", value);
    return buffer;
  }
  return json;
}

double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[static_cast<size_t>(q * static_cast<double>(v.size() - 1) + 0.5)];
}

const char* kAxisNames[] = {"x", "y", "z"};

}  // namespace

void HtmlPage::AddParagraph(const std::string& text) { body_ += "<p>" + Escape(text) + "</p>\n"; }

void HtmlPage::AddPlot(const std::string& heading, const std::string& caption,
                       const SvgPlot& plot) {
  AddSvg(heading, caption, plot.ToSvg());
}

void HtmlPage::AddSvg(const std::string& heading, const std::string& caption,
                      const std::string& svg) {
  body_ += "<section class=\"plot\">\n<h2>" + Escape(heading) + "</h2>\n";
  if (!caption.empty()) body_ += "<p class=\"caption\">" + Escape(caption) + "</p>\n";
  const size_t start = svg.find("<svg");
  body_ += start == std::string::npos ? svg : svg.substr(start);
  body_ += "</section>\n";
}

void HtmlPage::AddTable(const std::string& heading, const JsonReport& report) {
  body_ += "<section>\n<h2>" + Escape(heading) + "</h2>\n<table class=\"report\">\n";
  for (const auto& [key, value] : report.entries()) {
    body_ += "<tr><td>" + Escape(key) + "</td><td>" + Escape(DisplayValue(value)) + "</td></tr>\n";
  }
  body_ += "</table>\n</section>\n";
}

std::string HtmlPage::ToHtml() const {
  return "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<title>" + Escape(title_) + "</title>\n" +
         kHead + "</head>\n<body>\n<h1>" + Escape(title_) + "</h1>\n" + body_ + kScript +
         "</body>\n</html>\n";
}

bool ReprojectionDue(size_t keyframes) {
  if (keyframes <= 100) return true;
  return keyframes % (keyframes <= 1000 ? 10 : 100) == 0;
}

std::pair<int, int> TopViewAxes(const std::vector<Eigen::Vector3d>& points) {
  if (points.size() < 2) return {0, 1};
  Eigen::Vector3d lo = points[0], hi = points[0];
  for (const Eigen::Vector3d& p : points) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const Eigen::Vector3d spread = hi - lo;
  int dropped = 0;
  for (int a = 1; a < 3; ++a) {
    if (spread[a] < spread[dropped]) dropped = a;
  }
  return dropped == 0   ? std::pair<int, int>{1, 2}
         : dropped == 1 ? std::pair<int, int>{0, 2}
                        : std::pair<int, int>{0, 1};
}

namespace {

struct TopView {
  std::pair<int, int> axes;
  std::string unit;  // " (m)" after alignment, " (map units)" without.
  std::vector<double> Coordinate(const std::vector<Eigen::Vector3d>& points, int axis) const {
    std::vector<double> out;
    out.reserve(points.size());
    for (const Eigen::Vector3d& p : points) out.push_back(p[axis]);
    return out;
  }
  void Add(SvgPanel* panel, const std::string& name, const std::vector<Eigen::Vector3d>& points,
           size_t color, bool line, double radius) const {
    SvgSeries& s = panel->AddSeries(name, Coordinate(points, axes.first),
                                    Coordinate(points, axes.second), SeriesColor(color));
    s.line = line;  // Without a line: a cloud of dots of `radius`.
    s.marker_radius = radius;
  }
};

std::vector<Eigen::Vector3d> Positions(const Trajectory& trajectory, const Similarity3* alignment) {
  std::vector<Eigen::Vector3d> out;
  out.reserve(trajectory.size());
  for (const StampedPose& pose : trajectory) {
    out.push_back(alignment != nullptr ? (*alignment) * pose.T_world_camera.t
                                       : pose.T_world_camera.t);
  }
  return out;
}

// The map points inside the box of their 2nd to 98th percentiles on each axis (grown by a
// tenth, and to hold the trajectory), at most `limit` of them, evenly spread over their order;
// *dropped counts those left out of the box.
std::vector<Eigen::Vector3d> PointsToDraw(const std::vector<Eigen::Vector3d>& points,
                                          const std::vector<Eigen::Vector3d>& path, size_t limit,
                                          size_t* dropped) {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  for (int a = 0; a < 3; ++a) {
    std::vector<double> values;
    for (const Eigen::Vector3d& p : points) values.push_back(p[a]);
    if (!values.empty()) {
      const double q0 = Quantile(values, 0.02), q1 = Quantile(values, 0.98);
      lo[a] = q0 - 0.1 * (q1 - q0);
      hi[a] = q1 + 0.1 * (q1 - q0);
    }
    for (const Eigen::Vector3d& p : path) {
      lo[a] = std::min(lo[a], p[a]);
      hi[a] = std::max(hi[a], p[a]);
    }
  }
  std::vector<Eigen::Vector3d> inside;
  for (const Eigen::Vector3d& p : points) {
    if ((p.array() >= lo.array()).all() && (p.array() <= hi.array()).all()) inside.push_back(p);
  }
  *dropped = points.size() - inside.size();
  if (inside.size() <= limit) return inside;
  std::vector<Eigen::Vector3d> kept;
  for (size_t i = 0; i < limit; ++i) kept.push_back(inside[i * inside.size() / limit]);
  return kept;
}

}  // namespace

std::string ReconstructionPage(const ReconstructionRecord& record, const JsonReport& report) {
  HtmlPage page(record.title);
  if (!record.description.empty()) page.AddParagraph(record.description);
  const Similarity3* alignment = record.has_alignment ? &record.alignment : nullptr;
  const std::vector<Eigen::Vector3d> path = Positions(record.trajectory, alignment);
  // The ground truth over the frames tracked, not the whole sequence's.
  Trajectory ground_truth;
  if (!record.trajectory.empty()) {
    const auto [first, last] = std::minmax_element(
        record.trajectory.begin(), record.trajectory.end(),
        [](const StampedPose& a, const StampedPose& b) { return a.timestamp < b.timestamp; });
    for (const StampedPose& pose : record.ground_truth) {
      if (pose.timestamp >= first->timestamp && pose.timestamp <= last->timestamp) {
        ground_truth.push_back(pose);
      }
    }
  }
  const std::vector<Eigen::Vector3d> truth = Positions(ground_truth, nullptr);
  TopView view;
  view.axes = TopViewAxes(alignment != nullptr && !truth.empty() ? truth : path);
  view.unit = alignment != nullptr ? " (m)" : " (map units)";
  const std::string plane =
      std::string(kAxisNames[view.axes.first]) + "-" + kAxisNames[view.axes.second] + " plane";
  {
    SvgPlot plot("Trajectory from above", kAxisNames[view.axes.first] + view.unit);
    plot.set_equal_aspect(true);
    plot.set_panel_height(560);
    SvgPanel& panel = plot.AddPanel(kAxisNames[view.axes.second] + view.unit);
    if (alignment != nullptr) view.Add(&panel, "ground truth", truth, 7, true, 3.0);
    view.Add(&panel, alignment != nullptr ? "estimate (aligned)" : "estimate", path, 0, true, 3.0);
    char caption[256];
    if (alignment != nullptr) {
      std::snprintf(caption, sizeof(caption),
                    "Every tracked frame's camera centre on the %s, after the similarity "
                    "alignment onto the ground truth (scale %.4g).",
                    plane.c_str(), record.alignment.scale);
    } else {
      std::snprintf(caption, sizeof(caption),
                    "Every tracked frame's camera centre on the %s (no ground truth: the map's "
                    "own frame and, for a monocular run, arbitrary scale).",
                    plane.c_str());
    }
    page.AddPlot("Trajectory", caption, plot);
  }
  {
    std::vector<Eigen::Vector3d> points = record.map_points, centres = record.keyframe_centres;
    if (alignment != nullptr) {
      for (Eigen::Vector3d& p : points) p = (*alignment) * p;
      for (Eigen::Vector3d& c : centres) c = (*alignment) * c;
    }
    size_t dropped = 0;
    const std::vector<Eigen::Vector3d> drawn = PointsToDraw(points, centres, 20000, &dropped);
    SvgPlot plot("Map from above", kAxisNames[view.axes.first] + view.unit);
    plot.set_equal_aspect(true);
    plot.set_panel_height(560);
    SvgPanel& panel = plot.AddPanel(kAxisNames[view.axes.second] + view.unit);
    view.Add(&panel, "landmarks", drawn, 7, false, 0.8);
    view.Add(&panel, "keyframes", centres, 1, true, 3.0);
    char caption[256];
    std::snprintf(caption, sizeof(caption),
                  "%zu landmarks and %zu keyframe centres on the %s; %zu far landmarks (outside "
                  "their 2nd-98th percentiles) not drawn, %zu drawn.",
                  points.size(), centres.size(), plane.c_str(), dropped, drawn.size());
    page.AddPlot("Map", caption, plot);
  }
  std::vector<double> index, tracking_ms, mapping_ms, found, attempted, lost_index, lost_zero;
  std::vector<double> keyframe_index, keyframe_found;
  for (const FrameRecord& f : record.frames) {
    const double i = static_cast<double>(f.index);
    const double nan = std::numeric_limits<double>::quiet_NaN();
    index.push_back(i);
    // A frame that was not tracked breaks the lines (its times are still in the report's
    // medians).
    tracking_ms.push_back(f.tracked || f.lost ? f.tracking_ms : nan);
    mapping_ms.push_back(f.mapping_ms);
    found.push_back(f.tracked || f.lost ? f.found : nan);
    attempted.push_back(f.tracked || f.lost ? f.attempted : nan);
    if (f.lost) {
      lost_index.push_back(i);
      lost_zero.push_back(0.0);
    }
    if (f.keyframe) {
      keyframe_index.push_back(i);
      keyframe_found.push_back(f.found);
    }
  }
  {
    SvgPlot plot("Time per frame", "frame");
    plot.AddPanel("tracking ms").AddSeries("tracking", index, tracking_ms, SeriesColor(0));
    plot.AddPanel("mapping ms")
        .AddSeries("keyframe insertion and adjustments", index, mapping_ms, SeriesColor(1));
    page.AddPlot("Tracking and mapping time",
                 "Wall time of each frame's tracking, and of the mapping work done after it "
                 "(with --threaded_mapping that runs in its own thread and shows here only as "
                 "the hand-over).",
                 plot);
  }
  {
    std::vector<double> keyframes(record.adjustment_map_keyframes.begin(),
                                  record.adjustment_map_keyframes.end());
    SvgPlot plot("Adjustment time per keyframe", "keyframes in the map");
    plot.AddPanel("adjustment ms")
        .AddSeries("foreground adjustment", keyframes, record.adjustment_ms, SeriesColor(2),
                   record.adjustment_ms.size() <= 60);
    page.AddPlot("Adjustment time",
                 "Each foreground adjustment of the mapping (the one the tracker waits for) "
                 "against the map's size when it started (adjustments.csv).",
                 plot);
  }
  {
    SvgPlot plot("Landmarks found per frame", "frame");
    SvgPanel& panel = plot.AddPanel("landmarks");
    panel.AddSeries("searched", index, attempted, SeriesColor(7));
    panel.AddSeries("found", index, found, SeriesColor(0));
    panel.AddSeries("keyframe", keyframe_index, keyframe_found, SeriesColor(2), true).line = false;
    if (!lost_index.empty()) {
      panel.AddSeries("lost", lost_index, lost_zero, SeriesColor(1), true).line = false;
    }
    page.AddPlot("Found landmarks",
                 "The landmarks the tracker searched for and found in each frame; dots mark "
                 "keyframes and lost frames.",
                 plot);
  }
  {
    std::vector<double> x, y;
    for (const auto& [frame, px] : record.reprojection_px) {
      x.push_back(static_cast<double>(frame));
      y.push_back(px);
    }
    SvgPlot plot("Reprojection error over the run", "frame");
    plot.AddPanel("RMS px").AddSeries("map RMS reprojection error", x, y, SeriesColor(4),
                                      x.size() <= 60);
    page.AddPlot("Reprojection error",
                 record.reprojection_px.empty()
                     ? record.reprojection_note
                     : "The RMS reprojection error of the map's inlier measurements, pixels, "
                       "after keyframes were mapped (each of the first 100, every 10th to "
                       "1000, every 100th beyond) and after the final adjustment.",
                 plot);
  }
  page.AddTable("Report (report.json)", report);
  return page.ToHtml();
}

}  // namespace rba
