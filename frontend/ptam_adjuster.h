// PTAM's mapping strategy behind the MapAdjuster seam (rba/map_adjuster.h): after each new
// keyframe, a local adjustment of that keyframe and its local_ba_neighbours nearest keyframes
// (by camera centre), with every other keyframe that sees their landmarks held constant; every
// full_ba_interval-th keyframe, a full adjustment of every inlier measurement instead.
//
// Sequential (no mutex): the adjustment runs on the map in place, inside OnKeyframeAdded, once
// per keyframe.
// With a mutex: a thread of its own adjusts, and OnKeyframeAdded only announces the keyframe.
// Each local adjustment takes the newest keyframe announced when it starts: the keyframes that
// arrived while the previous one ran are adjusted together (they are each other's nearest
// neighbours), as PTAM's mapper adjusts its newest keyframe, rather than one after the other
// behind a growing queue. The selection is built and its part of the map copied under the
// mutex (rba::PreparedAdjustment), solved without it, and its values written back under it;
// the caller only appends to the map meanwhile (and flags outliers), so every id prepared stays
// valid. New keyframes come first, as in PTAM's mapper: the full adjustment, due once
// full_ba_interval keyframes have arrived since the last one, runs only when no keyframe waits,
// and only when it should complete an iteration before the next keyframe arrives (the last full
// adjustment's time to its first iteration, per measurement, against the shorter of the last
// two intervals between keyframes; or once the keyframes have paused that long). A keyframe that
// arrives while it runs ends it at the end of its iteration (stop_full_for_new_keyframe), the
// values reached kept; one stopped before its first iteration changes nothing and stays due.
// Without this, a full adjustment of a large map started beside a fast camera (a car's keyframe
// every other frame) only ever set up, held the mutex to copy the map, and gave way.
// KeyframesBehind counts the keyframes announced that no adjustment has started on, and Flush waits
// until every keyframe announced has been adjusted (ending a running full adjustment at its
// iteration's end, and starting none until the next keyframe).
#ifndef FRONTEND_PTAM_ADJUSTER_H_
#define FRONTEND_PTAM_ADJUSTER_H_

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <string>
#include <thread>

#include "rba/bundle_adjuster.h"
#include "rba/map.h"
#include "rba/map_adjuster.h"

namespace rba {

struct PtamAdjusterOptions {
  BundleAdjusterOptions ba;  // Its solver.max_num_iterations is replaced by the two below.
  int local_ba_neighbours = 4;
  int full_ba_interval = 5;  // A full adjustment every this many keyframes (0: never).
  int local_ba_iterations = 10;
  int full_ba_iterations = 15;
  // With a mutex: a keyframe that arrives while a full adjustment runs ends it at the end of
  // its iteration (BundleAdjusterOptions::stop), the values reached kept, so that the newest
  // keyframe's local adjustment comes next, as PTAM's mapper abandons its global adjustment
  // for a new keyframe. A full adjustment stopped after an iteration counts as its interval's.
  bool stop_full_for_new_keyframe = true;

  // False, with the field and value at fault in *error, if an option is invalid.
  bool Check(std::string* error) const;
};

class PtamMapAdjuster : public MapAdjuster {
 public:
  // CHECK-fails on invalid options.
  PtamMapAdjuster(Map* map, std::mutex* map_mutex, const PtamAdjusterOptions& options);
  ~PtamMapAdjuster() override;  // With a mutex: stops its thread (a running adjustment ends).

  PtamMapAdjuster(const PtamMapAdjuster&) = delete;
  PtamMapAdjuster& operator=(const PtamMapAdjuster&) = delete;

  void OnKeyframeAdded(KeyframeId keyframe) override;
  void Flush() override;
  // mapping "ptam"; local_ms: every adjustment, local and full, in order.
  MapAdjusterStats stats() const override { return stats_; }
  int KeyframesBehind() const override { return waiting_; }

 private:
  // The options and the selection of the local adjustment of `keyframe` and its neighbours,
  // or of the full one (every inlier measurement), from the map's current values (with the
  // mutex held, if there is one).
  void Plan(KeyframeId keyframe, bool full, BundleAdjusterOptions* options,
            ProblemSelection* selection);
  bool FullDue() const {
    return options_.full_ba_interval > 0 && keyframes_since_full_ >= options_.full_ba_interval;
  }
  void RecordAdjustment(double ms, int map_keyframes, const AdjustmentSummary& summary);
  // With a mutex, held: seconds to wait before the due full adjustment should start (0: now).
  double SecondsBeforeFull(std::chrono::steady_clock::time_point now) const;
  // With a mutex, held on entry and exit (released for the solve).
  void RunAdjustment(KeyframeId keyframe, bool full, std::unique_lock<std::mutex>* lock);
  void Worker();  // With a mutex.

  Map* map_;
  std::mutex* mutex_;
  PtamAdjusterOptions options_;
  int keyframes_since_full_ = 0;
  MapAdjusterStats stats_;  // With a mutex, written with it held.

  // With a mutex, guarded by it.
  std::condition_variable changed_;
  KeyframeId newest_ = kInvalidKeyframe;  // The newest keyframe announced.
  int waiting_ = 0;                       // Announced since the last adjustment started.
  bool running_ = false;
  bool running_full_ = false;  // The running adjustment is a full one.
  bool flushed_ = false;       // Flush since the last announcement: no full adjustment starts.
  bool stop_ = false;
  // The newest announcement, the interval before it and the shorter of that and the one
  // before (seconds; < 0: not known yet).
  std::chrono::steady_clock::time_point last_announcement_;
  double last_interval_s_ = -1.0;
  double keyframe_interval_s_ = -1.0;
  // The last full adjustment's set-up and first iteration, seconds per measurement in the map,
  // or at least the time of an attempt that gave way before its first (< 0: no attempt yet).
  double full_seconds_per_measurement_ = -1.0;
  std::atomic<bool> stop_adjustment_{false};  // BundleAdjusterOptions::stop of the running one.
  std::thread worker_;
};

}  // namespace rba

#endif  // FRONTEND_PTAM_ADJUSTER_H_
