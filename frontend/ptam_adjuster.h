// PTAM's mapping strategy behind the MapAdjuster seam (rba/map_adjuster.h): after each new
// keyframe, a local adjustment of that keyframe and its local_ba_neighbours nearest keyframes
// (by camera centre), with every other keyframe that sees their landmarks held constant; every
// full_ba_interval-th keyframe, a full adjustment of every inlier measurement instead.
//
// Sequential (no mutex): the adjustment runs on the map in place, inside OnKeyframeAdded.
// With a mutex: the selection is built and the map copied under the mutex, the copy is solved
// without it, and its values are written back under it (the caller only appends to the map
// meanwhile, so every id of the copy stays valid). Either way the adjustment has finished when
// OnKeyframeAdded returns, so Flush has nothing to wait for.
#ifndef FRONTEND_PTAM_ADJUSTER_H_
#define FRONTEND_PTAM_ADJUSTER_H_

#include <mutex>
#include <string>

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

  // False, with the field and value at fault in *error, if an option is invalid.
  bool Check(std::string* error) const;
};

class PtamMapAdjuster : public MapAdjuster {
 public:
  // CHECK-fails on invalid options.
  PtamMapAdjuster(Map* map, std::mutex* map_mutex, const PtamAdjusterOptions& options);

  void OnKeyframeAdded(KeyframeId keyframe) override;
  void Flush() override {}
  // mapping "ptam"; local_ms: every adjustment, local and full, in order.
  MapAdjusterStats stats() const override { return stats_; }

 private:
  // The options and the selection of the adjustment that follows `keyframe`, from the map's
  // current values (with the mutex held, if there is one). Counts towards the next full one.
  void Plan(KeyframeId keyframe, BundleAdjusterOptions* options, ProblemSelection* selection);

  Map* map_;
  std::mutex* mutex_;
  PtamAdjusterOptions options_;
  int keyframes_since_full_ = 0;
  MapAdjusterStats stats_;  // With a mutex, written with it held.
};

}  // namespace rba

#endif  // FRONTEND_PTAM_ADJUSTER_H_
