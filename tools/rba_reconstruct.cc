// rba_reconstruct: a monocular image sequence in, the camera trajectory and a 3D map out.
//
//   rba_reconstruct --dataset=tum --path=../shared/data/vamr/desk_checkerboard_736 --out=out/desk
//
// Writes to --out: trajectory.txt (every tracked frame, TUM format, camera in world),
// keyframes.txt (same format), map.ply (landmarks and keyframe centres) and report.json.
#include <gflags/gflags.h>
#include <glog/logging.h>
#include <sys/stat.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <string>

#include "frontend/dataset.h"
#include "frontend/slam_system.h"
#include "rba/trajectory_io.h"
#include "tools/json_report.h"
#include "tools/run_outputs.h"
#include "tools/solver_flags.h"

DEFINE_string(dataset, "tum", "Dataset layout: tum, euroc, kitti, folder or video.");
DEFINE_string(path, "", "Dataset path (see frontend/dataset.h for each layout).");
DEFINE_string(out, "", "Output directory (created if missing).");
DEFINE_string(calibration, "", "YAML calibration overriding the dataset's own.");
DEFINE_int32(first_frame, 0, "First frame to process.");
DEFINE_int32(last_frame, -1, "Last frame to process (inclusive; -1: all).");
DEFINE_int32(step, 1, "Process every step-th frame.");
DEFINE_string(frame, "relative", "Bundle adjustment frame: relative or global.");
DEFINE_int32(keyframe_min_frames, 10, "At least this many frames between keyframes.");
DEFINE_double(keyframe_translation, 0.08,
              "Keyframe when the camera has moved this share of "
              "the median scene depth from every keyframe.");
DEFINE_int32(full_ba_interval, 5, "A full adjustment every this many keyframes.");
DEFINE_bool(stop_on_missing_image, false, "Stop at an unreadable image instead of skipping it.");
DEFINE_bool(progress, true, "Print progress while running.");
DEFINE_bool(verbose, false, "Print a line for every frame.");
DEFINE_double(coarse_radius, 40.0, "Coarse tracking stage search radius, level-0 pixels.");
DEFINE_double(fine_radius, 8.0, "Fine tracking stage search radius, level-0 pixels.");
DEFINE_double(
    good_fraction, 0.2,
    "Tracking is good (keyframes allowed) when this share of the searched landmarks is found.");
DEFINE_bool(threaded_mapping, false,
            "Map keyframes in a mapping thread while tracking goes on, as PTAM does. Off by "
            "default, so that a run is deterministic (each keyframe mapped right after its "
            "frame).");
DEFINE_bool(wait_for_mapper, true,
            "With --threaded_mapping: hold the next frame while three keyframes wait to be "
            "mapped (offline; false drops keyframes instead, as a live system must).");
DEFINE_int32(keyframe_search_budget, 3000,
             "Landmarks searched again in each new keyframe (0: only those the tracker found).");
DEFINE_double(lost_fraction, 0.08, "Tracking is lost below this share.");
DEFINE_double(max_dt, 0.02, "Ground-truth association tolerance, seconds.");

namespace rba {
namespace {

int Fail(const std::string& message) {
  std::cerr << "rba_reconstruct: " << message << "\n";
  return 1;
}

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t i = std::min(v.size() - 1, static_cast<size_t>(q * (v.size() - 1) + 0.5));
  return v[i];
}

int Run() {
  std::string error;
  if (FLAGS_path.empty()) return Fail("--path is required");
  if (FLAGS_out.empty()) return Fail("--out is required");
  if (FLAGS_frame != "relative" && FLAGS_frame != "global") {
    return Fail("--frame must be relative or global, got '" + FLAGS_frame + "'");
  }
  DatasetOptions dataset_options;
  dataset_options.type = FLAGS_dataset;
  dataset_options.path = FLAGS_path;
  dataset_options.calibration_file = FLAGS_calibration;
  dataset_options.first_frame = FLAGS_first_frame;
  dataset_options.last_frame = FLAGS_last_frame;
  dataset_options.step = FLAGS_step;
  std::unique_ptr<Dataset> dataset;
  if (!OpenDataset(dataset_options, &dataset, &error)) return Fail(error);

  SlamOptions options;
  if (!SolverOptionsFromFlags(&options.ba, &error)) return Fail(error);
  if (!TreeOptionsFromFlags(&options.tree, &error)) return Fail(error);
  options.global_frame = FLAGS_frame == "global";
  options.min_frames_between_keyframes = FLAGS_keyframe_min_frames;
  options.keyframe_translation_ratio = FLAGS_keyframe_translation;
  options.full_ba_interval = FLAGS_full_ba_interval;
  options.coarse_radius_px = FLAGS_coarse_radius;
  options.fine_radius_px = FLAGS_fine_radius;
  options.good_fraction = FLAGS_good_fraction;
  options.lost_fraction = FLAGS_lost_fraction;
  options.keyframe_search_budget = FLAGS_keyframe_search_budget;
  options.threaded_mapping = FLAGS_threaded_mapping;
  options.wait_for_mapper = FLAGS_wait_for_mapper;
  if (!options.Check(&error)) return Fail(error);
  if (!MakeDirectories(FLAGS_out, &error)) return Fail(error);

  if (FLAGS_progress) std::printf("%s\n", dataset->description().c_str());
  const auto wall_start = std::chrono::steady_clock::now();
  SlamSystem slam(dataset->camera(), options);
  Trajectory trajectory;
  std::vector<double> tracking_ms, decode_ms;
  int tracked = 0, skipped = 0, lost = 0;
  std::string last_message;
  cv::Mat image;
  for (size_t i = 0; i < dataset->size(); ++i) {
    const auto decode_start = std::chrono::steady_clock::now();
    if (!dataset->LoadImage(i, &image, &error)) {
      if (FLAGS_stop_on_missing_image) return Fail(error);
      std::cerr << "rba_reconstruct: skipping frame " << i << ": " << error << "\n";
      ++skipped;
      continue;
    }
    decode_ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - decode_start)
            .count());
    const FrameResult r = slam.ProcessFrame(image, dataset->timestamp(i));
    if (slam.initialised()) tracking_ms.push_back(r.tracking_ms);
    if (r.tracked) {
      ++tracked;
      trajectory.push_back({dataset->timestamp(i), r.T_world_camera});
    } else if (r.state == TrackingState::kLost) {
      ++lost;
    }
    if (!r.message.empty()) last_message = r.message;
    if (FLAGS_verbose ||
        (FLAGS_progress && (r.new_keyframe || i % 50 == 0 || r.initialised_here))) {
      std::printf(
          "frame %zu/%zu %s: %d/%d found, %.1f ms track, %.1f ms map, %zu keyframes, "
          "%zu landmarks%s%s\n",
          i + 1, dataset->size(), TrackingStateName(r.state), r.found, r.attempted, r.tracking_ms,
          r.mapping_ms, slam.map().num_keyframes(), slam.map().num_landmarks(),
          r.message.empty() ? "" : ": ", r.message.c_str());
    }
  }
  AdjustmentSummary final_summary;
  if (slam.initialised() && !slam.FinalAdjustment(&final_summary, &error)) {
    std::cerr << "rba_reconstruct: final adjustment failed: " << error << "\n";
  }
  const double wall_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();

  JsonReport report;
  report.Set("dataset", FLAGS_dataset);
  report.Set("path", FLAGS_path);
  report.Set("frame", FLAGS_frame);
  report.Set("threaded_mapping", FLAGS_threaded_mapping);
  report.Set("frames", dataset->size());
  report.Set("frames_skipped", skipped);
  report.Set("frames_tracked", tracked);
  report.Set("frames_lost", lost);
  report.Set("initialised", slam.initialised());
  report.Set("init_frame", slam.init_frame());
  report.Set("init_message", slam.init_message());
  size_t landmarks = 0;
  for (const Landmark& lm : slam.map().landmarks()) landmarks += lm.removed ? 0 : 1;
  report.Set("keyframes", slam.initialised() ? slam.map().num_keyframes() : 0);
  report.Set("landmarks", slam.initialised() ? landmarks : 0);
  report.Set("tracking_ms_median", Percentile(tracking_ms, 0.5));
  report.Set("tracking_ms_p95", Percentile(tracking_ms, 0.95));
  report.Set("decode_ms_median", Percentile(decode_ms, 0.5));
  report.Set("ba_ms_median", Percentile(slam.ba_milliseconds(), 0.5));
  report.Set("ba_ms_max", Percentile(slam.ba_milliseconds(), 1.0));
  report.Set("wall_seconds", wall_seconds);
  if (dataset->size() > 1) {
    const double duration = dataset->timestamp(dataset->size() - 1) - dataset->timestamp(0);
    report.Set("sequence_seconds", duration);
    report.Set("real_time_factor", wall_seconds > 0 ? duration / wall_seconds : 0.0);
  }
  report.Set("rms_reprojection_px",
             slam.initialised() ? ComputeReprojectionStats(slam.map()).rms_px : 0.0);
  report.Set("message", last_message);
  if (slam.initialised()) {
    // The cost (1/2 sum of Huber-robustified squared residuals in sigma units, all inlier
    // measurements) of the map as the mapping left it, and after one complete adjustment
    // started from it: the gap is what the mapping's partial adjustments left undone.
    report.Set("total_reprojection_error", final_summary.initial_cost);
    report.Set("full_ba_reprojection_error", final_summary.final_cost);
  }
  if (slam.initialised() && !dataset->ground_truth().empty() && trajectory.size() >= 3) {
    AteOptions ate_options;
    ate_options.max_dt = FLAGS_max_dt;
    AteResult ate;
    if (ComputeAte(trajectory, dataset->ground_truth(), ate_options, &ate, &error)) {
      report.Set("ate_rmse_m", ate.rmse);
      report.Set("ate_matched", ate.matched);
      report.Set("ate_scale", ate.scale);
    } else {
      std::cerr << "rba_reconstruct: no ATE: " << error << "\n";
    }
  }
  // A map built from noise is never written: without initialisation the outputs say so.
  RunOutputs outputs;
  outputs.trajectory = trajectory;
  if (slam.initialised()) {
    outputs.keyframes = slam.KeyframeTrajectory();
    outputs.map = &slam.map();
  }
  outputs.report = &report;
  if (!WriteRunOutputs(FLAGS_out, outputs, &error)) return Fail(error);
  std::printf("%s", report.ToString().c_str());
  if (!slam.initialised()) {
    std::printf("not initialised: %s\n", slam.init_message().c_str());
  }
  return 0;
}

}  // namespace
}  // namespace rba

int main(int argc, char** argv) {
  gflags::SetUsageMessage("Reconstructs a monocular sequence (see --helpshort).");
  gflags::ParseCommandLineFlags(&argc, &argv, true);
  google::InitGoogleLogging(argv[0]);
  if (argc > 1) return rba::Fail(std::string("unexpected argument '") + argv[1] + "'");
  return rba::Run();
}
