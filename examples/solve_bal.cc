// Solves a Bundle Adjustment in the Large (BAL) problem with the installed rba package and
// prints the solver's summary; links rba::rba only (Ceres, Eigen, glog: no OpenCV).
//
//   solve_bal problem.txt [relative|global]
//
// relative: the keyframes in a tree chosen by covisibility, each landmark in the keyframe that
// sees it first (relative-frame BA); global: every keyframe and landmark in camera 0's frame.
#include <cstdio>
#include <string>

#include "rba/bal_io.h"
#include "rba/bundle_adjuster.h"
#include "rba/keyframe_tree.h"

int main(int argc, char** argv) {
  const std::string frame = argc == 3 ? argv[2] : "relative";
  if (argc < 2 || argc > 3 || (frame != "relative" && frame != "global")) {
    std::fprintf(stderr, "usage: %s PROBLEM.txt [relative|global]\n", argv[0]);
    return 2;
  }
  std::string error;
  rba::BalScene scene;  // A star tree rooted at BAL camera 0, points in its frame.
  if (!rba::ReadBal(argv[1], &scene, &error)) {
    std::fprintf(stderr, "%s\n", error.c_str());
    return 1;
  }
  rba::Map map = frame == "global" ? scene.map : rba::ToRelativeFrame(scene.map);

  rba::BundleAdjusterOptions options;
  options.optimize_intrinsics = true;  // BAL: each camera's f, k1 and k2 are estimated too.
  options.solver.max_num_iterations = 50;
  rba::AdjustmentSummary summary;
  if (!rba::Adjust(options, rba::ProblemSelection(), &map, &summary, &error)) {
    std::fprintf(stderr, "%s\n", error.c_str());
    return 1;
  }
  std::printf("%s frame: %s\n", frame.c_str(), summary.BriefReport().c_str());
  // Poses and points come back in the root's (camera 0's) frame; BAL's world is T_world_root.
  const rba::KeyframeId last = static_cast<rba::KeyframeId>(map.num_keyframes() - 1);
  const Eigen::Vector3d centre = scene.T_world_root * map.T_root_keyframe(last).t;
  std::printf("camera %u centre in the BAL world: %.6f %.6f %.6f\n", last.value(), centre.x(),
              centre.y(), centre.z());
  return summary.final_cost < summary.initial_cost ? 0 : 1;
}
