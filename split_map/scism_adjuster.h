// SCISM (split_map/scism_mapper.h) behind the MapAdjuster seam (rba/map_adjuster.h), so that a
// frontend can map with it without knowing it: every keyframe goes to a ScismMapper, which is
// threaded (a local and a bulk thread of its own) exactly when the adjuster is built with a
// mutex, and sequential (every adjustment inside OnKeyframeAdded, bit for bit repeatable)
// without one.
#ifndef SPLIT_MAP_SCISM_ADJUSTER_H_
#define SPLIT_MAP_SCISM_ADJUSTER_H_

#include <mutex>

#include "rba/map.h"
#include "rba/map_adjuster.h"
#include "split_map/scism_mapper.h"

namespace rba {

class ScismMapAdjuster : public MapAdjuster {
 public:
  // options.threaded is ignored: the mapper is threaded iff map_mutex is not null.
  // CHECK-fails on invalid options.
  ScismMapAdjuster(Map* map, std::mutex* map_mutex, const ScismMapperOptions& options);

  void OnKeyframeAdded(KeyframeId keyframe) override { mapper_.OnKeyframeAdded(keyframe); }
  void Flush() override { mapper_.Flush(); }
  void FlushForCompleteAdjustment() override { mapper_.FlushForCompleteAdjustment(); }
  // mapping "scism"; local_ms and bulk_ms: each local and bulk adjustment; limbo_count and
  // excluded_measurements: the mapper's (ScismStats); stopped: its bulk_stopped plus local_stopped.
  MapAdjusterStats stats() const override;
  int KeyframesBehind() const override { return mapper_.keyframes_waiting(); }

  const ScismMapper& mapper() const { return mapper_; }

 private:
  ScismMapper mapper_;
};

}  // namespace rba

#endif  // SPLIT_MAP_SCISM_ADJUSTER_H_
