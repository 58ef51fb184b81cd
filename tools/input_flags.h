// The input of the adjusting tools (rba_solve, rba_bench), with one set of flags: a BAL file
// (--bal) or a generated synthetic scene (--synthetic and its options), perturbed from the
// ground truth into a starting point.
#ifndef TOOLS_INPUT_FLAGS_H_
#define TOOLS_INPUT_FLAGS_H_

#include <gflags/gflags.h>

#include <string>

#include "rba/bundle_adjuster.h"
#include "rba/keyframe_tree.h"
#include "rba/map.h"
#include "rba/synthetic_scene.h"

DECLARE_string(bal);
DECLARE_string(synthetic);
DECLARE_int32(keyframes);
DECLARE_uint64(seed);
DECLARE_double(pixel_noise);
DECLARE_double(outliers);
DECLARE_double(perturb_rotation);
DECLARE_double(perturb_translation);
DECLARE_double(perturb_point);

namespace rba {

struct AdjustmentInput {
  bool is_bal = false;
  Map start;                 // Global frame for BAL; the perturbed relative-frame scene otherwise.
  Rigid3d T_world_root;      // BAL only: to write results back in the file's frame.
  SyntheticScene synthetic;  // Synthetic only: the ground truth.
  std::string name;          // For reports: the file name, or the scene and its seed.
};

// Reads or generates the input. For BAL input, intrinsics are estimated unless
// --optimize_intrinsics was given explicitly. False with the flag or file at fault in *error.
bool LoadAdjustmentInput(const ParentRuleOptions& tree, BundleAdjusterOptions* options,
                         AdjustmentInput* input, std::string* error);

}  // namespace rba

#endif  // TOOLS_INPUT_FLAGS_H_
