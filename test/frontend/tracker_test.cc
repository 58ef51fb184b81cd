#include "frontend/tracker.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <vector>

#include "frontend/geometry.h"
#include "frontend/synthetic_renderer.h"

namespace rba {
namespace {
constexpr int kWidth = 640, kHeight = 480;

// The rendered exploration with 1 grey level of noise, at full size: at 320 x 240 the tracker
// finds a quarter of the landmarks it searches by frame 30 and its error reaches 6 mm.
struct Scene {
  RenderOptions render;
  std::unique_ptr<SyntheticRoom> room;
  Trajectory truth;
};

const Scene& Explore() {
  static const Scene* scene = [] {
    auto* s = new Scene;
    s->render = DefaultRenderOptions(kWidth, kHeight);
    s->render.noise_sigma = 1.0;
    s->room = std::make_unique<SyntheticRoom>(s->render);
    s->truth = MakeTrajectory(RenderScenario::kExplore, 300);
    return s;
  }();
  return *scene;
}

// A frame's features as SlamSystem assembles them (descriptors given: the matcher is kBoth).
struct Features {
  ImagePyramid pyramid;
  std::vector<Corner> corners;
  std::vector<CornerGrid> grids;
  CornerDescriptors descriptors;
  ImageFeatures view() const { return ImageFeatures{&pyramid, &corners, &grids, &descriptors}; }
};

Features Detect(const cv::Mat& gray, const SlamOptions& options) {
  Features f;
  f.pyramid = ImagePyramid::Build(gray, options.detector.num_levels);
  f.corners = DetectCorners(f.pyramid, options.detector);
  f.grids = MakeGrids(f.pyramid, f.corners);
  f.descriptors = ComputeDescriptors(f.pyramid, f.corners, options.orb);
  return f;
}

// A one-keyframe map of `image` (seen from T_world_camera) whose landmarks are its strongest
// corners at their exact rendered depths, as SlamSystem::SeedMap builds it.
void SeedMap(const Scene& scene, const Rigid3d& T_world_camera, const cv::Mat& image,
             const SlamOptions& options, FrontendMap* map) {
  map->Reset();
  map->map().AddKeyframe(kInvalidKeyframe, Vector6d::Zero());
  map->AddKeyframeImage(image, options.detector);
  FeatureDetectorOptions detector;
  detector.num_levels = 1;
  std::vector<Corner> corners = DetectCorners(ImagePyramid::Build(image, 1), detector);
  std::sort(corners.begin(), corners.end(),
            [](const Corner& a, const Corner& b) { return a.score > b.score; });
  int added = 0;
  for (const Corner& c : corners) {
    if (added >= 600) break;
    const Eigen::Vector2d pixel = c.Level0();
    double depth;
    Eigen::Vector2d normalized;
    if (!scene.room->Depth(T_world_camera, pixel, &depth) ||
        !scene.render.camera.Unproject(pixel, &normalized)) {
      continue;
    }
    const LandmarkId id =
        map->AddLandmark(0, depth * Eigen::Vector3d(normalized.x(), normalized.y(), 1.0), pixel, 0);
    map->AddMeasurement(id, 0, pixel, 0);
    ++added;
  }
}

double AngleDeg(const Eigen::Matrix3d& R) {
  return std::acos(std::clamp((R.trace() - 1.0) / 2.0, -1.0, 1.0)) * 180.0 / M_PI;
}

// A tracker on a map seeded from frame 0 of the exploration.
class TrackerTest : public ::testing::Test {
 protected:
  TrackerTest() : scene_(Explore()) { Restart(SlamOptions()); }

  // A new map seeded from frame 0 and a new tracker with `options`, at keyframe 0.
  void Restart(const SlamOptions& options) {
    options_ = options;
    map_ = std::make_unique<FrontendMap>(scene_.render.camera, /*global_frame=*/false, options.orb);
    SeedMap(scene_, truth(0), Render(0), options_, map_.get());
    tracker_ = std::make_unique<Tracker>(options_);
    tracker_->SetImageWidth(scene_.render.width);
    tracker_->Start(0, Rigid3d::Identity());
  }

  const Rigid3d& truth(int i) const { return scene_.truth[i].T_world_camera; }
  cv::Mat Render(int i, int noise_frame = -1) const {
    return scene_.room->Render(truth(i), noise_frame < 0 ? i : noise_frame);
  }
  // The frame's pose in keyframe 0 (the seeded frame) as the tracker has it.
  Rigid3d Estimate() const {
    return map_->map().T_root_keyframe(tracker_->latest()) * tracker_->T_camera_latest().Inverse();
  }
  Rigid3d Expected(int i) const { return truth(0).Inverse() * truth(i); }
  TrackedFrame Track(const cv::Mat& image, FrameResult* result) {
    const Features features = Detect(image, options_);
    return tracker_->Track(*map_, features.view(), /*keyframes_queued=*/0, result);
  }

  const Scene& scene_;
  SlamOptions options_;
  std::unique_ptr<FrontendMap> map_;
  std::unique_ptr<Tracker> tracker_;
};

// The seeded map is exact, so every pose of the next 30 frames is recovered closely (the camera
// moves ~1.5 cm per frame, 2-4 m from what it sees; measured: worst 1.45 mm and 0.016 deg).
TEST_F(TrackerTest, RecoversRenderedPosesFromAnExactMap) {
  double worst_position = 0.0, worst_angle = 0.0;
  for (int i = 1; i <= 30; ++i) {
    FrameResult r;
    const TrackedFrame tracked = Track(Render(i), &r);
    ASSERT_TRUE(tracked.tracked) << "frame " << i << ": " << r.message;
    EXPECT_EQ(r.state, TrackingState::kTracking);
    EXPECT_EQ(tracker_->state(), TrackingState::kTracking);
    EXPECT_GE(r.found, options_.min_found);
    EXPECT_EQ(tracked.inliers.size(), static_cast<size_t>(r.found));
    const Rigid3d estimate = Estimate();
    const Rigid3d expected = Expected(i);
    worst_position = std::max(worst_position, (estimate.t - expected.t).norm());
    worst_angle = std::max(worst_angle, AngleDeg(estimate.R.transpose() * expected.R));
  }
  std::printf("worst of 30 frames: %.2f mm, %.3f deg\n", worst_position * 1e3, worst_angle);
  EXPECT_LT(worst_position, 0.004);
  EXPECT_LT(worst_angle, 0.06);
}

// After frames the map cannot explain (a uniform grey image, then the far side of the room), the
// tracker reports lost; when the camera comes back near the seeded view it relocalises from the
// keyframe and tracks again at the right pose.
TEST_F(TrackerTest, LostThenRelocalisesNearTheSeededView) {
  for (int i = 1; i <= 5; ++i) {
    FrameResult r;
    ASSERT_TRUE(Track(Render(i), &r).tracked) << i << ": " << r.message;
  }
  const cv::Mat blank(scene_.render.height, scene_.render.width, CV_8UC1, cv::Scalar(128));
  std::vector<cv::Mat> unrelated = {blank, blank};
  for (int i : {150, 155}) unrelated.push_back(Render(i));  // Halfway round: the other side.
  for (const cv::Mat& image : unrelated) {
    FrameResult r;
    const TrackedFrame tracked = Track(image, &r);
    EXPECT_FALSE(tracked.tracked);
    EXPECT_FALSE(tracked.make_keyframe);
    EXPECT_FALSE(r.tracked);
    EXPECT_EQ(r.state, TrackingState::kLost);
    EXPECT_EQ(tracker_->state(), TrackingState::kLost);
    EXPECT_NE(r.message.find("lost"), std::string::npos) << r.message;
  }
  // Back near the start (a few centimetres from the keyframe), then on along the trajectory.
  for (int i = 6; i <= 10; ++i) {
    FrameResult r;
    ASSERT_TRUE(Track(Render(i), &r).tracked) << i << ": " << r.message;
    EXPECT_EQ(r.state, TrackingState::kTracking);
    const Rigid3d estimate = Estimate();
    const Rigid3d expected = Expected(i);
    EXPECT_LT((estimate.t - expected.t).norm(), 0.004) << i;
    EXPECT_LT(AngleDeg(estimate.R.transpose() * expected.R), 0.1) << i;
  }
}

// A camera that has turned 50 degrees about its optical axis since the seeded view: PTAM's
// small-blurry-image relocaliser cannot place it (its patches do not rotate), the descriptors
// (ORB's oriented BRIEF) do, and tracking goes on from there.
TEST_F(TrackerTest, RelocalisesATurnedViewByItsDescriptors) {
  for (int i = 1; i <= 3; ++i) {
    FrameResult r;
    ASSERT_TRUE(Track(Render(i), &r).tracked) << i << ": " << r.message;
  }
  tracker_->ForgetPose();
  Rigid3d roll;
  roll.R = Eigen::AngleAxisd(50.0 * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Rigid3d T_world_turned = truth(6) * roll;
  FrameResult r;
  ASSERT_TRUE(Track(scene_.room->Render(T_world_turned, 6), &r).tracked) << r.message;
  EXPECT_TRUE(r.relocalised);
  EXPECT_TRUE(r.relocalised_by_descriptors);
  EXPECT_GT(r.relocalisation_ms, 0.0);
  const Rigid3d expected = truth(0).Inverse() * T_world_turned;
  const Rigid3d estimate = Estimate();
  EXPECT_LT((estimate.t - expected.t).norm(), 0.005);
  EXPECT_LT(AngleDeg(estimate.R.transpose() * expected.R), 0.2);
  // Without the descriptor relocaliser the same view stays lost.
  SlamOptions options;
  options.descriptor_relocalisation = false;
  Restart(options);
  tracker_->ForgetPose();
  FrameResult without;
  EXPECT_FALSE(Track(scene_.room->Render(T_world_turned, 6), &without).tracked);
}

// What the keyframe decision saw in a frame: the camera's true distance from the keyframe
// (the seeded frame) against the true median depth of the landmarks found, and the share of
// the landmarks found against their peak.
struct KeyframeRequest {
  int frame = -1;  // -1: no request.
  double ratio = 0.0, share = 0.0;
  double last_refused_ratio = 0.0;
};

// The keyframe decision (Tracker::ShouldAddKeyframe) on a camera that stands still: it never
// asks for a keyframe, whatever the noise.
TEST_F(TrackerTest, StillCameraNeverAsksForAKeyframe) {
  for (int n = 0; n < 12; ++n) {
    FrameResult r;
    const TrackedFrame tracked = Track(Render(0, 1000 + n), &r);  // Frame 0, fresh noise.
    ASSERT_TRUE(tracked.tracked) << r.message;
    EXPECT_FALSE(tracked.make_keyframe) << "still camera, frame " << n;
    EXPECT_GT(r.reference_share, 0.9) << n;
    EXPECT_LT(Estimate().t.norm(), 0.001) << n;
  }
}

class TrackerKeyframeTest : public TrackerTest {
 protected:
  // Follows the exploration from frame 1 until the tracker asks for a keyframe (at most 60
  // frames; none is added, so keyframe 0 stays the only one).
  KeyframeRequest FirstRequest() {
    KeyframeRequest request;
    for (int i = 1; i <= 60; ++i) {
      FrameResult r;
      const TrackedFrame tracked = Track(Render(i), &r);
      EXPECT_TRUE(tracked.tracked) << i << ": " << r.message;
      if (!tracked.tracked) return request;
      std::vector<double> depths;
      const Rigid3d T_camera_keyframe = Expected(i).Inverse();
      for (const FoundLandmark& f : tracked.inliers) {
        depths.push_back((T_camera_keyframe * map_->map().landmark(f.landmark).position).z());
      }
      const double ratio = Expected(i).t.norm() / Median(depths);
      if (tracked.make_keyframe) {
        request.frame = i;
        request.ratio = ratio;
        request.share = r.reference_share;
        return request;
      }
      request.last_refused_ratio = ratio;
    }
    return request;
  }
};

// The distance rule alone (the share rule off): the first request comes once the camera is
// keyframe_translation_ratio (0.08) of the median depth from the keyframe, not before
// (measured: refused at 0.0788, asked at 0.0815, frame 23).
TEST_F(TrackerKeyframeTest, AsksOnceTheCameraIsFarEnoughFromTheKeyframe) {
  SlamOptions options;
  options.keyframe_reference_share = 0.0;
  Restart(options);
  const KeyframeRequest request = FirstRequest();
  std::printf("distance rule: frame %d at %.4f of the depth (last refused %.4f)\n", request.frame,
              request.ratio, request.last_refused_ratio);
  ASSERT_GT(request.frame, 0) << "no keyframe asked for in 60 frames";
  const double threshold = options.keyframe_translation_ratio;
  EXPECT_LT(request.last_refused_ratio, threshold * 1.02);
  EXPECT_GT(request.ratio, threshold * 0.98);
  EXPECT_LT(request.ratio, threshold * 1.25);
}

// The view-moved-on rule alone (the distance rule out of reach): the first request comes when
// the landmarks found fall under keyframe_reference_share (0.5) of their peak, the camera being
// more than keyframe_min_translation_ratio (0.01) of the depth away (measured: frame 19, share
// 0.497, 0.068 of the depth).
TEST_F(TrackerKeyframeTest, AsksWhenTheLandmarksFoundFallUnderTheirShare) {
  SlamOptions options;
  options.keyframe_translation_ratio = 100.0;
  Restart(options);
  const KeyframeRequest request = FirstRequest();
  std::printf("share rule: frame %d, share %.3f at %.4f of the depth\n", request.frame,
              request.share, request.ratio);
  ASSERT_GT(request.frame, 0) << "no keyframe asked for in 60 frames";
  EXPECT_LT(request.share, options.keyframe_reference_share);
  EXPECT_GT(request.share, options.keyframe_reference_share - 0.05);  // The first frame under.
  EXPECT_GT(request.ratio, options.keyframe_min_translation_ratio);
}

// The adaptive radii (Tracker::UpdateSearchRadii): they start at their widest for the image
// width (a sixth and a thirtieth of it), good frames narrow them to the minimum options, and
// after a jump of the camera (frames 9-13 skipped, ~9 cm) the first prediction fails, the
// widest windows are tried (tracking_attempts > 1) and track the frame, which was poor, so the
// next frame's radii are doubled from the minimum; then good frames narrow them again
// (measured: 2 attempts, then 40 / 12 px).
TEST_F(TrackerTest, SearchRadiiNarrowOnGoodFramesAndWidenAfterAJump) {
  const double widest_coarse = scene_.render.width / 6.0;
  const double widest_fine = scene_.render.width / 30.0;
  FrameResult r;
  ASSERT_TRUE(Track(Render(1), &r).tracked) << r.message;
  EXPECT_DOUBLE_EQ(r.coarse_radius_px, widest_coarse);
  EXPECT_DOUBLE_EQ(r.fine_radius_px, widest_fine);
  EXPECT_EQ(r.tracking_attempts, 1);
  for (int i = 2; i <= 8; ++i) {
    ASSERT_TRUE(Track(Render(i), &r).tracked) << i << ": " << r.message;
    EXPECT_EQ(r.tracking_attempts, 1) << i;
    EXPECT_LE(r.coarse_radius_px, widest_coarse) << i;
    EXPECT_GE(r.coarse_radius_px, options_.min_coarse_radius_px) << i;
    EXPECT_GE(r.fine_radius_px, options_.min_fine_radius_px) << i;
  }
  EXPECT_DOUBLE_EQ(r.coarse_radius_px, options_.min_coarse_radius_px);
  EXPECT_DOUBLE_EQ(r.fine_radius_px, options_.min_fine_radius_px);

  const int jump = 14;
  ASSERT_TRUE(Track(Render(jump), &r).tracked) << r.message;
  std::printf("jump: %d attempts, radii %.1f / %.1f px\n", r.tracking_attempts, r.coarse_radius_px,
              r.fine_radius_px);
  EXPECT_GT(r.tracking_attempts, 1);
  EXPECT_DOUBLE_EQ(r.coarse_radius_px, widest_coarse);
  EXPECT_DOUBLE_EQ(r.fine_radius_px, widest_fine);
  EXPECT_LT((Estimate().t - Expected(jump).t).norm(), 0.004);

  ASSERT_TRUE(Track(Render(jump + 1), &r).tracked) << r.message;
  std::printf("after the jump: %d attempts, radii %.1f / %.1f px\n", r.tracking_attempts,
              r.coarse_radius_px, r.fine_radius_px);
  EXPECT_GT(r.coarse_radius_px, options_.min_coarse_radius_px);
  EXPECT_GT(r.fine_radius_px, options_.min_fine_radius_px);
  for (int i = jump + 2; i <= jump + 10; ++i) {
    ASSERT_TRUE(Track(Render(i), &r).tracked) << i << ": " << r.message;
  }
  EXPECT_EQ(r.tracking_attempts, 1);
  EXPECT_DOUBLE_EQ(r.coarse_radius_px, options_.min_coarse_radius_px);
  EXPECT_DOUBLE_EQ(r.fine_radius_px, options_.min_fine_radius_px);
}

}  // namespace
}  // namespace rba
