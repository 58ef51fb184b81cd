#include "rba/bal_export.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <string>

#include "rba/bal_io.h"
#include "rba/bundle_adjuster.h"
#include "rba/synthetic_scene.h"
#include "test/support/temp_dir_test.h"

namespace rba {
namespace {

class BalExportTest : public test::TempDirTest {};

SyntheticScene Scene(double pixel_noise) {
  SyntheticSceneOptions options;
  options.num_keyframes = 10;
  options.pixel_noise = pixel_noise;
  SyntheticScene scene;
  std::string error;
  EXPECT_TRUE(GenerateSyntheticScene(options, &scene, &error)) << error;
  return scene;
}

// Written, read back by the BAL reader and projected with BAL's camera model, an exact scene
// reprojects exactly: poses, points and the undistorted pixels agree.
TEST_F(BalExportTest, ExactSceneReprojectsExactlyAfterTheRoundTrip) {
  const SyntheticScene scene = Scene(0.0);
  BalScene bal;
  std::string error;
  ASSERT_TRUE(PinholeMapToBal(scene.map, &bal, &error)) << error;
  const std::string path = TempPath("exported.txt");
  ASSERT_TRUE(WriteBal(path, bal.map, bal.T_world_root, &error)) << error;
  BalScene read;
  ASSERT_TRUE(ReadBal(path, &read, &error)) << error;
  EXPECT_EQ(read.map.num_keyframes(), scene.map.num_keyframes());
  EXPECT_EQ(read.map.num_landmarks(), scene.map.num_landmarks());
  EXPECT_EQ(read.map.num_measurements(), scene.map.num_measurements());
  const ReprojectionStats stats = ComputeReprojectionStats(read.map);
  EXPECT_LT(std::sqrt(stats.sum_squared_px / stats.count), 1e-6);
  // BAL's world is the map's root: camera 3's centre is where the map has keyframe 3.
  const Rigid3d T_world_camera3 = read.T_world_root * read.map.T_root_keyframe(3);
  EXPECT_LT((T_world_camera3.t - scene.map.T_root_keyframe(3).t).norm(), 1e-9);
}

// With noise, the BAL problem's error is the original's, seen in the undistorted image, and a
// BAL adjustment brings it under the noise.
TEST_F(BalExportTest, NoisySceneKeepsItsErrorAndAdjusts) {
  const SyntheticScene scene = Scene(0.5);
  BalScene bal;
  std::string error;
  ASSERT_TRUE(PinholeMapToBal(scene.map, &bal, &error)) << error;
  const ReprojectionStats original = ComputeReprojectionStats(scene.map);
  const ReprojectionStats exported = ComputeReprojectionStats(bal.map);
  const double rms_original = std::sqrt(original.sum_squared_px / original.count);
  const double rms_exported = std::sqrt(exported.sum_squared_px / exported.count);
  EXPECT_NEAR(rms_exported, rms_original, 0.15 * rms_original);
  BundleAdjusterOptions options;
  options.loss = LossType::kNone;
  AdjustmentSummary summary;
  ASSERT_TRUE(Adjust(options, ProblemSelection(), &bal.map, &summary, &error)) << error;
  // 0.5 px per axis: an rms pixel distance of 0.71 at the truth, a little less at the optimum.
  EXPECT_LT(summary.rms_reprojection_px, rms_exported);
  EXPECT_LT(summary.rms_reprojection_px, 0.5 * std::sqrt(2.0));
}

TEST(PinholeMapToBalTest, RefusesOtherCamerasAndEmptyMaps) {
  BalScene bal;
  std::string error;
  EXPECT_FALSE(PinholeMapToBal(Map(), &bal, &error));
  EXPECT_EQ(error, "BAL export: the map has no keyframe");
  Map map;
  map.AddCamera(Camera::Bal(500, 0, 0));
  map.AddKeyframe(kInvalidKeyframe, Vector6d::Zero());
  EXPECT_FALSE(PinholeMapToBal(map, &bal, &error));
  EXPECT_EQ(error, "BAL export: camera 0 is not a pinhole radial-tangential one");
}

}  // namespace
}  // namespace rba
