#include "frontend/relocaliser.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <opencv2/imgproc.hpp>
#include <set>
#include <vector>

#include "frontend/slam_options.h"
#include "frontend/synthetic_renderer.h"

namespace rba {
namespace {

constexpr int kWidth = 640, kHeight = 480;

double AngleDeg(const Eigen::Matrix3d& R) {
  return std::acos(std::clamp((R.trace() - 1.0) / 2.0, -1.0, 1.0)) * 180.0 / M_PI;
}

// Keyframes of the rendered exploration every `spacing` frames, each with landmarks at its
// strongest corners' exact depths (no adjustment, no measurement between keyframes): a map
// whose only error is the corners' own, so that a relocalised pose can be held to millimetres.
class RelocaliserTest : public ::testing::Test {
 protected:
  static constexpr int kSpacing = 25;
  static constexpr int kKeyframes = 8;

  RelocaliserTest() {
    render_ = DefaultRenderOptions(kWidth, kHeight);
    render_.noise_sigma = 1.0;
    room_ = std::make_unique<SyntheticRoom>(render_);
    truth_ = MakeTrajectory(RenderScenario::kExplore, 300);
    map_ = std::make_unique<FrontendMap>(render_.camera, /*global_frame=*/false, options_.orb);
    map_->Reset();
    for (int k = 0; k < kKeyframes; ++k) AddKeyframe(k * kSpacing);
  }

  const Rigid3d& truth(int i) const { return truth_[i].T_world_camera; }
  Rigid3d Expected(int i) const { return truth(0).Inverse() * truth(i); }  // In keyframe 0.

  void AddKeyframe(int frame) {
    Map& map = map_->map();
    const KeyframeId id = static_cast<KeyframeId>(map.num_keyframes());
    if (id == 0) {
      map.AddKeyframe(kInvalidKeyframe, Vector6d::Zero());
    } else {
      map.AddKeyframe(0, LogSE3(Expected(frame)));
    }
    const cv::Mat image = room_->Render(truth(frame), frame);
    map_->AddKeyframeImage(image, options_.detector);
    std::vector<Corner> corners = map_->image(id).corners;
    std::sort(corners.begin(), corners.end(),
              [](const Corner& a, const Corner& b) { return a.score > b.score; });
    int added = 0;
    for (const Corner& c : corners) {
      if (added >= 500) break;
      const Eigen::Vector2d pixel = c.Level0();
      double depth;
      Eigen::Vector2d x;
      if (!room_->Depth(truth(frame), pixel, &depth) || !render_.camera.Unproject(pixel, &x)) {
        continue;
      }
      const LandmarkId landmark =
          map_->AddLandmark(id, depth * Eigen::Vector3d(x.x(), x.y(), 1.0), pixel, c.level);
      map_->AddMeasurement(landmark, id, pixel, c.level);
      ++added;
    }
  }

  Relocalisation RelocaliseFrame(Relocaliser* relocaliser, const cv::Mat& image,
                                 std::vector<Corner>* corners_out = nullptr) const {
    const ImagePyramid pyramid = ImagePyramid::Build(image, options_.detector.num_levels);
    const std::vector<Corner> corners = DetectCorners(pyramid, options_.detector);
    if (corners_out != nullptr) *corners_out = corners;
    const CornerDescriptors descriptors = ComputeDescriptors(pyramid, corners, options_.orb);
    return relocaliser->Relocalise(*map_, corners, descriptors);
  }

  SlamOptions options_;
  RenderOptions render_;
  std::unique_ptr<SyntheticRoom> room_;
  Trajectory truth_;
  std::unique_ptr<FrontendMap> map_;
};

// Frames between the keyframes, with no pose to start from, are placed within a centimetre
// and half a degree (the keyframes are 25 frames, about 35 cm, apart).
TEST_F(RelocaliserTest, PlacesFramesBetweenKeyframesFromTheirImageAlone) {
  Relocaliser relocaliser{RelocaliserOptions()};
  int placed = 0;
  double worst_position = 0.0, worst_angle = 0.0, worst_ms = 0.0;
  for (int i = 12; i < (kKeyframes - 1) * kSpacing; i += kSpacing) {
    const Relocalisation r = RelocaliseFrame(&relocaliser, room_->Render(truth(i), 1000 + i));
    if (!r.success) {
      ADD_FAILURE() << "frame " << i << ": " << r.matches << " matches, " << r.candidates_tried
                    << " candidates tried";
      continue;
    }
    ++placed;
    worst_ms = std::max(worst_ms, r.milliseconds);
    const Rigid3d expected = Expected(i);
    worst_position = std::max(worst_position, (r.T_root_camera.t - expected.t).norm());
    worst_angle = std::max(worst_angle, AngleDeg(r.T_root_camera.R.transpose() * expected.R));
    EXPECT_GE(r.inliers, RelocaliserOptions().min_inliers);
  }
  EXPECT_EQ(placed, kKeyframes - 1);
  EXPECT_LT(worst_position, 0.01);
  EXPECT_LT(worst_angle, 0.5);
  std::printf("placed %d frames, worst %.2f mm, %.3f deg, slowest %.1f ms\n", placed,
              1e3 * worst_position, worst_angle, worst_ms);
}

// The inliers' landmark-corner pairs (what a join of two maps pairs landmarks by): one per
// inlier (a landmark matched at two corners once), each corner and each landmark once, each
// landmark where the map has it and projecting at the placed pose onto its corner. With
// project_landmarks, the landmarks found at the pose are added, so that many more corners are
// paired.
TEST_F(RelocaliserTest, InlierMatchesAreTheLandmarksAtTheirCorners) {
  size_t pairs[2] = {0, 0};
  for (bool project : {false, true}) {
    RelocaliserOptions options;
    options.project_landmarks = project;
    Relocaliser relocaliser{options};
    std::vector<Corner> corners;
    const Relocalisation r =
        RelocaliseFrame(&relocaliser, room_->Render(truth(37), 1037), &corners);
    ASSERT_TRUE(r.success);
    pairs[project] = r.inlier_matches.size();
    // A landmark matched at two corners is paired once.
    if (!project) {
      EXPECT_LE(static_cast<int>(r.inlier_matches.size()), r.inliers);
      EXPECT_GE(static_cast<int>(r.inlier_matches.size()), 0.9 * r.inliers);
    }
    std::vector<char> seen(corners.size(), 0);
    std::set<LandmarkId> landmarks;
    const Rigid3d T_camera_root = r.T_root_camera.Inverse();
    int near = 0;
    for (const RelocalisationInlier& m : r.inlier_matches) {
      ASSERT_GE(m.corner, 0);
      ASSERT_LT(m.corner, static_cast<int>(corners.size()));
      EXPECT_FALSE(seen[m.corner]) << "corner " << m.corner << " twice";
      seen[m.corner] = 1;
      EXPECT_TRUE(landmarks.insert(m.landmark).second) << "landmark " << m.landmark << " twice";
      EXPECT_EQ(m.p_root, map_->map().PositionInRoot(m.landmark));
      Eigen::Vector2d pixel;
      ASSERT_TRUE(render_.camera.Project(T_camera_root * m.p_root, &pixel));
      const double radius = 3.0 * ImagePyramid::Scale(corners[m.corner].level);
      if ((pixel - corners[m.corner].Level0()).norm() < radius) ++near;
    }
    EXPECT_GE(near, 0.95 * r.inlier_matches.size());
  }
  EXPECT_GT(pairs[1], pairs[0] + pairs[0] / 4);
  std::printf("pairs: %zu inliers, %zu with the projected landmarks\n", pairs[0], pairs[1]);
}

// The guided second round: when the descriptor matches' pose has fewer than min_inliers
// inliers (but at least min_pnp_inliers), the place's landmarks projected at that pose make up
// the rest, and the pose found on all of them is as exact as a first-round one.
TEST_F(RelocaliserTest, TooFewDescriptorInliersAreMadeUpByTheProjectedLandmarks) {
  Relocaliser first_round{RelocaliserOptions()};
  const cv::Mat image = room_->Render(truth(37), 1037);
  const Relocalisation plain = RelocaliseFrame(&first_round, image);
  ASSERT_TRUE(plain.success);
  EXPECT_FALSE(plain.guided);
  // Ask for half as many inliers again as the descriptor matches gave (RANSAC varies by a few
  // between runs): only the second round reaches them.
  RelocaliserOptions options;
  options.min_inliers = plain.inliers + plain.inliers / 2;
  options.min_pnp_inliers = 12;
  Relocaliser guided_round{options};
  const Relocalisation r = RelocaliseFrame(&guided_round, image);
  ASSERT_TRUE(r.success) << plain.inliers << " inliers in the first round";
  EXPECT_TRUE(r.guided);
  EXPECT_GE(r.inliers, options.min_inliers);
  EXPECT_EQ(static_cast<int>(r.inlier_matches.size()), r.inliers);
  const Rigid3d expected = Expected(37);
  EXPECT_LT((r.T_root_camera.t - expected.t).norm(), 0.01);
  EXPECT_LT(AngleDeg(r.T_root_camera.R.transpose() * expected.R), 0.5);
  std::printf("%d inliers in the first round, %d with the projected landmarks\n", plain.inliers,
              r.inliers);
}

// An image of nothing the map holds (pure noise) is not placed.
TEST_F(RelocaliserTest, AnUnknownViewIsNotPlaced) {
  Relocaliser relocaliser{RelocaliserOptions()};
  cv::Mat noise(kHeight, kWidth, CV_8UC1);
  cv::randu(noise, 0, 255);
  cv::GaussianBlur(noise, noise, cv::Size(3, 3), 0.8);
  const Relocalisation r = RelocaliseFrame(&relocaliser, noise);
  EXPECT_FALSE(r.success) << r.inliers << " inliers";
}

TEST(RelocaliserOptionsTest, BadOptionsAreRefused) {
  std::string error;
  EXPECT_TRUE(RelocaliserOptions().Check(&error)) << error;
  RelocaliserOptions options;
  options.min_inliers = 3;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_EQ(error, "relocaliser min_inliers and min_pnp_inliers must be >= 6, got 3 and 12");
  options = RelocaliserOptions();
  options.min_pnp_inliers = 5;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_EQ(error, "relocaliser min_inliers and min_pnp_inliers must be >= 6, got 30 and 5");
}

}  // namespace
}  // namespace rba
