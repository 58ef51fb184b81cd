#include "frontend/initializer.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "frontend/geometry.h"
#include "frontend/synthetic_renderer.h"

namespace rba {
namespace {

double AngleDeg(const Eigen::Matrix3d& R) {
  return std::acos(std::clamp((R.trace() - 1.0) / 2.0, -1.0, 1.0)) * 180.0 / M_PI;
}

double DirectionErrorDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180.0 / M_PI;
}

// True if the depth 2 pixels away on either axis is within 3 percent of `depth`.
bool SmoothDepth(const SyntheticRoom& room, const Rigid3d& T_world_camera,
                 const Eigen::Vector2d& pixel, double depth) {
  for (const Eigen::Vector2d& step : {Eigen::Vector2d(2, 0), Eigen::Vector2d(-2, 0),
                                      Eigen::Vector2d(0, 2), Eigen::Vector2d(0, -2)}) {
    double neighbour = 0.0;
    if (!room.Depth(T_world_camera, pixel + step, &neighbour) ||
        std::abs(neighbour - depth) > 0.03 * depth) {
      return false;
    }
  }
  return true;
}

RenderOptions SmallRender() {
  RenderOptions render = DefaultRenderOptions(320, 240);
  render.noise_sigma = 1.0;
  return render;
}

// On the rendered exploration (320 x 240, 1 grey level of noise; the camera starts with a
// sideways translation) the initialiser follows the reference frame's corners until the two
// views have parallax and initialises: the relative pose's rotation and translation direction
// are recovered within a few degrees, and its landmarks' depths are the renderer's up to one
// scale, near the baseline (measured: initialised at frame 5 from frame 0 over 7.6 cm, rotation
// 0.087 deg, direction 1.21 deg; the landmarks reproject onto their pixels in both views within
// 0.67 px (median 0.04); of 258 landmarks the 208 off depth edges have a median depth
// error of 3.9 percent, 9.3 at the 90th percentile; the fitted scale is 0.93 of the baseline).
TEST(InitializerTest, RenderedSequenceGivesThePoseAndDepthsUpToScale) {
  const RenderOptions render = SmallRender();
  const SyntheticRoom room(render);
  const Trajectory truth = MakeTrajectory(RenderScenario::kExplore, 60);
  Initializer initializer(render.camera, SlamOptions());
  InitialMap initial;
  int current = -1;
  for (int i = 0; i < static_cast<int>(truth.size()) && current < 0; ++i) {
    if (initializer.ProcessFrame(room.Render(truth[i].T_world_camera, i), truth[i].timestamp, i,
                                 &initial)) {
      current = i;
    }
  }
  ASSERT_GE(current, 0) << initializer.message();
  const int reference = initial.reference_frame;
  ASSERT_LT(reference, current);
  EXPECT_EQ(initial.reference_timestamp, truth[reference].timestamp);
  ASSERT_EQ(initial.reference_pixels.size(), initial.points_reference.size());
  ASSERT_EQ(initial.current_pixels.size(), initial.points_reference.size());
  ASSERT_GE(initial.points_reference.size(), 100u);
  EXPECT_GT(initial.median_parallax_deg, SlamOptions().two_view.min_parallax_deg);

  const Rigid3d& T_world_reference = truth[reference].T_world_camera;
  const Rigid3d expected = T_world_reference.Inverse() * truth[current].T_world_camera;
  const Rigid3d estimate = ExpSE3(initial.twist_reference_current);
  const double rotation_error = AngleDeg(estimate.R.transpose() * expected.R);
  const double direction_error = DirectionErrorDeg(estimate.t, expected.t);

  // One scale for all depths (the median ratio), then each depth's relative error.
  // Each landmark is where its pixels say, in both views (the reference's frame, the pose).
  std::vector<double> reprojection_errors;
  for (size_t k = 0; k < initial.points_reference.size(); ++k) {
    Eigen::Vector2d uv_reference, uv_current;
    ASSERT_TRUE(render.camera.Project(initial.points_reference[k], &uv_reference));
    ASSERT_TRUE(
        render.camera.Project(estimate.Inverse() * initial.points_reference[k], &uv_current));
    reprojection_errors.push_back((uv_reference - initial.reference_pixels[k]).norm());
    reprojection_errors.push_back((uv_current - initial.current_pixels[k]).norm());
  }
  const double worst_reprojection =
      *std::max_element(reprojection_errors.begin(), reprojection_errors.end());
  EXPECT_LT(Median(reprojection_errors), 0.2);
  EXPECT_LT(worst_reprojection, 1.5);

  // Landmarks on a depth edge (a corner on a box's silhouette has two depths) are left out.
  std::vector<double> ratios, true_depths;
  for (size_t k = 0; k < initial.points_reference.size(); ++k) {
    double depth = 0.0;
    ASSERT_TRUE(room.Depth(T_world_reference, initial.reference_pixels[k], &depth));
    ASSERT_GT(initial.points_reference[k].z(), 0.0) << k;
    if (!SmoothDepth(room, T_world_reference, initial.reference_pixels[k], depth)) continue;
    true_depths.push_back(depth);
    ratios.push_back(depth / initial.points_reference[k].z());
  }
  const double scale = Median(ratios);
  std::vector<double> errors;
  for (size_t k = 0; k < ratios.size(); ++k) {
    errors.push_back(std::abs(scale / ratios[k] - 1.0));  // |scale z - depth| / depth.
  }
  ASSERT_GE(errors.size(), 100u);
  std::sort(errors.begin(), errors.end());
  const double median_error = errors[errors.size() / 2];
  const double p90_error = errors[errors.size() * 9 / 10];
  std::printf(
      "initialised at frame %d from %d (%s): rotation %.3f deg, direction %.2f deg, %zu "
      "landmarks off depth edges, scale %.3f m per unit, depth error median %.2f%% p90 %.2f%%; "
      "reprojection median %.2f px, worst %.2f px\n",
      current, reference, initial.model.c_str(), rotation_error, direction_error, errors.size(),
      scale, 100.0 * median_error, 100.0 * p90_error, Median(reprojection_errors),
      worst_reprojection);
  EXPECT_LT(rotation_error, 0.5);
  EXPECT_LT(direction_error, 4.0);
  // The map's unit is the baseline (|t| = 1).
  EXPECT_NEAR(estimate.t.norm(), 1.0, 1e-6);
  EXPECT_NEAR(scale, expected.t.norm(), 0.15 * expected.t.norm());
  EXPECT_LT(median_error, 0.08);
  EXPECT_LT(p90_error, 0.18);
}

// A camera that stands still (frame 0 again and again, fresh noise each time): the initialiser
// never initialises, and says why (too little parallax).
TEST(InitializerTest, StillCameraNeverInitialisesAndSaysWhy) {
  const RenderOptions render = SmallRender();
  const SyntheticRoom room(render);
  const Rigid3d T_world_camera = MakeTrajectory(RenderScenario::kExplore, 1)[0].T_world_camera;
  Initializer initializer(render.camera, SlamOptions());
  InitialMap initial;
  for (int i = 0; i < 40; ++i) {
    ASSERT_FALSE(initializer.ProcessFrame(room.Render(T_world_camera, i), i / 30.0, i, &initial))
        << "initialised at frame " << i << " without motion";
  }
  std::printf("after 40 still frames: %s\n", initializer.message().c_str());
  EXPECT_NE(initializer.message().find("parallax"), std::string::npos) << initializer.message();
  EXPECT_EQ(initializer.message().find("tracks lost"), std::string::npos) << initializer.message();
}

}  // namespace
}  // namespace rba
