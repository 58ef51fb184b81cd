// The seam between a SLAM frontend, which grows a map (keyframes, landmarks, measurements), and
// a mapping strategy, which adjusts it: PTAM-style local and periodic full adjustments
// (frontend/), SCISM's split local and bulk maps and conventional submapping (split_map/), or a
// complete adjustment after every keyframe (FullMapAdjuster below, the reference). The frontend
// depends on this interface only, never on a strategy, so that frontend/ and split_map/ stay
// independent; a tool picks the strategy with a MapAdjusterFactory.
//
// Threads. An adjuster is built on a map and an optional mutex. Without a mutex it is
// sequential: OnKeyframeAdded adjusts before it returns, and the caller may hold whatever it
// likes. With one, the caller holds the mutex whenever it touches the map and never while it
// calls the adjuster; the adjuster takes the mutex for its own reads and writes (it solves on
// copies without it: rba::PreparedAdjustment copies what the problem holds, not the map) and may
// keep adjusting in threads of its own after OnKeyframeAdded returns. Adjusters only change values
// (twists, landmark positions and, with BundleAdjusterOptions::outlier_sigma, the outlier flags
// of the measurements they adjusted); the map's structure is the caller's.
#ifndef RBA_MAP_ADJUSTER_H_
#define RBA_MAP_ADJUSTER_H_

#include <cstddef>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "rba/bundle_adjuster.h"
#include "rba/map.h"

namespace rba {

struct MapAdjusterStats {
  std::string mapping;  // The strategy's name ("full", "ptam", "scism", "submap").
  // Wall time of each foreground adjustment (the one the tracker waits for: local map, current
  // submap, or the whole map), milliseconds, in order.
  std::vector<double> local_ms;
  // Keyframes in the map when each of them started (same order): the x axis of the paper's
  // Fig. 12a.
  std::vector<int> local_map_keyframes;
  // Keyframes each of them optimised (AdjustmentSummary::num_keyframes); may be empty.
  std::vector<int> local_problem_keyframes;
  // Residuals of each of them, and the solving thread's CPU time of each (AdjustmentSummary::
  // solve_cpu_seconds, ms): the work, apart from waiting for a core. Either may be empty.
  std::vector<int> local_problem_residuals;
  std::vector<double> local_cpu_ms;
  // Levenberg-Marquardt iterations of each of them (AdjustmentSummary::iterations); may be empty.
  std::vector<int> local_iterations;
  // Wall time of each background adjustment (SCISM's bulk map; submap joins), milliseconds.
  std::vector<double> bulk_ms;
  int limbo_count = 0;               // SCISM: keyframes that waited in limbo, summed.
  size_t excluded_measurements = 0;  // SCISM: measurements crossing the partition, now.
  int submaps = 0;                   // Submapping: submaps spawned (the first included).
  int full_adjustments = 0;  // PTAM: the full adjustments among local_ms (stopped ones too).
  // Adjustments ended early (BundleAdjusterOptions::stop): PTAM's full ones for a new keyframe,
  // SCISM's local ones for a new keyframe and its bulk for a complete adjustment
  // (FlushForCompleteAdjustment).
  int stopped = 0;
};

class MapAdjuster {
 public:
  virtual ~MapAdjuster() = default;

  // The caller added `keyframe`, the newest, with its landmarks and measurements.
  virtual void OnKeyframeAdded(KeyframeId keyframe) = 0;
  // Returns once every keyframe added so far has been adjusted and nothing runs any more, with
  // all results written to the map (call it before reading the final map).
  virtual void Flush() = 0;
  // Flush for a caller that adjusts the whole map next (SlamSystem::FinalAdjustment), which
  // supersedes the adjuster's background work: that may end early (SCISM's bulk at the end of
  // its iteration, its values written). The same as Flush unless the adjuster says otherwise.
  virtual void FlushForCompleteAdjustment() { Flush(); }
  // Read after Flush (or, with a mutex, while holding it).
  virtual MapAdjusterStats stats() const = 0;
  // Keyframes announced that no foreground adjustment has started on yet: nonzero only for an
  // adjuster with threads of its own (with a mutex, call it holding the mutex). An offline
  // caller may hold new frames back while it grows, as it would for its own queue.
  virtual int KeyframesBehind() const { return 0; }
};

// Builds an adjuster on `map`; `map_mutex` is null for a sequential one (see above).
using MapAdjusterFactory =
    std::function<std::unique_ptr<MapAdjuster>(Map* map, std::mutex* map_mutex)>;

// Builds an adjuster of type T (or a ScismMapper: any class constructed from a map, a mutex
// and options with Check) from options that come from outside, a host program's configuration
// or a user's flags: null with the reason in *error where the constructor would CHECK-fail.
// The constructors treat invalid options as a programming error and abort.
template <typename T, typename Options>
std::unique_ptr<T> CreateAdjuster(Map* map, std::mutex* map_mutex, const Options& options,
                                  std::string* error) {
  if (map == nullptr) {
    *error = "no map given to the adjuster";
    return nullptr;
  }
  if (!options.Check(error)) return nullptr;
  return std::make_unique<T>(map, map_mutex, options);
}

// The reference strategy: every keyframe triggers a complete adjustment of every inlier
// measurement (the root fixed and, with options.fix_scale, the scale held), in whichever frame
// the map is kept. With a mutex, the problem is prepared
// and written back under it and solved without it, in the caller's thread.
class FullMapAdjuster : public MapAdjuster {
 public:
  FullMapAdjuster(Map* map, std::mutex* map_mutex, const BundleAdjusterOptions& options);
  void OnKeyframeAdded(KeyframeId keyframe) override;
  void Flush() override {}
  MapAdjusterStats stats() const override { return stats_; }

 private:
  Map* map_;
  std::mutex* mutex_;
  BundleAdjusterOptions options_;
  MapAdjusterStats stats_;
};

}  // namespace rba

#endif  // RBA_MAP_ADJUSTER_H_
