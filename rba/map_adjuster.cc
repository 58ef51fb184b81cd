#include "rba/map_adjuster.h"

#include <glog/logging.h>

#include <chrono>

namespace rba {

FullMapAdjuster::FullMapAdjuster(Map* map, std::mutex* map_mutex,
                                 const BundleAdjusterOptions& options)
    : map_(map), mutex_(map_mutex), options_(options) {
  CHECK(map_ != nullptr);
  std::string error;
  CHECK(options_.Check(&error)) << error;
  stats_.mapping = "full";
}

void FullMapAdjuster::OnKeyframeAdded(KeyframeId /*keyframe*/) {
  const auto start = std::chrono::steady_clock::now();
  int keyframes = 0;
  AdjustmentSummary summary;
  std::string error;
  bool ok = false;
  if (mutex_ == nullptr) {
    keyframes = static_cast<int>(map_->num_keyframes());
    ok = Adjust(options_, ProblemSelection(), map_, &summary, &error);
  } else {
    // The caller only appends to the map while the problem is solved, so every id prepared
    // stays valid.
    PreparedAdjustment adjustment;
    {
      std::lock_guard<std::mutex> lock(*mutex_);
      keyframes = static_cast<int>(map_->num_keyframes());
      ok = adjustment.Prepare(options_, ProblemSelection(), *map_, &error);
    }
    ok = ok && adjustment.Solve(&summary, &error);
    if (ok) {
      std::lock_guard<std::mutex> lock(*mutex_);
      adjustment.WriteBack(map_);
    }
  }
  if (!ok) LOG(WARNING) << "full adjustment failed: " << error;
  stats_.local_map_keyframes.push_back(keyframes);
  stats_.local_problem_keyframes.push_back(summary.num_keyframes);
  stats_.local_problem_residuals.push_back(summary.num_residuals);
  stats_.local_cpu_ms.push_back(1e3 * summary.solve_cpu_seconds);
  stats_.local_iterations.push_back(summary.iterations);
  stats_.local_ms.push_back(
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
}

}  // namespace rba
