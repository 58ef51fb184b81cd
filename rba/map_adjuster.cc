#include "rba/map_adjuster.h"

#include <glog/logging.h>

#include <chrono>

namespace rba {

void CopyValues(const Map& from, Map* to) {
  CHECK_LE(from.num_keyframes(), to->num_keyframes());
  CHECK_LE(from.num_landmarks(), to->num_landmarks());
  for (KeyframeId k = 0; k < from.num_keyframes(); ++k) {
    to->mutable_twist(k) = from.keyframe(k).twist_parent_keyframe;
  }
  for (LandmarkId i = 0; i < from.num_landmarks(); ++i) {
    to->mutable_position(i) = from.landmark(i).position;
  }
}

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
    // The caller only appends to the map while the copy is adjusted, so every id stays valid.
    Map copy;
    {
      std::lock_guard<std::mutex> lock(*mutex_);
      copy = *map_;
    }
    keyframes = static_cast<int>(copy.num_keyframes());
    ok = Adjust(options_, ProblemSelection(), &copy, &summary, &error);
    if (ok) {
      std::lock_guard<std::mutex> lock(*mutex_);
      CopyValues(copy, map_);
    }
  }
  if (!ok) LOG(WARNING) << "full adjustment failed: " << error;
  stats_.local_map_keyframes.push_back(keyframes);
  stats_.local_problem_keyframes.push_back(summary.num_keyframes);
  stats_.local_ms.push_back(
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
}

}  // namespace rba
