#include "tools/input_flags.h"

#include <cmath>
#include <cstdio>
#include <filesystem>

#include "rba/bal_io.h"
#include "tools/solver_flags.h"

DEFINE_string(bal, "", "BAL problem file (otherwise a synthetic scene is generated).");
DEFINE_string(synthetic, "explore", "Synthetic trajectory: explore, loop or turn90.");
DEFINE_int32(keyframes, 60, "Synthetic scene: number of keyframes.");
DEFINE_uint64(seed, 1, "Synthetic scene: random seed (scene and perturbation).");
DEFINE_double(pixel_noise, 0.5, "Synthetic scene: measurement noise, pixels.");
DEFINE_double(outliers, 0.02, "Synthetic scene: share of outlier measurements.");
DEFINE_double(perturb_rotation, 0.01, "Synthetic scene: start perturbation of twists, rad.");
DEFINE_double(perturb_translation, 0.02, "Synthetic scene: start perturbation of twists, m.");
DEFINE_double(perturb_point, 0.05, "Synthetic scene: start perturbation of landmarks, m.");

namespace rba {

bool LoadAdjustmentInput(const ParentRuleOptions& tree, BundleAdjusterOptions* options,
                         AdjustmentInput* input, std::string* error) {
  input->is_bal = !FLAGS_bal.empty();
  if (input->is_bal) {
    BalScene scene;
    if (!ReadBal(FLAGS_bal, &scene, error)) return false;
    input->start = std::move(scene.map);
    input->T_world_root = scene.T_world_root;
    input->name = std::filesystem::path(FLAGS_bal).filename().string();
    // BAL problems estimate f, k1, k2 per camera unless told otherwise.
    options->optimize_intrinsics =
        gflags::GetCommandLineFlagInfoOrDie("optimize_intrinsics").is_default
            ? true
            : FLAGS_optimize_intrinsics;
    return true;
  }
  SyntheticSceneOptions scene_options;
  if (!ParseSyntheticTrajectory(FLAGS_synthetic, &scene_options.trajectory)) {
    *error = "--synthetic must be explore, loop or turn90, got '" + FLAGS_synthetic + "'";
    return false;
  }
  const std::pair<const char*, double> sigmas[] = {
      {"perturb_rotation", FLAGS_perturb_rotation},
      {"perturb_translation", FLAGS_perturb_translation},
      {"perturb_point", FLAGS_perturb_point}};
  for (const auto& [name, value] : sigmas) {
    if (!(value >= 0.0) || !std::isfinite(value)) {
      char buffer[32];
      std::snprintf(buffer, sizeof(buffer), "%g", value);
      *error = std::string("--") + name + " must be >= 0, got " + buffer;
      return false;
    }
  }
  scene_options.num_keyframes = FLAGS_keyframes;
  scene_options.seed = FLAGS_seed;
  scene_options.pixel_noise = FLAGS_pixel_noise;
  scene_options.outlier_fraction = FLAGS_outliers;
  scene_options.tree = tree;
  if (!scene_options.Check(error)) return false;
  if (!GenerateSyntheticScene(scene_options, &input->synthetic, error)) return false;
  input->start = input->synthetic.map;
  PerturbMap(FLAGS_perturb_rotation, FLAGS_perturb_translation, FLAGS_perturb_point, FLAGS_seed + 1,
             &input->start);
  input->name = "synthetic " + FLAGS_synthetic + ", " + std::to_string(FLAGS_keyframes) +
                " keyframes, seed " + std::to_string(FLAGS_seed);
  return true;
}

}  // namespace rba
