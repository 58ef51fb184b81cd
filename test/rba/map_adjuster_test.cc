#include "rba/map_adjuster.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <mutex>
#include <string>
#include <vector>

#include "rba/bundle_adjuster.h"
#include "rba/synthetic_scene.h"
#include "test/support/growing_scene.h"

namespace rba {
namespace {

BundleAdjusterOptions TightOptions() {
  BundleAdjusterOptions options;
  options.solver.max_num_iterations = 100;
  options.solver.function_tolerance = 1e-12;
  options.solver.gradient_tolerance = 1e-12;
  options.solver.parameter_tolerance = 1e-12;
  options.solver.num_threads = 1;
  return options;
}

SyntheticSceneOptions SceneOptions(double pixel_noise) {
  SyntheticSceneOptions options;
  options.trajectory = SyntheticTrajectory::kExplore;
  options.num_keyframes = 10;
  options.pixel_noise = pixel_noise;
  options.seed = 7;
  return options;
}

// Feeds the scene to a FullMapAdjuster keyframe by keyframe, as a frontend would (from the
// second keyframe on: one keyframe makes no problem); with `use_mutex` through the hand-over
// (the map grown with the mutex held, the adjuster called without it).
void GrowAndAdjust(bool use_mutex, test::GrowingScene* scene, MapAdjusterStats* stats) {
  std::mutex mutex;
  FullMapAdjuster adjuster(&scene->map(), use_mutex ? &mutex : nullptr, TightOptions());
  while (!scene->done()) {
    KeyframeId k;
    {
      std::lock_guard<std::mutex> lock(mutex);
      k = scene->Reveal();
    }
    if (k >= 1) adjuster.OnKeyframeAdded(k);
  }
  adjuster.Flush();
  *stats = adjuster.stats();
}

double PositionRmse(const Map& map, const std::vector<Rigid3d>& truth) {
  double sum = 0.0;
  for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
    sum += (map.T_root_keyframe(k).t - truth[k].t).squaredNorm();
  }
  return std::sqrt(sum / map.num_keyframes());
}

// Without noise, a complete adjustment after every keyframe brings the perturbed scene back to
// the ground truth (the gauge, root and |rho| of the scale anchor, is the truth's), and it
// reports one adjustment per keyframe after the first.
TEST(FullMapAdjusterTest, NoiseFreeSceneFedKeyframeByKeyframeReachesTheGroundTruth) {
  test::GrowingScene scene(SceneOptions(0.0), /*perturb_seed=*/11);
  const double start_error = PositionRmse(scene.start(), scene.truth().T_world_keyframe);
  MapAdjusterStats stats;
  GrowAndAdjust(/*use_mutex=*/false, &scene, &stats);
  EXPECT_GT(start_error, 1e-3);
  EXPECT_LT(PositionRmse(scene.map(), scene.truth().T_world_keyframe), 1e-6);
  EXPECT_LT(ComputeReprojectionStats(scene.map()).rms_px, 1e-6);
  EXPECT_EQ(stats.mapping, "full");
  EXPECT_EQ(stats.local_ms.size(), scene.map().num_keyframes() - 1);
  EXPECT_TRUE(stats.bulk_ms.empty());
}

// With 0.5 px noise, the keyframe-by-keyframe route ends where one adjustment of the whole
// perturbed scene does (the same minimum: keyframe centres within a micrometre, landmarks within
// 1e-4 of their range, the same squared error to 1e-8; measured: 7e-8 m, and 1.3e-5 for the
// worst landmark, 16 m away, whose depth the solver leaves least settled).
TEST(FullMapAdjusterTest, KeyframeByKeyframeEndsWhereOneAdjustmentOfEverythingDoes) {
  test::GrowingScene scene(SceneOptions(0.5), /*perturb_seed=*/11);
  MapAdjusterStats stats;
  GrowAndAdjust(/*use_mutex=*/false, &scene, &stats);

  Map once = scene.start();
  AdjustmentSummary summary;
  std::string error;
  ASSERT_TRUE(Adjust(TightOptions(), ProblemSelection(), &once, &summary, &error)) << error;
  ASSERT_EQ(once.num_keyframes(), scene.map().num_keyframes());
  double worst_keyframe = 0.0, worst_landmark = 0.0;
  for (KeyframeId k = 0; k < once.num_keyframes(); ++k) {
    worst_keyframe = std::max(
        worst_keyframe, (once.T_root_keyframe(k).t - scene.map().T_root_keyframe(k).t).norm());
  }
  for (LandmarkId i = 0; i < once.num_landmarks(); ++i) {
    const LandmarkId grown = scene.grown_id(i);
    ASSERT_NE(grown, kInvalidLandmark);
    const Eigen::Vector3d p = once.PositionInRoot(i);
    const double range = (p - once.T_root_keyframe(once.landmark(i).reference).t).norm();
    worst_landmark =
        std::max(worst_landmark, (p - scene.map().PositionInRoot(grown)).norm() / range);
  }
  std::printf("worst keyframe %.3g m, worst landmark %.3g of its range\n", worst_keyframe,
              worst_landmark);
  EXPECT_LT(worst_keyframe, 1e-6);
  EXPECT_LT(worst_landmark, 1e-4);
  EXPECT_NEAR(ComputeReprojectionStats(scene.map()).sum_squared_px,
              ComputeReprojectionStats(once).sum_squared_px,
              1e-8 * ComputeReprojectionStats(once).sum_squared_px);
}

// With a mutex the adjustment runs on a copy that is written back: the same values, bit for bit,
// as adjusting in place.
TEST(FullMapAdjusterTest, WithAMutexTheResultIsTheSequentialOne) {
  test::GrowingScene sequential(SceneOptions(0.5), /*perturb_seed=*/11);
  test::GrowingScene locked(SceneOptions(0.5), /*perturb_seed=*/11);
  MapAdjusterStats sequential_stats, locked_stats;
  GrowAndAdjust(/*use_mutex=*/false, &sequential, &sequential_stats);
  GrowAndAdjust(/*use_mutex=*/true, &locked, &locked_stats);
  ASSERT_EQ(sequential.map().num_keyframes(), locked.map().num_keyframes());
  for (KeyframeId k = 0; k < sequential.map().num_keyframes(); ++k) {
    EXPECT_EQ(sequential.map().keyframe(k).twist_parent_keyframe,
              locked.map().keyframe(k).twist_parent_keyframe)
        << "keyframe " << k;
  }
  ASSERT_EQ(sequential.map().num_landmarks(), locked.map().num_landmarks());
  for (LandmarkId i = 0; i < sequential.map().num_landmarks(); ++i) {
    EXPECT_EQ(sequential.map().landmark(i).position, locked.map().landmark(i).position)
        << "landmark " << i;
  }
  EXPECT_EQ(locked_stats.local_ms.size(), sequential_stats.local_ms.size());
}

// The three phases of an adjustment with the map growing between them, as the mapping
// threads use them: the result is that of one Adjust call on the map as it was prepared, only
// what the problem optimised is written back, and what the map gained meanwhile is left alone.
TEST(PreparedAdjustmentTest, SolvesWhatWasPreparedWhileTheMapGrows) {
  test::GrowingScene scene(SceneOptions(0.5), /*perturb_seed=*/3);
  for (int i = 0; i < 5; ++i) scene.Reveal();
  // A local window: the measurements of keyframes 3 and 4's landmarks, keyframes 0-2 held.
  ProblemSelection selection;
  selection.all_measurements = false;
  const Map& map = scene.map();
  std::vector<char> seen(map.num_landmarks(), 0);
  for (KeyframeId k : {3, 4}) {
    for (size_t m : map.keyframe_measurements(k)) seen[map.measurements()[m].landmark] = 1;
  }
  for (size_t m = 0; m < map.num_measurements(); ++m) {
    if (seen[map.measurements()[m].landmark]) selection.measurements.push_back(m);
  }
  selection.constant_keyframes = {0, 1, 2};
  ASSERT_FALSE(selection.measurements.empty());

  Map reference = scene.map();
  AdjustmentSummary reference_summary;
  std::string error;
  ASSERT_TRUE(Adjust(TightOptions(), selection, &reference, &reference_summary, &error)) << error;

  PreparedAdjustment adjustment;
  ASSERT_TRUE(adjustment.Prepare(TightOptions(), selection, scene.map(), &error)) << error;
  const KeyframeId newest = scene.Reveal();  // The map grows while the problem is solved...
  const Vector6d newest_twist = scene.map().keyframe(newest).twist_parent_keyframe;
  LandmarkId unselected = kInvalidLandmark;  // ...and a value outside the problem changes.
  for (LandmarkId i = 0; i < seen.size() && unselected == kInvalidLandmark; ++i) {
    if (!seen[i]) unselected = i;
  }
  ASSERT_NE(unselected, kInvalidLandmark);
  const Eigen::Vector3d moved =
      scene.map().landmark(unselected).position + Eigen::Vector3d(0, 0, 1);
  scene.map().mutable_position(unselected) = moved;

  AdjustmentSummary summary;
  ASSERT_TRUE(adjustment.Solve(&summary, &error)) << error;
  adjustment.WriteBack(&scene.map());

  EXPECT_EQ(summary.final_cost, reference_summary.final_cost);
  EXPECT_EQ(summary.iterations, reference_summary.iterations);
  EXPECT_EQ(summary.rms_reprojection_px, reference_summary.rms_reprojection_px);
  EXPECT_EQ(summary.num_keyframes, reference_summary.num_keyframes);
  EXPECT_EQ(summary.num_landmarks, reference_summary.num_landmarks);
  const std::vector<KeyframeId> optimised = adjustment.optimised_keyframes();
  EXPECT_EQ(optimised.size(), static_cast<size_t>(summary.num_keyframes));
  for (KeyframeId k : optimised) EXPECT_GE(k, 3u) << "held keyframe " << k << " written";
  for (KeyframeId k = 0; k < reference.num_keyframes(); ++k) {
    EXPECT_EQ(scene.map().keyframe(k).twist_parent_keyframe,
              reference.keyframe(k).twist_parent_keyframe)
        << "keyframe " << k;
  }
  for (LandmarkId i = 0; i < reference.num_landmarks(); ++i) {
    if (i == unselected) continue;
    EXPECT_EQ(scene.map().landmark(i).position, reference.landmark(i).position) << "landmark " << i;
  }
  EXPECT_EQ(scene.map().landmark(unselected).position, moved);
  EXPECT_EQ(scene.map().keyframe(newest).twist_parent_keyframe, newest_twist);
  EXPECT_GT(summary.num_landmarks, 0);
  EXPECT_LT(static_cast<size_t>(summary.num_landmarks), reference.num_landmarks());
}

// A failed preparation names what is at fault and leaves nothing to solve.
TEST(PreparedAdjustmentTest, RefusesAnInvalidSelection) {
  test::GrowingScene scene(SceneOptions(0.5), /*perturb_seed=*/3);
  for (int i = 0; i < 3; ++i) scene.Reveal();
  ProblemSelection selection;
  selection.all_measurements = false;
  selection.measurements = {scene.map().num_measurements()};
  PreparedAdjustment adjustment;
  std::string error;
  EXPECT_FALSE(adjustment.Prepare(TightOptions(), selection, scene.map(), &error));
  EXPECT_NE(error.find("measurement index"), std::string::npos) << error;
}

}  // namespace
}  // namespace rba
