// End to end on the rendered driving sequence (rba_render --scenario=drive): a forward-looking
// car camera at 10 Hz, about 1 m per frame down a textured street with parked cars, posts and
// facades at several depths, two 90-degree turns of about 3 s. The frontend runs with its
// default options, the same as for the handheld sequences.
#include <gtest/gtest.h>

#include <cstdio>

#include "frontend/slam_system.h"
#include "frontend/synthetic_renderer.h"
#include "rba/trajectory_io.h"

namespace rba {
namespace {

// Every frame after initialisation is tracked, initialisation comes within the first 15 frames
// and the Sim(3)-aligned trajectory error is under 1 percent of the path (measured: 144 of 144
// after initialisation at frame 5, 9.1 cm over 149 m, 0.06 percent; the whole drive in
// BENCHMARKS.md).
TEST(SlamDriveTest, RenderedDriveIsTrackedWithDefaultOptions) {
  RenderOptions render = DefaultRenderOptions(640, 480);
  render.scene = ScenarioScene(RenderScenario::kDrive);
  render.supersample = 1;  // Faster; edges alias a little.
  const SyntheticRoom street(render);
  // The first half of the drive, with its first turn (the whole drive takes ~50 s here;
  // benchmarks/frontend_sequences.sh runs all of it).
  const Trajectory truth = MakeTrajectory(RenderScenario::kDrive, 150);
  SlamSystem slam(render.camera, SlamOptions());
  Trajectory estimate;
  int after_init = 0, tracked_after_init = 0;
  double path = 0.0;
  for (size_t i = 0; i < truth.size(); ++i) {
    if (i > 0) path += (truth[i].T_world_camera.t - truth[i - 1].T_world_camera.t).norm();
    const FrameResult r =
        slam.ProcessFrame(street.Render(truth[i].T_world_camera, i), truth[i].timestamp);
    if (slam.initialised() && !r.initialised_here) {
      ++after_init;
      tracked_after_init += r.tracked ? 1 : 0;
    }
    if (r.tracked) estimate.push_back({truth[i].timestamp, r.T_world_camera});
  }
  ASSERT_TRUE(slam.initialised()) << slam.init_message();
  EXPECT_LE(slam.init_frame(), 15);
  EXPECT_EQ(tracked_after_init, after_init);
  AteResult ate;
  std::string error;
  ASSERT_TRUE(ComputeAte(estimate, truth, AteOptions(), &ate, &error)) << error;
  std::printf("tracked %d of %d after initialisation, ATE %.3f m over %.1f m (%.2f %%)\n",
              tracked_after_init, after_init, ate.rmse, path, 100.0 * ate.rmse / path);
  EXPECT_GT(path, 140.0);
  EXPECT_LT(ate.rmse, 0.01 * path);
}

}  // namespace
}  // namespace rba
