#include "tools/svg_plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>
#include <utility>

namespace rba {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Layout, in pixels.
constexpr int kTitleHeight = 44;
constexpr int kYLabelSpace = 34;  // Left of the tick labels: the rotated y label.
constexpr int kMarginRight = 24;
constexpr int kPanelTop = 10;       // Inside a panel, above its plot area.
constexpr int kPanelBottom = 42;    // Inside a panel, below its plot area (tick labels).
constexpr int kXLabelHeight = 30;   // Below the last panel.
constexpr double kCharWidth = 7.0;  // Rough width of a 12 px sans-serif character.

double Pow10(int n) {
  double p = 1.0;
  for (int i = 0; i < std::abs(n) && i < 400; ++i) p *= 10.0;
  return p;
}

std::string Num(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.2f", v);
  return buffer;
}

struct Range {
  double lo = kInf;
  double hi = -kInf;
  void Add(double v) {
    if (!std::isfinite(v)) return;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  bool empty() const { return lo > hi; }
};

size_t Length(const SvgSeries& s) { return std::min(s.x.size(), s.y.size()); }

bool Finite(const SvgSeries& s, size_t i) { return std::isfinite(s.x[i]) && std::isfinite(s.y[i]); }

// Maps data to pixels for one panel's plot area.
struct Frame {
  double left, top, width, height;
  double x0, x1, y0, y1;
  double X(double x) const { return left + (x - x0) / (x1 - x0) * width; }
  double Y(double y) const { return top + height - (y - y0) / (y1 - y0) * height; }
};

void Text(std::ostringstream& out, double x, double y, const std::string& anchor,
          const std::string& text, const std::string& extra = "") {
  out << "<text x=\"" << Num(x) << "\" y=\"" << Num(y) << "\" text-anchor=\"" << anchor << "\""
      << extra << ">" << EscapeXml(text) << "</text>\n";
}

// The top left of the legend, in the corner of the plot area where a width x height box covers
// the fewest points of the panel's series and of their lines (sampled every 4 px): top left,
// top right, bottom left, bottom right, the first on a tie.
std::pair<double, double> LegendCorner(const SvgPanel& panel, const Frame& f, double width,
                                       double height) {
  const double lefts[2] = {f.left + 8, f.left + f.width - 8 - width};
  const double tops[2] = {f.top + 8, f.top + f.height - 8 - height};
  size_t counts[4] = {0, 0, 0, 0};
  auto count = [&](double x, double y) {
    for (int c = 0; c < 4; ++c) {
      const double l = lefts[c % 2], t = tops[c / 2];
      if (x >= l && x <= l + width && y >= t && y <= t + height) ++counts[c];
    }
  };
  for (const SvgSeries& s : panel.series) {
    const size_t n = Length(s);
    for (size_t i = 0; i < n; ++i) {
      if (!Finite(s, i)) continue;
      const double x = f.X(s.x[i]), y = f.Y(s.y[i]);
      count(x, y);
      if (!s.line || i + 1 >= n || !Finite(s, i + 1)) continue;
      const double dx = f.X(s.x[i + 1]) - x, dy = f.Y(s.y[i + 1]) - y;
      const int steps = std::min(1000, static_cast<int>(std::hypot(dx, dy) / 4.0));
      for (int k = 1; k < steps; ++k) {
        const double t = static_cast<double>(k) / steps;
        count(x + t * dx, y + t * dy);
      }
    }
  }
  const int best = static_cast<int>(std::min_element(counts, counts + 4) - counts);
  return {lefts[best % 2], tops[best / 2]};
}

void DrawPanel(const SvgPanel& panel, const Frame& f, const std::vector<double>& x_ticks,
               const std::vector<double>& y_ticks, std::ostringstream& out) {
  const double right = f.left + f.width;
  const double bottom = f.top + f.height;
  // Grid, zero line and tick labels.
  out << "<g stroke=\"#e3e3e3\" stroke-width=\"1\">\n";
  for (double t : x_ticks) {
    out << "<line x1=\"" << Num(f.X(t)) << "\" y1=\"" << Num(f.top) << "\" x2=\"" << Num(f.X(t))
        << "\" y2=\"" << Num(bottom) << "\"/>\n";
  }
  for (double t : y_ticks) {
    out << "<line x1=\"" << Num(f.left) << "\" y1=\"" << Num(f.Y(t)) << "\" x2=\"" << Num(right)
        << "\" y2=\"" << Num(f.Y(t)) << "\"/>\n";
  }
  out << "</g>\n";
  if (f.y0 < 0.0 && f.y1 > 0.0) {
    out << "<line x1=\"" << Num(f.left) << "\" y1=\"" << Num(f.Y(0)) << "\" x2=\"" << Num(right)
        << "\" y2=\"" << Num(f.Y(0)) << "\" stroke=\"#888888\" stroke-width=\"1\"/>\n";
  }
  out << "<rect x=\"" << Num(f.left) << "\" y=\"" << Num(f.top) << "\" width=\"" << Num(f.width)
      << "\" height=\"" << Num(f.height) << "\" fill=\"none\" stroke=\"#333333\"/>\n";
  const double x_step = x_ticks.size() > 1 ? x_ticks[1] - x_ticks[0] : 1.0;
  const double y_step = y_ticks.size() > 1 ? y_ticks[1] - y_ticks[0] : 1.0;
  for (double t : x_ticks) Text(out, f.X(t), bottom + 16, "middle", FormatTick(t, x_step));
  for (double t : y_ticks) Text(out, f.left - 6, f.Y(t) + 4, "end", FormatTick(t, y_step));
  const double mid = f.top + f.height / 2;
  Text(out, 16, mid, "middle", panel.y_label, " transform=\"rotate(-90 16 " + Num(mid) + ")\"");

  // Series: polylines through runs of finite points, dots where asked or where a run is a point.
  for (size_t index = 0; index < panel.series.size(); ++index) {
    const SvgSeries& s = panel.series[index];
    const size_t n = Length(s);
    out << "<g class=\"series\" data-series=\"" << index << "\">\n";
    std::vector<std::pair<double, double>> run;
    std::vector<std::pair<double, double>> dots;
    auto flush = [&]() {
      // A cloud's points, or an isolated point of a line (markers add every point below).
      if (!s.markers && (!s.line || run.size() == 1))
        dots.insert(dots.end(), run.begin(), run.end());
      if (run.size() >= 2 && s.line) {
        out << "<polyline fill=\"none\" stroke=\"" << EscapeXml(s.color)
            << "\" stroke-width=\"1.6\" points=\"";
        for (size_t i = 0; i < run.size(); ++i) {
          out << (i > 0 ? " " : "") << Num(run[i].first) << "," << Num(run[i].second);
        }
        out << "\"/>\n";
      }
      run.clear();
    };
    for (size_t i = 0; i < n; ++i) {
      if (!Finite(s, i)) {
        flush();
        continue;
      }
      const std::pair<double, double> p(f.X(s.x[i]), f.Y(s.y[i]));
      run.push_back(p);
      if (s.markers) dots.push_back(p);
    }
    flush();
    if (s.marker_radius <= 1.5) {
      if (!dots.empty()) {
        const double side = 2 * s.marker_radius;
        out << "<path fill=\"" << EscapeXml(s.color) << "\" d=\"";
        for (const auto& p : dots) {
          out << "M" << Num(p.first - s.marker_radius) << " " << Num(p.second - s.marker_radius)
              << "h" << Num(side) << "v" << Num(side) << "h-" << Num(side) << "z";
        }
        out << "\"/>\n";
      }
    } else {
      for (const auto& p : dots) {
        out << "<circle cx=\"" << Num(p.first) << "\" cy=\"" << Num(p.second) << "\" r=\""
            << Num(s.marker_radius) << "\" fill=\"" << EscapeXml(s.color) << "\"/>\n";
      }
    }
    out << "</g>\n";
  }

  // Legend, inside the plot area, in the corner that hides the fewest points.
  if (panel.series.empty()) return;
  size_t longest = 0;
  for (const SvgSeries& s : panel.series) longest = std::max(longest, s.name.size());
  const double width = 40 + kCharWidth * static_cast<double>(longest);
  const double height = 8 + 18 * static_cast<double>(panel.series.size());
  const auto [x0, top] = LegendCorner(panel, f, width, height);
  out << "<rect x=\"" << Num(x0) << "\" y=\"" << Num(top) << "\" width=\"" << Num(width)
      << "\" height=\"" << Num(height)
      << "\" fill=\"white\" fill-opacity=\"0.85\" stroke=\"#bbbbbb\"/>\n";
  for (size_t i = 0; i < panel.series.size(); ++i) {
    const SvgSeries& s = panel.series[i];
    const double y = top + 4 + 18 * static_cast<double>(i) + 9;
    out << "<g class=\"legend\" data-series=\"" << i << "\">\n";
    out << "<line x1=\"" << Num(x0 + 6) << "\" y1=\"" << Num(y) << "\" x2=\"" << Num(x0 + 28)
        << "\" y2=\"" << Num(y) << "\" stroke=\"" << EscapeXml(s.color)
        << "\" stroke-width=\"2.5\"/>\n";
    Text(out, x0 + 34, y + 4, "start", s.name);
    out << "</g>\n";
  }
}

}  // namespace

SvgSeries& SvgPanel::AddSeries(const std::string& name, const std::vector<double>& x,
                               const std::vector<double>& y, const std::string& color,
                               bool markers) {
  SvgSeries s;
  s.name = name;
  s.x = x;
  s.y = y;
  s.color = color;
  s.markers = markers;
  series.push_back(std::move(s));
  return series.back();
}

SvgPanel& SvgPlot::AddPanel(const std::string& y_label) {
  panels_.push_back({y_label, {}});
  return panels_.back();
}

std::string SvgPlot::ToSvg() const {
  const int num_panels = std::max<int>(1, static_cast<int>(panels_.size()));
  const int height = kTitleHeight + num_panels * panel_height_ + kXLabelHeight;
  std::ostringstream out;
  out << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << width_ << "\" height=\"" << height
      << "\" viewBox=\"0 0 " << width_ << " " << height
      << "\" font-family=\"sans-serif\" font-size=\"12\">\n";
  out << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  Text(out, width_ / 2.0, 26, "middle", title_, " font-size=\"16\" font-weight=\"bold\"");

  // The panels share the x axis.
  Range x_range;
  for (const SvgPanel& panel : panels_) {
    for (const SvgSeries& s : panel.series) {
      for (size_t i = 0; i < Length(s); ++i) {
        if (Finite(s, i)) x_range.Add(s.x[i]);
      }
    }
  }
  const std::vector<double> x_ticks =
      x_range.empty() ? NiceTicks(0, 1) : NiceTicks(x_range.lo, x_range.hi, 8);
  // Each panel's y ticks; the left margin fits the longest tick label of any panel, so that the
  // panels line up.
  std::vector<std::vector<double>> y_ticks;
  size_t longest_label = 1;
  for (const SvgPanel& panel : panels_) {
    Range y_range;
    for (const SvgSeries& s : panel.series) {
      for (size_t i = 0; i < Length(s); ++i) {
        if (Finite(s, i)) y_range.Add(s.y[i]);
      }
    }
    y_ticks.push_back(y_range.empty() ? NiceTicks(0, 1) : NiceTicks(y_range.lo, y_range.hi, 5));
    const std::vector<double>& ticks = y_ticks.back();
    for (double t : ticks)
      longest_label = std::max(longest_label, FormatTick(t, ticks[1] - ticks[0]).size());
  }
  const double margin_left = kYLabelSpace + 8 + kCharWidth * static_cast<double>(longest_label);
  const double plot_width = std::max(10.0, width_ - margin_left - kMarginRight);
  const double plot_height = std::max(10, panel_height_ - kPanelTop - kPanelBottom);
  for (size_t p = 0; p < panels_.size(); ++p) {
    Frame frame{margin_left,
                static_cast<double>(kTitleHeight + static_cast<int>(p) * panel_height_ + kPanelTop),
                plot_width,
                plot_height,
                x_ticks.front(),
                x_ticks.back(),
                y_ticks[p].front(),
                y_ticks[p].back()};
    std::vector<double> panel_x_ticks = x_ticks;
    if (equal_aspect_) {
      // The same units per pixel on both axes: the tighter axis is widened about its centre,
      // and the ticks are those of the widened ranges that fall inside them.
      const double per_pixel =
          std::max((frame.x1 - frame.x0) / frame.width, (frame.y1 - frame.y0) / frame.height);
      const double cx = 0.5 * (frame.x0 + frame.x1), cy = 0.5 * (frame.y0 + frame.y1);
      frame.x0 = cx - 0.5 * per_pixel * frame.width;
      frame.x1 = cx + 0.5 * per_pixel * frame.width;
      frame.y0 = cy - 0.5 * per_pixel * frame.height;
      frame.y1 = cy + 0.5 * per_pixel * frame.height;
      auto inside = [](std::vector<double> ticks, double lo, double hi) {
        std::vector<double> kept;
        for (double t : ticks) {
          if (t >= lo - 1e-9 * (hi - lo) && t <= hi + 1e-9 * (hi - lo)) kept.push_back(t);
        }
        return kept.size() >= 2 ? kept : ticks;
      };
      panel_x_ticks = inside(NiceTicks(frame.x0, frame.x1, 8), frame.x0, frame.x1);
      y_ticks[p] = inside(NiceTicks(frame.y0, frame.y1, 5), frame.y0, frame.y1);
    }
    out << "<g class=\"panel\">\n";
    DrawPanel(panels_[p], frame, panel_x_ticks, y_ticks[p], out);
    out << "</g>\n";
  }
  Text(out, margin_left + plot_width / 2, height - 10, "middle", x_label_);
  out << "</svg>\n";
  return out.str();
}

std::vector<double> NiceTicks(double lo, double hi, int target_count) {
  if (!std::isfinite(lo) || !std::isfinite(hi)) return {0.0, 1.0};
  if (lo > hi) std::swap(lo, hi);
  const double magnitude = std::max(std::abs(lo), std::abs(hi));
  if (hi - lo <= 1e-9 * magnitude || hi == lo) {
    const double pad = magnitude > 0.0 ? 0.1 * magnitude : 1.0;
    lo -= pad;
    hi += pad;
  }
  const double raw = (hi - lo) / std::max(1, target_count);
  if (!std::isfinite(raw) || raw <= 0.0) return {lo, hi};
  int exponent = static_cast<int>(std::floor(std::log10(raw)));
  const double fraction = raw / std::pow(10.0, exponent);
  const double slack = 1.0 + 1e-9;  // So that 2.0000000001 from rounding still gives 2.
  int mantissa = fraction <= slack ? 1 : fraction <= 2 * slack ? 2 : fraction <= 5 * slack ? 5 : 10;
  if (mantissa == 10) {
    mantissa = 1;
    ++exponent;
  }
  // index * mantissa * 10^exponent, dividing by an exact power of ten for negative exponents so
  // that e.g. 0.6 comes out as the double nearest 0.6, not 3 * 0.2.
  const double power = Pow10(exponent);
  auto tick = [&](long long index) {
    const double units = static_cast<double>(index) * mantissa;
    return exponent >= 0 ? units * power : units / power;
  };
  const double step = tick(1);
  const auto first = static_cast<long long>(std::floor(lo / step + 1e-9));
  const auto last = static_cast<long long>(std::ceil(hi / step - 1e-9));
  std::vector<double> ticks;
  for (long long i = first; i <= last && ticks.size() < 1000; ++i) ticks.push_back(tick(i));
  if (ticks.size() < 2) ticks = {tick(first), tick(first + 1)};
  return ticks;
}

std::string FormatTick(double value, double step) {
  step = std::abs(step);
  if (!std::isfinite(step) || step == 0.0) step = 1.0;
  if (std::abs(value) < 1e-9 * step) value = 0.0;
  char buffer[40];
  if (std::max(std::abs(value), step) >= 1e6 || step < 1e-4) {
    // Enough significant digits that neighbouring ticks differ.
    const int digits = static_cast<int>(std::floor(std::log10(std::max(std::abs(value), step)))) -
                       static_cast<int>(std::floor(std::log10(step))) + 1;
    std::snprintf(buffer, sizeof(buffer), "%.*g", std::clamp(digits, 1, 15), value);
  } else {
    const int decimals = step >= 1.0 ? 0 : static_cast<int>(std::ceil(-std::log10(step) - 1e-9));
    std::snprintf(buffer, sizeof(buffer), "%.*f", decimals, value);
  }
  std::string text = buffer;
  if (text.find_first_not_of("-0.") == std::string::npos && text[0] == '-') text.erase(0, 1);
  return text;
}

std::string SeriesColor(size_t index) {
  static const char* kTableau[] = {"#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd",
                                   "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"};
  if (index < 10) return kTableau[index];
  // HSL to RGB with the hue stepped by the golden angle, lightness alternating.
  const double h = std::fmod(137.50776 * static_cast<double>(index - 10), 360.0) / 60.0;
  const double l = (index % 2 == 0) ? 0.38 : 0.55;
  const double s = 0.75;
  const double c = (1.0 - std::abs(2.0 * l - 1.0)) * s;
  const double x = c * (1.0 - std::abs(std::fmod(h, 2.0) - 1.0));
  double r = 0, g = 0, b = 0;
  if (h < 1)
    r = c, g = x;
  else if (h < 2)
    r = x, g = c;
  else if (h < 3)
    g = c, b = x;
  else if (h < 4)
    g = x, b = c;
  else if (h < 5)
    r = x, b = c;
  else
    r = c, b = x;
  const double m = l - c / 2.0;
  char buffer[8];
  std::snprintf(
      buffer, sizeof(buffer), "#%02x%02x%02x", static_cast<int>(std::lround(255 * (r + m))),
      static_cast<int>(std::lround(255 * (g + m))), static_cast<int>(std::lround(255 * (b + m))));
  return buffer;
}

std::string EscapeXml(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (char c : text) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&apos;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

}  // namespace rba
