// PTAM's mapping strategy behind the MapAdjuster seam (rba/map_adjuster.h): after each new
// keyframe, a local adjustment of that keyframe and its local_ba_neighbours nearest keyframes
// (by camera centre), with every other keyframe that sees their landmarks held constant; every
// full_ba_interval-th keyframe, a full adjustment of every inlier measurement instead.
//
// Sequential (no mutex): the adjustment runs on the map in place, inside OnKeyframeAdded, once
// per keyframe.
// With a mutex: a thread of its own adjusts, and OnKeyframeAdded only announces the keyframe.
// Each adjustment takes the newest keyframe announced when it starts: the keyframes that
// arrived while the previous one ran are adjusted together (they are each other's nearest
// neighbours), as PTAM's mapper adjusts its newest keyframe, rather than one after the other
// behind a growing queue. The selection is built and its part of the map copied under the
// mutex (rba::PreparedAdjustment), solved without it, and its values written back under it;
// the caller only appends to the map meanwhile (and flags outliers), so every id prepared stays
// valid. The full adjustment comes when full_ba_interval keyframes have arrived since the last
// one, and ends early when another arrives (stop_full_for_new_keyframe). KeyframesBehind
// counts the keyframes announced that no adjustment has started on, and Flush waits until every
// keyframe announced has been adjusted.
#ifndef FRONTEND_PTAM_ADJUSTER_H_
#define FRONTEND_PTAM_ADJUSTER_H_

#include <atomic>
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
  // for a new keyframe. A stopped full adjustment counts as its interval's.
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
  // The options and the selection of the adjustment that follows `keyframe` and `arrived`
  // keyframes before it (counted towards the next full adjustment), from the map's current
  // values (with the mutex held, if there is one).
  void Plan(KeyframeId keyframe, int arrived, BundleAdjusterOptions* options,
            ProblemSelection* selection);
  void RecordAdjustment(double ms, int map_keyframes, const AdjustmentSummary& summary);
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
  bool stop_ = false;
  std::atomic<bool> stop_adjustment_{false};  // BundleAdjusterOptions::stop of the running one.
  std::thread worker_;
};

}  // namespace rba

#endif  // FRONTEND_PTAM_ADJUSTER_H_
