#include "tools/run_progress.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>

namespace rba {

std::string FormatDuration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0.0) return "?";
  const long long total = std::llround(seconds);
  char buffer[32];
  if (total >= 3600) {
    std::snprintf(buffer, sizeof(buffer), "%lld:%02lld:%02lld", total / 3600, total / 60 % 60,
                  total % 60);
  } else {
    std::snprintf(buffer, sizeof(buffer), "%lld:%02lld", total / 60, total % 60);
  }
  return buffer;
}

std::string ProgressLine::Format(double seconds, size_t done, size_t total,
                                 const std::string& state, size_t keyframes) {
  const double rate = seconds > 0.0 ? static_cast<double>(done) / seconds : 0.0;
  const std::string left =
      rate > 0.0 ? FormatDuration(static_cast<double>(total - std::min(done, total)) / rate) : "?";
  char buffer[256];
  std::snprintf(buffer, sizeof(buffer), "frame %zu/%zu, %.1f frames/s, %s left, %s, %zu keyframes",
                done, total, rate, left.c_str(), state.c_str(), keyframes);
  return buffer;
}

void ProgressLine::Update(double seconds, size_t done, size_t total, const std::string& state,
                          size_t keyframes) {
  if (out_ == nullptr) return;
  const bool last = done >= total;
  const double interval = terminal_ ? 0.1 : log_interval_;
  if (!last && seconds - last_ < interval) return;
  last_ = seconds;
  const std::string line = Format(seconds, done, total, state, keyframes);
  if (terminal_) {
    // Back to the line's start, the text, and the rest of the old line erased (ANSI EL).
    std::fprintf(out_, "\r%s\033[K", line.c_str());
    open_ = true;
  } else {
    std::fprintf(out_, "%s\n", line.c_str());
  }
  std::fflush(out_);
}

void ProgressLine::Finish() {
  if (out_ != nullptr && open_) std::fprintf(out_, "\n");
  open_ = false;
}

std::string SummaryTable(const std::vector<std::pair<std::string, std::string>>& rows) {
  size_t width = 0;
  for (const auto& row : rows) width = std::max(width, row.first.size());
  std::string out;
  for (const auto& [name, value] : rows) {
    out += "  " + name + std::string(width - name.size() + 2, ' ') + value + "\n";
  }
  return out;
}

std::string ReportSummary(const JsonReport& report, double wall_seconds) {
  auto value = [&report](const std::string& key) {
    for (const auto& [k, v] : report.entries()) {
      if (k == key) return v;
    }
    return std::string();
  };
  std::vector<std::pair<std::string, std::string>> rows = {
      {"frames tracked", value("frames_tracked") + " of " + value("frames_processed")},
      {"keyframes", value("keyframes")},
      {"landmarks", value("landmarks")}};
  char text[160];
  if (!value("ate_rmse_m").empty()) {
    std::snprintf(text, sizeof(text), "%.4g m RMSE over %s poses (Sim(3), scale %.4g)",
                  std::strtod(value("ate_rmse_m").c_str(), nullptr), value("ate_matched").c_str(),
                  std::strtod(value("ate_scale").c_str(), nullptr));
    rows.push_back({"ATE", text});
  }
  std::snprintf(text, sizeof(text), "%.1f s (%s)", wall_seconds,
                FormatDuration(wall_seconds).c_str());
  rows.push_back({"time", text});
  std::string message = value("message");  // JSON: quoted.
  if (message.size() >= 2) message = message.substr(1, message.size() - 2);
  rows.push_back({"outcome", message});
  return SummaryTable(rows);
}

std::string RunOutcome(const RunTally& tally) {
  std::string out;
  if (tally.interrupted) {
    out = "interrupted after " + std::to_string(tally.processed) + " of " +
          std::to_string(tally.frames) + " frames; ";
  }
  if (!tally.initialised) return out + "not initialised: " + tally.init_message;
  const size_t frames = tally.interrupted ? tally.processed : tally.frames;
  out += "tracked " + std::to_string(tally.tracked) + " of " + std::to_string(frames) + " frames";
  if (tally.lost_at_end) {
    out += tally.last_tracked_frame >= 0
               ? ", lost after frame " + std::to_string(tally.last_tracked_frame) +
                     " and not recovered"
               : ", lost and not recovered";
    if (!tally.last_message.empty()) out += ": " + tally.last_message;
  } else if (tally.lost > 0) {
    out += " (lost in " + std::to_string(tally.lost) + ", recovered)";
  }
  return out;
}

}  // namespace rba
