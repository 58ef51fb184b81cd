// rba_solve: bundle adjusts a BAL file or a generated synthetic scene in the global or the
// relative frame, prints the solver summary and writes a JSON report. The outputs (--output,
// --iterations_csv, --report) are written as one set (tools/output_set.h), the report last with
// "complete": true; their folders are checked writable before the solve.
//
//   rba_solve --bal=problem.txt --frame=relative --report=out.json
//   rba_solve --synthetic=loop --keyframes=100 --frame=global
#include <gflags/gflags.h>
#include <glog/logging.h>

#include <cstdio>
#include <iostream>
#include <string>
#include <vector>

#include "rba/bal_io.h"
#include "rba/bundle_adjuster.h"
#include "rba/colmap_io.h"
#include "rba/keyframe_tree.h"
#include "rba/synthetic_scene.h"
#include "tools/input_flags.h"
#include "tools/json_report.h"
#include "tools/output_set.h"
#include "tools/solver_flags.h"
#include "tools/tool_flags.h"

DEFINE_string(frame, "relative", "Frame of the adjustment: global or relative.");
DEFINE_string(output, "", "BAL input only: write the solved problem here (BAL format).");
DEFINE_string(report, "", "Write a JSON report of the solve to this file.");
DEFINE_bool(full_report, false, "Print Ceres' full report.");
DEFINE_string(colmap, "",
              "Write the solved problem as a COLMAP text model (cameras.txt, images.txt, "
              "points3D.txt) into this folder.");
DEFINE_string(iterations_csv, "",
              "Write iteration,cost,cumulative_seconds per solver iteration to this file.");

namespace rba {
namespace {

int Fail(const std::string& message) {
  std::cerr << "rba_solve: " << message << "\n";
  return 1;
}

int Run() {
  std::string error;
  BundleAdjusterOptions options;
  if (!SolverOptionsFromFlags(&options, &error)) return Fail(error);
  ParentRuleOptions tree;
  if (!TreeOptionsFromFlags(&tree, &error)) return Fail(error);
  if (FLAGS_frame != "global" && FLAGS_frame != "relative") {
    return Fail("--frame must be global or relative, got '" + FLAGS_frame + "'");
  }
  if (!FLAGS_output.empty() && FLAGS_bal.empty()) return Fail("--output needs --bal");
  std::vector<std::string> output_paths;
  for (const std::string& path : {FLAGS_output, FLAGS_iterations_csv, FLAGS_report}) {
    if (!path.empty()) output_paths.push_back(path);
  }
  OutputSet outputs("", output_paths);
  if (!outputs.CheckWritable(&error)) return Fail(error);
  const char* kColmapFiles[] = {"cameras.txt", "images.txt", "points3D.txt"};
  OutputSet colmap_outputs(FLAGS_colmap, {"cameras.txt", "images.txt", "points3D.txt"});
  if (!FLAGS_colmap.empty() && !colmap_outputs.CheckWritable(&error)) {
    return Fail("--colmap: " + error);
  }

  AdjustmentInput loaded;
  if (!LoadAdjustmentInput(tree, &options, &loaded, &error)) return Fail(error);
  const bool is_bal = loaded.is_bal;
  const Map& input = loaded.start;
  const SyntheticScene& synthetic = loaded.synthetic;
  const Rigid3d& T_world_root = loaded.T_world_root;
  // Both frames start from the same state: the input, re-expressed exactly.
  Map map = FLAGS_frame == "global" ? ToGlobalFrame(input) : ToRelativeFrame(input, tree);

  const TreeStatistics tree_stats = ComputeTreeStatistics(map);
  const ReprojectionStats initial = ComputeReprojectionStats(map);
  AdjustmentSummary summary;
  if (!Adjust(options, ProblemSelection(), &map, &summary, &error)) return Fail(error);

  std::printf("%s\n", summary.BriefReport().c_str());
  if (FLAGS_full_report) std::printf("%s\n", summary.ceres.FullReport().c_str());

  JsonReport report;
  report.Set("frame", FLAGS_frame);
  report.Set("input", is_bal ? FLAGS_bal : "synthetic:" + FLAGS_synthetic);
  report.Set("initial_cost", summary.initial_cost);
  report.Set("final_cost", summary.final_cost);
  report.Set("iterations", summary.iterations);
  report.Set("solve_seconds", summary.solve_seconds);
  report.Set("setup_seconds", summary.setup_seconds);
  report.Set("seconds_per_iteration",
             summary.iterations > 0 ? summary.solve_seconds / summary.iterations : 0.0);
  report.Set("initial_rms_reprojection_px", initial.rms_px);
  report.Set("rms_reprojection_px", summary.rms_reprojection_px);
  report.Set("num_cameras", map.num_keyframes());
  report.Set("num_points", map.num_landmarks());
  report.Set("num_observations", map.num_measurements());
  // The solver Ceres used (the automatic choice's, or the one given), and how it was chosen.
  report.Set("linear_solver",
             ceres::LinearSolverTypeToString(summary.ceres.linear_solver_type_used));
  report.Set("linear_solver_flag", LinearSolverName(options));
  report.Set("num_threads", options.solver.num_threads);
  report.Set("loss", LossTypeName(options.loss));
  report.Set("loss_scale", options.loss_scale);
  report.Set("jacobian", options.jacobian == JacobianType::kAnalytic ? "analytic" : "automatic");
  report.Set("tree_max_depth", tree_stats.max_depth);
  report.Set("mean_chain_length", tree_stats.mean_chain_length);
  report.Set("max_chain_length", tree_stats.max_chain_length);
  report.Set("converged", summary.converged);
  report.Set("termination", summary.termination);
  if (!is_bal) {
    // The gauge (root fixed, |rho| of the scale anchor fixed) matches the ground truth's, so
    // positions are compared directly, without alignment.
    double sum = 0.0;
    for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
      sum += (map.T_root_keyframe(k).t - synthetic.T_world_keyframe[k].t).squaredNorm();
    }
    report.Set("keyframe_position_rmse_m", std::sqrt(sum / map.num_keyframes()));
    std::vector<size_t> inliers;
    for (size_t m = 0; m < synthetic.outlier.size(); ++m) {
      if (!synthetic.outlier[m]) inliers.push_back(m);
    }
    const double inlier_rms = ComputeReprojectionStats(map, &inliers).rms_px;
    report.Set("inlier_rms_reprojection_px", inlier_rms);
    std::printf("ground truth: keyframe position rmse %.6g m, inlier rms %.4g px (%zu outliers)\n",
                std::sqrt(sum / map.num_keyframes()), inlier_rms,
                synthetic.outlier.size() - inliers.size());
  }
  if (!FLAGS_iterations_csv.empty()) {
    std::string csv = "iteration,cost,cumulative_seconds\n";
    char line[96];
    for (const ceres::IterationSummary& it : summary.ceres.iterations) {
      std::snprintf(line, sizeof(line), "%d,%.17g,%.6f\n", it.iteration, it.cost,
                    it.cumulative_time_in_seconds);
      csv += line;
    }
    if (!outputs.Add(FLAGS_iterations_csv, csv, &error)) return Fail(error);
  }
  if (!FLAGS_output.empty()) {
    std::string bal;
    if (!FormatBal(FLAGS_output, map, T_world_root, &bal, &error) ||
        !outputs.Add(FLAGS_output, bal, &error)) {
      return Fail(error);
    }
  }
  if (!FLAGS_colmap.empty()) {
    // Images named after the BAL cameras (or the synthetic keyframes); a synthetic camera's
    // image is SyntheticSceneOptions' default size, BAL's derived from its measurements.
    std::vector<ColmapImageInfo> images;
    for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
      images.push_back({"camera_" + std::to_string(k)});
    }
    const SyntheticSceneOptions synthetic_options;
    const std::vector<ColmapCameraSize> sizes(
        map.num_cameras(),
        is_bal ? ColmapCameraSize{}
               : ColmapCameraSize{synthetic_options.image_width, synthetic_options.image_height});
    ColmapModelText model;
    if (!MapToColmapText(map, images, sizes, {}, &model, &error)) return Fail(error);
    const std::string* texts[] = {&model.cameras, &model.images, &model.points3D};
    for (int f = 0; f < 3; ++f) {
      if (!colmap_outputs.Add(kColmapFiles[f], *texts[f], &error)) return Fail(error);
    }
    // The model goes in before the report that names the run.
    if (!colmap_outputs.Commit("", JsonReport(), &error)) return Fail(error);
  }
  if (!outputs.Commit(FLAGS_report, report, &error)) return Fail(error);
  return 0;
}

}  // namespace
}  // namespace rba

int main(int argc, char** argv) {
  rba::ParseToolFlags({"rba_solve",
                       "Bundle adjusts a BAL file or a synthetic scene in the global or the "
                       "relative frame.\n  rba_solve --bal=problem.txt --frame=relative "
                       "--report=out.json",
                       ""},
                      &argc, &argv);
  google::InitGoogleLogging(argv[0]);
  if (argc > 1) return rba::Fail(std::string("unexpected argument '") + argv[1] + "'");
  return rba::Run();
}
