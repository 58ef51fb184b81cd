#include "frontend/frame_placer.h"

#include <gtest/gtest.h>

#include <algorithm>

#include "frontend/synthetic_renderer.h"
#include "rba/trajectory_io.h"
#include "test/support/explored_room.h"

namespace rba {
namespace {

// The frames before the exploration's initialisation, and frames of the explored stretch
// rendered with other noise, are placed in the finished map within 1 cm of the truth (the map
// aligned to it by its keyframes); a black frame is not placed; the map is not changed.
TEST(FramePlacerTest, PlacesFramesInAFinishedMapAndLeavesItAsItIs) {
  const test::ExploredRoom& explored = test::Exploration();
  const FrontendMap& map = explored.slam->frontend_map();
  const size_t landmarks = map.map().num_landmarks();
  const size_t measurements = map.map().num_measurements();
  AteResult alignment;
  std::string error;
  ASSERT_TRUE(ComputeAte(explored.slam->KeyframeTrajectory(), explored.truth, AteOptions(),
                         &alignment, &error))
      << error;
  const SyntheticRoom room(explored.render);
  FramePlacer placer(SlamOptions{});
  const int first_tracked = explored.slam->init_frame();
  ASSERT_GT(first_tracked, 2);
  int placed = 0;
  double worst = 0.0;
  for (int i = 0; i < test::ExploredRoom::kFrames; i += i < first_tracked ? 1 : 9) {
    const Rigid3d& truth = explored.truth[i].T_world_camera;
    Rigid3d T;
    if (!placer.Place(map, room.Render(truth, 5000 + i), &T)) {
      ADD_FAILURE() << "frame " << i << " not placed";
      continue;
    }
    ++placed;
    const StampedPose aligned = alignment.alignment * StampedPose{0.0, T};
    worst = std::max(worst, (aligned.T_world_camera.t - truth.t).norm());
  }
  EXPECT_GE(placed, first_tracked + 10);
  EXPECT_LT(worst, 0.01);
  Rigid3d T;
  EXPECT_FALSE(placer.Place(
      map, cv::Mat::zeros(test::ExploredRoom::kHeight, test::ExploredRoom::kWidth, CV_8UC1), &T));
  EXPECT_EQ(map.map().num_landmarks(), landmarks);
  EXPECT_EQ(map.map().num_measurements(), measurements);
}

}  // namespace
}  // namespace rba
