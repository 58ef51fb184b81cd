// rba_eval: compares an estimated trajectory with ground truth, after associating the poses by
// timestamp and aligning the estimate in Sim(3) (monocular, default) or SE(3): prints the
// absolute trajectory error (ATE) statistics, the scale found and the relative pose error (RPE),
// and writes them as a JSON report.
//
//   rba_eval --estimate=est.txt --groundtruth=groundtruth.txt --json=eval.json
//   rba_eval --estimate=est.txt --format=kitti --groundtruth=poses/06.txt
//            --groundtruth_format=kitti --kitti_times=sequences/06/times.txt
//   rba_eval --estimate=est.txt --groundtruth=mav0/state_groundtruth_estimate0/data.csv
//            --groundtruth_format=euroc --T_BS_yaml=mav0/cam0/sensor.yaml
//
//   rba_eval --estimate=video_run/trajectory.txt --groundtruth=gt_by_frame.txt --time_scale=30
//
// Association: by timestamp (the estimate's times through --time_scale and --time_offset first)
// or, with --associate=index, the i-th pose of each file. Fewer than --min_matched of the
// estimated poses matched is an error: two clocks that disagree pair a few poses by chance and
// give a small, meaningless ATE. --aligned writes the estimate after the alignment (TUM).
//
// JSON keys: ate_rmse_m, ate_mean_m, ate_median_m, ate_max_m, matched, scale, rpe_rmse_m (null
// when --rpe_delta=0), and the inputs and options. Errors: a message on stderr and exit 1.
#include <gflags/gflags.h>
#include <glog/logging.h>

#include <cmath>
#include <cstdio>
#include <iostream>
#include <limits>
#include <opencv2/core/version.hpp>
#include <string>

#include "frontend/dataset.h"
#include "rba/stamped_pose.h"
#include "rba/trajectory_io.h"
#include "tools/json_report.h"
#include "tools/tool_flags.h"

DEFINE_string(estimate, "", "Estimated trajectory (camera to world).");
DEFINE_string(groundtruth, "", "Ground truth trajectory.");
DEFINE_string(format, "tum", "Format of --estimate: tum or kitti.");
DEFINE_string(groundtruth_format, "tum", "Format of --groundtruth: tum, kitti or euroc.");
DEFINE_string(kitti_times, "",
              "times.txt for the files in KITTI format (otherwise their timestamps are the "
              "frame numbers).");
DEFINE_string(T_BS_yaml, "",
              "EuRoC ground truth: the camera's sensor.yaml, whose T_BS turns the body poses into "
              "camera poses (without it the body poses are compared).");
DEFINE_double(max_dt, 0.02, "Largest timestamp difference of an associated pair, seconds.");
DEFINE_string(associate, "time",
              "How poses are paired: time (nearest timestamp within --max_dt) or index (the "
              "i-th pose of the estimate with the i-th of the ground truth).");
DEFINE_double(time_scale, 1.0,
              "The estimate's timestamps are multiplied by this before association (e.g. 30 "
              "for a video run stamped k/30 s against ground truth numbered by frame).");
DEFINE_double(time_offset, 0.0,
              "Seconds added to the estimate's timestamps (after --time_scale) before "
              "association.");
DEFINE_double(min_matched, 0.5,
              "Fail when fewer than this share of the estimated poses match a ground truth "
              "pose (0: accept any number from 2).");
DEFINE_string(aligned, "",
              "Write the estimate after the alignment to this file (TUM; ground truth frame and "
              "units, the estimate's timestamps as given).");
DEFINE_string(alignment, "sim3", "Alignment of the estimate: sim3 (with scale) or se3.");
DEFINE_int32(rpe_delta, 1, "RPE over pairs this many matched frames apart (0: no RPE).");
DEFINE_double(rpe_delta_m, 0.0,
              "If > 0, RPE over pairs this many metres of ground truth travel apart instead.");
DEFINE_int32(scale_window, 0,
             "Scale drift: Sim(3) scale and pose spacing (against the ground truth) over "
             "consecutive windows of this many matched poses (0: off).");
DEFINE_string(json, "", "Write the results to this JSON file.");

namespace rba {
namespace {

int Fail(const std::string& message) {
  std::cerr << "rba_eval: " << message << "\n";
  return 1;
}

bool ReadTrajectory(const std::string& path, const std::string& format, Trajectory* trajectory,
                    std::string* error) {
  if (format == "tum") return ReadTumTrajectory(path, trajectory, error);
  if (format == "kitti") return ReadKittiTrajectory(path, FLAGS_kitti_times, trajectory, error);
  if (format == "euroc") {
    Trajectory body;
    if (!ReadEurocGroundTruth(path, &body, error)) return false;
    if (FLAGS_T_BS_yaml.empty()) {
      std::cerr << "rba_eval: note: no --T_BS_yaml, comparing with the EuRoC body (IMU) poses\n";
      *trajectory = body;
      return true;
    }
    EurocCameraSensor sensor;
    if (!ReadEurocSensorYaml(FLAGS_T_BS_yaml, /*need_camera=*/false, &sensor, error)) {
      return false;
    }
    *trajectory = BodyToCameraTrajectory(body, sensor.T_BS);
    return true;
  }
  *error = "unknown format '" + format + "'";
  return false;
}

int Run() {
  if (FLAGS_estimate.empty()) return Fail("--estimate is required");
  if (FLAGS_groundtruth.empty()) return Fail("--groundtruth is required");
  if (FLAGS_format != "tum" && FLAGS_format != "kitti") {
    return Fail("--format must be tum or kitti, got '" + FLAGS_format + "'");
  }
  if (FLAGS_groundtruth_format != "tum" && FLAGS_groundtruth_format != "kitti" &&
      FLAGS_groundtruth_format != "euroc") {
    return Fail("--groundtruth_format must be tum, kitti or euroc, got '" +
                FLAGS_groundtruth_format + "'");
  }
  if (!FLAGS_T_BS_yaml.empty() && FLAGS_groundtruth_format != "euroc") {
    return Fail("--T_BS_yaml applies to --groundtruth_format=euroc only");
  }
  if (FLAGS_alignment != "sim3" && FLAGS_alignment != "se3") {
    return Fail("--alignment must be sim3 or se3, got '" + FLAGS_alignment + "'");
  }
  if (!(FLAGS_max_dt >= 0.0)) return Fail("--max_dt must be >= 0");
  if (FLAGS_associate != "time" && FLAGS_associate != "index") {
    return Fail("--associate must be time or index, got '" + FLAGS_associate + "'");
  }
  if (!(FLAGS_time_scale > 0.0) || !std::isfinite(FLAGS_time_scale)) {
    return Fail("--time_scale must be a positive number");
  }
  if (!std::isfinite(FLAGS_time_offset)) return Fail("--time_offset must be finite");
  if (!(FLAGS_min_matched >= 0.0 && FLAGS_min_matched <= 1.0)) {
    return Fail("--min_matched must be in [0, 1]");
  }
  if (FLAGS_rpe_delta < 0) return Fail("--rpe_delta must be >= 0");
  if (!(FLAGS_rpe_delta_m >= 0.0)) return Fail("--rpe_delta_m must be >= 0");
  if (FLAGS_scale_window < 0 || FLAGS_scale_window == 1) {
    return Fail("--scale_window must be 0 (off) or >= 2, got " +
                std::to_string(FLAGS_scale_window));
  }

  std::string error;
  Trajectory estimate;
  Trajectory groundtruth;
  if (!ReadTrajectory(FLAGS_estimate, FLAGS_format, &estimate, &error) ||
      !ReadTrajectory(FLAGS_groundtruth, FLAGS_groundtruth_format, &groundtruth, &error)) {
    return Fail(error);
  }

  const Trajectory as_given = estimate;
  for (StampedPose& pose : estimate) {
    pose.timestamp = pose.timestamp * FLAGS_time_scale + FLAGS_time_offset;
  }
  AteOptions ate_options;
  ate_options.max_dt = FLAGS_max_dt;
  ate_options.with_scale = FLAGS_alignment == "sim3";
  ate_options.by_index = FLAGS_associate == "index";
  ate_options.min_matched_fraction = FLAGS_min_matched;
  AteResult ate;
  if (!ComputeAte(estimate, groundtruth, ate_options, &ate, &error)) {
    if (!ate_options.by_index) {
      error +=
          ". If the two clocks differ (a video or folder run is stamped k/fps s, ground truth "
          "may count frames), give --time_scale and --time_offset, or --associate=index";
    }
    return Fail(error);
  }
  if (!ate_options.with_scale) {
    // A monocular estimate has an arbitrary scale, which SE(3) keeps: say how far off it is.
    AteOptions sim3 = ate_options;
    sim3.with_scale = true;
    AteResult scaled;
    if (ComputeAte(estimate, groundtruth, sim3, &scaled, &error) &&
        std::abs(std::log(scaled.scale)) > std::log(1.05)) {
      std::fprintf(stderr,
                   "rba_eval: note: the estimate's scale is %.4g of the ground truth's; SE(3) "
                   "alignment keeps it, so this ATE mostly measures the scale. A monocular run "
                   "has an arbitrary scale: use --alignment=sim3 (ATE %.4g m).\n",
                   1.0 / scaled.scale, scaled.rmse);
    }
  }
  if (!FLAGS_aligned.empty() &&
      !WriteTumTrajectory(FLAGS_aligned, TransformTrajectory(ate.alignment, as_given), &error)) {
    return Fail(error);
  }

  const bool with_rpe = FLAGS_rpe_delta > 0 || FLAGS_rpe_delta_m > 0.0;
  RpeResult rpe;
  if (with_rpe) {
    RpeOptions rpe_options;
    rpe_options.delta_frames = FLAGS_rpe_delta;
    rpe_options.delta_metres = FLAGS_rpe_delta_m;
    if (!ComputeRpe(TransformTrajectory(ate.alignment, estimate), groundtruth, ate.matches,
                    rpe_options, &rpe, &error)) {
      return Fail(error);
    }
  }

  std::vector<ScaleWindow> profile;
  if (FLAGS_scale_window > 0 && !ComputeScaleProfile(estimate, groundtruth, ate.matches,
                                                     FLAGS_scale_window, &profile, &error)) {
    return Fail(error);
  }

  std::printf("estimate: %s (%zu poses), ground truth: %s (%zu poses)\n", FLAGS_estimate.c_str(),
              estimate.size(), FLAGS_groundtruth.c_str(), groundtruth.size());
  if (FLAGS_associate == "index") {
    std::printf("alignment: %s, associated by index\n", FLAGS_alignment.c_str());
  } else {
    std::printf("alignment: %s, max_dt: %g s\n", FLAGS_alignment.c_str(), FLAGS_max_dt);
  }
  std::printf("matched: %zu\n", ate.matched);
  std::printf("scale: %.9g\n", ate.scale);
  std::printf("ate_rmse_m: %.9g\n", ate.rmse);
  std::printf("ate_mean_m: %.9g\n", ate.mean);
  std::printf("ate_median_m: %.9g\n", ate.median);
  std::printf("ate_max_m: %.9g\n", ate.max);
  if (with_rpe) {
    if (FLAGS_rpe_delta_m > 0.0) {
      std::printf("rpe over %g m of travel: %zu pairs\n", FLAGS_rpe_delta_m, rpe.pairs);
    } else {
      std::printf("rpe over %d frames: %zu pairs\n", FLAGS_rpe_delta, rpe.pairs);
    }
    std::printf("rpe_rmse_m: %.9g\n", rpe.translation_rmse);
    std::printf("rpe_rotation_rmse_deg: %.9g\n", rpe.rotation_rmse_deg);
  } else {
    std::printf("rpe: not computed (--rpe_delta=0)\n");
  }

  if (!profile.empty()) {
    std::printf(
        "scale windows of %d poses (scale: ground truth / estimate, Sim(3) per window; "
        "spacing: estimate / ground truth path length, x the global scale):\n",
        FLAGS_scale_window);
    std::printf("  first_time  poses  scale  scale/first  spacing\n");
    for (const ScaleWindow& w : profile) {
      std::printf("  %10.3f  %5zu  %.4f  %.4f  %.4f\n", w.groundtruth_time, w.count, w.scale,
                  w.scale / profile[0].scale, w.spacing_ratio * ate.scale);
    }
  }

  if (!FLAGS_json.empty()) {
    JsonReport report;
    report.Set("estimate", FLAGS_estimate);
    report.Set("groundtruth", FLAGS_groundtruth);
    report.Set("alignment", FLAGS_alignment);
    report.Set("max_dt_s", FLAGS_max_dt);
    report.Set("associate", FLAGS_associate);
    report.Set("time_scale", FLAGS_time_scale);
    report.Set("time_offset_s", FLAGS_time_offset);
    report.Set("estimate_poses", estimate.size());
    report.Set("groundtruth_poses", groundtruth.size());
    report.Set("matched", ate.matched);
    report.Set("scale", ate.scale);
    report.Set("ate_rmse_m", ate.rmse);
    report.Set("ate_mean_m", ate.mean);
    report.Set("ate_median_m", ate.median);
    report.Set("ate_max_m", ate.max);
    const double nan = std::numeric_limits<double>::quiet_NaN();
    report.Set("rpe_delta_frames", FLAGS_rpe_delta_m > 0.0 ? 0 : FLAGS_rpe_delta);
    report.Set("rpe_delta_m", FLAGS_rpe_delta_m);
    report.Set("rpe_pairs", with_rpe ? rpe.pairs : size_t{0});
    report.Set("rpe_rmse_m", with_rpe ? rpe.translation_rmse : nan);
    report.Set("rpe_rotation_rmse_deg", with_rpe ? rpe.rotation_rmse_deg : nan);
    if (!profile.empty()) {
      std::vector<double> times, scales, spacing;
      for (const ScaleWindow& w : profile) {
        times.push_back(w.groundtruth_time);
        scales.push_back(w.scale);
        spacing.push_back(w.spacing_ratio * ate.scale);
      }
      report.Set("scale_window", FLAGS_scale_window);
      report.Set("scale_window_times", times);
      report.Set("scale_window_scales", scales);
      report.Set("scale_window_spacing", spacing);
    }
    if (!report.Write(FLAGS_json, &error)) return Fail(error);
  }
  return 0;
}

}  // namespace
}  // namespace rba

int main(int argc, char** argv) {
  rba::ParseToolFlags({"rba_eval",
                       "Compares an estimated trajectory with ground truth: ATE after Sim(3) or "
                       "SE(3) alignment, RPE.\n"
                       "  rba_eval --estimate=out/trajectory.txt --groundtruth=groundtruth.txt",
                       "OpenCV " CV_VERSION},
                      &argc, &argv);
  google::InitGoogleLogging(argv[0]);
  if (argc > 1) return rba::Fail(std::string("unexpected argument '") + argv[1] + "'");
  return rba::Run();
}
