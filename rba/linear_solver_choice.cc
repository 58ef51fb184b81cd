#include "rba/linear_solver_choice.h"

#include <ceres/cost_function.h>
#include <glog/logging.h>

#include <algorithm>
#include <memory>
#include <string>
#include <unordered_map>

namespace rba {

double ReducedCameraSystem::Fill() const {
  if (num_cameras == 0) return 0.0;
  const double n = num_cameras;
  return static_cast<double>(num_nonzero_blocks) / (n * (n + 1.0) / 2.0);
}

LinearSolverChoice ChooseLinearSolver(const ReducedCameraSystem& system) {
  LinearSolverChoice choice;
  if (system.dimension <= kDenseMaxDimension ||
      (system.dimension <= kDenseMaxFilledDimension && system.Fill() >= kDenseMinFill)) {
    choice.type = ceres::DENSE_SCHUR;
  } else if (system.num_cameras >= kIterativeMinCameras) {
    choice.type = ceres::ITERATIVE_SCHUR;
    choice.preconditioner = ceres::SCHUR_JACOBI;
  } else {
    choice.type = ceres::SPARSE_SCHUR;
  }
  return choice;
}

namespace {

// S's cameras and dimension: the non-constant camera blocks, each once, with their indices.
ReducedCameraSystem CountCameras(const ceres::Problem& problem,
                                 const std::vector<double*>& camera_blocks,
                                 std::unordered_map<const double*, int>* camera_index) {
  ReducedCameraSystem system;
  for (double* block : camera_blocks) {
    CHECK(problem.HasParameterBlock(block));
    if (problem.IsParameterBlockConstant(block)) continue;
    if (camera_index->emplace(block, system.num_cameras).second) {
      ++system.num_cameras;
      system.dimension += problem.ParameterBlockTangentSize(block);
    }
  }
  return system;
}

}  // namespace

namespace {

// S's nonzero blocks (upper triangle, diagonal included) for num_cameras cameras numbered by
// camera_index, the landmarks of landmark_index eliminated; for_each_residual(fn) calls
// fn(blocks, n) with each residual's n parameter blocks.
template <typename ForEachResidual>
int64_t CountNonzeroBlocks(int num_cameras,
                           const std::unordered_map<const double*, int>& camera_index,
                           const std::unordered_map<const double*, int>& landmark_index,
                           ForEachResidual&& for_each_residual) {
  // The cameras coupled through each eliminated landmark; a residual without one couples its
  // own cameras directly.
  std::vector<std::vector<int>> group_cameras(landmark_index.size());
  std::vector<int> cameras;
  for_each_residual([&](double* const* blocks, size_t n) {
    int group = -1;
    cameras.clear();
    for (size_t s = 0; s < n; ++s) {
      const auto landmark = landmark_index.find(blocks[s]);
      if (landmark != landmark_index.end()) group = landmark->second;
      const auto camera = camera_index.find(blocks[s]);
      if (camera != camera_index.end()) cameras.push_back(camera->second);
    }
    if (cameras.empty()) return;
    if (group < 0) {
      group = static_cast<int>(group_cameras.size());
      group_cameras.emplace_back();
    }
    std::vector<int>& members = group_cameras[group];
    members.insert(members.end(), cameras.begin(), cameras.end());
  });

  // S's block (a, b) is nonzero when a and b share a group: count each camera's neighbours
  // b >= a once, through every group it is in.
  std::vector<std::vector<int>> camera_groups(num_cameras);
  for (size_t g = 0; g < group_cameras.size(); ++g) {
    std::vector<int>& members = group_cameras[g];
    std::sort(members.begin(), members.end());
    members.erase(std::unique(members.begin(), members.end()), members.end());
    for (int a : members) camera_groups[a].push_back(static_cast<int>(g));
  }
  int64_t num_nonzero_blocks = 0;
  std::vector<int> seen_by(num_cameras, -1);
  for (int a = 0; a < num_cameras; ++a) {
    seen_by[a] = a;
    ++num_nonzero_blocks;  // The diagonal block (Levenberg-Marquardt damps it).
    for (int g : camera_groups[a]) {
      for (int b : group_cameras[g]) {
        if (b > a && seen_by[b] != a) {
          seen_by[b] = a;
          ++num_nonzero_blocks;
        }
      }
    }
  }
  return num_nonzero_blocks;
}

// The choice for S of `system` (its cameras and dimension counted), S's fill measured by
// `measure` only where it decides: between kDenseMaxDimension and kDenseMaxFilledDimension
// (dense up to the one whatever it is, never dense beyond the other), the pass over every
// residual that measures it being most of the choice's time (a local adjustment's few cameras,
// or about 0.1 s of a 550,000-residual final adjustment).
template <typename Measure>
LinearSolverChoice Choose(ReducedCameraSystem system, Measure&& measure) {
  const bool measured =
      system.dimension > kDenseMaxDimension && system.dimension <= kDenseMaxFilledDimension;
  if (measured) system.num_nonzero_blocks = measure();
  const LinearSolverChoice choice = ChooseLinearSolver(system);
  VLOG(1) << "reduced camera system: " << system.num_cameras << " cameras, dimension "
          << system.dimension << ", fill "
          << (measured ? std::to_string(system.Fill()) : std::string("not needed")) << ": "
          << ceres::LinearSolverTypeToString(choice.type);
  return choice;
}

}  // namespace

ReducedCameraSystem MeasureReducedCameraSystem(const ceres::Problem& problem,
                                               const std::vector<double*>& landmark_blocks,
                                               const std::vector<double*>& camera_blocks) {
  std::unordered_map<const double*, int> camera_index;
  ReducedCameraSystem system = CountCameras(problem, camera_blocks, &camera_index);
  std::unordered_map<const double*, int> landmark_index;
  for (double* block : landmark_blocks) {
    CHECK(problem.HasParameterBlock(block));
    if (problem.IsParameterBlockConstant(block)) continue;
    landmark_index.emplace(block, static_cast<int>(landmark_index.size()));
  }
  system.num_nonzero_blocks =
      CountNonzeroBlocks(system.num_cameras, camera_index, landmark_index, [&](auto&& fn) {
        std::vector<ceres::ResidualBlockId> residuals;
        problem.GetResidualBlocks(&residuals);
        std::vector<double*> blocks;
        for (ceres::ResidualBlockId residual : residuals) {
          problem.GetParameterBlocksForResidualBlock(residual, &blocks);
          fn(blocks.data(), blocks.size());
        }
      });
  return system;
}

LinearSolverChoice ChooseLinearSolver(const SchurProblem& problem,
                                      const std::vector<double*>& landmark_blocks,
                                      const std::vector<double*>& camera_blocks, int dimension) {
  ReducedCameraSystem system;
  system.num_cameras = static_cast<int>(camera_blocks.size());
  system.dimension = dimension;
  return Choose(system, [&] {
    std::unordered_map<const double*, int> camera_index, landmark_index;
    for (double* block : camera_blocks) {
      camera_index.emplace(block, static_cast<int>(camera_index.size()));
    }
    std::vector<const double*> constant = problem.constant_blocks;
    std::sort(constant.begin(), constant.end());
    for (double* block : landmark_blocks) {
      if (std::binary_search(constant.begin(), constant.end(), block)) continue;
      landmark_index.emplace(block, static_cast<int>(landmark_index.size()));
    }
    return CountNonzeroBlocks(system.num_cameras, camera_index, landmark_index, [&](auto&& fn) {
      for (const SchurProblem::ResidualBlock& residual : problem.residuals) {
        fn(problem.blocks.data() + residual.first_block,
           residual.cost->parameter_block_sizes().size());
      }
    });
  });
}

void SetSchurOrdering(const std::vector<double*>& landmark_blocks,
                      const std::vector<double*>& camera_blocks, ceres::Solver::Options* options) {
  const ceres::LinearSolverType type = options->linear_solver_type;
  const bool schur =
      type == ceres::SPARSE_SCHUR || type == ceres::DENSE_SCHUR || type == ceres::ITERATIVE_SCHUR;
  if (schur && !options->linear_solver_ordering) {
    auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
    for (double* block : landmark_blocks) ordering->AddElementToGroup(block, 0);
    for (double* block : camera_blocks) ordering->AddElementToGroup(block, 1);
    options->linear_solver_ordering = ordering;
  }
}

void FinalizeSolverOptions(const ceres::Problem& problem,
                           const std::vector<double*>& landmark_blocks,
                           const std::vector<double*>& camera_blocks, bool automatic,
                           ceres::Solver::Options* options) {
  CHECK(options != nullptr);
  if (automatic) {
    std::unordered_map<const double*, int> camera_index;
    const ReducedCameraSystem system = CountCameras(problem, camera_blocks, &camera_index);
    const LinearSolverChoice choice = Choose(system, [&] {
      return MeasureReducedCameraSystem(problem, landmark_blocks, camera_blocks).num_nonzero_blocks;
    });
    options->linear_solver_type = choice.type;
    options->preconditioner_type = choice.preconditioner;
  }
  SetSchurOrdering(landmark_blocks, camera_blocks, options);
}

}  // namespace rba
