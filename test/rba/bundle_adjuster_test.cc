#include "rba/bundle_adjuster.h"

#include <ceres/iteration_callback.h>
#include <glog/logging.h>
#include <gtest/gtest.h>

#include <atomic>
#include <cstdio>
#include <random>

#include "rba/keyframe_tree.h"
#include "rba/synthetic_scene.h"

namespace rba {
namespace {

BundleAdjusterOptions TightOptions() {
  BundleAdjusterOptions options;
  options.solver.max_num_iterations = 200;
  options.solver.function_tolerance = 1e-14;
  options.solver.gradient_tolerance = 1e-14;
  options.solver.parameter_tolerance = 1e-14;
  return options;
}

double PositionRmse(const Map& map, const std::vector<Rigid3d>& truth) {
  double sum = 0.0;
  for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
    sum += (map.T_root_keyframe(k).t - truth[k].t).squaredNorm();
  }
  return std::sqrt(sum / map.num_keyframes());
}

// The measurements of a synthetic scene that were not replaced by outliers.
std::vector<size_t> TrueMeasurements(const SyntheticScene& scene) {
  std::vector<size_t> measurements;
  for (size_t m = 0; m < scene.outlier.size(); ++m) {
    if (!scene.outlier[m]) measurements.push_back(m);
  }
  return measurements;
}

// Two keyframes looking at a cloud; half of the landmarks are stored in keyframe 1, so the
// relative problem is parameterised differently from the global one.
Map TwoKeyframeScene() {
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0.0, 0.7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Map map;
  const Camera camera = Camera::PinholeRadTan(500, 500, 320, 240, -0.1, 0.01);
  map.AddCamera(camera);
  map.AddKeyframe(kInvalidKeyframe, Vector6d::Zero());
  Vector6d xi;
  xi << 0.5, 0.05, -0.02, 0.02, -0.1, 0.03;
  map.AddKeyframe(0, xi);
  const Rigid3d T_0_1 = ExpSE3(xi);
  for (int i = 0; i < 80; ++i) {
    const Eigen::Vector3d p0(1.5 * u(rng), 1.0 * u(rng), 4.0 + u(rng));
    const KeyframeId ref = i % 2;
    const Eigen::Vector3d p_ref = ref == 0 ? p0 : Eigen::Vector3d(T_0_1.Inverse() * p0);
    const LandmarkId id =
        map.AddLandmark(ref, p_ref + 0.05 * Eigen::Vector3d(u(rng), u(rng), u(rng)));
    Eigen::Vector2d uv;
    CHECK(camera.Project(p0, &uv)) << i;
    map.AddMeasurement(id, 0, uv + Eigen::Vector2d(noise(rng), noise(rng)));
    CHECK(camera.Project(T_0_1.Inverse() * p0, &uv));
    map.AddMeasurement(id, 1, uv + Eigen::Vector2d(noise(rng), noise(rng)));
  }
  // Start away from the truth.
  map.mutable_twist(1) += (Vector6d() << 0.0, 0.02, 0.01, 0.01, -0.01, 0.005).finished();
  return map;
}

TEST(BundleAdjusterTest, TwoKeyframesGiveTheSameSolutionInBothFrames) {
  Map relative = TwoKeyframeScene();
  Map global = ToGlobalFrame(relative);
  ASSERT_EQ(relative.landmark(1).reference, 1u);
  ASSERT_EQ(global.landmark(1).reference, 0u);
  std::string error;
  AdjustmentSummary rs, gs;
  ASSERT_TRUE(Adjust(TightOptions(), ProblemSelection(), &relative, &rs, &error)) << error;
  ASSERT_TRUE(Adjust(TightOptions(), ProblemSelection(), &global, &gs, &error)) << error;
  EXPECT_NEAR(rs.initial_cost, gs.initial_cost, 1e-9 * gs.initial_cost);
  EXPECT_LT(rs.final_cost, 0.5 * rs.initial_cost);
  EXPECT_NEAR(rs.final_cost, gs.final_cost, 1e-9 * gs.final_cost);
  const Rigid3d a = relative.T_root_keyframe(1);
  const Rigid3d b = global.T_root_keyframe(1);
  EXPECT_LT((a.R - b.R).norm(), 1e-7);
  EXPECT_LT((a.t - b.t).norm(), 1e-7);
  for (LandmarkId i = 0; i < relative.num_landmarks(); ++i) {
    EXPECT_LT((relative.PositionInRoot(i) - global.landmark(i).position).norm(), 1e-6) << i;
  }
}

TEST(BundleAdjusterTest, ScaleAnchorKeepsItsNorm) {
  Map map = TwoKeyframeScene();
  const double before = map.keyframe(1).twist_parent_keyframe.head<3>().norm();
  std::string error;
  AdjustmentSummary summary;
  ASSERT_TRUE(Adjust(TightOptions(), ProblemSelection(), &map, &summary, &error)) << error;
  EXPECT_EQ(ScaleAnchor(map), 1u);
  EXPECT_NEAR(map.keyframe(1).twist_parent_keyframe.head<3>().norm(), before, 1e-12);
}

TEST(BundleAdjusterTest, ANamedScaleAnchorKeepsItsNormInstead) {
  SyntheticSceneOptions scene_options;
  scene_options.num_keyframes = 12;
  scene_options.seed = 8;
  scene_options.tree.max_children = 2;  // Keyframes below the root's children.
  SyntheticScene scene;
  std::string error;
  ASSERT_TRUE(GenerateSyntheticScene(scene_options, &scene, &error)) << error;
  Map map = scene.map;
  PerturbMap(0.01, 0.02, 0.05, 4, &map);
  KeyframeId named = kInvalidKeyframe;
  for (KeyframeId k = 1; k < map.num_keyframes(); ++k) {
    if (map.keyframe(k).parent != map.root()) {
      named = k;
      break;
    }
  }
  ASSERT_NE(named, kInvalidKeyframe);
  const KeyframeId usual = ScaleAnchor(map);
  const double named_before = map.keyframe(named).twist_parent_keyframe.head<3>().norm();
  const double usual_before = map.keyframe(usual).twist_parent_keyframe.head<3>().norm();
  ProblemSelection selection;
  selection.scale_anchor = named;
  AdjustmentSummary summary;
  ASSERT_TRUE(Adjust(TightOptions(), selection, &map, &summary, &error)) << error;
  EXPECT_NEAR(map.keyframe(named).twist_parent_keyframe.head<3>().norm(), named_before, 1e-12);
  EXPECT_GT(std::abs(map.keyframe(usual).twist_parent_keyframe.head<3>().norm() - usual_before),
            1e-6);
}

// Metric input whose first keyframes' poses are known: holding them fixes the scale, and the
// others reach the truth without any alignment. With only fix_scale the scale is whatever the
// anchor's initial distance says: 5 % off (as a monocular initialisation may leave it), the
// whole solution is 5 % off.
TEST(BundleAdjusterTest, KnownFirstKeyframesHoldTheMetricScale) {
  SyntheticSceneOptions scene_options;
  scene_options.num_keyframes = 30;
  scene_options.pixel_noise = 0.5;
  scene_options.seed = 3;
  SyntheticScene scene;
  std::string error;
  ASSERT_TRUE(GenerateSyntheticScene(scene_options, &scene, &error)) << error;
  const KeyframeId kKnown = 3;
  for (KeyframeId k = 1; k < kKnown; ++k) ASSERT_LT(scene.map.keyframe(k).parent, kKnown);
  Map known = scene.map;
  PerturbMap(0.01, 0.02, 0.05, 17, &known);
  for (KeyframeId k = 1; k < kKnown; ++k) {
    known.mutable_twist(k) = scene.map.keyframe(k).twist_parent_keyframe;
  }
  Map anchored = known;
  anchored.mutable_twist(ScaleAnchor(anchored)).head<3>() *= 1.05;

  BundleAdjusterOptions options = TightOptions();
  options.known_first_keyframes = static_cast<int>(kKnown);
  AdjustmentSummary summary;
  ASSERT_TRUE(Adjust(options, ProblemSelection(), &known, &summary, &error)) << error;
  for (KeyframeId k = 0; k < kKnown; ++k) {
    EXPECT_EQ(known.keyframe(k).twist_parent_keyframe, scene.map.keyframe(k).twist_parent_keyframe);
  }
  const double known_error = PositionRmse(known, scene.T_world_keyframe);
  EXPECT_LT(known_error, 0.02);

  ASSERT_TRUE(Adjust(TightOptions(), ProblemSelection(), &anchored, &summary, &error)) << error;
  EXPECT_GT(PositionRmse(anchored, scene.T_world_keyframe), 5.0 * known_error);

  // More known keyframes than the map has, or a negative count, are refused.
  Map deep = scene.map;
  options.known_first_keyframes = 31;
  EXPECT_FALSE(Adjust(options, ProblemSelection(), &deep, &summary, &error));
  EXPECT_EQ(error, "known_first_keyframes 31 but the map has 30 keyframes");
  options.known_first_keyframes = -1;
  EXPECT_FALSE(Adjust(options, ProblemSelection(), &deep, &summary, &error));
  EXPECT_EQ(error, "known_first_keyframes must be >= 0, got -1");
}

TEST(BundleAdjusterTest, ConstantBlocksAreNotChanged) {
  Map map = TwoKeyframeScene();
  const Map before = map;
  ProblemSelection selection;
  selection.constant_keyframes = {1};
  selection.constant_landmarks = {0, 3};
  std::string error;
  AdjustmentSummary summary;
  ASSERT_TRUE(Adjust(TightOptions(), selection, &map, &summary, &error)) << error;
  EXPECT_EQ(map.keyframe(1).twist_parent_keyframe, before.keyframe(1).twist_parent_keyframe);
  EXPECT_EQ(map.landmark(0).position, before.landmark(0).position);
  EXPECT_EQ(map.landmark(3).position, before.landmark(3).position);
  EXPECT_NE(map.landmark(2).position, before.landmark(2).position);
  EXPECT_EQ(summary.num_keyframes, 0);
  EXPECT_EQ(summary.num_landmarks, 78);
}

TEST(BundleAdjusterTest, PointsBehindTheCameraAtTheStartAreLeftOut) {
  Map map = TwoKeyframeScene();
  ASSERT_EQ(map.landmark(4).reference, map.root());
  map.mutable_position(4) = -map.landmark(4).position;  // Behind the root camera.
  int measured_in_root = 0;
  for (const Measurement& z : map.measurements()) {
    if (z.landmark == 4 && z.keyframe == map.root()) ++measured_in_root;
  }
  ASSERT_GT(measured_in_root, 0);
  const Map before = map;
  std::string error;
  AdjustmentSummary summary;
  ASSERT_TRUE(Adjust(TightOptions(), ProblemSelection(), &map, &summary, &error)) << error;
  EXPECT_GE(summary.behind_camera, measured_in_root);
  EXPECT_EQ(map.landmark(4).position, before.landmark(4).position);  // Not in the problem.

  BundleAdjusterOptions keep = TightOptions();
  keep.reject_behind_camera = false;
  map = before;
  ASSERT_TRUE(Adjust(keep, ProblemSelection(), &map, &summary, &error)) << error;
  EXPECT_EQ(summary.behind_camera, 0);
  EXPECT_NE(map.landmark(4).position, before.landmark(4).position);
}

TEST(BundleAdjusterTest, BadInputIsReportedNotCrashed) {
  Map map = TwoKeyframeScene();
  std::string error;
  AdjustmentSummary summary;
  ProblemSelection selection;
  selection.all_measurements = false;
  selection.measurements = {0, 1000};
  EXPECT_FALSE(Adjust(TightOptions(), selection, &map, &summary, &error));
  EXPECT_EQ(error, "selection: measurement index 1000 out of range [0, 160)");
  // A list filled while all_measurements keeps its default is refused, not widened to all.
  selection = ProblemSelection();
  selection.measurements = {0, 1};
  EXPECT_FALSE(Adjust(TightOptions(), selection, &map, &summary, &error));
  EXPECT_EQ(error,
            "selection: 2 measurements listed but all_measurements is true (set it false to "
            "adjust only the listed ones)");
  selection = ProblemSelection();
  selection.scale_anchor = 7;
  EXPECT_FALSE(Adjust(TightOptions(), selection, &map, &summary, &error));
  EXPECT_EQ(error, "selection: scale_anchor keyframe 7 out of range [0, 2)");
  selection = ProblemSelection();
  selection.constant_keyframes = {2};
  EXPECT_FALSE(Adjust(TightOptions(), selection, &map, &summary, &error));
  EXPECT_EQ(error, "selection: constant keyframe 2 out of range [0, 2)");
  selection = ProblemSelection();
  selection.constant_landmarks = {80};
  EXPECT_FALSE(Adjust(TightOptions(), selection, &map, &summary, &error));
  EXPECT_EQ(error, "selection: constant landmark 80 out of range [0, 80)");
  BundleAdjusterOptions bad = TightOptions();
  bad.loss_scale = -1.0;
  EXPECT_FALSE(Adjust(bad, ProblemSelection(), &map, &summary, &error));
  EXPECT_EQ(error, "loss_scale must be finite and > 0, got -1.000000");
  bad = TightOptions();
  bad.solver.max_num_iterations = -3;
  EXPECT_FALSE(bad.Check(&error));
  EXPECT_NE(error.find("solver options:"), std::string::npos) << error;
}

struct SceneCase {
  SyntheticTrajectory trajectory;
  const char* name;
};

class SyntheticConvergenceTest : public ::testing::TestWithParam<SceneCase> {
 protected:
  // Perturbs the scene, adjusts it in both frames, returns the keyframe position errors.
  void Solve(double pixel_noise, double outlier_fraction, double* relative_error,
             double* global_error, double* start_error) {
    SyntheticSceneOptions scene_options;
    scene_options.trajectory = GetParam().trajectory;
    scene_options.num_keyframes = 30;
    scene_options.pixel_noise = pixel_noise;
    scene_options.outlier_fraction = outlier_fraction;
    scene_options.seed = 3;
    std::string error;
    ASSERT_TRUE(GenerateSyntheticScene(scene_options, &scene_, &error)) << error;
    relative_ = scene_.map;
    PerturbMap(0.01, 0.02, 0.05, 17, &relative_);
    global_ = ToGlobalFrame(relative_);
    *start_error = PositionRmse(relative_, scene_.T_world_keyframe);
    BundleAdjusterOptions options;
    options.solver.max_num_iterations = 100;
    options.solver.function_tolerance = 1e-12;
    options.solver.parameter_tolerance = 1e-12;
    ASSERT_TRUE(Adjust(options, ProblemSelection(), &relative_, &relative_summary_, &error))
        << error;
    ASSERT_TRUE(Adjust(options, ProblemSelection(), &global_, &global_summary_, &error)) << error;
    *relative_error = PositionRmse(relative_, scene_.T_world_keyframe);
    *global_error = PositionRmse(global_, scene_.T_world_keyframe);
  }

  SyntheticScene scene_;
  Map relative_, global_;
  AdjustmentSummary relative_summary_, global_summary_;
};

// Without noise, both frames return to the ground truth from a perturbed start (the gauge,
// root and |rho| of the scale anchor, is the ground truth's, so no alignment is needed).
TEST_P(SyntheticConvergenceTest, NoiseFreeBothFramesReturnToGroundTruth) {
  double relative_error, global_error, start_error;
  Solve(0.0, 0.0, &relative_error, &global_error, &start_error);
  EXPECT_GT(start_error, 1e-3);
  EXPECT_LT(relative_error, 1e-6) << GetParam().name;
  EXPECT_LT(global_error, 1e-6) << GetParam().name;
  EXPECT_LT(relative_summary_.rms_reprojection_px, 1e-6);
}

// With 0.5 px noise and 2 percent outliers under a Huber loss, both frames reach the same
// total reprojection error within 0.1 percent, inliers end at the noise level, and the
// keyframes stay within a few centimetres of the truth (the estimate itself drifts in scale
// from the 0.2 m anchor baseline over a 6 m path).
TEST_P(SyntheticConvergenceTest, NoisyBothFramesAgreeAndStayNearGroundTruth) {
  double relative_error, global_error, start_error;
  Solve(0.5, 0.02, &relative_error, &global_error, &start_error);
  EXPECT_NEAR(relative_summary_.final_cost, global_summary_.final_cost,
              1e-3 * global_summary_.final_cost)
      << GetParam().name;
  EXPECT_LT(relative_error, 0.1) << GetParam().name;
  EXPECT_LT(std::abs(relative_error - global_error), 1e-3) << GetParam().name;
  const std::vector<size_t> inliers = TrueMeasurements(scene_);
  // 2D residual RMS of pure noise is sqrt(2) * 0.5 px; the fit absorbs a little of it.
  const double rms = ComputeReprojectionStats(relative_, &inliers).rms_px;
  EXPECT_LT(rms, 0.5 * std::sqrt(2.0)) << GetParam().name;
  EXPECT_GT(rms, 0.5 * std::sqrt(2.0) * 0.8) << GetParam().name;
}

INSTANTIATE_TEST_SUITE_P(Trajectories, SyntheticConvergenceTest,
                         ::testing::Values(SceneCase{SyntheticTrajectory::kExplore, "explore"},
                                           SceneCase{SyntheticTrajectory::kLoop, "loop"},
                                           SceneCase{SyntheticTrajectory::kTurn90, "turn90"}),
                         [](const auto& info) { return std::string(info.param.name); });

// 20 keyframes with 0.5 px noise and 5 percent of the measurements replaced by uniformly
// random pixels (scene->outlier), and a start perturbed from them.
void OutlierScene(SyntheticScene* scene, Map* start) {
  SyntheticSceneOptions scene_options;
  scene_options.num_keyframes = 20;
  scene_options.pixel_noise = 0.5;
  scene_options.outlier_fraction = 0.05;
  scene_options.seed = 11;
  std::string error;
  ASSERT_TRUE(GenerateSyntheticScene(scene_options, scene, &error)) << error;
  *start = scene->map;
  PerturbMap(0.01, 0.02, 0.05, 23, start);
}

// The map's outlier flags against the scene's replaced measurements: nearly every replaced one
// flagged, few true ones (about 1 percent lie beyond 3 sigma of the noise alone), and as many
// flags as the summary counts.
struct FlagCounts {
  int true_outliers = 0, caught = 0, false_alarms = 0;
};
FlagCounts ExpectOutliersFlagged(const Map& map, const SyntheticScene& scene,
                                 int summary_outliers) {
  FlagCounts c;
  int flagged = 0;
  for (size_t m = 0; m < map.num_measurements(); ++m) {
    const bool is_flagged = map.measurements()[m].outlier;
    flagged += is_flagged;
    if (scene.outlier[m]) {
      ++c.true_outliers;
      c.caught += is_flagged;
    } else {
      c.false_alarms += is_flagged;
    }
  }
  EXPECT_EQ(flagged, summary_outliers);
  EXPECT_GT(c.true_outliers, 50);
  EXPECT_GE(c.caught, 0.95 * c.true_outliers);
  EXPECT_LE(c.false_alarms, 0.03 * (map.num_measurements() - c.true_outliers));
  return c;
}

// outlier_sigma: after the first solve the measurements beyond 3 sigma are left out, the rest
// is solved again, and WriteBack flags them. On a scene with 0.5 px noise and 5 percent of the
// measurements replaced by uniformly random pixels, nearly every replaced one is flagged and
// few true ones (about 1 percent of them lie beyond 3 sigma of the noise alone), and the
// keyframes end nearer the truth than under the Huber loss alone. A listed selection's flags
// stay within the list.
TEST(BundleAdjusterTest, OutliersBeyondTheThresholdAreLeftOutAndFlagged) {
  SyntheticScene scene;
  Map start;
  ASSERT_NO_FATAL_FAILURE(OutlierScene(&scene, &start));
  std::string error;
  BundleAdjusterOptions options = TightOptions();

  Map huber = start;
  AdjustmentSummary summary;
  ASSERT_TRUE(Adjust(options, ProblemSelection(), &huber, &summary, &error)) << error;
  EXPECT_EQ(summary.outliers, 0);
  EXPECT_EQ(summary.solves, 1);
  for (const Measurement& z : huber.measurements()) ASSERT_FALSE(z.outlier);

  options.outlier_sigma = 3.0;
  Map rejected = start;
  ASSERT_TRUE(Adjust(options, ProblemSelection(), &rejected, &summary, &error)) << error;
  EXPECT_EQ(summary.solves, 2);
  const FlagCounts flags = ExpectOutliersFlagged(rejected, scene, summary.outliers);
  // The true measurements fit better once the wrong ones no longer pull.
  const std::vector<size_t> inliers = TrueMeasurements(scene);
  const double rms_rejected = ComputeReprojectionStats(rejected, &inliers).rms_px;
  const double rms_huber = ComputeReprojectionStats(huber, &inliers).rms_px;
  EXPECT_LT(rms_rejected, rms_huber);
  std::printf(
      "%d of %d outliers flagged, %d true measurements flagged of %zu; true ones' rms "
      "%.4f px, %.4f under Huber alone; keyframes %.4f m from the truth, %.4f\n",
      flags.caught, flags.true_outliers, flags.false_alarms,
      rejected.num_measurements() - flags.true_outliers, rms_rejected, rms_huber,
      PositionRmse(rejected, scene.T_world_keyframe), PositionRmse(huber, scene.T_world_keyframe));

  // Only the listed measurements (the first half) are in the problem, and only they get flags.
  ProblemSelection half;
  half.all_measurements = false;
  for (size_t m = 0; m < start.num_measurements() / 2; ++m) half.measurements.push_back(m);
  Map listed = start;
  ASSERT_TRUE(Adjust(options, half, &listed, &summary, &error)) << error;
  EXPECT_GT(summary.outliers, 0);
  for (size_t m = start.num_measurements() / 2; m < listed.num_measurements(); ++m) {
    ASSERT_FALSE(listed.measurements()[m].outlier) << m;
  }

  options.outlier_sigma = -1.0;
  EXPECT_FALSE(Adjust(options, ProblemSelection(), &listed, &summary, &error));
  EXPECT_EQ(error, "outlier_sigma must be finite and >= 0 (0: off), got -1.000000");
}

// max_residual_removals: the outlier round takes its outliers out of the problem one by one,
// or (more of them than that) builds the problem again without them, with the held blocks and
// the scale anchor as before. Both ways give the same flags and the same solution, in both
// frames and with either minimiser.
TEST(BundleAdjusterTest, OutliersRemovedOrLeftOutOfAProblemBuiltAgainAlike) {
  SyntheticScene scene;
  Map start;
  ASSERT_NO_FATAL_FAILURE(OutlierScene(&scene, &start));
  ProblemSelection holding;  // Two keyframes and three landmarks held.
  holding.constant_keyframes = {2, 5};
  holding.constant_landmarks = {0, 1, 2};
  for (const ProblemSelection& selection : {ProblemSelection(), holding}) {
    for (const bool relative : {true, false}) {
      for (const MinimizerType minimizer : {MinimizerType::kSchur, MinimizerType::kCeres}) {
        SCOPED_TRACE(std::string(relative ? "relative, " : "global, ") +
                     MinimizerTypeName(minimizer) +
                     (selection.constant_keyframes.empty() ? "" : ", holding"));
        BundleAdjusterOptions options = TightOptions();
        options.outlier_sigma = 3.0;
        options.minimizer = minimizer;
        const Map before = relative ? start : ToGlobalFrame(start);
        Map removed = before, rebuilt = before;
        AdjustmentSummary a, b;
        std::string error;
        options.max_residual_removals = 1000000;
        ASSERT_TRUE(Adjust(options, selection, &removed, &a, &error)) << error;
        options.max_residual_removals = 0;
        ASSERT_TRUE(Adjust(options, selection, &rebuilt, &b, &error)) << error;
        EXPECT_EQ(b.solves, 2);
        EXPECT_GT(b.outliers, 50);
        EXPECT_EQ(a.outliers, b.outliers);
        for (size_t m = 0; m < start.num_measurements(); ++m) {
          ASSERT_EQ(removed.measurements()[m].outlier, rebuilt.measurements()[m].outlier) << m;
        }
        EXPECT_NEAR(a.final_cost, b.final_cost, 1e-8 * a.final_cost);
        EXPECT_EQ(a.num_residuals, b.num_residuals);
        for (KeyframeId k = 0; k < start.num_keyframes(); ++k) {
          EXPECT_LT((removed.T_root_keyframe(k).t - rebuilt.T_root_keyframe(k).t).norm(), 1e-7)
              << "keyframe " << k;
        }
        for (KeyframeId k : selection.constant_keyframes) {
          EXPECT_EQ(rebuilt.T_parent_keyframe(k).t, before.T_parent_keyframe(k).t);
        }
        for (LandmarkId i : selection.constant_landmarks) {
          EXPECT_EQ(rebuilt.landmark(i).position, before.landmark(i).position);
        }
      }
    }
  }
  BundleAdjusterOptions bad;
  bad.max_residual_removals = -1;
  std::string error;
  EXPECT_FALSE(bad.Check(&error));
  EXPECT_EQ(error, "max_residual_removals must be >= 0, got -1");
}

// Raises a stop flag at a given iteration, as another thread would.
class RaiseAt : public ceres::IterationCallback {
 public:
  RaiseAt(int iteration, std::atomic<bool>* flag) : iteration_(iteration), flag_(flag) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& summary) override {
    if (summary.iteration == iteration_) *flag_ = true;
    return ceres::SOLVER_CONTINUE;
  }

 private:
  int iteration_;
  std::atomic<bool>* flag_;
};

TEST(BundleAdjusterTest, AStopFlagEndsTheSolveWithTheValuesReached) {
  SyntheticSceneOptions scene_options;
  scene_options.num_keyframes = 12;
  scene_options.pixel_noise = 0.5;
  scene_options.seed = 5;
  SyntheticScene scene;
  std::string error;
  ASSERT_TRUE(GenerateSyntheticScene(scene_options, &scene, &error)) << error;
  Map start = scene.map;
  PerturbMap(0.01, 0.02, 0.05, 29, &start);
  BundleAdjusterOptions options = TightOptions();
  options.outlier_sigma = 3.0;  // A stopped first solve has no second one.
  std::atomic<bool> stop{false};
  options.stop = &stop;

  // Never raised: the solve runs as without the flag.
  Map unstopped = start;
  AdjustmentSummary full;
  ASSERT_TRUE(Adjust(options, ProblemSelection(), &unstopped, &full, &error)) << error;
  EXPECT_FALSE(full.stopped);
  EXPECT_GT(full.iterations, 3);

  // Raised at the end of iteration 2: the solve ends there, its progress kept.
  RaiseAt raise(2, &stop);
  options.solver.callbacks.push_back(&raise);
  Map stopped = start;
  AdjustmentSummary summary;
  ASSERT_TRUE(Adjust(options, ProblemSelection(), &stopped, &summary, &error)) << error;
  EXPECT_TRUE(summary.stopped);
  EXPECT_EQ(summary.iterations, 2);
  EXPECT_EQ(summary.solves, 1);
  EXPECT_LT(summary.final_cost, summary.initial_cost);
  EXPECT_GT(summary.final_cost, full.final_cost);
  EXPECT_LT(ComputeReprojectionStats(stopped).rms_px, ComputeReprojectionStats(start).rms_px);

  // Raised before the solve: nothing moves.
  options.solver.callbacks.clear();
  Map untouched = start;
  ASSERT_TRUE(Adjust(options, ProblemSelection(), &untouched, &summary, &error)) << error;
  EXPECT_TRUE(summary.stopped);
  EXPECT_EQ(summary.iterations, 0);
  EXPECT_EQ(summary.num_keyframes, 0);
  EXPECT_EQ(summary.num_landmarks, 0);
  EXPECT_GT(summary.num_residuals, 0);
  EXPECT_EQ(ComputeReprojectionStats(untouched).rms_px, ComputeReprojectionStats(start).rms_px);
}

// min_iterations_before_stop: a flag already raised is read only once that many iterations
// have run; a first solve stopped after a step still finds its outliers (at the values reached)
// and flags them, with no second solve.
TEST(BundleAdjusterTest, AStopAfterAMinimumOfIterationsStillFlagsTheOutliers) {
  SyntheticScene scene;
  Map start;
  ASSERT_NO_FATAL_FAILURE(OutlierScene(&scene, &start));
  std::string error;
  BundleAdjusterOptions options = TightOptions();
  options.outlier_sigma = 3.0;
  std::atomic<bool> stop{true};
  options.stop = &stop;
  options.min_iterations_before_stop = 3;

  Map stopped = start;
  AdjustmentSummary summary;
  ASSERT_TRUE(Adjust(options, ProblemSelection(), &stopped, &summary, &error)) << error;
  EXPECT_TRUE(summary.stopped);
  EXPECT_EQ(summary.iterations, 3);
  EXPECT_EQ(summary.solves, 1);
  EXPECT_LT(summary.final_cost, summary.initial_cost);
  ExpectOutliersFlagged(stopped, scene, summary.outliers);

  // A minimum beyond the first solve's iterations (8 / 4 = 2): the outlier round runs, and the
  // second solve stops once both solves together have made the minimum.
  options.solver.max_num_iterations = 8;
  options.min_iterations_before_stop = 4;
  Map later = start;
  ASSERT_TRUE(Adjust(options, ProblemSelection(), &later, &summary, &error)) << error;
  EXPECT_TRUE(summary.stopped);
  EXPECT_EQ(summary.solves, 2);
  EXPECT_EQ(summary.iterations, 4);
  EXPECT_GT(summary.outliers, 0);

  options.min_iterations_before_stop = -1;
  EXPECT_FALSE(Adjust(options, ProblemSelection(), &later, &summary, &error));
  EXPECT_EQ(error, "min_iterations_before_stop must be >= 0, got -1");
}

TEST(BundleAdjusterTest, AnalyticAndAutomaticJacobiansSolveAlike) {
  SyntheticSceneOptions scene_options;
  scene_options.num_keyframes = 12;
  scene_options.seed = 8;
  SyntheticScene scene;
  std::string error;
  ASSERT_TRUE(GenerateSyntheticScene(scene_options, &scene, &error)) << error;
  Map analytic = scene.map;
  PerturbMap(0.01, 0.02, 0.05, 4, &analytic);
  Map automatic = analytic;
  BundleAdjusterOptions options;
  options.solver.max_num_iterations = 20;
  AdjustmentSummary as, bs;
  ASSERT_TRUE(Adjust(options, ProblemSelection(), &analytic, &as, &error)) << error;
  options.jacobian = JacobianType::kAutomatic;
  ASSERT_TRUE(Adjust(options, ProblemSelection(), &automatic, &bs, &error)) << error;
  EXPECT_EQ(as.iterations, bs.iterations);
  EXPECT_NEAR(as.final_cost, bs.final_cost, 1e-8 * as.final_cost);
  for (KeyframeId k = 1; k < analytic.num_keyframes(); ++k) {
    EXPECT_LT(
        (analytic.keyframe(k).twist_parent_keyframe - automatic.keyframe(k).twist_parent_keyframe)
            .norm(),
        1e-7);
  }
}

}  // namespace
}  // namespace rba
