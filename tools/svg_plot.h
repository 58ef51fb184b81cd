// A small self-contained SVG line-plot writer for the tools' reports: one or more panels stacked
// vertically that share the x axis, each with named series (lines, with markers where asked or
// where a series has a single point), automatic axis ranges with "nice" ticks, and a legend in
// the corner of the plot that hides the fewest points.
// Non-finite points are skipped (a line breaks there), so the output never contains "nan".
// Each panel is a <g class="panel">, each series in it a <g class="series" data-series="N"> and
// its legend entry a <g class="legend" data-series="N"> (N its index in the panel), for a page's
// script to toggle (tools/html_report.h).
//
//   SvgPlot plot("Reprojection error", "keyframes");
//   SvgPanel& top = plot.AddPanel("final cost");
//   top.AddSeries("global", x, global_cost, "#d62728");
//   top.AddSeries("relative", x, relative_cost, "#1f77b4");
//   WriteFileAtomically("error.svg", plot.ToSvg(), &error);
#ifndef TOOLS_SVG_PLOT_H_
#define TOOLS_SVG_PLOT_H_

#include <string>
#include <vector>

namespace rba {

struct SvgSeries {
  std::string name;
  std::vector<double> x;
  std::vector<double> y;  // Same length as x (extra values of the longer one are ignored).
  std::string color = "#1f77b4";
  bool markers = false;  // A dot at every point (always drawn for a single point).
  bool line = true;      // Lines between consecutive points (false: a cloud of dots).
  // A dot's radius, pixels; dots of at most 1.5 px are drawn as squares in one path, so that a
  // cloud of thousands of points stays small.
  double marker_radius = 3.0;
};

struct SvgPanel {
  std::string y_label;
  std::vector<SvgSeries> series;

  SvgSeries& AddSeries(const std::string& name, const std::vector<double>& x,
                       const std::vector<double>& y, const std::string& color,
                       bool markers = false);
};

class SvgPlot {
 public:
  SvgPlot(std::string title, std::string x_label) : title_(title), x_label_(x_label) {}

  // Panels are drawn top to bottom in the order added. The reference stays valid until the
  // next AddPanel.
  SvgPanel& AddPanel(const std::string& y_label);
  const std::vector<SvgPanel>& panels() const { return panels_; }

  void set_width(int pixels) { width_ = pixels; }
  void set_panel_height(int pixels) { panel_height_ = pixels; }
  // One unit is as long on the x axis as on the y axis (a trajectory seen from above); each
  // panel's ranges are widened around their centre to fit. Ticks then need not meet the frame.
  void set_equal_aspect(bool equal) { equal_aspect_ = equal; }

  std::string ToSvg() const;

 private:
  std::string title_;
  std::string x_label_;
  std::vector<SvgPanel> panels_;
  int width_ = 760;
  int panel_height_ = 280;
  bool equal_aspect_ = false;
};

// Colour `index` of a palette whose colours all differ: ten well-separated ones (Tableau's),
// then hues around the colour wheel by the golden angle, lighter and darker in turn.
std::string SeriesColor(size_t index);

// Tick values covering [lo, hi]: multiples of a step of 1, 2 or 5 times a power of ten, chosen
// so that there are about target_count intervals, from the largest multiple <= lo to the
// smallest >= hi. A degenerate or inverted range is widened around its value first; non-finite
// input gives {0, 1}.
std::vector<double> NiceTicks(double lo, double hi, int target_count = 5);

// A tick label: as many decimals as the step needs, or for very large values or tiny steps the
// shortest %g form whose significant digits still tell ticks a step apart; never "-0".
std::string FormatTick(double value, double step);

// Escapes &, <, >, " and ' for XML text and attribute values.
std::string EscapeXml(const std::string& text);

}  // namespace rba

#endif  // TOOLS_SVG_PLOT_H_
