// The rendered room's exploration (120 frames at 320 x 240, one grey level of noise) mapped by a
// SlamSystem with default options, once per test program: a real frontend map with its ground
// truth, for tests of what reads a finished map (saved maps, frames placed afterwards).
#ifndef TEST_SUPPORT_EXPLORED_ROOM_H_
#define TEST_SUPPORT_EXPLORED_ROOM_H_

#include <memory>

#include "frontend/slam_system.h"
#include "frontend/synthetic_renderer.h"
#include "rba/stamped_pose.h"

namespace rba {
namespace test {

struct ExploredRoom {
  static constexpr int kWidth = 320, kHeight = 240, kFrames = 120;
  RenderOptions render;
  Trajectory truth;    // Every frame's.
  Trajectory tracked;  // The frames the run placed, in its world frame.
  std::unique_ptr<SlamSystem> slam;
};

inline const ExploredRoom& Exploration() {
  static const ExploredRoom* explored = [] {
    auto* e = new ExploredRoom;
    e->render = DefaultRenderOptions(ExploredRoom::kWidth, ExploredRoom::kHeight);
    e->render.noise_sigma = 1.0;
    const SyntheticRoom room(e->render);
    e->slam = std::make_unique<SlamSystem>(e->render.camera, SlamOptions());
    for (const StampedPose& pose :
         MakeTrajectory(RenderScenario::kExplore, ExploredRoom::kFrames)) {
      const int i = static_cast<int>(e->truth.size());
      e->truth.push_back(pose);
      const FrameResult r =
          e->slam->ProcessFrame(room.Render(pose.T_world_camera, i), pose.timestamp);
      if (r.tracked) e->tracked.push_back({pose.timestamp, r.T_world_camera});
    }
    e->slam->WaitForMapping();
    return e;
  }();
  return *explored;
}

}  // namespace test
}  // namespace rba

#endif  // TEST_SUPPORT_EXPLORED_ROOM_H_
