// Comparison of maps for determinism tests.
#ifndef TEST_SUPPORT_MAP_COMPARE_H_
#define TEST_SUPPORT_MAP_COMPARE_H_

#include <cstring>

#include "rba/map.h"

namespace rba {
namespace test {

// The same structure sizes and bit for bit the same twists and landmark positions.
inline bool BitwiseEqual(const Map& a, const Map& b) {
  if (a.num_keyframes() != b.num_keyframes() || a.num_landmarks() != b.num_landmarks()) {
    return false;
  }
  for (KeyframeId k = 0; k < a.num_keyframes(); ++k) {
    if (std::memcmp(a.keyframe(k).twist_parent_keyframe.data(),
                    b.keyframe(k).twist_parent_keyframe.data(), 6 * sizeof(double)) != 0) {
      return false;
    }
  }
  for (LandmarkId i = 0; i < a.num_landmarks(); ++i) {
    if (std::memcmp(a.landmark(i).position.data(), b.landmark(i).position.data(),
                    3 * sizeof(double)) != 0) {
      return false;
    }
  }
  return true;
}

}  // namespace test
}  // namespace rba

#endif  // TEST_SUPPORT_MAP_COMPARE_H_
