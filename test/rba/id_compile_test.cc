// Compiled by id_compile_test.cmake once per case (-DRBA_CASE_...): the correct calls must
// compile, and each mistake below must not, because the ids do not convert into each other.
#include <Eigen/Core>
#include <string>
#include <unordered_map>
#include <vector>

#include "rba/map.h"

void Build(rba::Map& map, const Eigen::Vector2d& pixel) {
  map.AddCamera(rba::Camera::PinholeRadTan(500, 500, 320, 240));
  const rba::KeyframeId keyframe = map.AddKeyframe(rba::kInvalidKeyframe, rba::Vector6d::Zero());
  const rba::LandmarkId landmark = map.AddLandmark(keyframe, Eigen::Vector3d(0.0, 0.0, 2.0));
#if defined(RBA_CASE_CORRECT)
  // The calls and idioms that must keep compiling, without a warning.
  map.AddMeasurement(landmark, keyframe, pixel);
  map.AddMeasurement(landmark, /*keyframe=*/0, pixel);
  std::unordered_map<rba::KeyframeId, std::string> names;
  for (rba::KeyframeId k = 0; k < map.num_keyframes(); ++k) names[k] = std::to_string(k);
  std::vector<double> depth(map.num_landmarks());
  depth[landmark] = map.landmark(landmark).position.z();
#elif defined(RBA_CASE_SWAPPED)
  map.AddMeasurement(keyframe, landmark, pixel);
#elif defined(RBA_CASE_LANDMARK_AS_KEYFRAME)
  map.AddMeasurement(landmark, landmark, pixel);
#elif defined(RBA_CASE_LANDMARK_AS_REFERENCE)
  map.AddLandmark(landmark, Eigen::Vector3d::Zero());
#elif defined(RBA_CASE_ASSIGNED)
  rba::KeyframeId k = landmark;
  (void)k;
#elif defined(RBA_CASE_COMPARED)
  (void)(keyframe == landmark);
#else
#error "define one RBA_CASE_..."
#endif
}
