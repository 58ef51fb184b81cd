#include "tools/solver_flags.h"

DEFINE_string(
    linear_solver, "auto",
    "auto (chosen from the reduced camera system's size and sparsity: dense, sparse or "
    "iterative Schur), sparse_schur, dense_schur or iterative_schur (with SCHUR_JACOBI).");
DEFINE_string(sparse_linear_algebra_library, "suite_sparse",
              "Sparse Cholesky of SPARSE_SCHUR: suite_sparse (CHOLMOD) or eigen_sparse.");
DEFINE_string(dense_linear_algebra_library, "eigen",
              "Dense Cholesky of DENSE_SCHUR: eigen or lapack.");
DEFINE_int32(num_threads, 1,
             "Threads for Ceres (Jacobian evaluation and linear solver). 1 gives the same bytes "
             "run to run; more threads sum in a varying order, so results differ between runs in "
             "the last digits (see RELIABILITY.md).");
DEFINE_int32(max_iterations, 50, "Maximum Levenberg-Marquardt iterations.");
DEFINE_string(loss, "huber", "Robust loss: none, huber or cauchy.");
DEFINE_double(loss_scale, 1.0, "Scale of the robust loss, in units of the measurement sigma.");
DEFINE_string(jacobian, "analytic", "analytic (hand-derived) or automatic differentiation.");
DEFINE_string(minimizer, "schur",
              "schur (rba's Levenberg-Marquardt on the reduced camera system, "
              "rba/schur_minimizer.h, where the linear solver is dense_schur or sparse_schur; "
              "Ceres elsewhere) "
              "or ceres (ceres::Solve always).");
DEFINE_double(function_tolerance, 1e-6, "Ceres function_tolerance.");
DEFINE_double(gradient_tolerance, 1e-10, "Ceres gradient_tolerance.");
DEFINE_double(parameter_tolerance, 1e-8, "Ceres parameter_tolerance.");
DEFINE_bool(optimize_intrinsics, false, "Estimate the intrinsics too (default true for BAL).");
DEFINE_bool(fix_scale, true, "Hold the scale: |rho| of the root's first child is kept.");
DEFINE_bool(reject_behind_camera, true,
            "Cheirality: leave out measurements whose point starts behind its camera and reject "
            "steps that move a point behind one (false: use every measurement, as Ceres' "
            "bundle_adjuster example does).");
DEFINE_int32(min_shared_landmarks, 20, "Parent rule threshold on shared landmarks.");
DEFINE_int32(max_children, 0, "Parent rule: at most this many children (0: no limit).");

namespace rba {

bool SolverOptionsFromFlags(BundleAdjusterOptions* options, std::string* error) {
  ceres::Solver::Options& solver = options->solver;
  options->automatic_linear_solver = FLAGS_linear_solver == "auto";
  if (options->automatic_linear_solver) {
    // Adjust chooses per problem.
  } else if (FLAGS_linear_solver == "sparse_schur") {
    solver.linear_solver_type = ceres::SPARSE_SCHUR;
  } else if (FLAGS_linear_solver == "dense_schur") {
    solver.linear_solver_type = ceres::DENSE_SCHUR;
  } else if (FLAGS_linear_solver == "iterative_schur") {
    solver.linear_solver_type = ceres::ITERATIVE_SCHUR;
    solver.preconditioner_type = ceres::SCHUR_JACOBI;
  } else {
    *error = "--linear_solver must be auto, sparse_schur, dense_schur or iterative_schur, got '" +
             FLAGS_linear_solver + "'";
    return false;
  }
  if (FLAGS_sparse_linear_algebra_library == "suite_sparse") {
    solver.sparse_linear_algebra_library_type = ceres::SUITE_SPARSE;
  } else if (FLAGS_sparse_linear_algebra_library == "eigen_sparse") {
    solver.sparse_linear_algebra_library_type = ceres::EIGEN_SPARSE;
  } else {
    *error = "--sparse_linear_algebra_library must be suite_sparse or eigen_sparse, got '" +
             FLAGS_sparse_linear_algebra_library + "'";
    return false;
  }
  if (FLAGS_dense_linear_algebra_library == "eigen") {
    solver.dense_linear_algebra_library_type = ceres::EIGEN;
  } else if (FLAGS_dense_linear_algebra_library == "lapack") {
    solver.dense_linear_algebra_library_type = ceres::LAPACK;
  } else {
    *error = "--dense_linear_algebra_library must be eigen or lapack, got '" +
             FLAGS_dense_linear_algebra_library + "'";
    return false;
  }
  if (FLAGS_num_threads < 1) {
    *error = "--num_threads must be >= 1, got " + std::to_string(FLAGS_num_threads);
    return false;
  }
  if (FLAGS_max_iterations < 0) {
    *error = "--max_iterations must be >= 0, got " + std::to_string(FLAGS_max_iterations);
    return false;
  }
  solver.num_threads = FLAGS_num_threads;
  solver.max_num_iterations = FLAGS_max_iterations;
  solver.function_tolerance = FLAGS_function_tolerance;
  solver.gradient_tolerance = FLAGS_gradient_tolerance;
  solver.parameter_tolerance = FLAGS_parameter_tolerance;
  if (!ParseLossType(FLAGS_loss, &options->loss)) {
    *error = "--loss must be none, huber or cauchy, got '" + FLAGS_loss + "'";
    return false;
  }
  options->loss_scale = FLAGS_loss_scale;
  if (!ParseJacobianType(FLAGS_jacobian, &options->jacobian)) {
    *error = "--jacobian must be analytic or automatic, got '" + FLAGS_jacobian + "'";
    return false;
  }
  if (!ParseMinimizerType(FLAGS_minimizer, &options->minimizer)) {
    *error = "--minimizer must be ceres or schur, got '" + FLAGS_minimizer + "'";
    return false;
  }
  options->optimize_intrinsics = FLAGS_optimize_intrinsics;
  options->fix_scale = FLAGS_fix_scale;
  options->reject_behind_camera = FLAGS_reject_behind_camera;
  return options->Check(error);
}

std::string LinearSolverName(const BundleAdjusterOptions& options) {
  return options.automatic_linear_solver
             ? "auto"
             : ceres::LinearSolverTypeToString(options.solver.linear_solver_type);
}

bool TreeOptionsFromFlags(ParentRuleOptions* options, std::string* error) {
  options->min_shared_landmarks = FLAGS_min_shared_landmarks;
  options->max_children = FLAGS_max_children;
  return options->Check(error);
}

}  // namespace rba
