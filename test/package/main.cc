// A project outside this tree that finds the installed package and links rba::rba: it adjusts
// a small synthetic scene and fails unless the cost drops.
#include <cstdio>

#include "rba/bundle_adjuster.h"
#include "rba/synthetic_scene.h"

int main() {
  rba::SyntheticSceneOptions options;
  options.num_keyframes = 10;
  rba::SyntheticScene scene;
  std::string error;
  if (!rba::GenerateSyntheticScene(options, &scene, &error)) {
    std::fprintf(stderr, "%s\n", error.c_str());
    return 1;
  }
  rba::PerturbMap(0.01, 0.02, 0.05, 3, &scene.map);
  rba::AdjustmentSummary summary;
  if (!rba::Adjust(rba::BundleAdjusterOptions(), rba::ProblemSelection(), &scene.map, &summary,
                   &error)) {
    std::fprintf(stderr, "%s\n", error.c_str());
    return 1;
  }
  std::printf("%s\n", summary.BriefReport().c_str());
  return summary.final_cost < 0.5 * summary.initial_cost ? 0 : 1;
}
