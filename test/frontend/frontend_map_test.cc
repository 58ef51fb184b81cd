#include "frontend/frontend_map.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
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

// A keyframe added without its descriptors (the tracker leaves them to the mapping) and given
// them before the next keyframe, as the mapping does: until then its landmarks keep the
// descriptor of their previous view; after, every landmark has what measuring it in a keyframe
// with descriptors gave.
TEST(FrontendMapDescriptorsTest, DescriptorsAddedLaterGiveTheLandmarksWhatMeasuringGave) {
  const Camera camera = Camera::PinholeRadTan(400, 400, 160, 120);
  const FeatureDetectorOptions detector;
  FrontendMap at_once(camera, /*global_frame=*/false, OrbDescriptorOptions());
  FrontendMap later(camera, /*global_frame=*/false, OrbDescriptorOptions());
  cv::Mat noise(240, 320, CV_8UC1);
  cv::RNG cv_rng(11);
  constexpr int kLandmarks = 200;
  std::vector<std::vector<LandmarkAppearance>> expected;  // at_once's, after each keyframe.
  auto appearances = [](const FrontendMap& map) {
    std::vector<LandmarkAppearance> all;
    for (LandmarkId l = 0; l < map.map().num_landmarks(); ++l) all.push_back(map.appearance(l));
    return all;
  };
  auto same = [](const std::vector<LandmarkAppearance>& a,
                 const std::vector<LandmarkAppearance>& b) {
    if (a.size() != b.size()) return false;
    for (size_t i = 0; i < a.size(); ++i) {
      if (a[i].valid != b[i].valid || (a[i].valid && a[i].descriptor.bits != b[i].descriptor.bits))
        return false;
    }
    return true;
  };
  for (int k = 0; k < 3; ++k) {
    cv::Mat image;
    cv_rng.fill(noise, cv::RNG::UNIFORM, 0, 256);
    cv::GaussianBlur(noise, image, cv::Size(5, 5), 1.0);
    const ImagePyramid pyramid = ImagePyramid::Build(image, detector.num_levels);
    const std::vector<Corner> corners = DetectCorners(pyramid, detector);
    const std::vector<CornerGrid> grids = MakeGrids(pyramid, corners);
    std::vector<Eigen::Vector2d> pixels;  // Of level-0 corners.
    for (const Corner& c : corners) {
      if (c.level == 0) pixels.push_back(c.Level0());
    }
    ASSERT_GE(pixels.size(), static_cast<size_t>(kLandmarks));
    for (FrontendMap* map : {&at_once, &later}) {
      map->map().AddKeyframe(k == 0 ? kInvalidKeyframe : KeyframeId(k - 1), Vector6d::Zero());
      if (map == &at_once || k == 0) {
        map->AddKeyframeImage(pyramid, corners, grids);
      } else {
        map->AddKeyframeImageWithoutDescriptors(pyramid, corners, grids);
        EXPECT_FALSE(map->has_descriptors(k));
      }
      for (int i = 0; i < kLandmarks; ++i) {
        if (k == 0) map->AddLandmark(0, Eigen::Vector3d(0, 0, 2), pixels[i], 0);
        // Keyframe 2 measures every other landmark (the rest keep keyframe 1's descriptor).
        if (k < 2 || i % 2 == 0) map->AddMeasurement(LandmarkId(i), k, pixels[i], 0);
      }
    }
    expected.push_back(appearances(at_once));
    if (k == 0) continue;
    EXPECT_TRUE(same(appearances(later), expected[k - 1])) << "keyframe " << k;
    EXPECT_FALSE(same(expected[k], expected[k - 1])) << "keyframe " << k;
    later.SetKeyframeDescriptors(k, ComputeDescriptors(pyramid, corners, later.orb()));
    EXPECT_TRUE(later.has_descriptors(k));
    EXPECT_TRUE(same(appearances(later), expected[k])) << "keyframe " << k;
  }
  int valid = 0;
  for (const LandmarkAppearance& a : expected.back()) valid += a.valid ? 1 : 0;
  EXPECT_GE(valid, kLandmarks / 2);
}

}  // namespace
}  // namespace rba
