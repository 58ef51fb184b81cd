// A synthetic scene (rba/synthetic_scene.h) revealed keyframe by keyframe from a perturbed
// start, as a frontend grows its map: each keyframe arrives with its measurements of the
// landmarks already in the map, and with the landmarks it is the second to observe (as a
// frontend triangulates them from two views: stored in their first observer, with both
// measurements), so that no problem holds a landmark seen once. Outliers are flagged as such.
// For tests of the mapping strategies behind rba::MapAdjuster.
#ifndef TEST_SUPPORT_GROWING_SCENE_H_
#define TEST_SUPPORT_GROWING_SCENE_H_

#include <glog/logging.h>

#include <string>
#include <vector>

#include "rba/bundle_adjuster.h"
#include "rba/map.h"
#include "rba/synthetic_scene.h"

namespace rba {
namespace test {

class GrowingScene {
 public:
  // The scene of `options`, perturbed (rotation 0.002 rad, translation 0.01 m, points 0.05 m;
  // the gauge kept) with `perturb_seed`.
  GrowingScene(const SyntheticSceneOptions& options, uint64_t perturb_seed) {
    std::string error;
    CHECK(GenerateSyntheticScene(options, &scene_, &error)) << error;
    start_ = scene_.map;
    PerturbMap(/*rotation_sigma=*/0.002, /*translation_sigma=*/0.01, /*point_sigma=*/0.05,
               perturb_seed, &start_);
    map_.AddCamera(scene_.map.camera(0));
    by_keyframe_.resize(start_.num_keyframes());
    for (size_t m = 0; m < start_.num_measurements(); ++m) {
      by_keyframe_[start_.measurements()[m].keyframe].push_back(m);
    }
    grown_id_.assign(start_.num_landmarks(), kInvalidLandmark);
    first_measurement_.assign(start_.num_landmarks(), kNone);
  }

  bool done() const { return map_.num_keyframes() == start_.num_keyframes(); }

  // Adds the next keyframe to map() (the caller holds the map's mutex, if any); returns its id.
  KeyframeId Reveal() {
    CHECK(!done());
    const KeyframeId k = static_cast<KeyframeId>(map_.num_keyframes());
    const Keyframe& start = start_.keyframe(k);
    CHECK_EQ(map_.AddKeyframe(start.parent, start.twist_parent_keyframe), k);
    for (size_t m : by_keyframe_[k]) {
      const LandmarkId i = start_.measurements()[m].landmark;
      if (grown_id_[i] == kInvalidLandmark) {
        if (first_measurement_[i] == kNone) {  // The first observer: wait for the second.
          first_measurement_[i] = m;
          continue;
        }
        grown_id_[i] = map_.AddLandmark(start_.landmark(i).reference, start_.landmark(i).position);
        AddMeasurement(first_measurement_[i]);
      }
      AddMeasurement(m);
    }
    return k;
  }

  // The map grown so far (keyframe ids as in the scene; landmarks renumbered, see grown_id).
  Map& map() { return map_; }
  // The whole perturbed scene at once (outliers not flagged), for a reference adjustment.
  const Map& start() const { return start_; }
  const SyntheticScene& truth() const { return scene_; }
  // The id in map() of landmark `i` of the scene (kInvalidLandmark until revealed).
  LandmarkId grown_id(LandmarkId i) const { return grown_id_[i]; }

 private:
  static constexpr size_t kNone = static_cast<size_t>(-1);

  // Adds measurement m of the scene to map(), its landmark already there.
  void AddMeasurement(size_t m) {
    const Measurement& z = start_.measurements()[m];
    const size_t index = map_.AddMeasurement(grown_id_[z.landmark], z.keyframe, z.pixel, z.sigma);
    map_.mutable_measurement(index).outlier = scene_.outlier[m];
  }

  SyntheticScene scene_;
  Map start_;
  Map map_;
  std::vector<std::vector<size_t>> by_keyframe_;  // The scene's measurements, per keyframe.
  std::vector<LandmarkId> grown_id_;
  std::vector<size_t> first_measurement_;  // Per scene landmark: its first, or kNone.
};

}  // namespace test
}  // namespace rba

#endif  // TEST_SUPPORT_GROWING_SCENE_H_
