#include "frontend/trajectory_refiner.h"

#include <gtest/gtest.h>

#include <random>

#include "frontend/slam_system.h"
#include "rba/trajectory_io.h"
#include "test/support/explored_room.h"

namespace rba {
namespace {

Camera TestCamera() { return Camera::PinholeRadTan(400, 400, 320, 240, -0.1, 0.01, 0, 0); }

// A map of two keyframes (the root and one 0.5 m to its right) and 200 landmarks 3-6 m in front
// of them, in the root's coordinates.
Map TwoKeyframeMap(std::vector<Eigen::Vector3d>* points) {
  Map map;
  map.AddCamera(TestCamera());
  map.AddKeyframe(kInvalidKeyframe, Vector6d::Zero());
  Vector6d twist = Vector6d::Zero();
  twist[0] = 0.5;
  map.AddKeyframe(0, twist);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> lateral(-2.0, 2.0), depth(3.0, 6.0);
  for (int i = 0; i < 200; ++i) {
    points->emplace_back(lateral(rng), 0.7 * lateral(rng), depth(rng));
    map.AddLandmark(0, points->back());
  }
  return map;
}

// A frame between the two keyframes, its matches projected from the true pose with 0.3 px of
// noise and a tenth of them gross outliers, tracked at a pose 2 cm and 0.5 degrees off (as if
// the map had moved since): refined within 6 mm and 0.1 degrees of the truth (3 mm and 0.05
// degrees with this noise; exact without it). A keyframe's
// record takes the keyframe's pose; a frame whose landmarks were culled keeps its pose relative
// to its keyframe.
TEST(TrajectoryRefinerTest, ReoptimisesFramesAgainstTheMapAsItIs) {
  std::vector<Eigen::Vector3d> points;
  Map map = TwoKeyframeMap(&points);
  const Camera camera = TestCamera();
  Vector6d truth_twist;
  truth_twist << 0.2, 0.05, 0.1, 0.01, -0.02, 0.005;
  const Rigid3d T_root_camera = ExpSE3(truth_twist);
  const Rigid3d T_camera_root = T_root_camera.Inverse();
  std::mt19937 rng(11);
  std::normal_distribution<double> noise(0.0, 0.3);
  TrackedFrameRecord frame;
  frame.timestamp = 1.5;
  frame.latest = 1;
  for (LandmarkId l = 0; l < points.size(); ++l) {
    Eigen::Vector2d uv;
    ASSERT_TRUE(camera.Project(T_camera_root * points[l], &uv));
    uv += Eigen::Vector2d(noise(rng), noise(rng));
    if (l % 10 == 0) uv += Eigen::Vector2d(25.0, -18.0);
    frame.matches.push_back({l, static_cast<float>(uv.x()), static_cast<float>(uv.y()), 0});
  }
  Vector6d off;
  off << 0.02, 0.0, 0.0, 0.0, 0.0087, 0.0;
  const Rigid3d T_root_latest = map.T_root_keyframe(1);
  frame.T_camera_latest = ExpSE3(off) * T_camera_root * T_root_latest;
  TrackedFrameRecord keyframe{2.0, 1, 1, Rigid3d::Identity(), {}};
  TrackedFrameRecord culled = frame;
  culled.timestamp = 2.5;
  for (FrameMatch& match : culled.matches) match.landmark += 100;  // Landmarks 100-299.
  std::vector<LandmarkId> remove;
  for (LandmarkId l = 100; l < 200; ++l) remove.push_back(l);
  map.RemoveLandmarks(remove);
  culled.matches.resize(100);  // Only the removed ones: nothing left to optimise against.

  const TrajectoryRefinement refined =
      RefineTrajectory(map, camera, {frame, keyframe, culled}, TrajectoryRefinerOptions());
  ASSERT_EQ(refined.poses.size(), 3u);
  EXPECT_EQ(refined.optimised, 1);
  EXPECT_EQ(refined.keyframes, 1);
  EXPECT_EQ(refined.anchored, 1);
  const Rigid3d error = T_camera_root * refined.poses[0].T_world_camera;
  EXPECT_LT(error.t.norm(), 0.006);
  EXPECT_LT(LogSE3(error).tail<3>().norm(), 0.1 * M_PI / 180.0);
  EXPECT_DOUBLE_EQ(refined.poses[0].timestamp, 1.5);
  EXPECT_LT((refined.poses[1].T_world_camera.t - T_root_latest.t).norm(), 1e-12);
  const Rigid3d anchored = T_root_latest * culled.T_camera_latest.Inverse();
  EXPECT_LT((refined.poses[2].T_world_camera.t - anchored.t).norm(), 1e-12);

  // In parts on threads (more threads than records too): the same poses to the bit, in order.
  const std::vector<TrackedFrameRecord> records = {frame, keyframe, culled, frame, keyframe};
  const TrajectoryRefinement one =
      RefineTrajectory(map, camera, records, TrajectoryRefinerOptions());
  for (const int threads : {2, 3, 8}) {
    TrajectoryRefinerOptions options;
    options.num_threads = threads;
    const TrajectoryRefinement parts = RefineTrajectory(map, camera, records, options);
    ASSERT_EQ(parts.poses.size(), records.size()) << threads;
    EXPECT_EQ(parts.optimised, 2);
    EXPECT_EQ(parts.keyframes, 2);
    EXPECT_EQ(parts.anchored, 1);
    for (size_t i = 0; i < records.size(); ++i) {
      EXPECT_EQ(parts.poses[i].timestamp, one.poses[i].timestamp);
      EXPECT_EQ(parts.poses[i].T_world_camera.t, one.poses[i].T_world_camera.t)
          << threads << " " << i;
      EXPECT_EQ(parts.poses[i].T_world_camera.R, one.poses[i].T_world_camera.R);
    }
  }
}

// The rendered room's exploration: every tracked frame placed again in the finished map (after
// its final adjustment) is closer to the ground truth than as it was tracked, by more than half
// (5.9 mm as tracked, 1.5 mm refined), and each keyframe's frame is where the map has that
// keyframe.
TEST(TrajectoryRefinerTest, RefinementLowersTheRenderedRoomsTrajectoryError) {
  const test::ExploredRoom& explored = test::Exploration();
  SlamSystem& slam = *explored.slam;
  AdjustmentSummary summary;
  std::string error;
  ASSERT_TRUE(slam.FinalAdjustment(&summary, &error)) << error;
  ASSERT_EQ(slam.frame_records().size(), explored.tracked.size());
  const TrajectoryRefinement refined = slam.RefinedTrajectory();
  ASSERT_EQ(refined.poses.size(), explored.tracked.size());
  EXPECT_EQ(refined.keyframes, static_cast<int>(slam.map().num_keyframes()) - 1);
  EXPECT_GT(refined.optimised, refined.keyframes);
  AteResult tracked_ate, refined_ate;
  ASSERT_TRUE(ComputeAte(explored.tracked, explored.truth, AteOptions(), &tracked_ate, &error))
      << error;
  ASSERT_TRUE(ComputeAte(refined.poses, explored.truth, AteOptions(), &refined_ate, &error))
      << error;
  EXPECT_EQ(refined_ate.matched, tracked_ate.matched);
  EXPECT_LT(refined_ate.rmse, 0.5 * tracked_ate.rmse)
      << "tracked " << tracked_ate.rmse << " m, refined " << refined_ate.rmse << " m";
  const Trajectory keyframes = slam.KeyframeTrajectory();
  for (size_t i = 0; i < refined.poses.size(); ++i) {
    const TrackedFrameRecord& record = slam.frame_records()[i];
    if (record.keyframe == kInvalidKeyframe) continue;
    EXPECT_LT(
        (refined.poses[i].T_world_camera.t - keyframes[record.keyframe].T_world_camera.t).norm(),
        1e-12);
  }
}

}  // namespace
}  // namespace rba
