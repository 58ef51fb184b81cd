// The linear solver of a bundle adjustment, chosen from the problem: the size and sparsity of
// its reduced camera system S (the Schur complement of the landmarks, one block row per camera
// block that is optimised). A small S is factored densely (DENSE_SCHUR), a larger sparse one by
// sparse Cholesky (SPARSE_SCHUR), and one of thousands of cameras, whose Cholesky factor fills
// in, by conjugate gradients preconditioned with S's block diagonal (ITERATIVE_SCHUR with
// SCHUR_JACOBI). The thresholds are measured (BENCHMARKS.md, "The automatic linear solver").
#ifndef RBA_LINEAR_SOLVER_CHOICE_H_
#define RBA_LINEAR_SOLVER_CHOICE_H_

#include <ceres/problem.h>
#include <ceres/solver.h>

#include <cstdint>
#include <vector>

#include "rba/schur_minimizer.h"

namespace rba {

// The shape of a reduced camera system.
struct ReducedCameraSystem {
  int num_cameras = 0;             // Camera (non-eliminated) blocks that are optimised.
  int dimension = 0;               // Rows of S: the sum of their tangent sizes.
  int64_t num_nonzero_blocks = 0;  // Nonzero blocks of S's upper triangle, diagonal included.

  // num_nonzero_blocks over the upper triangle's n (n + 1) / 2 blocks; 0 without cameras.
  double Fill() const;
};

// Schur solvers only.
struct LinearSolverChoice {
  ceres::LinearSolverType type = ceres::SPARSE_SCHUR;
  ceres::PreconditionerType preconditioner = ceres::JACOBI;  // Used by ITERATIVE_SCHUR only.
};

// Dense up to this dimension of S whatever its fill, and up to kDenseMaxFilledDimension when at
// least kDenseMinFill of S is nonzero; iterative from kIterativeMinCameras camera blocks.
inline constexpr int kDenseMaxDimension = 1000;
inline constexpr int kDenseMaxFilledDimension = 2000;
inline constexpr double kDenseMinFill = 0.5;
inline constexpr int kIterativeMinCameras = 2000;

LinearSolverChoice ChooseLinearSolver(const ReducedCameraSystem& system);

// The shape of S when landmark_blocks are eliminated. camera_blocks are the problem's other
// parameter blocks; constant ones (of either kind) are left out, as Ceres leaves them out. Every
// block listed must be in the problem.
ReducedCameraSystem MeasureReducedCameraSystem(const ceres::Problem& problem,
                                               const std::vector<double*>& landmark_blocks,
                                               const std::vector<double*>& camera_blocks);

// The choice for a problem held as a SchurProblem (rba/schur_minimizer.h), as
// FinalizeSolverOptions makes it: camera_blocks are its non-constant camera blocks, each once,
// `dimension` their tangent sizes' sum (the caller knows them); S's fill is measured only where
// it decides.
LinearSolverChoice ChooseLinearSolver(const SchurProblem& problem,
                                      const std::vector<double*>& landmark_blocks,
                                      const std::vector<double*>& camera_blocks, int dimension);
// For a Schur solver without an ordering, the ordering that eliminates landmark_blocks (group
// 0) before camera_blocks (group 1); other options as they are.
void SetSchurOrdering(const std::vector<double*>& landmark_blocks,
                      const std::vector<double*>& camera_blocks, ceres::Solver::Options* options);
// The solver options for a problem whose landmark blocks are eliminated first: with
// `automatic`, the linear solver and preconditioner from ChooseLinearSolver (options' own are
// replaced); otherwise options' as given. For a Schur solver without an ordering, the ordering
// that eliminates landmark_blocks (group 0) before camera_blocks (group 1).
void FinalizeSolverOptions(const ceres::Problem& problem,
                           const std::vector<double*>& landmark_blocks,
                           const std::vector<double*>& camera_blocks, bool automatic,
                           ceres::Solver::Options* options);

}  // namespace rba

#endif  // RBA_LINEAR_SOLVER_CHOICE_H_
