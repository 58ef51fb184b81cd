#include "rba/schur_minimizer.h"

#include <ceres/autodiff_cost_function.h>
#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <random>

#include "rba/bal_io.h"
#include "rba/bundle_adjuster.h"
#include "rba/keyframe_tree.h"
#include "rba/scale_anchor_manifold.h"
#include "rba/synthetic_scene.h"
#include "test/support/data_dir.h"

namespace rba {
namespace {

// A pinhole camera as angle-axis, translation (and, with 9 parameters, f and two unused
// values), observing a point: parameter blocks point (3), camera (kCameraSize).
template <int kCameraSize>
struct Reprojection {
  template <typename T>
  bool operator()(const T* point, const T* camera, T* residual) const {
    T p[3];
    ceres::AngleAxisRotatePoint(camera, point, p);
    for (int i = 0; i < 3; ++i) p[i] += camera[3 + i];
    const T f = kCameraSize == 9 && use_focal ? camera[6] : T(500.0);
    residual[0] = f * p[0] / p[2] - T(u);
    residual[1] = f * p[1] / p[2] - T(v);
    return true;
  }
  double u, v;
  bool use_focal = true;
};

// A prior on a 9-value camera's f and the first unused value, without a point: its Jacobian's
// pose columns are zero.
struct IntrinsicsPrior {
  template <typename T>
  bool operator()(const T* camera, T* residual) const {
    residual[0] = T(0.01) * (camera[6] - T(500.0));
    residual[1] = T(0.01) * camera[7];
    return true;
  }
};

// A weak link between two 9-value cameras' x translations and f, without a point: a residual
// with two camera blocks and no landmark (its block of S is not any landmark's).
struct CameraLink {
  template <typename T>
  bool operator()(const T* a, const T* b, T* residual) const {
    residual[0] = T(0.01) * (b[3] - a[3] + T(0.3));
    residual[1] = T(0.01) * (b[6] - a[6]);
    return true;
  }
};

// A small bundle adjustment problem, built twice from the same numbers: cameras along a line
// looking at a cloud of points, 0.5 px of noise, 3 % of the observations replaced by random
// pixels, started away from the truth; camera 0 and point 0 held constant.
template <int kCameraSize>
struct SmallProblem {
  std::vector<double> points, cameras;
  std::vector<std::unique_ptr<ceres::LossFunction>> losses;
  ceres::Problem problem;

  // narrow_blocks (9-value cameras): the odd cameras' projections ignore f, and every camera has
  // an IntrinsicsPrior, so that camera Jacobian blocks come with zero intrinsics columns, zero
  // pose columns, or neither; cameras 1 and 5 are linked by a CameraLink.
  explicit SmallProblem(ceres::LossFunction* (*make_loss)(), unsigned seed = 3,
                        bool narrow_blocks = false)
      : problem(MakeOptions()) {
    std::mt19937 rng(seed);
    std::normal_distribution<double> noise(0.0, 0.5);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    const int num_cameras = 8, num_points = 120;
    cameras.assign(num_cameras * kCameraSize, 0.0);
    for (int c = 0; c < num_cameras; ++c) {
      double* camera = &cameras[c * kCameraSize];
      camera[1] = 0.05 * c;
      camera[3] = -0.3 * c;
      if (kCameraSize == 9) camera[6] = 500.0;
    }
    points.resize(3 * num_points);
    for (int i = 0; i < num_points; ++i) {
      points[3 * i] = 2.0 * u(rng) + 1.0;
      points[3 * i + 1] = 1.5 * u(rng);
      points[3 * i + 2] = 6.0 + 2.0 * u(rng);
    }
    for (int i = 0; i < num_points; ++i) {
      for (int c = 0; c < num_cameras; ++c) {
        if ((i + c) % 3 == 0) continue;  // Not every point in every camera.
        Reprojection<kCameraSize> projection{0.0, 0.0};
        double r[2];
        projection(&points[3 * i], &cameras[c * kCameraSize], r);
        const bool outlier = u(rng) > 0.94;
        const double du = outlier ? 40.0 * u(rng) : noise(rng);
        const double dv = outlier ? 40.0 * u(rng) : noise(rng);
        auto* cost = new ceres::AutoDiffCostFunction<Reprojection<kCameraSize>, 2, 3, kCameraSize>(
            new Reprojection<kCameraSize>{r[0] + du, r[1] + dv, !narrow_blocks || c % 2 == 0});
        ceres::LossFunction* loss = make_loss != nullptr ? make_loss() : nullptr;
        if (loss != nullptr) losses.emplace_back(loss);
        problem.AddResidualBlock(cost, loss, &points[3 * i], &cameras[c * kCameraSize]);
      }
    }
    if (narrow_blocks && kCameraSize == 9) {
      for (int c = 0; c < num_cameras; ++c) {
        problem.AddResidualBlock(
            new ceres::AutoDiffCostFunction<IntrinsicsPrior, 2, kCameraSize>(new IntrinsicsPrior),
            nullptr, &cameras[c * kCameraSize]);
      }
      problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<CameraLink, 2, kCameraSize, kCameraSize>(new CameraLink),
          nullptr, &cameras[1 * kCameraSize], &cameras[5 * kCameraSize]);
    }
    for (int i = 0; i < num_points; ++i) {
      for (int j = 0; j < 3; ++j) points[3 * i + j] += 0.05 * u(rng);
    }
    for (int c = 1; c < num_cameras; ++c) {
      for (int j = 0; j < 6; ++j) cameras[c * kCameraSize + j] += 0.01 * u(rng);
    }
    // The gauge: camera 0 and, for the scale, point 0 (whose residuals then have no
    // landmark block to eliminate).
    problem.SetParameterBlockConstant(&cameras[0]);
    problem.SetParameterBlockConstant(&points[0]);
  }

  static ceres::Problem::Options MakeOptions() {
    ceres::Problem::Options options;
    options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    return options;
  }

  std::vector<double*> PointBlocks() {
    std::vector<double*> blocks;
    for (size_t i = 0; i < points.size(); i += 3) blocks.push_back(&points[i]);
    return blocks;
  }

  ceres::Solver::Options DenseSchur(ceres::LinearSolverType type = ceres::DENSE_SCHUR) {
    ceres::Solver::Options options;
    options.linear_solver_type = type;
    options.max_num_iterations = 100;
    options.function_tolerance = 1e-14;
    options.gradient_tolerance = 1e-14;
    options.parameter_tolerance = 1e-14;
    auto* ordering = new ceres::ParameterBlockOrdering;
    for (double* block : PointBlocks()) ordering->AddElementToGroup(block, 0);
    for (size_t c = 0; c < cameras.size(); c += kCameraSize) {
      ordering->AddElementToGroup(&cameras[c], 1);
    }
    options.linear_solver_ordering.reset(ordering);
    return options;
  }
};

ceres::LossFunction* NoLoss() { return nullptr; }
ceres::LossFunction* Huber() { return new ceres::HuberLoss(1.0); }
ceres::LossFunction* Cauchy() { return new ceres::CauchyLoss(1.0); }
// rho'' > 0: the corrected Jacobian's second-order term (Triggs et al.) is exercised.
ceres::LossFunction* Tolerant() { return new ceres::TolerantLoss(2.0, 1.0); }

// threads > 1: ours in that many parts (a thread per residual: the problem is small). Ours with
// `type`'s reduced system (DENSE_SCHUR or SPARSE_SCHUR), against Ceres' DENSE_SCHUR.
template <int kCameraSize>
void ExpectSameSolutionAsCeres(ceres::LossFunction* (*make_loss)(), const char* name,
                               bool narrow_blocks = false, int threads = 1,
                               ceres::LinearSolverType type = ceres::DENSE_SCHUR) {
  SmallProblem<kCameraSize> ceres_side(make_loss, 3, narrow_blocks),
      ours(make_loss, 3, narrow_blocks);
  ceres::Solver::Summary reference, summary;
  ceres::Solve(ceres_side.DenseSchur(), &ceres_side.problem, &reference);
  std::string why_not;
  ceres::Solver::Options options = ours.DenseSchur(type);
  options.num_threads = threads;
  SchurMinimizerLimits limits;
  limits.min_residuals_per_thread = 1;
  ASSERT_TRUE(SchurMinimize(options, ours.PointBlocks(), nullptr, limits, &ours.problem, &summary,
                            &why_not))
      << why_not;
  EXPECT_EQ(summary.num_threads_used, threads) << name;
  EXPECT_EQ(summary.linear_solver_type_used, type) << name;
  EXPECT_EQ(reference.termination_type, ceres::CONVERGENCE) << name;
  EXPECT_EQ(summary.termination_type, ceres::CONVERGENCE) << name << ": " << summary.message;
  EXPECT_NEAR(summary.initial_cost, reference.initial_cost, 1e-12 * reference.initial_cost);
  EXPECT_LT(summary.final_cost, 0.5 * summary.initial_cost) << name;
  EXPECT_NEAR(summary.final_cost, reference.final_cost, 1e-9 * reference.final_cost) << name;
  for (size_t j = 0; j < ours.cameras.size(); ++j) {
    EXPECT_NEAR(ours.cameras[j], ceres_side.cameras[j], 1e-6) << name << " camera value " << j;
  }
  for (size_t j = 0; j < ours.points.size(); ++j) {
    EXPECT_NEAR(ours.points[j], ceres_side.points[j], 1e-5) << name << " point value " << j;
  }
  // Ceres' own accounting: iteration 0 then one entry per step.
  EXPECT_EQ(static_cast<int>(summary.iterations.size()),
            summary.num_successful_steps + summary.num_unsuccessful_steps + 1);
  EXPECT_EQ(summary.num_residual_blocks, ours.problem.NumResidualBlocks());
}

TEST(SchurMinimizerTest, ReachesCeresSolutionWithEveryLoss) {
  ExpectSameSolutionAsCeres<6>(NoLoss, "no loss");
  ExpectSameSolutionAsCeres<6>(Huber, "huber");
  ExpectSameSolutionAsCeres<6>(Cauchy, "cauchy");
  ExpectSameSolutionAsCeres<6>(Tolerant, "tolerant");
}

TEST(SchurMinimizerTest, ReachesCeresSolutionWithNineParameterCameras) {
  ExpectSameSolutionAsCeres<9>(NoLoss, "no loss");
  ExpectSameSolutionAsCeres<9>(Huber, "huber");
}

// Camera blocks whose Jacobians have zero intrinsics or zero pose columns (as rba's
// relative-frame chain links and local roots do) take the minimiser's narrow products.
TEST(SchurMinimizerTest, ReachesCeresSolutionWithNarrowCameraBlocks) {
  ExpectSameSolutionAsCeres<9>(NoLoss, "no loss, narrow blocks", true);
  ExpectSameSolutionAsCeres<9>(Cauchy, "cauchy, narrow blocks", true);
}

// The reduced system block-sparse, factored by CHOLMOD: Ceres' solution, with every loss, narrow
// blocks, a residual with two cameras and no landmark, and threads.
TEST(SchurMinimizerTest, ReachesCeresSolutionWithTheSparseReducedSystem) {
  ExpectSameSolutionAsCeres<6>(NoLoss, "sparse, no loss", false, 1, ceres::SPARSE_SCHUR);
  ExpectSameSolutionAsCeres<6>(Huber, "sparse, huber", false, 1, ceres::SPARSE_SCHUR);
  ExpectSameSolutionAsCeres<6>(Tolerant, "sparse, tolerant", false, 1, ceres::SPARSE_SCHUR);
  ExpectSameSolutionAsCeres<9>(Cauchy, "sparse, cauchy, narrow blocks", true, 1,
                               ceres::SPARSE_SCHUR);
  ExpectSameSolutionAsCeres<9>(Huber, "sparse, huber, narrow blocks, 3 threads", true, 3,
                               ceres::SPARSE_SCHUR);
}

// In parts on several threads: the same solution, and the same to the bit every run.
TEST(SchurMinimizerTest, ThreadsReachTheSameSolution) {
  ExpectSameSolutionAsCeres<6>(Huber, "huber, 2 threads", false, 2);
  ExpectSameSolutionAsCeres<9>(Tolerant, "tolerant, 3 threads, narrow blocks", true, 3);
  SmallProblem<9> first(Cauchy, 3, true), second(Cauchy, 3, true);
  for (SmallProblem<9>* problem : {&first, &second}) {
    ceres::Solver::Options options = problem->DenseSchur();
    options.num_threads = 3;
    SchurMinimizerLimits limits;
    limits.min_residuals_per_thread = 1;
    ceres::Solver::Summary summary;
    std::string why_not;
    ASSERT_TRUE(SchurMinimize(options, problem->PointBlocks(), nullptr, limits, &problem->problem,
                              &summary, &why_not));
  }
  EXPECT_EQ(first.cameras, second.cameras);
  EXPECT_EQ(first.points, second.points);
}

// A problem held as a SchurProblem, built by hand from the same costs and blocks: the
// ceres::Problem's iterations to the bit, with and without a manifold on a camera (rba's scale
// anchor, which keeps the norm of the block's first three values); and Read gives the same
// description.
TEST(SchurMinimizerTest, ASchurProblemSolvesAsTheCeresProblemItDescribes) {
  for (bool manifold : {false, true}) {
    SmallProblem<6> through_ceres(Huber), described_side(Huber);
    ScaleAnchorManifold anchor;
    if (manifold) {
      through_ceres.problem.SetManifold(&through_ceres.cameras[12], new ScaleAnchorManifold);
    }
    SchurProblem described;
    std::vector<ceres::ResidualBlockId> ids;
    described_side.problem.GetResidualBlocks(&ids);
    std::vector<double*> blocks;
    for (ceres::ResidualBlockId id : ids) {
      described_side.problem.GetParameterBlocksForResidualBlock(id, &blocks);
      described.AddResidualBlock(described_side.problem.GetCostFunctionForResidualBlock(id),
                                 described_side.problem.GetLossFunctionForResidualBlock(id),
                                 blocks);
    }
    described.constant_blocks = {&described_side.points[0], &described_side.cameras[0]};
    if (manifold) described.manifolds.emplace_back(&described_side.cameras[12], &anchor);

    SchurProblem read;
    std::string why_not;
    ASSERT_TRUE(read.Read(through_ceres.problem, &why_not)) << why_not;
    EXPECT_EQ(read.residuals.size(), described.residuals.size());
    EXPECT_EQ(read.blocks.size(), described.blocks.size());
    EXPECT_EQ(read.constant_blocks.size(), 2u);
    EXPECT_EQ(read.manifolds.size(), manifold ? 1u : 0u);

    auto norm = [](const double* x) { return std::sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]); };
    const double held = norm(&described_side.cameras[12]);
    ceres::Solver::Summary from_problem, from_description;
    ASSERT_TRUE(SchurMinimize(through_ceres.DenseSchur(), through_ceres.PointBlocks(), nullptr,
                              SchurMinimizerLimits(), &through_ceres.problem, &from_problem,
                              &why_not))
        << why_not;
    ASSERT_TRUE(SchurMinimize(described_side.DenseSchur(), described_side.PointBlocks(), nullptr,
                              SchurMinimizerLimits(), described, &from_description, &why_not))
        << why_not;
    EXPECT_EQ(from_problem.termination_type, ceres::CONVERGENCE);
    EXPECT_EQ(from_description.iterations.size(), from_problem.iterations.size());
    EXPECT_EQ(from_description.final_cost, from_problem.final_cost);
    EXPECT_EQ(described_side.cameras, through_ceres.cameras);
    EXPECT_EQ(described_side.points, through_ceres.points);
    if (manifold) {
      EXPECT_NEAR(norm(&described_side.cameras[12]), held, 1e-12);  // Held by the manifold.
    } else {
      EXPECT_GT(std::abs(norm(&described_side.cameras[12]) - held), 1e-6);
    }
  }
}

class StopAt : public ceres::IterationCallback {
 public:
  explicit StopAt(int iteration) : iteration_(iteration) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& summary) override {
    return summary.iteration >= iteration_ ? ceres::SOLVER_TERMINATE_SUCCESSFULLY
                                           : ceres::SOLVER_CONTINUE;
  }

 private:
  int iteration_;
};

TEST(SchurMinimizerTest, ACallbackEndsTheSolve) {
  SmallProblem<6> problem(Huber);
  ceres::Solver::Options options = problem.DenseSchur();
  StopAt stop(2);
  options.callbacks.push_back(&stop);
  ceres::Solver::Summary summary;
  std::string why_not;
  ASSERT_TRUE(SchurMinimize(options, problem.PointBlocks(), nullptr, SchurMinimizerLimits(),
                            &problem.problem, &summary, &why_not));
  EXPECT_EQ(summary.termination_type, ceres::USER_SUCCESS);
  EXPECT_EQ(summary.iterations.size(), 3u);
  EXPECT_LT(summary.final_cost, summary.initial_cost);
  double cost = 0.0;
  problem.problem.Evaluate(ceres::Problem::EvaluateOptions(), &cost, nullptr, nullptr, nullptr);
  EXPECT_NEAR(cost, summary.final_cost, 1e-9 * cost);  // The blocks hold the point reached.
}

TEST(SchurMinimizerTest, IterationLimitIsNoConvergence) {
  SmallProblem<6> problem(NoLoss);
  ceres::Solver::Options options = problem.DenseSchur();
  options.max_num_iterations = 1;
  ceres::Solver::Summary summary;
  std::string why_not;
  ASSERT_TRUE(SchurMinimize(options, problem.PointBlocks(), nullptr, SchurMinimizerLimits(),
                            &problem.problem, &summary, &why_not));
  EXPECT_EQ(summary.termination_type, ceres::NO_CONVERGENCE);
  EXPECT_EQ(summary.iterations.size(), 2u);
}

// A prior on a 7-value block.
struct Prior {
  template <typename T>
  bool operator()(const T* x, T* r) const {
    r[0] = x[0];
    r[1] = x[6];
    return true;
  }
};

TEST(SchurMinimizerTest, RefusesWhatItDoesNotHandleAndChangesNothing) {
  auto refuses = [](SmallProblem<6>* p, const ceres::Solver::Options& options,
                    const SchurMinimizerLimits& limits, const std::string& reason) {
    const std::vector<double> points = p->points, cameras = p->cameras;
    ceres::Solver::Summary summary;
    std::string why_not;
    EXPECT_FALSE(
        SchurMinimize(options, p->PointBlocks(), nullptr, limits, &p->problem, &summary, &why_not));
    EXPECT_NE(why_not.find(reason), std::string::npos) << why_not;
    EXPECT_EQ(p->points, points);
    EXPECT_EQ(p->cameras, cameras);
  };
  SmallProblem<6> problem(NoLoss);
  ceres::Solver::Options options = problem.DenseSchur();
  options.trust_region_strategy_type = ceres::DOGLEG;
  refuses(&problem, options, SchurMinimizerLimits(), "Levenberg-Marquardt");
  options = problem.DenseSchur();
  options.use_nonmonotonic_steps = true;
  refuses(&problem, options, SchurMinimizerLimits(), "non-monotonic");
  refuses(&problem, problem.DenseSchur(ceres::ITERATIVE_SCHUR), SchurMinimizerLimits(),
          "not ITERATIVE_SCHUR");
  options = problem.DenseSchur(ceres::SPARSE_SCHUR);
  options.sparse_linear_algebra_library_type = ceres::EIGEN_SPARSE;
  refuses(&problem, options, SchurMinimizerLimits(), "SuiteSparse only");
  SchurMinimizerLimits small;
  small.max_dimension = 30;  // 7 cameras of 6.
  refuses(&problem, problem.DenseSchur(), small, "42 rows");
  {  // The dense limit only: the sparse system has none.
    SmallProblem<6> sparse(NoLoss);
    ceres::Solver::Summary summary;
    std::string why_not;
    EXPECT_TRUE(SchurMinimize(sparse.DenseSchur(ceres::SPARSE_SCHUR), sparse.PointBlocks(), nullptr,
                              small, &sparse.problem, &summary, &why_not))
        << why_not;
  }
  problem.problem.SetParameterLowerBound(&problem.cameras[6], 3, -10.0);
  refuses(&problem, problem.DenseSchur(), SchurMinimizerLimits(), "bounds");

  // A camera block of another size.
  SmallProblem<6> other(NoLoss);
  double odd[7] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0};
  other.problem.AddParameterBlock(odd, 7);
  auto* cost =
      new ceres::AutoDiffCostFunction<Reprojection<6>, 2, 3, 6>(new Reprojection<6>{0.0, 0.0});
  other.problem.AddResidualBlock(cost, nullptr, &other.points[0], &other.cameras[6]);
  other.problem.AddResidualBlock(new ceres::AutoDiffCostFunction<Prior, 2, 7>(new Prior), nullptr,
                                 odd);
  ceres::Solver::Options other_options = other.DenseSchur();
  other_options.linear_solver_ordering->AddElementToGroup(odd, 1);
  refuses(&other, other_options, SchurMinimizerLimits(), "different sizes");
}

// A SchurProblem is not checked by Ceres: the minimiser refuses a camera block that two costs
// give different sizes, and changes nothing.
TEST(SchurMinimizerTest, RefusesASchurProblemWhoseCostsDisagreeOnABlocksSize) {
  SmallProblem<6> problem(NoLoss);
  SchurProblem described;
  std::string why_not;
  ASSERT_TRUE(described.Read(problem.problem, &why_not)) << why_not;
  const ceres::AutoDiffCostFunction<Prior, 2, 7> prior(new Prior);
  described.AddResidualBlock(&prior, nullptr, {&problem.cameras[6]});  // A 6-value camera.
  const std::vector<double> cameras = problem.cameras;
  ceres::Solver::Summary summary;
  EXPECT_FALSE(SchurMinimize(problem.DenseSchur(), problem.PointBlocks(), nullptr,
                             SchurMinimizerLimits(), described, &summary, &why_not));
  EXPECT_NE(why_not.find("different sizes"), std::string::npos) << why_not;
  EXPECT_EQ(problem.cameras, cameras);
}

// Through rba::Adjust: the Schur minimiser gives Ceres' solution on synthetic scenes, in
// both frames, with the scale anchor's manifold, the pose cache, cheirality and the outlier
// round, and returns a noise-free scene to its ground truth.
struct AdjustCase {
  SyntheticTrajectory trajectory;
  const char* name;
};

class SchurAdjustTest : public ::testing::TestWithParam<AdjustCase> {};

TEST_P(SchurAdjustTest, MatchesCeresAndReturnsToGroundTruth) {
  for (double noise : {0.0, 0.5}) {
    SyntheticSceneOptions scene_options;
    scene_options.trajectory = GetParam().trajectory;
    scene_options.num_keyframes = 20;
    scene_options.pixel_noise = noise;
    scene_options.outlier_fraction = noise > 0.0 ? 0.02 : 0.0;
    scene_options.seed = 11;
    SyntheticScene scene;
    std::string error;
    ASSERT_TRUE(GenerateSyntheticScene(scene_options, &scene, &error)) << error;
    for (bool relative : {true, false}) {
      Map start = relative ? scene.map : ToGlobalFrame(scene.map);
      PerturbMap(0.01, 0.02, 0.05, 17, &start);
      BundleAdjusterOptions options;
      options.solver.max_num_iterations = 100;
      options.solver.function_tolerance = 1e-12;
      options.solver.parameter_tolerance = 1e-12;
      options.outlier_sigma = noise > 0.0 ? 3.0 : 0.0;
      Map by_ceres = start, by_schur = start;
      AdjustmentSummary a, b;
      options.minimizer = MinimizerType::kCeres;
      ASSERT_TRUE(Adjust(options, ProblemSelection(), &by_ceres, &a, &error)) << error;
      options.minimizer = MinimizerType::kSchur;
      ASSERT_TRUE(Adjust(options, ProblemSelection(), &by_schur, &b, &error)) << error;
      const std::string label = std::string(GetParam().name) +
                                (relative ? " relative" : " global") + " noise " +
                                std::to_string(noise);
      EXPECT_EQ(a.minimizer, MinimizerType::kCeres);
      EXPECT_EQ(b.minimizer, MinimizerType::kSchur) << label;
      EXPECT_EQ(a.outliers, b.outliers) << label;
      // Both stop on tolerances (or the iteration limit on the slow loop), from steps that
      // differ in rounding: the same minimum to about 1e-7. One stopped at the limit is short
      // of the minimum along flat directions, where the two iterates differ a little more.
      const bool converged = a.converged && b.converged;
      EXPECT_NEAR(a.final_cost, b.final_cost, 1e-6 * a.final_cost + 1e-12) << label;
      for (KeyframeId k = 0; k < start.num_keyframes(); ++k) {
        const Eigen::Vector3d pa = by_ceres.T_root_keyframe(k).t;
        const Eigen::Vector3d pb = by_schur.T_root_keyframe(k).t;
        EXPECT_LT((pa - pb).norm(), converged ? 1e-4 : 1e-3) << label << " keyframe " << k;
        if (noise == 0.0) {
          EXPECT_LT((pb - scene.T_world_keyframe[k].t).norm(), 1e-6) << label << " keyframe " << k;
        }
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Trajectories, SchurAdjustTest,
                         ::testing::Values(AdjustCase{SyntheticTrajectory::kExplore, "explore"},
                                           AdjustCase{SyntheticTrajectory::kLoop, "loop"},
                                           AdjustCase{SyntheticTrajectory::kTurn90, "turn90"}),
                         [](const auto& info) { return std::string(info.param.name); });

// A real BAL problem (intrinsics per camera: 9-value blocks), both frames, with the example's
// tolerances: the same cost as Ceres' DENSE_SCHUR.
TEST(SchurAdjustTest, LadybugSubsetMatchesCeres) {
  const std::string path =
      test::DataPath("bal/shrunk/bal-ladybug-problem-49-7776-pre-shrink-1800.txt");
  RBA_REQUIRE_DATA_FILE(path);
  BalScene bal;
  std::string error;
  ASSERT_TRUE(ReadBal(path, &bal, &error)) << error;
  for (bool relative : {true, false}) {
    const Map start = relative ? ToRelativeFrame(bal.map) : ToGlobalFrame(bal.map);
    BundleAdjusterOptions options;
    options.optimize_intrinsics = true;
    options.loss = LossType::kNone;
    options.reject_behind_camera = false;
    options.solver.max_num_iterations = 50;
    options.solver.function_tolerance = 1e-16;
    options.solver.gradient_tolerance = 1e-16;
    Map by_ceres = start, by_schur = start;
    AdjustmentSummary a, b;
    options.minimizer = MinimizerType::kCeres;
    ASSERT_TRUE(Adjust(options, ProblemSelection(), &by_ceres, &a, &error)) << error;
    options.minimizer = MinimizerType::kSchur;
    ASSERT_TRUE(Adjust(options, ProblemSelection(), &by_schur, &b, &error)) << error;
    EXPECT_EQ(b.minimizer, MinimizerType::kSchur);
    EXPECT_EQ(a.ceres.linear_solver_type_used, ceres::DENSE_SCHUR);
    EXPECT_NEAR(a.final_cost, b.final_cost, 1e-6 * a.final_cost)
        << (relative ? "relative" : "global");
    EXPECT_NEAR(b.final_cost, 3001.359, 0.01);
    // On two threads (10,863 residuals: two parts), the same minimum.
    Map by_two = start;
    AdjustmentSummary c;
    options.solver.num_threads = 2;
    ASSERT_TRUE(Adjust(options, ProblemSelection(), &by_two, &c, &error)) << error;
    options.solver.num_threads = 1;
    EXPECT_EQ(c.ceres.num_threads_used, 2);
    EXPECT_NEAR(c.final_cost, b.final_cost, 1e-6 * b.final_cost);
  }
}

}  // namespace
}  // namespace rba
