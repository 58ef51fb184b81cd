// rba_bench: compares global-frame and relative-frame bundle adjustment on the same input, as
// section 4 of Holmes and Murray (2013), "Monocular SLAM with conditionally independent split
// mapping", does: total reprojection error (Fig. 5a/b), the normalized euclidean distance
// between the keyframes of the two solutions (Fig. 5c/d), and the time and number of steps to
// convergence (Fig. 6). Writes bench.csv, four SVG plots, report.html (the plots and the summary
// on one page, tools/html_report.h) and summary.json to --out.
//
//   rba_bench --bal=problem.txt --mode=single --out=/tmp/bench
//   rba_bench --synthetic=loop --keyframes=60 --max_children=2 --out=/tmp/bench_loop
//
// --mode=single: one solve in each frame from the same start. --mode=incremental: keyframes
// are added --step at a time, from --start_keyframes up to all of them; at each step both
// frames solve the sub-problem of the first n keyframes, each warm-started from its own
// previous solution, the new keyframes and landmarks starting from the input values.
#include <gflags/gflags.h>
#include <glog/logging.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <limits>
#include <sstream>
#include <string>
#include <system_error>
#include <utility>
#include <vector>

#include "rba/bal_io.h"
#include "rba/bundle_adjuster.h"
#include "rba/keyframe_tree.h"
#include "rba/synthetic_scene.h"
#include "tools/html_report.h"
#include "tools/input_flags.h"
#include "tools/json_report.h"
#include "tools/output_set.h"
#include "tools/solver_flags.h"
#include "tools/svg_plot.h"
#include "tools/tool_flags.h"

// Input flags (--bal, --synthetic, ...) are those of tools/input_flags.h, shared with rba_solve.
DEFINE_string(mode, "",
              "single or incremental (default: single for --bal, incremental for synthetic).");
DEFINE_int32(start_keyframes, 3, "Incremental mode: keyframes in the first problem (>= 2).");
DEFINE_int32(step, 1, "Incremental mode: keyframes added per step (>= 1).");
DEFINE_string(out, "", "Output directory (created if missing); required.");

namespace rba {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

int Fail(const std::string& message) {
  std::cerr << "rba_bench: " << message << "\n";
  return 1;
}

double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// One frame's current estimate of every keyframe, landmark and camera of the input, in the
// root keyframe's frame, so that it can be re-expressed in any tree.
struct FrameState {
  std::vector<Rigid3d> T_root_keyframe;
  std::vector<Eigen::Vector3d> p_root;
  std::vector<Camera> cameras;
};

FrameState StateOf(const Map& map) {
  FrameState state;
  for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
    state.T_root_keyframe.push_back(map.T_root_keyframe(k));
  }
  for (LandmarkId i = 0; i < map.num_landmarks(); ++i)
    state.p_root.push_back(map.PositionInRoot(i));
  state.cameras = map.cameras();
  return state;
}

// The sub-problem of the first n keyframes of an input map: their measurements of the
// landmarks that at least two of them measure (inlier measurements; culled landmarks are left
// out), renumbered densely (in input order). Outlier flags are carried over.
struct SubMap {
  std::vector<KeyframeId> keyframes;    // Sub-map id -> input id.
  std::vector<LandmarkId> landmarks;    // Sub-map id -> input id.
  std::vector<size_t> measurements;     // Input measurement indices, in input order.
  std::vector<LandmarkId> landmark_id;  // Input id -> sub-map id, or kInvalidLandmark.
  // The relative-frame tree over the sub-map (CovisibilityTreeParents), landmarks in their
  // first observers among the n keyframes; and the global-frame star tree.
  std::vector<KeyframeId> relative_parents;
  std::vector<KeyframeId> relative_references;
  std::vector<KeyframeId> global_parents;
  std::vector<KeyframeId> global_references;
};

// The sub-map with the values of `state`, in the tree given by parents and references (sub-map
// ids). Cameras keep their input ids; the root is the input's root.
Map BuildSubMap(const Map& input, const SubMap& sub, const FrameState& state,
                const std::vector<KeyframeId>& parents, const std::vector<KeyframeId>& references) {
  Map star;
  for (const Camera& camera : state.cameras) star.AddCamera(camera);
  const Rigid3d T_sub_root = state.T_root_keyframe[sub.keyframes[0]].Inverse();
  for (size_t k = 0; k < sub.keyframes.size(); ++k) {
    const KeyframeId id = sub.keyframes[k];
    const Vector6d twist =
        k == 0 ? Vector6d::Zero() : LogSE3(T_sub_root * state.T_root_keyframe[id]);
    star.AddKeyframe(k == 0 ? kInvalidKeyframe : KeyframeId(0), twist, input.keyframe(id).camera);
    star.mutable_timestamp(static_cast<KeyframeId>(k)) = input.keyframe(id).timestamp;
  }
  for (LandmarkId id : sub.landmarks) star.AddLandmark(0, T_sub_root * state.p_root[id]);
  for (size_t m : sub.measurements) {
    const Measurement& z = input.measurements()[m];
    // The sub-map's keyframes are the first n of the input: their ids do not change.
    star.AddMeasurement(sub.landmark_id[z.landmark], z.keyframe, z.pixel, z.sigma);
    star.mutable_measurement(star.num_measurements() - 1).outlier = z.outlier;
  }
  if (parents.empty()) return star;
  std::string error;
  Map out = Reexpress(star, parents, references, &error);
  CHECK(error.empty()) << error;
  return out;
}

SubMap SelectFirstKeyframes(const Map& input, size_t n, const ParentRuleOptions& tree) {
  SubMap sub;
  for (KeyframeId k = 0; k < n; ++k) sub.keyframes.push_back(k);
  std::vector<std::vector<KeyframeId>> observers(input.num_landmarks());
  for (const Measurement& z : input.measurements()) {
    if (z.keyframe < n && !z.outlier) observers[z.landmark].push_back(z.keyframe);
  }
  sub.landmark_id.assign(input.num_landmarks(), kInvalidLandmark);
  for (LandmarkId i = 0; i < input.num_landmarks(); ++i) {
    if (input.landmark(i).removed) continue;
    std::vector<KeyframeId>& o = observers[i];
    std::sort(o.begin(), o.end());
    if (std::unique(o.begin(), o.end()) - o.begin() < 2) continue;
    sub.landmark_id[i] = static_cast<LandmarkId>(sub.landmarks.size());
    sub.landmarks.push_back(i);
  }
  for (size_t m = 0; m < input.num_measurements(); ++m) {
    const Measurement& z = input.measurements()[m];
    if (z.keyframe < n && sub.landmark_id[z.landmark] != kInvalidLandmark) {
      sub.measurements.push_back(m);
    }
  }
  // The star map (no tree given) carries the structure from which the relative tree is built.
  const Map star = BuildSubMap(input, sub, StateOf(input), {}, {});
  sub.global_parents = Parents(star);
  sub.global_references = References(star);
  sub.relative_parents = CovisibilityTreeParents(star, tree);
  sub.relative_references = FirstObservers(star);
  return sub;
}

// Copies a solved sub-map back into the state (input ids).
void StoreSolution(const Map& solved, const SubMap& sub, FrameState* state) {
  const Rigid3d T_root_sub = state->T_root_keyframe[sub.keyframes[0]];
  for (KeyframeId k = 0; k < solved.num_keyframes(); ++k) {
    state->T_root_keyframe[sub.keyframes[k]] = T_root_sub * solved.T_root_keyframe(k);
  }
  for (LandmarkId i = 0; i < solved.num_landmarks(); ++i) {
    state->p_root[sub.landmarks[i]] = T_root_sub * solved.PositionInRoot(i);
  }
  state->cameras = solved.cameras();
}

// The paper's normalized euclidean distance: the global solution carried into the relative
// tree. For each child k of a in the relative tree, t_R is the translation of the relative
// solution's T_a_k and t_G that of T_root_a^-1 T_root_k from the global solution; the mean over
// k of |t_R - t_G| / |t_R|. Keyframe ids must agree between the maps.
double NormalizedKeyframeDistance(const Map& global, const Map& relative) {
  double sum = 0.0;
  int count = 0;
  for (KeyframeId k = 0; k < relative.num_keyframes(); ++k) {
    const KeyframeId a = relative.keyframe(k).parent;
    if (a == kInvalidKeyframe) continue;
    const Eigen::Vector3d t_R = relative.T_parent_keyframe(k).t;
    const Eigen::Vector3d t_G = (global.T_root_keyframe(a).Inverse() * global.T_root_keyframe(k)).t;
    if (t_R.norm() == 0.0) continue;
    sum += (t_R - t_G).norm() / t_R.norm();
    ++count;
  }
  return count > 0 ? sum / count : kNaN;
}

// Keyframe position RMSE against ground truth (world = root frame), metres.
double PositionRmse(const Map& map, const SubMap* sub, const std::vector<Rigid3d>& truth) {
  double sum = 0.0;
  for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
    const KeyframeId id = sub != nullptr ? sub->keyframes[k] : k;
    sum += (map.T_root_keyframe(k).t - truth[id].t).squaredNorm();
  }
  return map.num_keyframes() > 0 ? std::sqrt(sum / map.num_keyframes()) : kNaN;
}

struct Row {
  size_t keyframes = 0;
  size_t landmarks = 0;
  size_t observations = 0;
  AdjustmentSummary global;
  AdjustmentSummary relative;
  double normalized_distance = kNaN;
  TreeStatistics tree;
  double global_position_rmse = kNaN;  // Synthetic input only.
  double relative_position_rmse = kNaN;
  // Why a solve failed (empty if it did not); its final cost and rms are then NaN.
  std::string global_error;
  std::string relative_error;

  double cost_difference() const { return global.final_cost - relative.final_cost; }
  double difference_percent() const {
    return global.final_cost != 0.0 ? 100.0 * cost_difference() / global.final_cost : kNaN;
  }
};

// converged, not_converged (stopped by the iteration limit or another non-convergence) or
// failed (Ceres could not evaluate or solve; the map was left at its start).
const char* Status(const AdjustmentSummary& summary, const std::string& error) {
  if (!error.empty()) return "failed";
  return summary.converged ? "converged" : "not_converged";
}

void SolveOne(const BundleAdjusterOptions& options, const char* frame, Map* map,
              AdjustmentSummary* summary, std::string* failure) {
  if (Adjust(options, ProblemSelection(), map, summary, failure)) return;
  if (failure->empty()) *failure = "unknown failure";
  if (!(summary->initial_cost >= 0.0)) summary->initial_cost = kNaN;  // Ceres' -1: not evaluated.
  summary->final_cost = kNaN;
  summary->rms_reprojection_px = kNaN;
  summary->converged = false;
  std::cerr << "rba_bench: warning: " << frame << "-frame solve with " << map->num_keyframes()
            << " keyframes failed: " << *failure << "\n";
}

// Solves both maps in place (same options) and fills the metrics that need no ground truth. A
// failed solve is recorded in the row (and reported on stderr), not fatal: a benchmark reports
// divergence as a result.
void SolveBoth(const BundleAdjusterOptions& options, Map* global, Map* relative, Row* row) {
  row->keyframes = relative->num_keyframes();
  row->landmarks = relative->num_landmarks();
  row->observations = relative->num_measurements();
  row->tree = ComputeTreeStatistics(*relative);
  SolveOne(options, "global", global, &row->global, &row->global_error);
  SolveOne(options, "relative", relative, &row->relative, &row->relative_error);
  if (row->global_error.empty() && row->relative_error.empty()) {
    row->normalized_distance = NormalizedKeyframeDistance(*global, *relative);
  }
}

// Position RMSEs against the ground truth, for the solves that did not fail.
void SetPositionRmse(const Map& global, const Map& relative, const SubMap* sub,
                     const std::vector<Rigid3d>& truth, Row* row) {
  if (row->global_error.empty()) row->global_position_rmse = PositionRmse(global, sub, truth);
  if (row->relative_error.empty()) {
    row->relative_position_rmse = PositionRmse(relative, sub, truth);
  }
}

std::string CsvNumber(double v) {
  if (!std::isfinite(v)) return "";
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.10g", v);
  return buffer;
}

const char* const kCsvColumns =
    "keyframes,landmarks,observations,global_initial_cost,global_final_cost,"
    "relative_initial_cost,relative_final_cost,cost_difference,relative_difference_percent,"
    "global_rms_px,relative_rms_px,normalized_keyframe_distance,global_iterations,"
    "relative_iterations,global_seconds,relative_seconds,tree_max_depth,mean_chain_length,"
    "max_chain_length,global_setup_seconds,relative_setup_seconds,global_status,"
    "relative_status,global_position_rmse_m,relative_position_rmse_m";

std::string Csv(const std::vector<Row>& rows, const std::string& input, const std::string& mode) {
  std::ostringstream out;
  out << "# rba_bench: global-frame vs relative-frame bundle adjustment; input " << input
      << ", mode " << mode << ".\n"
      << "# Costs are Ceres costs, the 'total reprojection error': 1/2 the sum over the\n"
      << "# measurements not flagged as outliers (synthetic outliers are not flagged: the loss\n"
      << "# handles them) of the robustified squared residuals (pixel error / sigma).\n"
      << "# cost_difference = global_final_cost - relative_final_cost;\n"
      << "# relative_difference_percent = 100 * cost_difference / global_final_cost.\n"
      << "# rms_px: final RMS reprojection error, pixels. normalized_keyframe_distance: mean over\n"
      << "# child keyframes k of parent a in the relative tree of |t_R - t_G| / |t_R|, t = the\n"
      << "# translation of T_a_k from each solution. seconds: ceres::Solve wall time;\n"
      << "# iterations: LM steps, successful or not. tree_max_depth, *_chain_length: the\n"
      << "# relative tree. *_status: converged, not_converged (e.g. iteration limit) or failed\n"
      << "# (Ceres could not evaluate the start or solve: cost and rms left empty).\n"
      << "# position_rmse_m: keyframe positions against ground truth (synthetic input only).\n"
      << kCsvColumns << "\n";
  for (const Row& r : rows) {
    out << r.keyframes << "," << r.landmarks << "," << r.observations << ","
        << CsvNumber(r.global.initial_cost) << "," << CsvNumber(r.global.final_cost) << ","
        << CsvNumber(r.relative.initial_cost) << "," << CsvNumber(r.relative.final_cost) << ","
        << CsvNumber(r.cost_difference()) << "," << CsvNumber(r.difference_percent()) << ","
        << CsvNumber(r.global.rms_reprojection_px) << ","
        << CsvNumber(r.relative.rms_reprojection_px) << "," << CsvNumber(r.normalized_distance)
        << "," << r.global.iterations << "," << r.relative.iterations << ","
        << CsvNumber(r.global.solve_seconds) << "," << CsvNumber(r.relative.solve_seconds) << ","
        << r.tree.max_depth << "," << CsvNumber(r.tree.mean_chain_length) << ","
        << r.tree.max_chain_length << "," << CsvNumber(r.global.setup_seconds) << ","
        << CsvNumber(r.relative.setup_seconds) << "," << Status(r.global, r.global_error) << ","
        << Status(r.relative, r.relative_error) << "," << CsvNumber(r.global_position_rmse) << ","
        << CsvNumber(r.relative_position_rmse) << "\n";
  }
  return out.str();
}

void PrintHeader() {
  std::printf("%5s %7s %8s %13s %13s %10s %9s %9s %4s %4s %8s %8s %5s %5s %4s\n", "kf", "lms",
              "obs", "global_cost", "rel_cost", "diff", "diff%", "kf_dist", "it_g", "it_r",
              "t_g[s]", "t_r[s]", "depth", "chain", "g/r");
}

void PrintRow(const Row& r) {
  // C: converged, N: not converged, F: failed.
  const char g = static_cast<char>(std::toupper(Status(r.global, r.global_error)[0]));
  const char rel = static_cast<char>(std::toupper(Status(r.relative, r.relative_error)[0]));
  std::printf(
      "%5zu %7zu %8zu %13.6g %13.6g %10.3g %9.2e %9.2e %4d %4d %8.3f %8.3f %5d %5.2f  %c/%c\n",
      r.keyframes, r.landmarks, r.observations, r.global.final_cost, r.relative.final_cost,
      r.cost_difference(), r.difference_percent(), r.normalized_distance, r.global.iterations,
      r.relative.iterations, r.global.solve_seconds, r.relative.solve_seconds, r.tree.max_depth,
      r.tree.mean_chain_length, g, rel);
  std::fflush(stdout);
}

const char* const kGlobalColor = "#d62728";  // As in the paper: global red, relative blue.
const char* const kRelativeColor = "#1f77b4";

// Adds the four plots to the run's outputs and to its page; x is the number of keyframes.
bool AddPlots(const std::vector<Row>& rows, const std::string& input, OutputSet* set,
              HtmlPage* page, std::string* error) {
  std::vector<double> x, g_cost, r_cost, diff, dist, g_time, r_time, g_it, r_it;
  for (const Row& r : rows) {
    x.push_back(static_cast<double>(r.keyframes));
    g_cost.push_back(r.global.final_cost);
    r_cost.push_back(r.relative.final_cost);
    diff.push_back(r.cost_difference());
    dist.push_back(r.normalized_distance);
    g_time.push_back(r.global.solve_seconds);
    r_time.push_back(r.relative.solve_seconds);
    g_it.push_back(r.global.iterations);
    r_it.push_back(r.relative.iterations);
  }
  const bool markers = rows.size() <= 30;
  const std::string subtitle = " (" + input + ")";
  struct Output {
    std::string name;
    SvgPlot plot;
    std::string caption;
  };
  std::vector<Output> outputs;

  SvgPlot error_plot("Total reprojection error" + subtitle, "keyframes");
  SvgPanel& cost = error_plot.AddPanel("final cost (1/2 sum sq. residuals)");
  cost.AddSeries("global frame", x, g_cost, kGlobalColor, markers);
  cost.AddSeries("relative frame", x, r_cost, kRelativeColor, markers);
  error_plot.AddPanel("global - relative").AddSeries("difference", x, diff, "#333333", markers);
  outputs.push_back(
      {"reprojection_error.svg", error_plot,
       "The final cost of each step's solve in the global and the relative frame, and "
       "their difference."});

  SvgPlot distance_plot("Normalized keyframe distance, global vs relative" + subtitle, "keyframes");
  distance_plot.AddPanel("mean |t_R - t_G| / |t_R|")
      .AddSeries("normalized distance", x, dist, "#2ca02c", markers);
  outputs.push_back({"keyframe_distance.svg", distance_plot,
                     "How far apart the two solutions' keyframe positions are, relative to their "
                     "distance from the origin."});

  SvgPlot time_plot("Time to convergence" + subtitle, "keyframes");
  SvgPanel& time = time_plot.AddPanel("ceres::Solve seconds");
  time.AddSeries("global frame", x, g_time, kGlobalColor, markers);
  time.AddSeries("relative frame", x, r_time, kRelativeColor, markers);
  outputs.push_back(
      {"time.svg", time_plot, "Wall time of ceres::Solve at each step, in each frame."});

  SvgPlot iteration_plot("Steps to convergence" + subtitle, "keyframes");
  SvgPanel& iterations = iteration_plot.AddPanel("LM iterations");
  iterations.AddSeries("global frame", x, g_it, kGlobalColor, markers);
  iterations.AddSeries("relative frame", x, r_it, kRelativeColor, markers);
  outputs.push_back({"iterations.svg", iteration_plot,
                     "Levenberg-Marquardt iterations of each step's solve, in each frame."});

  for (const Output& output : outputs) {
    if (!set->Add(output.name, output.plot.ToSvg(), error)) return false;
    page->AddPlot(output.name, output.caption, output.plot);
  }
  return true;
}

bool CheckFlags(bool is_bal, std::string* mode, std::string* error) {
  auto fail = [error](const std::string& message) {
    *error = message;
    return false;
  };
  if (FLAGS_out.empty()) return fail("--out=DIR is required");
  if (mode->empty()) *mode = is_bal ? "single" : "incremental";
  if (*mode != "single" && *mode != "incremental") {
    return fail("--mode must be single or incremental, got '" + *mode + "'");
  }
  if (FLAGS_start_keyframes < 2) {
    return fail("--start_keyframes must be >= 2, got " + std::to_string(FLAGS_start_keyframes));
  }
  if (FLAGS_step < 1) return fail("--step must be >= 1, got " + std::to_string(FLAGS_step));
  return true;
}

int Run() {
  const auto run_start = std::chrono::steady_clock::now();
  std::string error;
  BundleAdjusterOptions options;
  if (!SolverOptionsFromFlags(&options, &error)) return Fail(error);
  ParentRuleOptions tree;
  if (!TreeOptionsFromFlags(&tree, &error)) return Fail(error);
  const bool is_bal = !FLAGS_bal.empty();
  std::string mode = FLAGS_mode;
  if (!CheckFlags(is_bal, &mode, &error)) return Fail(error);

  AdjustmentInput loaded;
  if (!LoadAdjustmentInput(tree, &options, &loaded, &error)) return Fail(error);
  Map input = std::move(loaded.start);
  const SyntheticScene& synthetic = loaded.synthetic;
  std::string input_name = loaded.name;
  const size_t num_keyframes = input.num_keyframes();
  if (mode == "incremental" && static_cast<size_t>(FLAGS_start_keyframes) > num_keyframes) {
    return Fail("--start_keyframes=" + std::to_string(FLAGS_start_keyframes) +
                " exceeds the input's " + std::to_string(num_keyframes) + " keyframes");
  }
  // Every file the tool writes into --out, summary.json (its report) last.
  OutputSet outputs(FLAGS_out, {"bench.csv", "reprojection_error.svg", "keyframe_distance.svg",
                                "time.svg", "iterations.svg", "report.html", "summary.json"});
  if (!outputs.CheckWritable(&error)) return Fail("--out: " + error);
  if (tree.max_children > 0) input_name += ", max_children " + std::to_string(tree.max_children);

  std::vector<Row> rows;
  PrintHeader();
  if (mode == "single") {
    // Both frames from the same start: the input, re-expressed exactly.
    Map global = ToGlobalFrame(input);
    Map relative = ToRelativeFrame(input, tree);
    Row row;
    SolveBoth(options, &global, &relative, &row);
    if (!is_bal) SetPositionRmse(global, relative, nullptr, synthetic.T_world_keyframe, &row);
    PrintRow(row);
    rows.push_back(row);
  } else {
    std::vector<size_t> steps;
    for (size_t n = FLAGS_start_keyframes; n < num_keyframes; n += FLAGS_step) steps.push_back(n);
    steps.push_back(num_keyframes);
    // Each frame's latest estimate of everything; new parts come from the input.
    FrameState global_state = StateOf(input);
    FrameState relative_state = global_state;
    for (size_t n : steps) {
      const SubMap sub = SelectFirstKeyframes(input, n, tree);
      Map global = BuildSubMap(input, sub, global_state, sub.global_parents, sub.global_references);
      Map relative =
          BuildSubMap(input, sub, relative_state, sub.relative_parents, sub.relative_references);
      Row row;
      SolveBoth(options, &global, &relative, &row);
      // A failed solve left its map at the start values, which are stored as they were.
      StoreSolution(global, sub, &global_state);
      StoreSolution(relative, sub, &relative_state);
      if (!is_bal) SetPositionRmse(global, relative, &sub, synthetic.T_world_keyframe, &row);
      PrintRow(row);
      rows.push_back(row);
    }
  }
  const double total_seconds = SecondsSince(run_start);

  if (!outputs.Add("bench.csv", Csv(rows, input_name, mode), &error)) return Fail(error);
  HtmlPage page("rba_bench: global vs relative frame (" + input_name + ", " + mode + ")");
  if (!AddPlots(rows, input_name, &outputs, &page, &error)) return Fail(error);

  const Row& last = rows.back();
  JsonReport report;
  report.Set("input", is_bal ? FLAGS_bal : "synthetic:" + FLAGS_synthetic);
  report.Set("mode", mode);
  report.Set("steps", rows.size());
  report.Set("keyframes", last.keyframes);
  report.Set("landmarks", last.landmarks);
  report.Set("observations", last.observations);
  report.Set("global_initial_cost", last.global.initial_cost);
  report.Set("global_final_cost", last.global.final_cost);
  report.Set("relative_initial_cost", last.relative.initial_cost);
  report.Set("relative_final_cost", last.relative.final_cost);
  report.Set("cost_difference", last.cost_difference());
  report.Set("relative_difference_percent", last.difference_percent());
  report.Set("global_rms_px", last.global.rms_reprojection_px);
  report.Set("relative_rms_px", last.relative.rms_reprojection_px);
  report.Set("normalized_keyframe_distance", last.normalized_distance);
  report.Set("global_iterations", last.global.iterations);
  report.Set("relative_iterations", last.relative.iterations);
  report.Set("global_seconds", last.global.solve_seconds);
  report.Set("relative_seconds", last.relative.solve_seconds);
  report.Set("global_status", Status(last.global, last.global_error));
  report.Set("relative_status", Status(last.relative, last.relative_error));
  int global_failures = 0;
  int relative_failures = 0;
  for (const Row& r : rows) {
    global_failures += r.global_error.empty() ? 0 : 1;
    relative_failures += r.relative_error.empty() ? 0 : 1;
  }
  report.Set("global_failed_steps", global_failures);
  report.Set("relative_failed_steps", relative_failures);
  report.Set("tree_max_depth", last.tree.max_depth);
  report.Set("mean_chain_length", last.tree.mean_chain_length);
  report.Set("max_chain_length", last.tree.max_chain_length);
  if (!is_bal) {
    report.Set("global_position_rmse_m", last.global_position_rmse);
    report.Set("relative_position_rmse_m", last.relative_position_rmse);
  }
  report.Set("linear_solver", LinearSolverName(options));
  report.Set("num_threads", options.solver.num_threads);
  report.Set("loss", LossTypeName(options.loss));
  report.Set("loss_scale", options.loss_scale);
  report.Set("optimize_intrinsics", options.optimize_intrinsics);
  report.Set("max_children", tree.max_children);
  report.Set("min_shared_landmarks", tree.min_shared_landmarks);
  report.Set("total_seconds", total_seconds);
  page.AddTable("Summary (summary.json)", report);
  if (!outputs.Add("report.html", page.ToHtml(), &error)) return Fail(error);
  if (!outputs.Commit("summary.json", report, &error)) return Fail(error);
  std::printf(
      "%zu steps in %.2f s; wrote %s/{bench.csv,summary.json,reprojection_error.svg,"
      "keyframe_distance.svg,time.svg,iterations.svg,report.html}\n",
      rows.size(), total_seconds, FLAGS_out.c_str());
  return 0;
}

}  // namespace
}  // namespace rba

int main(int argc, char** argv) {
  gflags::SetUsageMessage(
      "Compares global- and relative-frame bundle adjustment on a BAL file or a synthetic "
      "scene; writes bench.csv, SVG plots and summary.json to --out (see --helpshort).");
  // The paper compares the frames on the tracker's matches, outliers already removed.
  gflags::SetCommandLineOptionWithMode("outliers", "0", gflags::SET_FLAGS_DEFAULT);
  rba::ParseToolFlags(
      {"rba_bench",
       "Compares global-frame and relative-frame bundle adjustment on one input "
       "(paper, section 4).\n  rba_bench --bal=problem.txt --mode=single --out=DIR\n"
       "  rba_bench --synthetic=loop --keyframes=60 --out=DIR",
       ""},
      &argc, &argv);
  google::InitGoogleLogging(argv[0]);
  if (argc > 1) return rba::Fail(std::string("unexpected argument '") + argv[1] + "'");
  return rba::Run();
}
