// A synthetic scene (rba/synthetic_scene.h) revealed keyframe by keyframe from a perturbed
// start: each keyframe arrives with the landmarks it is the first to observe (their reference)
// and all its measurements, outliers flagged as such, stamped interval_s apart. 2 % outliers
// and a tree of at most two children per keyframe (so that partitions are not at the root).
// For the split mappers' tests; test/support/growing_scene.h is the variant that reveals a
// landmark only with its second observer, as a frontend triangulates.
#ifndef TEST_SUPPORT_REVEALED_SCENE_H_
#define TEST_SUPPORT_REVEALED_SCENE_H_

#include <glog/logging.h>

#include <string>
#include <vector>

#include "rba/map.h"
#include "rba/synthetic_scene.h"

namespace rba {
namespace test {

class RevealedScene {
 public:
  RevealedScene(SyntheticTrajectory trajectory, uint64_t seed, int num_keyframes,
                double interval_s = 1.0)
      : interval_s_(interval_s) {
    SyntheticSceneOptions options;
    options.trajectory = trajectory;
    options.num_keyframes = num_keyframes;
    options.outlier_fraction = 0.02;
    options.seed = seed;
    options.tree.max_children = 2;
    std::string error;
    CHECK(GenerateSyntheticScene(options, &scene_, &error)) << error;
    start_ = scene_.map;
    PerturbMap(/*rotation_sigma=*/0.002, /*translation_sigma=*/0.01, /*point_sigma=*/0.05,
               seed + 100, &start_);
    map_.AddCamera(scene_.map.camera(0));
    by_reference_.resize(start_.num_keyframes());
    for (LandmarkId i = 0; i < start_.num_landmarks(); ++i) {
      by_reference_[start_.landmark(i).reference].push_back(i);
    }
    by_keyframe_.resize(start_.num_keyframes());
    for (size_t m = 0; m < start_.num_measurements(); ++m) {
      by_keyframe_[start_.measurements()[m].keyframe].push_back(m);
    }
    new_id_.assign(start_.num_landmarks(), kInvalidLandmark);
  }

  bool done() const { return map_.num_keyframes() == start_.num_keyframes(); }

  // Adds the next keyframe (the caller holds the map's lock, if any); returns its id.
  KeyframeId Reveal() {
    CHECK(!done());
    const KeyframeId k = static_cast<KeyframeId>(map_.num_keyframes());
    const Keyframe& start = start_.keyframe(k);
    CHECK_EQ(map_.AddKeyframe(start.parent, start.twist_parent_keyframe), k);
    map_.mutable_timestamp(k) = interval_s_ * k;
    for (LandmarkId i : by_reference_[k]) {
      new_id_[i] = map_.AddLandmark(k, start_.landmark(i).position);
    }
    for (size_t m : by_keyframe_[k]) {
      const Measurement& z = start_.measurements()[m];
      CHECK_NE(new_id_[z.landmark], kInvalidLandmark);
      const size_t index = map_.AddMeasurement(new_id_[z.landmark], k, z.pixel, z.sigma);
      map_.mutable_measurement(index).outlier = scene_.outlier[m];
    }
    return k;
  }

  Map& map() { return map_; }
  const SyntheticScene& truth() const { return scene_; }

 private:
  double interval_s_;
  SyntheticScene scene_;
  Map start_;
  Map map_;
  std::vector<std::vector<LandmarkId>> by_reference_;
  std::vector<std::vector<size_t>> by_keyframe_;
  std::vector<LandmarkId> new_id_;
};

}  // namespace test
}  // namespace rba

#endif  // TEST_SUPPORT_REVEALED_SCENE_H_
