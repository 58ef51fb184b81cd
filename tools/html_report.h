// A report to look at: one self-contained HTML page (inline SVG plots from tools/svg_plot.h, a
// table of a JsonReport's fields, and a short inline script of its own that toggles a series
// when its legend entry is clicked; nothing from the network), written beside a tool's other
// outputs as report.html.
//
//   HtmlPage page("rba_bench: global vs relative frame");
//   page.AddPlot("Reprojection error", "the final cost after each step", error_plot);
//   page.AddTable("Summary", report);
//   set.Add("report.html", page.ToHtml(), &error);
//
// ReconstructionPage builds rba_reconstruct's page from a ReconstructionRecord.
#ifndef TOOLS_HTML_REPORT_H_
#define TOOLS_HTML_REPORT_H_

#include <Eigen/Core>
#include <string>
#include <utility>
#include <vector>

#include "rba/stamped_pose.h"
#include "rba/trajectory_io.h"
#include "tools/json_report.h"
#include "tools/svg_plot.h"

namespace rba {

class HtmlPage {
 public:
  explicit HtmlPage(std::string title) : title_(std::move(title)) {}

  // A paragraph of plain text (escaped).
  void AddParagraph(const std::string& text);
  // A section with a heading, a caption (plain text, may be empty) and the plot as inline SVG.
  void AddPlot(const std::string& heading, const std::string& caption, const SvgPlot& plot);
  // A section with an SVG made elsewhere (an SVG file that a script gathers): inserted as it is,
  // so it must be trusted SVG text starting with "<svg" (an XML declaration before it is
  // dropped).
  void AddSvg(const std::string& heading, const std::string& caption, const std::string& svg);
  // The report's fields as a two-column table (<table class="report">, one row per field):
  // strings unquoted, numbers with at most 6 significant digits, arrays as they are.
  void AddTable(const std::string& heading, const JsonReport& report);

  std::string ToHtml() const;

 private:
  std::string title_;
  std::string body_;
};

// What rba_reconstruct's page shows, gathered during the run.
struct FrameRecord {
  size_t index = 0;  // In the dataset's frames (after --first_frame/--step).
  bool tracked = false;
  bool lost = false;
  bool keyframe = false;  // A keyframe was made from this frame.
  int found = 0;          // Landmarks found of those searched.
  int attempted = 0;
  double tracking_ms = 0.0;
  double mapping_ms = 0.0;  // Keyframe insertion and adjustments after this frame.
};

struct ReconstructionRecord {
  std::string title;        // The page's title.
  std::string description;  // A paragraph under it (the dataset, its camera).
  std::vector<FrameRecord> frames;
  Trajectory trajectory;    // Tracked frames, camera in world.
  Trajectory ground_truth;  // Empty when the dataset has none.
  // The alignment of the trajectory onto the ground truth (ground truth ~= S * estimate); used
  // only with has_alignment.
  bool has_alignment = false;
  Similarity3 alignment;
  std::vector<Eigen::Vector3d> map_points;        // Landmarks, world frame.
  std::vector<Eigen::Vector3d> keyframe_centres;  // World frame.
  // Each foreground adjustment of the mapping: its time and the keyframes in the map then.
  std::vector<double> adjustment_ms;
  std::vector<int> adjustment_map_keyframes;
  // The map's RMS reprojection error after some keyframes: (frame index, pixels).
  std::vector<std::pair<size_t, double>> reprojection_px;
  std::string reprojection_note;  // Why reprojection_px is empty, when it is.
};

// Whether the reprojection curve samples the map when it has `keyframes` keyframes: at each of
// the first 100, every 10th to 1000, every 100th beyond (each sample costs a pass over every
// measurement, so a long run's samples cost about as much as a short run's).
bool ReprojectionDue(size_t keyframes);

// The two coordinate axes (0 x, 1 y, 2 z; the first smaller) along which `points` spread most:
// the view from above drops the third. {0, 1} for fewer than two points.
std::pair<int, int> TopViewAxes(const std::vector<Eigen::Vector3d>& points);

// rba_reconstruct's page: the trajectory from above (equal aspect) against the aligned ground
// truth, the map points from above, tracking and mapping time per frame, adjustment time per
// adjustment, landmarks found per frame, the reprojection error over the run, and the report.
std::string ReconstructionPage(const ReconstructionRecord& record, const JsonReport& report);

}  // namespace rba

#endif  // TOOLS_HTML_REPORT_H_
