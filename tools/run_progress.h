// How a long run shows itself on stderr: a progress line while it runs (on a terminal one line
// rewritten in place, in a log a line every few seconds), a summary table and the run's outcome
// in a sentence at the end.
#ifndef TOOLS_RUN_PROGRESS_H_
#define TOOLS_RUN_PROGRESS_H_

#include <cstdio>
#include <string>
#include <utility>
#include <vector>

#include "tools/json_report.h"

namespace rba {

class ProgressLine {
 public:
  // `terminal`: rewrite one line (isatty(fileno(out))); otherwise a line every
  // `log_interval_seconds`. Writes nothing when `out` is null.
  ProgressLine(FILE* out, bool terminal, double log_interval_seconds = 5.0)
      : out_(out), terminal_(terminal), log_interval_(log_interval_seconds) {}

  // After frame `done` of `total`, `seconds` after the start: prints when the line is due (on a
  // terminal at most ten times a second, and always for the last frame).
  void Update(double seconds, size_t done, size_t total, const std::string& state,
              size_t keyframes);
  // Ends the terminal's line (before anything else is printed).
  void Finish();

  // "frame 120/736, 41.2 frames/s, 0:15 left, tracking, 12 keyframes".
  static std::string Format(double seconds, size_t done, size_t total, const std::string& state,
                            size_t keyframes);

 private:
  FILE* out_;
  bool terminal_;
  double log_interval_;
  double last_ = -1e300;  // When the line was last printed.
  bool open_ = false;     // A terminal line is waiting for its newline.
};

// "1:05" (minutes:seconds), or "1:02:05" from an hour; "?" for a negative or non-finite time.
std::string FormatDuration(double seconds);

// Rows of two columns, the first padded to the longest, each line indented by two spaces.
std::string SummaryTable(const std::vector<std::pair<std::string, std::string>>& rows);

// rba_reconstruct's closing table from its report: frames tracked, keyframes, landmarks, the
// ATE (when the report has one), the time and the outcome (its "message").
std::string ReportSummary(const JsonReport& report, double wall_seconds);

// What a reconstruction came to, for the report's "message" and the end of the run.
struct RunTally {
  size_t frames = 0;     // In the dataset.
  size_t processed = 0;  // Before an interrupt.
  int tracked = 0;
  int lost = 0;  // Frames lost.
  bool initialised = false;
  std::string init_message;     // Why not initialised.
  bool lost_at_end = false;     // The last frame processed was not tracked after init.
  int last_tracked_frame = -1;  // Its index, when lost_at_end.
  std::string last_message;     // The tracker's last status line, when lost_at_end.
  bool interrupted = false;
};

// "tracked 292 of 300 frames (lost in 8, recovered)", "... lost from frame 250 to the end: ...",
// "not initialised: ...", each prefixed by "interrupted after 120 of 300 frames; " when so.
std::string RunOutcome(const RunTally& tally);

}  // namespace rba

#endif  // TOOLS_RUN_PROGRESS_H_
