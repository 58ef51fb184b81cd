// rba_scism_turn: scale drift through a sharp 90-degree turn (the paper's Fig. 12c), SCISM
// (crossing measurements excluded, retained in the local problem, retained in both) against a
// complete adjustment at every keyframe, on a synthetic L-shaped corridor
// (rba/synthetic_scene.h, kTurn90) revealed keyframe by keyframe as a frontend grows its map.
// Prints, per window of keyframes, the keyframe spacing relative to the ground truth's
// (normalised to the first window, so 1 means no drift since the start) and writes it as CSV.
//
//   rba_scism_turn --keyframes=120 --window=10 --csv=turn.csv
#include <gflags/gflags.h>
#include <glog/logging.h>

#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "rba/map_adjuster.h"
#include "rba/trajectory_io.h"
#include "split_map/scism_adjuster.h"
#include "test/support/growing_scene.h"

DEFINE_int32(keyframes, 120, "Keyframes of the corridor (the turn is in the middle).");
DEFINE_int32(window, 10, "Keyframes per window of the scale profile.");
DEFINE_int32(min_local, 14, "SCISM |K_L|min.");
DEFINE_int32(max_local, 40, "SCISM |K_L|max.");
DEFINE_int32(bulk_every, 3, "Sequential SCISM: a bulk adjustment spans this many local ones.");
DEFINE_int32(max_iterations, 10, "Iterations per adjustment.");
DEFINE_uint64(seed, 7, "Scene seed.");
DEFINE_string(csv, "", "Write the profiles here (window, first keyframe, spacing per mapping).");

namespace rba {
namespace {

struct Run {
  std::string name;
  std::vector<ScaleWindow> profile;
  double max_error = 0.0;
};

Run RunMapping(const std::string& name) {
  SyntheticSceneOptions options;
  options.trajectory = SyntheticTrajectory::kTurn90;
  options.num_keyframes = FLAGS_keyframes;
  options.seed = FLAGS_seed;
  test::GrowingScene scene(options, FLAGS_seed + 100);
  BundleAdjusterOptions ba;
  ba.solver.max_num_iterations = FLAGS_max_iterations;
  std::unique_ptr<MapAdjuster> adjuster;
  if (name == "full") {
    adjuster = std::make_unique<FullMapAdjuster>(&scene.map(), nullptr, ba);
  } else {
    ScismMapperOptions scism;
    scism.ba = ba;
    scism.schedule.partition.min_local_keyframes = FLAGS_min_local;
    scism.schedule.max_local_keyframes = FLAGS_max_local;
    scism.schedule.retain_bulk_measurements = name != "scism";
    scism.schedule.retain_local_measurements = name == "scism_both";
    scism.sequential_bulk_locals = FLAGS_bulk_every;
    adjuster = std::make_unique<ScismMapAdjuster>(&scene.map(), nullptr, scism);
  }
  while (!scene.done()) {
    const KeyframeId k = scene.Reveal();
    if (k > 0) adjuster->OnKeyframeAdded(k);
  }
  adjuster->Flush();
  Trajectory estimate, truth;
  Run run;
  run.name = name;
  for (KeyframeId k = 0; k < scene.map().num_keyframes(); ++k) {
    estimate.push_back({double(k), scene.map().T_root_keyframe(k)});
    truth.push_back({double(k), scene.truth().T_world_keyframe[k]});
    run.max_error = std::max(
        run.max_error, (estimate.back().T_world_camera.t - truth.back().T_world_camera.t).norm());
  }
  std::string error;
  CHECK(ComputeScaleProfile(estimate, truth, Associate(estimate, truth, 0.1), FLAGS_window,
                            &run.profile, &error))
      << error;
  return run;
}

int Main() {
  if (FLAGS_keyframes < 2 * FLAGS_window || FLAGS_window < 2) {
    std::fprintf(stderr, "rba_scism_turn: need --window >= 2 and --keyframes >= 2 windows\n");
    return 1;
  }
  std::vector<Run> runs;
  for (const char* name : {"full", "scism", "scism_retained", "scism_both"}) {
    runs.push_back(RunMapping(name));
  }
  std::string csv = "window,first_keyframe";
  for (const Run& run : runs) csv += "," + run.name + "_spacing";
  csv += "\n";
  std::printf(
      "keyframe spacing / ground truth, normalised to the first window (turn at keyframes"
      " %d-%d):\n  first kf",
      FLAGS_keyframes / 2 - 3, FLAGS_keyframes / 2 + 3);
  for (const Run& run : runs) std::printf("  %14s", run.name.c_str());
  std::printf("\n");
  for (size_t w = 0; w < runs[0].profile.size(); ++w) {
    std::printf("  %8zu", runs[0].profile[w].first);
    char row[64];
    std::snprintf(row, sizeof(row), "%zu,%zu", w, runs[0].profile[w].first);
    csv += row;
    for (const Run& run : runs) {
      const double ratio = run.profile[w].spacing_ratio / run.profile[0].spacing_ratio;
      std::printf("  %14.4f", ratio);
      std::snprintf(row, sizeof(row), ",%.6f", ratio);
      csv += row;
    }
    std::printf("\n");
    csv += "\n";
  }
  for (const Run& run : runs) {
    std::printf("%s: max keyframe position error %.4f m\n", run.name.c_str(), run.max_error);
  }
  if (!FLAGS_csv.empty()) {
    std::FILE* f = std::fopen(FLAGS_csv.c_str(), "w");
    if (f == nullptr || std::fputs(csv.c_str(), f) < 0 || std::fclose(f) != 0) {
      std::fprintf(stderr, "rba_scism_turn: cannot write %s\n", FLAGS_csv.c_str());
      return 1;
    }
  }
  return 0;
}

}  // namespace
}  // namespace rba

int main(int argc, char** argv) {
  gflags::ParseCommandLineFlags(&argc, &argv, true);
  google::InitGoogleLogging(argv[0]);
  return rba::Main();
}
