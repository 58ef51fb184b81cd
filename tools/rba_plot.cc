// rba_plot: line plots (SVG) of columns of CSV tables, for the figures of BENCHMARKS.md.
//
//   rba_plot --out=fig12a.svg --title="Local adjustment time" --x=keyframes
//     --series=scism:scism/adjustments.csv,full:full/adjustments.csv --panels=local_ms
//   (one command line)
//
// Every series (name:path) is one CSV table (tools/csv_table.h). --panels lists the panels,
// separated by ';', each a '+'-separated list of columns drawn in it (one line per series and
// column); --y_labels optionally names them, in the same order. A series without a panel's
// column is left out of that panel; a column that no series has is an error.
//
// Trajectories from above: --trajectories lists TUM trajectory files (name:path, as
// trajectory.txt, groundtruth.txt or rba_eval --aligned writes them), drawn in one panel with
// equal axes in the --plane of their coordinates (x z: the ground plane of a camera looking
// along z with y down).
//   rba_eval --estimate=out/trajectory.txt --groundtruth=gt.txt --aligned=out/aligned.txt
//   rba_plot --trajectories=truth:gt.txt,estimate:out/aligned.txt --out=path.svg
#include <gflags/gflags.h>

#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "rba/atomic_file.h"
#include "rba/trajectory_io.h"
#include "tools/csv_table.h"
#include "tools/json_report.h"
#include "tools/svg_plot.h"
#include "tools/tool_flags.h"

DEFINE_string(out, "", "Output SVG file.");
DEFINE_string(title, "", "Plot title.");
DEFINE_string(x, "", "Column of the x axis (in every series).");
DEFINE_string(x_label, "", "Label of the x axis (default: the column name).");
DEFINE_string(series, "", "Comma-separated name:path of the CSV tables.");
DEFINE_string(panels, "", "';'-separated panels, each a '+'-separated list of columns.");
DEFINE_string(y_labels, "", "';'-separated y-axis labels, one per panel (default: the columns).");
DEFINE_bool(markers, false, "Draw a dot at every point.");
DEFINE_string(trajectories, "",
              "Comma-separated name:path of TUM trajectories to draw from above instead of CSV "
              "columns (--x, --series, --panels not used).");
DEFINE_string(plane, "xz", "With --trajectories: the two coordinates drawn (xz, xy or yz).");

namespace rba {
namespace {

int Fail(const std::string& message) {
  std::cerr << "rba_plot: " << message << "\n";
  return 1;
}

std::vector<std::string> Split(const std::string& text, char separator) {
  std::vector<std::string> parts;
  std::stringstream in(text);
  std::string part;
  while (std::getline(in, part, separator)) parts.push_back(part);
  return parts;
}

// --trajectories: one equal-aspect panel, a line per trajectory.
int PlotTrajectories() {
  if (FLAGS_plane.size() != 2 || FLAGS_plane.find_first_not_of("xyz") != std::string::npos ||
      FLAGS_plane[0] == FLAGS_plane[1]) {
    return Fail("--plane must be two of x, y, z (xz, xy, yz), got '" + FLAGS_plane + "'");
  }
  const int a = FLAGS_plane[0] - 'x', b = FLAGS_plane[1] - 'x';
  SvgPlot plot(FLAGS_title,
               FLAGS_x_label.empty() ? std::string(1, FLAGS_plane[0]) + " (m)" : FLAGS_x_label);
  plot.set_equal_aspect(true);
  SvgPanel& panel = plot.AddPanel(FLAGS_y_labels.empty() ? std::string(1, FLAGS_plane[1]) + " (m)"
                                                         : FLAGS_y_labels);
  size_t color = 0;
  for (const std::string& item : Split(FLAGS_trajectories, ',')) {
    const size_t colon = item.find(':');
    if (colon == std::string::npos || colon == 0 || colon + 1 == item.size()) {
      return Fail("--trajectories: expected name:path, got '" + item + "'");
    }
    Trajectory trajectory;
    std::string error;
    if (!ReadTumTrajectory(item.substr(colon + 1), &trajectory, &error)) return Fail(error);
    if (trajectory.empty()) return Fail(item.substr(colon + 1) + ": no poses");
    std::vector<double> u, v;
    for (const StampedPose& pose : trajectory) {
      u.push_back(pose.T_world_camera.t[a]);
      v.push_back(pose.T_world_camera.t[b]);
    }
    panel.AddSeries(item.substr(0, colon), u, v, SeriesColor(color++), FLAGS_markers);
  }
  std::string error;
  if (!WriteFileAtomically(FLAGS_out, plot.ToSvg(), &error)) return Fail(error);
  return 0;
}

int Main() {
  if (FLAGS_out.empty()) return Fail("--out is required");
  if (!FLAGS_trajectories.empty()) return PlotTrajectories();
  if (FLAGS_x.empty()) return Fail("--x is required");
  if (FLAGS_series.empty()) return Fail("--series is required");
  if (FLAGS_panels.empty()) return Fail("--panels is required");
  struct Series {
    std::string name;
    CsvTable table;
  };
  std::vector<Series> series;
  for (const std::string& item : Split(FLAGS_series, ',')) {
    const size_t colon = item.find(':');
    if (colon == std::string::npos || colon == 0 || colon + 1 == item.size()) {
      return Fail("--series: expected name:path, got '" + item + "'");
    }
    Series s{item.substr(0, colon), {}};
    std::string error;
    if (!ReadCsvTable(item.substr(colon + 1), &s.table, &error)) return Fail(error);
    if (s.table.Find(FLAGS_x) < 0) {
      return Fail(item.substr(colon + 1) + ": no column '" + FLAGS_x + "' (--x)");
    }
    series.push_back(std::move(s));
  }
  const std::vector<std::string> panels = Split(FLAGS_panels, ';');
  const std::vector<std::string> labels = Split(FLAGS_y_labels, ';');
  if (!FLAGS_y_labels.empty() && labels.size() != panels.size()) {
    return Fail("--y_labels has " + std::to_string(labels.size()) + " labels for " +
                std::to_string(panels.size()) + " panels");
  }
  SvgPlot plot(FLAGS_title, FLAGS_x_label.empty() ? FLAGS_x : FLAGS_x_label);
  for (size_t p = 0; p < panels.size(); ++p) {
    const std::vector<std::string> columns = Split(panels[p], '+');
    SvgPanel& panel = plot.AddPanel(labels.empty() ? panels[p] : labels[p]);
    size_t color = 0;
    for (const std::string& column : columns) {
      bool found = false;
      for (const Series& s : series) {
        const int c = s.table.Find(column);
        if (c < 0) continue;
        found = true;
        const std::string name = columns.size() > 1 ? s.name + " " + column : s.name;
        panel.AddSeries(name, s.table.columns[s.table.Find(FLAGS_x)], s.table.columns[c],
                        SeriesColor(color++), FLAGS_markers);
      }
      if (!found) return Fail("no series has the column '" + column + "' (--panels)");
    }
  }
  std::string error;
  if (!WriteFileAtomically(FLAGS_out, plot.ToSvg(), &error)) return Fail(error);
  return 0;
}

}  // namespace
}  // namespace rba

int main(int argc, char** argv) {
  rba::ParseToolFlags({"rba_plot",
                       "Line plots (SVG) of CSV columns, or trajectories from above.\n"
                       "  rba_plot --out=F.svg --x=COLUMN --series=name:a.csv,... --panels=...\n"
                       "  rba_plot --out=F.svg --trajectories=truth:gt.txt,estimate:aligned.txt",
                       ""},
                      &argc, &argv);
  return rba::Main();
}
