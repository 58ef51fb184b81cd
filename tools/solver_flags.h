// Flags shared by the tools that run the bundle adjuster, so that every tool spells and checks
// the solver options the same way.
#ifndef TOOLS_SOLVER_FLAGS_H_
#define TOOLS_SOLVER_FLAGS_H_

#include <gflags/gflags.h>

#include <string>

#include "rba/bundle_adjuster.h"
#include "rba/keyframe_tree.h"

DECLARE_string(linear_solver);
DECLARE_string(sparse_linear_algebra_library);
DECLARE_string(dense_linear_algebra_library);
DECLARE_int32(num_threads);
DECLARE_int32(max_iterations);
DECLARE_string(loss);
DECLARE_double(loss_scale);
DECLARE_string(jacobian);
DECLARE_double(function_tolerance);
DECLARE_double(gradient_tolerance);
DECLARE_double(parameter_tolerance);
DECLARE_bool(optimize_intrinsics);
DECLARE_bool(fix_scale);
DECLARE_bool(reject_behind_camera);
DECLARE_int32(min_shared_landmarks);
DECLARE_int32(max_children);

namespace rba {

// Fill the options from the flags; false with a message naming the flag at fault.
bool SolverOptionsFromFlags(BundleAdjusterOptions* options, std::string* error);
// "auto" for the automatic choice, else Ceres' name of the linear solver the options give.
std::string LinearSolverName(const BundleAdjusterOptions& options);
bool TreeOptionsFromFlags(ParentRuleOptions* options, std::string* error);

}  // namespace rba

#endif  // TOOLS_SOLVER_FLAGS_H_
