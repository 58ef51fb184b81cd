#include "frontend/frontend_map.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <opencv2/core.hpp>
#include <random>
#include <set>
#include <utility>
#include <vector>

namespace rba {
namespace {

// A map of 30 keyframes on a line (noise images: only their corners' grids are read) whose
// landmarks are each measured by a run of nearby keyframes, and some by a far one too, so that
// the covisibility counts have ties and long-range links; a tenth of the landmarks are culled.
class FrontendMapTest : public ::testing::Test {
 protected:
  static constexpr int kKeyframes = 30;

  FrontendMapTest()
      : map_(Camera::PinholeRadTan(400, 400, 160, 120), /*global_frame=*/false,
             OrbDescriptorOptions()) {
    cv::Mat image(240, 320, CV_8UC1);
    cv::RNG cv_rng(7);
    FeatureDetectorOptions detector;
    for (int k = 0; k < kKeyframes; ++k) {
      map_.map().AddKeyframe(k == 0 ? kInvalidKeyframe : KeyframeId(k - 1), Vector6d::Zero());
      cv_rng.fill(image, cv::RNG::UNIFORM, 0, 256);
      map_.AddKeyframeImage(image, detector);
    }
    std::mt19937 rng(3);
    std::uniform_int_distribution<int> first(0, kKeyframes - 1), span(1, 6), far(0, 9);
    std::vector<LandmarkId> culled;
    for (int i = 0; i < 1500; ++i) {
      const int k0 = first(rng);
      const int k1 = std::min(kKeyframes - 1, k0 + span(rng));
      const LandmarkId id =
          map_.AddLandmark(k0, Eigen::Vector3d(0, 0, 2), Eigen::Vector2d(50, 50), 0);
      for (int k = k0; k <= k1; ++k) map_.AddMeasurement(id, k, Eigen::Vector2d(50, 50), 0);
      if (far(rng) == 0 && k1 + 10 < kKeyframes) {
        map_.AddMeasurement(id, k1 + 10, Eigen::Vector2d(50, 50), 0);
      }
      if (far(rng) == 1) culled.push_back(id);
    }
    map_.map().RemoveLandmarks(culled);
  }

  // The covisible keyframes counted the plain way: landmarks shared with `keyframe` (culled
  // ones left out), most first, the lower id first among equal counts.
  std::vector<KeyframeId> Reference(KeyframeId keyframe, size_t max_count) const {
    std::map<KeyframeId, int> shared;
    for (LandmarkId l = 0; l < map_.map().num_landmarks(); ++l) {
      if (map_.map().landmark(l).removed) continue;
      const std::vector<KeyframeId>& observers = map_.observers(l);
      if (std::find(observers.begin(), observers.end(), keyframe) == observers.end()) continue;
      for (KeyframeId k : observers) {
        if (k != keyframe) ++shared[k];
      }
    }
    std::vector<std::pair<int, KeyframeId>> ranked;
    for (const auto& [k, count] : shared) ranked.emplace_back(-count, k);
    std::sort(ranked.begin(), ranked.end());
    std::vector<KeyframeId> out;
    for (size_t i = 0; i < ranked.size() && i < max_count; ++i) out.push_back(ranked[i].second);
    return out;
  }

  FrontendMap map_;
};

TEST_F(FrontendMapTest, CovisibleKeyframesEqualsAPlainCountWithOneScratchForEveryQuery) {
  CovisibilityScratch scratch;
  int with_ties = 0;
  for (size_t max_count : {1, 4, 10, 100}) {
    for (KeyframeId k = 0; k < kKeyframes; ++k) {
      const std::vector<KeyframeId> expected = Reference(k, max_count);
      EXPECT_EQ(map_.CovisibleKeyframes(k, max_count, &scratch), expected) << "keyframe " << k;
      EXPECT_EQ(map_.CovisibleKeyframes(k, max_count), expected) << "keyframe " << k;
      if (max_count == 100) with_ties += expected.size() > 10;
    }
  }
  EXPECT_GT(with_ties, 10);  // The far links make rankings longer than the runs alone.
  // The counts are back to 0 between queries.
  for (int count : scratch.shared) EXPECT_EQ(count, 0);
}

TEST_F(FrontendMapTest, LocalLandmarksAreThoseOfTheSeedAndItsCovisibleRings) {
  CovisibilityScratch scratch;
  for (KeyframeId seed : {0, 7, 15, 29}) {
    std::set<KeyframeId> keyframes = {seed};
    for (KeyframeId k : Reference(seed, 4)) {
      keyframes.insert(k);
      for (KeyframeId j : Reference(k, 2)) keyframes.insert(j);
    }
    std::set<LandmarkId> expected;
    for (LandmarkId l = 0; l < map_.map().num_landmarks(); ++l) {
      if (map_.map().landmark(l).removed) continue;
      for (KeyframeId k : map_.observers(l)) {
        if (keyframes.count(k) > 0) expected.insert(l);
      }
    }
    std::vector<LandmarkId> landmarks;
    map_.LocalLandmarks(seed, 4, &scratch, &landmarks);
    const std::set<LandmarkId> got(landmarks.begin(), landmarks.end());
    EXPECT_EQ(got.size(), landmarks.size()) << "a landmark listed twice";
    EXPECT_EQ(got, expected) << "seed " << seed;
  }
}

}  // namespace
}  // namespace rba
