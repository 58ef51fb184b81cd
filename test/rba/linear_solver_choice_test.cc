#include "rba/linear_solver_choice.h"

#include <ceres/ceres.h>
#include <gtest/gtest.h>

#include <memory>
#include <string>
#include <vector>

#include "rba/bundle_adjuster.h"
#include "rba/synthetic_scene.h"

namespace rba {
namespace {

ReducedCameraSystem System(int num_cameras, int block_size, double fill) {
  ReducedCameraSystem system;
  system.num_cameras = num_cameras;
  system.dimension = num_cameras * block_size;
  const double n = num_cameras;
  system.num_nonzero_blocks = static_cast<int64_t>(fill * n * (n + 1.0) / 2.0);
  return system;
}

TEST(LinearSolverChoiceTest, FillIsTheUpperTriangleFraction) {
  EXPECT_EQ(ReducedCameraSystem().Fill(), 0.0);
  ReducedCameraSystem system;
  system.num_cameras = 4;
  system.num_nonzero_blocks = 5;  // Of 10.
  EXPECT_DOUBLE_EQ(system.Fill(), 0.5);
}

TEST(LinearSolverChoiceTest, SmallSystemsAreDense) {
  // Ladybug-49: 49 cameras of 9 (twist and f, k1, k2), whatever the fill.
  EXPECT_EQ(ChooseLinearSolver(System(49, 9, 0.02)).type, ceres::DENSE_SCHUR);
  EXPECT_EQ(ChooseLinearSolver(System(1, 6, 1.0)).type, ceres::DENSE_SCHUR);
  // The last dimension that is dense whatever its fill, and the first that is not.
  EXPECT_EQ(ChooseLinearSolver(System(kDenseMaxDimension / 6, 6, 0.01)).type, ceres::DENSE_SCHUR);
  ReducedCameraSystem above = System(kDenseMaxDimension / 6, 6, 0.01);
  above.dimension = kDenseMaxDimension + 1;
  EXPECT_EQ(ChooseLinearSolver(above).type, ceres::SPARSE_SCHUR);
}

TEST(LinearSolverChoiceTest, FilledMidSizeSystemsAreDenseAndSparseOnesSparse) {
  const int cameras = kDenseMaxFilledDimension / 9;  // Between the two dense limits.
  ASSERT_GT(cameras * 9, kDenseMaxDimension);
  EXPECT_EQ(ChooseLinearSolver(System(cameras, 9, kDenseMinFill + 0.01)).type, ceres::DENSE_SCHUR);
  EXPECT_EQ(ChooseLinearSolver(System(cameras, 9, kDenseMinFill - 0.01)).type, ceres::SPARSE_SCHUR);
  // Above the filled limit, sparse whatever the fill.
  EXPECT_EQ(ChooseLinearSolver(System(kDenseMaxFilledDimension / 6 + 1, 6, 1.0)).type,
            ceres::SPARSE_SCHUR);
}

TEST(LinearSolverChoiceTest, ThousandsOfCamerasAreIterativeWithSchurJacobi) {
  const LinearSolverChoice below = ChooseLinearSolver(System(kIterativeMinCameras - 1, 6, 0.01));
  EXPECT_EQ(below.type, ceres::SPARSE_SCHUR);
  const LinearSolverChoice at = ChooseLinearSolver(System(kIterativeMinCameras, 6, 0.01));
  EXPECT_EQ(at.type, ceres::ITERATIVE_SCHUR);
  EXPECT_EQ(at.preconditioner, ceres::SCHUR_JACOBI);
  EXPECT_EQ(ChooseLinearSolver(System(10000, 9, 0.001)).type, ceres::ITERATIVE_SCHUR);
}

// A residual of any block sizes whose value is zero: only the problem's structure matters.
class ZeroCost final : public ceres::CostFunction {
 public:
  explicit ZeroCost(std::vector<int32_t> sizes) {
    set_num_residuals(2);
    *mutable_parameter_block_sizes() = std::move(sizes);
  }
  bool Evaluate(double const* const*, double* residuals, double** jacobians) const override {
    residuals[0] = residuals[1] = 0.0;
    if (jacobians == nullptr) return true;
    for (size_t b = 0; b < parameter_block_sizes().size(); ++b) {
      if (jacobians[b] != nullptr) std::fill_n(jacobians[b], 2 * parameter_block_sizes()[b], 0.0);
    }
    return true;
  }
};

// Cameras 0-3 (size 6; 3 held constant; 2 on a 4-dimensional subset manifold), landmarks 0-3
// (size 3; 3 held constant).
class MeasureTest : public ::testing::Test {
 protected:
  MeasureTest() : cameras_(4, std::vector<double>(6, 0.0)), landmarks_(4, std::vector<double>(3)) {
    for (auto& c : cameras_) camera_blocks_.push_back(c.data());
    for (auto& l : landmarks_) landmark_blocks_.push_back(l.data());
  }
  void Add(int landmark, std::vector<int> cameras) {
    std::vector<double*> blocks = {landmark_blocks_[landmark]};
    std::vector<int32_t> sizes = {3};
    for (int c : cameras) {
      blocks.push_back(camera_blocks_[c]);
      sizes.push_back(6);
    }
    problem_.AddResidualBlock(new ZeroCost(sizes), nullptr, blocks);
  }
  void Hold() {
    problem_.SetParameterBlockConstant(camera_blocks_[3]);
    problem_.SetParameterBlockConstant(landmark_blocks_[3]);
    problem_.SetManifold(camera_blocks_[2], new ceres::SubsetManifold(6, {0, 1}));
  }

  std::vector<std::vector<double>> cameras_, landmarks_;
  std::vector<double*> camera_blocks_, landmark_blocks_;
  ceres::Problem problem_;
};

TEST_F(MeasureTest, CamerasThatShareALandmarkOrAResidualAreCoupled) {
  Add(0, {0});
  Add(0, {1});  // Landmark 0 couples cameras 0 and 1.
  Add(1, {1});
  Add(1, {2});
  Add(1, {1, 2});  // A chain of two links: the same pair again.
  Add(0, {3});     // Camera 3 is held: no block row.
  Add(3, {0, 2});  // Landmark 3 is held: the residual's own cameras are coupled.
  Add(3, {1});     // Nothing new.
  Add(2, {0});     // A landmark seen once: only the diagonal.
  Hold();
  const ReducedCameraSystem system =
      MeasureReducedCameraSystem(problem_, landmark_blocks_, camera_blocks_);
  EXPECT_EQ(system.num_cameras, 3);
  EXPECT_EQ(system.dimension, 6 + 6 + 4);
  // Diagonal 3, and (0,1), (1,2), (0,2).
  EXPECT_EQ(system.num_nonzero_blocks, 6);
  EXPECT_DOUBLE_EQ(system.Fill(), 1.0);
}

TEST_F(MeasureTest, UncoupledCamerasHaveOnlyTheirDiagonal) {
  Add(0, {0});
  Add(1, {1});
  Add(2, {2});
  Add(3, {0, 1});  // Camera 3 idle; landmark 3 held, but (0, 1) is coupled by the residual.
  problem_.AddParameterBlock(camera_blocks_[3], 6);
  Hold();
  const ReducedCameraSystem system =
      MeasureReducedCameraSystem(problem_, landmark_blocks_, camera_blocks_);
  EXPECT_EQ(system.num_cameras, 3);
  EXPECT_EQ(system.num_nonzero_blocks, 4);
  EXPECT_DOUBLE_EQ(system.Fill(), 4.0 / 6.0);
}

TEST_F(MeasureTest, FinalizeOrdersLandmarksFirstForSchurAndKeepsExplicitChoices) {
  Add(0, {0, 1});
  Add(1, {1, 2});
  Add(2, {2, 3});
  Add(3, {3, 0});
  ceres::Solver::Options automatic;
  automatic.linear_solver_type = ceres::CGNR;
  automatic.preconditioner_type = ceres::IDENTITY;
  FinalizeSolverOptions(problem_, landmark_blocks_, camera_blocks_, true, &automatic);
  EXPECT_EQ(automatic.linear_solver_type, ceres::DENSE_SCHUR);
  EXPECT_EQ(automatic.preconditioner_type, ceres::JACOBI);
  ASSERT_TRUE(automatic.linear_solver_ordering);
  EXPECT_EQ(automatic.linear_solver_ordering->NumGroups(), 2);
  for (double* l : landmark_blocks_) EXPECT_EQ(automatic.linear_solver_ordering->GroupId(l), 0);
  for (double* c : camera_blocks_) EXPECT_EQ(automatic.linear_solver_ordering->GroupId(c), 1);

  ceres::Solver::Options sparse;
  sparse.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  FinalizeSolverOptions(problem_, landmark_blocks_, camera_blocks_, false, &sparse);
  EXPECT_EQ(sparse.linear_solver_type, ceres::SPARSE_NORMAL_CHOLESKY);
  EXPECT_FALSE(sparse.linear_solver_ordering);  // Not a Schur solver: the problem's order.

  ceres::Solver::Options iterative;
  iterative.linear_solver_type = ceres::ITERATIVE_SCHUR;
  iterative.preconditioner_type = ceres::SCHUR_JACOBI;
  auto given = std::make_shared<ceres::ParameterBlockOrdering>();
  for (double* c : camera_blocks_) given->AddElementToGroup(c, 1);
  for (double* l : landmark_blocks_) given->AddElementToGroup(l, 0);
  iterative.linear_solver_ordering = given;
  FinalizeSolverOptions(problem_, landmark_blocks_, camera_blocks_, false, &iterative);
  EXPECT_EQ(iterative.linear_solver_type, ceres::ITERATIVE_SCHUR);
  EXPECT_EQ(iterative.preconditioner_type, ceres::SCHUR_JACOBI);
  EXPECT_EQ(iterative.linear_solver_ordering, given);
}

// Between the two dense limits the choice reads S's fill: for a SchurProblem as for the
// ceres::Problem it describes. 200 cameras of 6 (1,200 rows), each landmark seen by two
// neighbours (sparse), or one landmark seen by all (filled) unless it is held.
TEST(LinearSolverChoiceTest, ASchurProblemIsChosenForAsItsCeresProblem) {
  struct Case {
    bool filled, held;
    ceres::LinearSolverType expected;
  };
  for (const Case& c :
       {Case{false, false, ceres::SPARSE_SCHUR}, Case{true, false, ceres::DENSE_SCHUR},
        Case{true, true, ceres::SPARSE_SCHUR}}) {
    const int n = 200;
    std::vector<std::vector<double>> cameras(n, std::vector<double>(6, 0.0));
    std::vector<std::vector<double>> landmarks(n, std::vector<double>(3, 0.0));
    std::vector<double*> camera_blocks, landmark_blocks;
    for (auto& camera : cameras) camera_blocks.push_back(camera.data());
    for (auto& landmark : landmarks) landmark_blocks.push_back(landmark.data());
    ceres::Problem::Options problem_options;
    problem_options.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    ceres::Problem problem(problem_options);
    SchurProblem described;
    std::vector<std::unique_ptr<ZeroCost>> costs;
    auto add = [&](int landmark, int camera) {
      costs.push_back(std::make_unique<ZeroCost>(std::vector<int32_t>{3, 6}));
      const std::vector<double*> blocks = {landmark_blocks[landmark], camera_blocks[camera]};
      problem.AddResidualBlock(costs.back().get(), nullptr, blocks);
      described.AddResidualBlock(costs.back().get(), nullptr, blocks);
    };
    for (int k = 0; k < n; ++k) {
      add(k, k);
      add(k, (k + 1) % n);
      if (c.filled) add(0, k);
    }
    if (c.held) {
      problem.SetParameterBlockConstant(landmark_blocks[0]);
      described.constant_blocks.push_back(landmark_blocks[0]);
    }
    ceres::Solver::Options options;
    FinalizeSolverOptions(problem, landmark_blocks, camera_blocks, true, &options);
    EXPECT_EQ(options.linear_solver_type, c.expected);
    EXPECT_EQ(ChooseLinearSolver(described, landmark_blocks, camera_blocks, 6 * n).type,
              c.expected);
  }
}

// Through Adjust: the automatic choice for a small scene is dense, an explicit one is exact, and
// both reach the same cost.
TEST(LinearSolverChoiceAdjustTest, AdjustUsesTheChoiceOrTheGivenSolver) {
  SyntheticSceneOptions scene_options;
  scene_options.num_keyframes = 12;
  scene_options.seed = 4;
  SyntheticScene scene;
  std::string error;
  ASSERT_TRUE(GenerateSyntheticScene(scene_options, &scene, &error)) << error;
  PerturbMap(0.01, 0.02, 0.05, 9, &scene.map);

  BundleAdjusterOptions automatic;
  ASSERT_TRUE(automatic.automatic_linear_solver);  // The default.
  Map a = scene.map;
  AdjustmentSummary summary_a;
  ASSERT_TRUE(Adjust(automatic, ProblemSelection(), &a, &summary_a, &error)) << error;
  EXPECT_EQ(summary_a.ceres.linear_solver_type_used, ceres::DENSE_SCHUR);

  for (ceres::LinearSolverType type :
       {ceres::SPARSE_SCHUR, ceres::ITERATIVE_SCHUR, ceres::SPARSE_NORMAL_CHOLESKY}) {
    BundleAdjusterOptions given;
    given.automatic_linear_solver = false;
    given.solver.linear_solver_type = type;
    given.solver.preconditioner_type = ceres::SCHUR_JACOBI;
    Map b = scene.map;
    AdjustmentSummary summary_b;
    ASSERT_TRUE(Adjust(given, ProblemSelection(), &b, &summary_b, &error)) << error;
    EXPECT_EQ(summary_b.ceres.linear_solver_type_used, type);
    EXPECT_NEAR(summary_b.final_cost, summary_a.final_cost, 1e-3 * summary_a.final_cost)
        << ceres::LinearSolverTypeToString(type);
  }
}

// Every keyframe held: S is empty (dense, of dimension 0) and only the landmarks move; every
// landmark held: nothing to eliminate, and Ceres replaces the Schur solver by its own choice.
TEST(LinearSolverChoiceAdjustTest, AllCamerasOrAllLandmarksHeldStillSolve) {
  SyntheticSceneOptions scene_options;
  scene_options.num_keyframes = 6;
  scene_options.seed = 8;
  SyntheticScene scene;
  std::string error;
  ASSERT_TRUE(GenerateSyntheticScene(scene_options, &scene, &error)) << error;
  PerturbMap(0.0, 0.0, 0.05, 3, &scene.map);
  const BundleAdjusterOptions options;

  ProblemSelection cameras_held;
  for (KeyframeId k = 0; k < scene.map.num_keyframes(); ++k) {
    cameras_held.constant_keyframes.push_back(k);
  }
  Map a = scene.map;
  AdjustmentSummary summary;
  ASSERT_TRUE(Adjust(options, cameras_held, &a, &summary, &error)) << error;
  EXPECT_LT(summary.final_cost, summary.initial_cost);
  EXPECT_EQ(summary.num_keyframes, 0);

  ProblemSelection landmarks_held;
  for (LandmarkId i = 0; i < scene.map.num_landmarks(); ++i) {
    landmarks_held.constant_landmarks.push_back(i);
  }
  Map b = scene.map;
  ASSERT_TRUE(Adjust(options, landmarks_held, &b, &summary, &error)) << error;
  EXPECT_LE(summary.final_cost, summary.initial_cost);
  EXPECT_EQ(summary.num_landmarks, 0);
}

}  // namespace
}  // namespace rba
