// rba_scaling: how the global-frame and the relative-frame bundle adjusters scale with the
// number of keyframes. For each size, a seeded synthetic scene is generated, perturbed, and
// solved twice from the same start with the same options: in the global frame (ToGlobalFrame of
// the perturbed map, a star tree) and in the relative frame (the perturbed map itself). One CSV
// line per (size, frame) goes to stdout, and to --csv if given; Ceres' one-line summaries go to
// stderr.
//
//   rba_scaling --keyframes=20,50,100,200,350,500 --trajectory=explore --csv=scaling.csv
//
// Each data point is a single solve (seconds long at the larger sizes), so this is a plain
// program rather than a Google Benchmark: repetitions would not fit the time budget, and the
// solve time is measured by the adjuster itself (ceres::Solve only, problem construction
// excluded).
#include <gflags/gflags.h>
#include <glog/logging.h>

#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "rba/bundle_adjuster.h"
#include "rba/keyframe_tree.h"
#include "rba/map.h"
#include "rba/synthetic_scene.h"

DEFINE_string(keyframes, "20,50,100,200,350,500", "Comma-separated list of keyframe counts.");
DEFINE_string(trajectory, "explore", "Synthetic trajectory: explore, loop or turn90.");
DEFINE_uint64(seed, 1, "Seed of the synthetic scene.");
DEFINE_uint64(perturb_seed, 0, "Seed of the start perturbation (0: the value of --seed).");
DEFINE_double(perturb_rotation, 0.01, "Start perturbation of the twists' rotations, rad.");
DEFINE_double(perturb_translation, 0.02, "Start perturbation of the twists' translations, m.");
DEFINE_double(perturb_point, 0.05, "Start perturbation of the landmarks, m.");
DEFINE_string(frames, "global,relative", "Comma-separated frames to solve in: global, relative.");
DEFINE_int32(max_iterations, 50, "Ceres: maximum number of iterations.");
DEFINE_int32(num_threads, 1, "Ceres: number of threads.");
DEFINE_string(csv, "", "Also write the CSV to this file.");

namespace rba {
namespace {

bool ParseIntList(const std::string& text, std::vector<int>* out) {
  out->clear();
  std::stringstream stream(text);
  std::string item;
  while (std::getline(stream, item, ',')) {
    if (item.empty()) continue;
    size_t used = 0;
    int value = 0;
    try {
      value = std::stoi(item, &used);
    } catch (const std::exception&) {
      return false;
    }
    if (used != item.size() || value < 2) return false;
    out->push_back(value);
  }
  return !out->empty();
}

std::vector<std::string> SplitList(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream stream(text);
  std::string item;
  while (std::getline(stream, item, ',')) {
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

// Mean number of links over the inlier measurements that the adjuster puts in the problem.
double MeanChainLength(const Map& map) {
  size_t total = 0;
  size_t count = 0;
  for (const Measurement& z : map.measurements()) {
    if (z.outlier) continue;
    total += Chain(map, z.keyframe, map.landmark(z.landmark).reference).size();
    ++count;
  }
  return count == 0 ? 0.0 : static_cast<double>(total) / static_cast<double>(count);
}

int Fail(const std::string& message) {
  std::cerr << "rba_scaling: " << message << "\n";
  return 1;
}

int Run() {
  std::vector<int> sizes;
  if (!ParseIntList(FLAGS_keyframes, &sizes)) {
    return Fail("--keyframes must be a comma-separated list of integers >= 2, got '" +
                FLAGS_keyframes + "'");
  }
  SyntheticTrajectory trajectory;
  if (!ParseSyntheticTrajectory(FLAGS_trajectory, &trajectory)) {
    return Fail("--trajectory must be explore, loop or turn90, got '" + FLAGS_trajectory + "'");
  }
  const std::vector<std::string> frames = SplitList(FLAGS_frames);
  if (frames.empty()) return Fail("--frames is empty");
  for (const std::string& frame : frames) {
    if (frame != "global" && frame != "relative") {
      return Fail("--frames: unknown frame '" + frame + "' (global or relative)");
    }
  }

  BundleAdjusterOptions options;  // Huber 1.0, analytic Jacobians.
  // SPARSE_SCHUR at every size, as recorded in BENCHMARKS.md, not the automatic choice.
  options.automatic_linear_solver = false;
  options.solver.linear_solver_type = ceres::SPARSE_SCHUR;
  options.solver.max_num_iterations = FLAGS_max_iterations;
  options.solver.num_threads = FLAGS_num_threads;
  std::string error;
  if (!options.Check(&error)) return Fail(error);

  std::ofstream csv_file;
  if (!FLAGS_csv.empty()) {
    csv_file.open(FLAGS_csv);
    if (!csv_file) return Fail("cannot open --csv file '" + FLAGS_csv + "'");
  }
  auto emit = [&](const std::string& line) {
    std::cout << line << std::endl;
    if (csv_file.is_open()) csv_file << line << "\n" << std::flush;
  };
  emit(
      "keyframes,landmarks,observations,frame,iterations,solve_seconds,seconds_per_iteration,"
      "final_cost,rms_px,mean_chain_length");

  for (int num_keyframes : sizes) {
    SyntheticSceneOptions scene_options;
    scene_options.trajectory = trajectory;
    scene_options.num_keyframes = num_keyframes;
    scene_options.seed = FLAGS_seed;
    SyntheticScene scene;
    if (!GenerateSyntheticScene(scene_options, &scene, &error)) {
      return Fail("keyframes " + std::to_string(num_keyframes) + ": " + error);
    }
    Map relative = std::move(scene.map);
    PerturbMap(FLAGS_perturb_rotation, FLAGS_perturb_translation, FLAGS_perturb_point,
               FLAGS_perturb_seed != 0 ? FLAGS_perturb_seed : FLAGS_seed, &relative);
    const Map global = ToGlobalFrame(relative);

    for (const std::string& frame : frames) {
      Map map = frame == "global" ? global : relative;
      const double mean_chain = MeanChainLength(map);
      AdjustmentSummary summary;
      if (!Adjust(options, ProblemSelection(), &map, &summary, &error)) {
        return Fail("keyframes " + std::to_string(num_keyframes) + ", " + frame + ": " + error);
      }
      std::cerr << num_keyframes << " keyframes, " << frame << ": " << summary.BriefReport()
                << "\n";
      const double per_iteration =
          summary.iterations > 0 ? summary.solve_seconds / summary.iterations : 0.0;
      char line[512];
      std::snprintf(line, sizeof(line), "%d,%zu,%zu,%s,%d,%.4f,%.6f,%.6g,%.6f,%.4f", num_keyframes,
                    map.num_landmarks(), map.num_measurements(), frame.c_str(), summary.iterations,
                    summary.solve_seconds, per_iteration, summary.final_cost,
                    summary.rms_reprojection_px, mean_chain);
      emit(line);
    }
  }
  return 0;
}

}  // namespace
}  // namespace rba

int main(int argc, char** argv) {
  gflags::SetUsageMessage(
      "rba_scaling --keyframes=20,50,100 [--trajectory=explore|loop|turn90] [--csv=FILE]");
  gflags::ParseCommandLineFlags(&argc, &argv, true);
  google::InitGoogleLogging(argv[0]);
  return rba::Run();
}
