#include "rba/linear_solver_choice.h"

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

  // The cameras coupled through each eliminated landmark; a residual without one couples its
  // own cameras directly.
  std::vector<std::vector<int>> group_cameras(landmark_index.size());
  std::vector<ceres::ResidualBlockId> residuals;
  problem.GetResidualBlocks(&residuals);
  std::vector<double*> blocks;
  std::vector<int> cameras;
  for (ceres::ResidualBlockId residual : residuals) {
    problem.GetParameterBlocksForResidualBlock(residual, &blocks);
    int group = -1;
    cameras.clear();
    for (const double* block : blocks) {
      const auto landmark = landmark_index.find(block);
      if (landmark != landmark_index.end()) group = landmark->second;
      const auto camera = camera_index.find(block);
      if (camera != camera_index.end()) cameras.push_back(camera->second);
    }
    if (cameras.empty()) continue;
    if (group < 0) {
      group = static_cast<int>(group_cameras.size());
      group_cameras.emplace_back();
    }
    std::vector<int>& members = group_cameras[group];
    members.insert(members.end(), cameras.begin(), cameras.end());
  }

  // S's block (a, b) is nonzero when a and b share a group: count each camera's neighbours
  // b >= a once, through every group it is in.
  std::vector<std::vector<int>> camera_groups(system.num_cameras);
  for (size_t g = 0; g < group_cameras.size(); ++g) {
    std::vector<int>& members = group_cameras[g];
    std::sort(members.begin(), members.end());
    members.erase(std::unique(members.begin(), members.end()), members.end());
    for (int a : members) camera_groups[a].push_back(static_cast<int>(g));
  }
  std::vector<int> seen_by(system.num_cameras, -1);
  for (int a = 0; a < system.num_cameras; ++a) {
    seen_by[a] = a;
    ++system.num_nonzero_blocks;  // The diagonal block (Levenberg-Marquardt damps it).
    for (int g : camera_groups[a]) {
      for (int b : group_cameras[g]) {
        if (b > a && seen_by[b] != a) {
          seen_by[b] = a;
          ++system.num_nonzero_blocks;
        }
      }
    }
  }
  return system;
}

void FinalizeSolverOptions(const ceres::Problem& problem,
                           const std::vector<double*>& landmark_blocks,
                           const std::vector<double*>& camera_blocks, bool automatic,
                           ceres::Solver::Options* options) {
  CHECK(options != nullptr);
  if (automatic) {
    // The fill decides only between kDenseMaxDimension and kDenseMaxFilledDimension (dense up
    // to the one whatever it is, never dense beyond the other): the pass over every residual
    // that measures it (most of this function's time: a local adjustment's few cameras, or
    // about 0.1 s of a 550,000-residual final adjustment) only there.
    std::unordered_map<const double*, int> camera_index;
    ReducedCameraSystem system = CountCameras(problem, camera_blocks, &camera_index);
    const bool measured =
        system.dimension > kDenseMaxDimension && system.dimension <= kDenseMaxFilledDimension;
    if (measured) system = MeasureReducedCameraSystem(problem, landmark_blocks, camera_blocks);
    const LinearSolverChoice choice = ChooseLinearSolver(system);
    VLOG(1) << "reduced camera system: " << system.num_cameras << " cameras, dimension "
            << system.dimension << ", fill "
            << (measured ? std::to_string(system.Fill()) : std::string("not needed")) << ": "
            << ceres::LinearSolverTypeToString(choice.type);
    options->linear_solver_type = choice.type;
    options->preconditioner_type = choice.preconditioner;
  }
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

}  // namespace rba
