#include "rba/id.h"

#include <gtest/gtest.h>

#include <limits>
#include <string>
#include <unordered_set>
#include <vector>

namespace rba {
namespace {

TEST(IdTest, InvalidValuesAreTheLargestUint32) {
  EXPECT_EQ(kInvalidKeyframe.value(), std::numeric_limits<uint32_t>::max());
  EXPECT_EQ(kInvalidLandmark.value(), std::numeric_limits<uint32_t>::max());
  EXPECT_EQ(kInvalidCamera.value(), std::numeric_limits<uint32_t>::max());
  EXPECT_EQ(std::numeric_limits<KeyframeId>::max(), kInvalidKeyframe);
  EXPECT_EQ(KeyframeId().value(), 0u);
}

TEST(IdTest, IncrementsAndDecrementsAsItsInteger) {
  KeyframeId k = 5;
  EXPECT_EQ((k++).value(), 5u);
  EXPECT_EQ(k.value(), 6u);
  EXPECT_EQ((++k).value(), 7u);
  EXPECT_EQ((k--).value(), 7u);
  EXPECT_EQ((--k).value(), 5u);
  k += 10;
  EXPECT_EQ(k.value(), 15u);
  KeyframeId wrapped = kInvalidKeyframe;
  ++wrapped;  // Unsigned arithmetic, as uint32_t's.
  EXPECT_EQ(wrapped.value(), 0u);
}

TEST(IdTest, ReadsAsAnIntegerInLoopsIndexesAndStrings) {
  const std::vector<int> values = {10, 11, 12};
  int sum = 0;
  for (LandmarkId i = 0; i < values.size(); ++i) sum += values[i];
  EXPECT_EQ(sum, 33);
  const LandmarkId last = values.size() - 1;
  EXPECT_EQ(last + 1, values.size());
  EXPECT_EQ(std::to_string(last), "2");
  EXPECT_LT(last, kInvalidLandmark);
}

TEST(IdTest, HashesAsItsInteger) {
  EXPECT_EQ(std::hash<CameraId>()(CameraId(42)), std::hash<uint32_t>()(42u));
  std::unordered_set<KeyframeId> seen = {1, 2, 3};
  EXPECT_EQ(seen.count(2), 1u);
  EXPECT_EQ(seen.count(4), 0u);
}

TEST(IdTest, ConvertsToAnotherKindOnlyWhenSpelledOut) {
  static_assert(!std::is_convertible_v<KeyframeId, CameraId>);
  static_assert(!std::is_convertible_v<CameraId, LandmarkId>);
  static_assert(std::is_convertible_v<uint32_t, KeyframeId>);
  static_assert(std::is_convertible_v<KeyframeId, uint32_t>);
  const KeyframeId k = 3;
  EXPECT_EQ(CameraId(k).value(), 3u);  // BAL: one camera per keyframe, with its id.
}

}  // namespace
}  // namespace rba
