// Levenberg-Marquardt for bundle adjustment on the reduced camera system, in place of
// ceres::Solve for the problems it fits: Ceres still holds the model (the ceres::Problem with
// its cost functions, losses, manifolds and constant blocks), and this minimiser replaces
// Ceres' TrustRegionMinimizer with DENSE_SCHUR or SPARSE_SCHUR. It runs the same algorithm (the
// same Levenberg-Marquardt radius updates, Jacobi scaling, damping clamps, step acceptance and
// termination tests, so the same iterations to within rounding), with bundle adjustment's
// structure written out instead of discovered: every residual has 2 rows, at most one landmark
// block of size 3 (eliminated) and any number of camera blocks of one size, 6 or 9. Per
// Jacobian it forms J^T J's landmark blocks, landmark-camera blocks and the camera-camera part
// of S once; a rejected step only redoes the elimination with its new damping. With
// DENSE_SCHUR the reduced system is a dense matrix factored by Eigen's Cholesky (up to
// SchurMinimizerLimits::max_dimension rows); with SPARSE_SCHUR (SuiteSparse only) it is stored
// block by block, only the blocks of camera pairs that share a landmark or a residual, and
// factored by CHOLMOD, as Ceres' SPARSE_SCHUR factors it (the pattern analysed once, at the
// start). With options.num_threads > 1 the
// loops over residuals and landmarks run in parts on that many threads (the factorisation of
// the reduced system stays on one); a thread count gives the same result every run, and
// another thread count the same to within rounding.
//
// Why: on these problems Ceres spends more time in its generic machinery (per residual block
// bookkeeping, per cell mutexes, block-sparse scaling) than in the arithmetic
// (BENCHMARKS.md, "The Schur minimiser").
#ifndef RBA_SCHUR_MINIMIZER_H_
#define RBA_SCHUR_MINIMIZER_H_

#include <ceres/evaluation_callback.h>
#include <ceres/problem.h>
#include <ceres/solver.h>

#include <string>
#include <utility>
#include <vector>

namespace rba {

struct SchurMinimizerLimits {
  // DENSE_SCHUR: rows of the reduced camera system (camera blocks x their size). SPARSE_SCHUR
  // has no limit: its storage grows with S's nonzero blocks.
  int max_dimension = 2000;
  // Threads: one per this many residual blocks, at most options.num_threads (on smaller
  // problems waking a thread costs more than the part it would take).
  int min_residuals_per_thread = 4000;
};

// A bundle adjustment problem as the minimiser reads it, without a ceres::Problem, for a
// caller that holds its costs, losses and parameter blocks itself (rba::PreparedAdjustment):
// building a ceres::Problem only for the minimiser to read back, and destroying it, cost about
// a third of a local adjustment's time (BENCHMARKS.md, "Local adjustments without a
// ceres::Problem"). Residual blocks are evaluated in their order here. A parameter block is a
// plain vector of the size its costs give it (every cost the same; the minimiser refuses a
// landmark or camera block given two sizes), without bounds, unless it is listed as constant
// or given a manifold; nothing here is owned.
struct SchurProblem {
  struct ResidualBlock {
    const ceres::CostFunction* cost = nullptr;
    const ceres::LossFunction* loss = nullptr;  // Null: the squared loss.
    int first_block = 0;  // Its parameter blocks, in the cost's order, from blocks[first_block].
  };
  std::vector<ResidualBlock> residuals;
  std::vector<double*> blocks;
  std::vector<const double*> constant_blocks;  // Any order.
  std::vector<std::pair<const double*, const ceres::Manifold*>> manifolds;

  void AddResidualBlock(const ceres::CostFunction* cost, const ceres::LossFunction* loss,
                        const std::vector<double*>& parameter_blocks);
  // The same problem read from `problem` (its residual blocks in its order); false, with the
  // reason, if a parameter block has bounds.
  bool Read(const ceres::Problem& problem, std::string* why_not);
};

// Minimises `problem` with the options that apply to Levenberg-Marquardt (max_num_iterations,
// max_solver_time_in_seconds, the three tolerances, the trust region radii, min_lm_diagonal,
// max_lm_diagonal, min_relative_decrease, jacobi_scaling, max_num_consecutive_invalid_steps,
// callbacks), eliminating `landmark_blocks`. The parameter blocks hold the result, and
// *summary is filled as ceres::Solve fills it (termination, costs, iterations, timings).
// `callback`, if not null, is the problem's evaluation callback (Ceres gives no access to it):
// it is told of each evaluation point, as Ceres tells it.
//
// Returns false, with the reason in *why_not and nothing changed, when the problem or the
// options are outside what it handles (another minimiser or strategy, inner iterations,
// non-monotonic steps, a linear solver other than DENSE_SCHUR or SPARSE_SCHUR with SuiteSparse,
// bounds, residuals other than 2-vectors, a residual with two landmark blocks, camera blocks of
// different sizes or of a size other than 6 or 9, a dense reduced system beyond `limits`):
// solve those with ceres::Solve.
bool SchurMinimize(const ceres::Solver::Options& options,
                   const std::vector<double*>& landmark_blocks, ceres::EvaluationCallback* callback,
                   const SchurMinimizerLimits& limits, ceres::Problem* problem,
                   ceres::Solver::Summary* summary, std::string* why_not);
// The same for a problem held as a SchurProblem (the same iterations, bit for bit, as for
// the ceres::Problem it describes).
bool SchurMinimize(const ceres::Solver::Options& options,
                   const std::vector<double*>& landmark_blocks, ceres::EvaluationCallback* callback,
                   const SchurMinimizerLimits& limits, const SchurProblem& problem,
                   ceres::Solver::Summary* summary, std::string* why_not);

}  // namespace rba

#endif  // RBA_SCHUR_MINIMIZER_H_
