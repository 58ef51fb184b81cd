#include "frontend/slam_system.h"

#include <gtest/gtest.h>

#include <memory>

#include "frontend/dataset.h"
#include "frontend/synthetic_renderer.h"
#include "rba/trajectory_io.h"
#include "test/support/data_dir.h"

namespace rba {
namespace {

struct RunStats {
  bool initialised = false;
  int frames = 0;
  int tracked = 0;
  int tracked_after_init = 0;
  int frames_after_init = 0;
  double ate_rmse = -1.0;
  size_t keyframes = 0;
  std::string message;
};

RunStats RunSequence(const DatasetOptions& dataset_options, const SlamOptions& options) {
  RunStats stats;
  std::unique_ptr<Dataset> dataset;
  std::string error;
  EXPECT_TRUE(OpenDataset(dataset_options, &dataset, &error)) << error;
  if (dataset == nullptr) return stats;
  SlamSystem slam(dataset->camera(), options);
  Trajectory trajectory;
  cv::Mat image;
  for (size_t i = 0; i < dataset->size(); ++i) {
    EXPECT_TRUE(dataset->LoadImage(i, &image, &error)) << error;
    const FrameResult r = slam.ProcessFrame(image, dataset->timestamp(i));
    ++stats.frames;
    if (slam.initialised() && !r.initialised_here) ++stats.frames_after_init;
    if (r.tracked) {
      ++stats.tracked;
      if (!r.initialised_here) ++stats.tracked_after_init;
      trajectory.push_back({dataset->timestamp(i), r.T_world_camera});
    }
  }
  stats.initialised = slam.initialised();
  stats.message = slam.init_message();
  stats.keyframes = slam.map().num_keyframes();
  if (stats.initialised && trajectory.size() >= 3 && !dataset->ground_truth().empty()) {
    AteResult ate;
    if (ComputeAte(trajectory, dataset->ground_truth(), AteOptions(), &ate, &error)) {
      stats.ate_rmse = ate.rmse;
    }
  }
  return stats;
}

// EuRoC V1_01 first 95 frames: the camera stands still (2 mm in all). A monocular system must
// not initialise, and must say why.
TEST(SlamSystemTest, StillCameraDoesNotInitialise) {
  const std::string path = test::DataPath("euroc/V1_01_easy_95f");
  RBA_REQUIRE_DATA_FILE(path + "/mav0/cam0/data.csv");
  DatasetOptions dataset_options;
  dataset_options.type = "euroc";
  dataset_options.path = path;
  const RunStats stats = RunSequence(dataset_options, SlamOptions());
  EXPECT_FALSE(stats.initialised);
  EXPECT_EQ(stats.tracked, 0);
  EXPECT_NE(stats.message.find("parallax"), std::string::npos) << stats.message;
}

// The handheld desk sequence (VAMR), first 200 frames: it initialises by itself, keeps
// tracking, and the Sim(3)-aligned trajectory error stays at a few centimetres (the scene is
// 0.3 m across, 0.46 m away; on all 736 frames: 92 percent tracked after initialisation,
// 2.6 cm).
TEST(SlamSystemTest, DeskSequenceInitialisesAndTracks) {
  const std::string path = test::DataPath("vamr/desk_checkerboard_736");
  RBA_REQUIRE_DATA_FILE(path + "/rgb.txt");
  DatasetOptions dataset_options;
  dataset_options.type = "tum";
  dataset_options.path = path;
  dataset_options.last_frame = 199;
  const RunStats stats = RunSequence(dataset_options, SlamOptions());
  ASSERT_TRUE(stats.initialised) << stats.message;
  EXPECT_GE(stats.keyframes, 5u);
  EXPECT_GE(stats.tracked_after_init, 0.9 * stats.frames_after_init);
  EXPECT_GT(stats.ate_rmse, 0.0);
  EXPECT_LT(stats.ate_rmse, 0.05);
}

// KITTI 06, frames 0-50 (a car driving straight ahead, about 1 m per frame at 10 Hz): with
// keyframes allowed every frame and wider search radii it initialises, tracks at least 90
// percent of the frames after initialisation, and the Sim(3)-aligned ATE stays at a few
// centimetres over 45 m (measured: all 46 frames after initialisation, 2.4 cm; COLMAP 3.8
// reaches 2.0 cm here in about 5 minutes).
TEST(SlamSystemTest, KittiForwardMotionIsTracked) {
  const std::string path = test::DataPath("kitti/odometry_06_first51");
  RBA_REQUIRE_DATA_FILE(path + "/sequences/06/times.txt");
  DatasetOptions dataset_options;
  dataset_options.type = "kitti";
  dataset_options.path = path;
  SlamOptions options;
  options.min_frames_between_keyframes = 1;
  options.coarse_radius_px = 80.0;
  options.fine_radius_px = 16.0;
  const RunStats stats = RunSequence(dataset_options, options);
  ASSERT_TRUE(stats.initialised) << stats.message;
  EXPECT_GE(stats.tracked_after_init, 0.9 * stats.frames_after_init);
  EXPECT_GT(stats.ate_rmse, 0.0);
  EXPECT_LT(stats.ate_rmse, 0.06);
}

// End to end on the built-in rendered room (explore, 200 frames, 1 grey level of noise): it
// initialises within the first frames, tracks every frame after that, and the Sim(3)-aligned
// trajectory error is below 2 cm over a 2-3 m path (measured: 0.8 cm on 300 frames).
TEST(SlamSystemTest, RenderedSequenceIsTrackedThroughout) {
  RenderOptions render;
  render.noise_sigma = 1.0;
  const SyntheticRoom room(render);
  const Trajectory truth = MakeTrajectory(RenderScenario::kExplore, 200);
  SlamSystem slam(render.camera, SlamOptions());
  Trajectory estimate;
  int after_init = 0, tracked_after_init = 0;
  for (size_t i = 0; i < truth.size(); ++i) {
    const FrameResult r =
        slam.ProcessFrame(room.Render(truth[i].T_world_camera, i), truth[i].timestamp);
    if (slam.initialised() && !r.initialised_here) {
      ++after_init;
      tracked_after_init += r.tracked ? 1 : 0;
    }
    if (r.tracked) estimate.push_back({truth[i].timestamp, r.T_world_camera});
  }
  ASSERT_TRUE(slam.initialised()) << slam.init_message();
  EXPECT_LT(slam.init_frame(), 30);
  EXPECT_EQ(tracked_after_init, after_init);
  AteResult ate;
  std::string error;
  ASSERT_TRUE(ComputeAte(estimate, truth, AteOptions(), &ate, &error)) << error;
  EXPECT_LT(ate.rmse, 0.02);
}

}  // namespace
}  // namespace rba
