#include "frontend/keyframe_inserter.h"

#include <glog/logging.h>
#include <gtest/gtest.h>

#include <opencv2/core.hpp>
#include <vector>

namespace rba {
namespace {

// Two keyframes 0.5 m apart seeing three landmarks exactly; one landmark's second measurement
// is moved 20 pixels away (an injected outlier).
Map TwoViewsWithAnOutlier(const Camera& camera) {
  Map map;
  map.AddCamera(camera);
  map.AddKeyframe(kInvalidKeyframe, Vector6d::Zero());
  Vector6d twist = Vector6d::Zero();
  twist(0) = 0.5;
  map.AddKeyframe(0, twist);
  const Eigen::Vector3d points[3] = {{0.1, 0.2, 3.0}, {-0.4, 0.1, 2.5}, {0.3, -0.3, 4.0}};
  for (int i = 0; i < 3; ++i) {
    const LandmarkId id = map.AddLandmark(0, points[i]);
    for (KeyframeId k = 0; k < 2; ++k) {
      Eigen::Vector2d uv;
      CHECK(camera.Project(map.T_a_b(k, 0) * points[i], &uv));
      if (i == 1 && k == 1) uv.x() += 20.0;
      map.AddMeasurement(id, k, uv, 1.0);
    }
  }
  return map;
}

// The outlier is flagged, and its landmark, left with one inlier, is culled; the others stay.
TEST(KeyframeInserterTest, CullingRemovesALandmarkWithAnInjectedOutlier) {
  const Camera camera = Camera::PinholeRadTan(450.0, 450.0, 319.5, 239.5, 0.0, 0.0, 0.0, 0.0);
  Map map = TwoViewsWithAnOutlier(camera);
  FlagOutliersAndCull(camera, /*landmarks=*/nullptr, &map);
  EXPECT_FALSE(map.landmark(0).removed);
  EXPECT_TRUE(map.landmark(1).removed);
  EXPECT_FALSE(map.landmark(2).removed);
  for (const Measurement& m : map.measurements()) {
    if (m.landmark != 1) {
      EXPECT_FALSE(m.outlier) << m.landmark;
    }
  }
}

// With a list, only the listed landmarks are checked: the outlier's landmark survives a check
// of the others and is culled by its own.
TEST(KeyframeInserterTest, CullingChecksOnlyTheListedLandmarks) {
  const Camera camera = Camera::PinholeRadTan(450.0, 450.0, 319.5, 239.5, 0.0, 0.0, 0.0, 0.0);
  Map map = TwoViewsWithAnOutlier(camera);
  const std::vector<LandmarkId> others = {0, 2};
  FlagOutliersAndCull(camera, &others, &map);
  for (const Measurement& m : map.measurements()) EXPECT_FALSE(m.outlier) << m.landmark;
  EXPECT_FALSE(map.landmark(1).removed);
  const std::vector<LandmarkId> suspect = {1};
  FlagOutliersAndCull(camera, &suspect, &map);
  EXPECT_TRUE(map.landmark(1).removed);
  EXPECT_FALSE(map.landmark(0).removed);
  EXPECT_FALSE(map.landmark(2).removed);
}

TEST(KeyframeInserterTest, NearestKeyframeIsTheClosestCentre) {
  Map map;
  map.AddCamera(Camera::PinholeRadTan(450.0, 450.0, 319.5, 239.5, 0.0, 0.0, 0.0, 0.0));
  map.AddKeyframe(kInvalidKeyframe, Vector6d::Zero());
  EXPECT_EQ(NearestKeyframe(map, 0), kInvalidKeyframe);
  for (double x : {2.0, 0.5, 3.0}) {
    Vector6d twist = Vector6d::Zero();
    twist(0) = x;
    map.AddKeyframe(0, twist);
  }
  EXPECT_EQ(NearestKeyframe(map, 0), 2u);
  EXPECT_EQ(NearestKeyframe(map, 3), 1u);
}

// New landmarks are triangulated against the nearest keyframe that sees the same place: keyframe
// 3 is nearer than 1 but shares one landmark of ten (under a quarter of keyframe 1's ten), and
// the root, as near, shares none (it looks the other way). Alone in its view, a keyframe takes
// the nearest.
TEST(KeyframeInserterTest, TriangulatesAgainstTheNearestKeyframeThatSeesItsView) {
  const Camera camera = Camera::PinholeRadTan(450.0, 450.0, 319.5, 239.5, 0.0, 0.0, 0.0, 0.0);
  FrontendMap map(camera, /*global_frame=*/false, OrbDescriptorOptions());
  const cv::Mat gray(240, 320, CV_8UC1, cv::Scalar(128));
  for (double x : {0.0, 0.3, 0.6, 0.05, 0.1}) {
    Vector6d twist = Vector6d::Zero();
    twist(0) = x;
    map.map().AddKeyframe(x == 0.0 ? kInvalidKeyframe : KeyframeId(0), twist);
    map.AddKeyframeImage(gray, FeatureDetectorOptions());
  }
  EXPECT_EQ(NearestKeyframe(map.map(), 4), 3u);
  EXPECT_EQ(NearestViewingKeyframe(map, 4), 3u);  // No landmark yet: the nearest.
  for (int i = 0; i < 10; ++i) {
    const Eigen::Vector2d pixel(20.0 + 25.0 * i, 120.0);
    const LandmarkId l = map.AddLandmark(1, Eigen::Vector3d(0.1 * i, 0.0, 3.0), pixel, 0);
    for (uint32_t k : {1u, 2u, 4u}) map.AddMeasurement(l, k, pixel, 0);
    if (i == 0) map.AddMeasurement(l, 3, pixel, 0);
  }
  EXPECT_EQ(NearestKeyframe(map.map(), 4), 3u);
  EXPECT_EQ(NearestViewingKeyframe(map, 4), 1u);
  EXPECT_EQ(NearestViewingKeyframe(map, 0), 3u);  // The root shares nothing: the nearest.
}

}  // namespace
}  // namespace rba
