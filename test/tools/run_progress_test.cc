#include "tools/run_progress.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <string>

namespace rba {
namespace {

// What was written to a temporary file.
std::string Contents(FILE* file) {
  std::fflush(file);
  std::rewind(file);
  std::string text;
  char buffer[512];
  size_t n;
  while ((n = std::fread(buffer, 1, sizeof(buffer), file)) > 0) text.append(buffer, n);
  return text;
}

TEST(ProgressLineTest, Format) {
  EXPECT_EQ(ProgressLine::Format(10.0, 100, 400, "tracking", 12),
            "frame 100/400, 10.0 frames/s, 0:30 left, tracking, 12 keyframes");
  EXPECT_EQ(ProgressLine::Format(0.0, 0, 400, "not_initialised", 0),
            "frame 0/400, 0.0 frames/s, ? left, not_initialised, 0 keyframes");
}

// In a log: a line when due (every 5 s here) and for the last frame, never in between.
TEST(ProgressLineTest, LogGetsALineEveryInterval) {
  FILE* file = std::tmpfile();
  ASSERT_NE(file, nullptr);
  ProgressLine progress(file, false, 5.0);
  for (int frame = 1; frame <= 100; ++frame) {
    progress.Update(0.13 * frame, frame, 100, "tracking", 3);
  }
  progress.Finish();
  // At 0.13 s (the first), then 5.2 s (frame 40), 10.27 s (79) and the last frame.
  EXPECT_EQ(Contents(file),
            "frame 1/100, 7.7 frames/s, 0:13 left, tracking, 3 keyframes\n"
            "frame 40/100, 7.7 frames/s, 0:08 left, tracking, 3 keyframes\n"
            "frame 79/100, 7.7 frames/s, 0:03 left, tracking, 3 keyframes\n"
            "frame 100/100, 7.7 frames/s, 0:00 left, tracking, 3 keyframes\n");
  std::fclose(file);
}

// On a terminal: one line rewritten in place, ended by Finish.
TEST(ProgressLineTest, TerminalRewritesOneLine) {
  FILE* file = std::tmpfile();
  ASSERT_NE(file, nullptr);
  ProgressLine progress(file, true);
  progress.Update(1.0, 1, 2, "tracking", 0);
  progress.Update(1.05, 2, 2, "lost", 1);
  progress.Finish();
  EXPECT_EQ(Contents(file),
            "\rframe 1/2, 1.0 frames/s, 0:01 left, tracking, 0 keyframes\033[K"
            "\rframe 2/2, 1.9 frames/s, 0:00 left, lost, 1 keyframes\033[K\n");
  std::fclose(file);
}

TEST(ProgressLineTest, NullWritesNothing) {
  ProgressLine progress(nullptr, true);
  progress.Update(1.0, 1, 1, "tracking", 0);
  progress.Finish();
}

TEST(FormatDurationTest, MinutesAndHours) {
  EXPECT_EQ(FormatDuration(0.4), "0:00");
  EXPECT_EQ(FormatDuration(65), "1:05");
  EXPECT_EQ(FormatDuration(3725), "1:02:05");
  EXPECT_EQ(FormatDuration(-1), "?");
}

TEST(SummaryTableTest, AlignsTheValues) {
  EXPECT_EQ(SummaryTable({{"frames tracked", "9 of 10"}, {"ATE", "0.1 m"}}),
            "  frames tracked  9 of 10\n"
            "  ATE             0.1 m\n");
}

TEST(ReportSummaryTest, TheReportsMainFigures) {
  JsonReport report;
  report.Set("frames_processed", 100);
  report.Set("frames_tracked", 92);
  report.Set("keyframes", 8);
  report.Set("landmarks", 1235);
  report.Set("message", "tracked 92 of 100 frames");
  const std::string without_ate = ReportSummary(report, 65.04);
  EXPECT_EQ(without_ate,
            "  frames tracked  92 of 100\n"
            "  keyframes       8\n"
            "  landmarks       1235\n"
            "  time            65.0 s (1:05)\n"
            "  outcome         tracked 92 of 100 frames\n");
  report.Set("ate_rmse_m", 0.00091812);
  report.Set("ate_matched", 92);
  report.Set("ate_scale", 0.0083571);
  EXPECT_NE(ReportSummary(report, 65.04)
                .find("\n  ATE             0.0009181 m RMSE over 92 poses (Sim(3), scale "
                      "0.008357)\n  time "),
            std::string::npos);
}

// The outcome never carries a stale "lost" once tracking has recovered.
TEST(RunOutcomeTest, SaysWhatTheRunCameTo) {
  RunTally tally;
  tally.frames = 300;
  tally.processed = 300;
  tally.init_message = "too little motion";
  EXPECT_EQ(RunOutcome(tally), "not initialised: too little motion");
  tally.initialised = true;
  tally.tracked = 292;
  tally.lost = 8;
  tally.last_message = "lost: 3 of 200 found";
  EXPECT_EQ(RunOutcome(tally), "tracked 292 of 300 frames (lost in 8, recovered)");
  tally.lost = 0;
  EXPECT_EQ(RunOutcome(tally), "tracked 292 of 300 frames");
  tally.lost_at_end = true;
  tally.last_tracked_frame = 291;
  EXPECT_EQ(RunOutcome(tally),
            "tracked 292 of 300 frames, lost after frame 291 and not recovered: lost: 3 of 200 "
            "found");
  tally.lost_at_end = false;
  tally.interrupted = true;
  tally.processed = 120;
  tally.tracked = 110;
  EXPECT_EQ(RunOutcome(tally), "interrupted after 120 of 300 frames; tracked 110 of 120 frames");
}

}  // namespace
}  // namespace rba
