// rba_reconstruct: a monocular image sequence in, the camera trajectory and a 3D map out.
//
//   rba_reconstruct --dataset=tum --path=../shared/data/vamr/desk_checkerboard_736 --out=out/desk
//
// Frames are mapped in segments (frontend/segmented_slam.h): after --new_segment_after seconds
// lost, a new map initialises. Writes to --out: trajectory.txt (every frame placed in the
// largest map, TUM format, camera in world; each tracked frame placed again in the finished map
// after the final adjustment, frontend/trajectory_refiner.h; frames no segment placed are placed
// in it after the run, frontend/frame_placer.h), trajectory_segment_N.txt (each other segment's),
// keyframes.txt (same format), map.ply (landmarks and keyframe centres), adjustments.csv,
// insertions.csv, checkpoints.csv (with --checkpoint_every), report.html (tools/html_report.h) and
// report.json (fields in REPORT.md), as one set (tools/output_set.h): report.json last, with
// "complete": true, and the files of an earlier run that this one does not write removed. The first
// SIGINT or SIGTERM stops reading frames; the outputs for the frames processed are written
// ("interrupted": true) and the exit status is 130 or 143. A second one exits at once, the earlier
// outputs left as they were (tools/interrupt.h).
// --load_map starts from a saved map.rbamap (frontend/saved_map.h) instead of initialising.
// --mapping chooses the strategy that adjusts the map behind the frontend (rba/map_adjuster.h).
// Progress and the closing summary go to stderr (tools/run_progress.h); stdout gets the line
// naming the outputs, and the report with --print_report.
#include <gflags/gflags.h>
#include <glog/logging.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <iostream>
#include <map>
#include <memory>
#include <mutex>
#include <opencv2/core/version.hpp>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "frontend/dataset.h"
#include "frontend/frame_placer.h"
#include "frontend/saved_map.h"
#include "frontend/segmented_slam.h"
#include "frontend/slam_system.h"
#include "rba/map_adjuster.h"
#include "rba/trajectory_io.h"
#include "split_map/scism_adjuster.h"
#include "split_map/submap_adjuster.h"
#include "tools/html_report.h"
#include "tools/interrupt.h"
#include "tools/json_report.h"
#include "tools/map_colours.h"
#include "tools/output_set.h"
#include "tools/run_outputs.h"
#include "tools/run_progress.h"
#include "tools/segment_outputs.h"
#include "tools/solver_flags.h"
#include "tools/tool_flags.h"

DEFINE_string(dataset, "tum", "Dataset layout: tum, euroc, kitti, folder or video.");
DEFINE_string(path, "", "Dataset path (see frontend/dataset.h for each layout).");
DEFINE_string(out, "", "Output directory (created if missing).");
DEFINE_string(calibration, "",
              "Calibration overriding the dataset's own: rba's YAML, OpenCV's FileStorage YAML "
              "or a ROS camera_info YAML (README, \"Calibration\").");
DEFINE_string(groundtruth, "",
              "Ground truth for the ATE, replacing the dataset's own (any dataset type): a TUM "
              "trajectory or KITTI poses.");
DEFINE_string(groundtruth_time, "auto",
              "Times of --groundtruth: seconds, frames (0 = the first frame of the sequence) or "
              "auto (frames when they are all whole numbers and the dataset's clock is not).");
DEFINE_int32(first_frame, 0, "First frame to process.");
DEFINE_int32(last_frame, -1, "Last frame to process (inclusive; -1: all).");
DEFINE_int32(step, 1, "Process every step-th frame.");
DEFINE_string(frame, "relative", "Bundle adjustment frame: relative or global.");
DEFINE_int32(keyframe_min_frames, 1, "At least this many frames between keyframes.");
DEFINE_double(keyframe_translation, 0.08,
              "Keyframe when the camera has moved this share of "
              "the median scene depth from every keyframe.");
DEFINE_string(mapping, "ptam",
              "How the map is adjusted after each keyframe: ptam (a local adjustment of the new "
              "keyframe and its 4 nearest, a full one every --full_ba_interval keyframes), full "
              "(a complete adjustment every keyframe), scism (SCISM's split local and bulk maps; "
              "threaded, in a local and a bulk thread, only with --threaded_mapping, otherwise "
              "sequential and deterministic) or submap (conventional submapping: the active submap "
              "adjusted after each keyframe, submaps spawned by adjustment time and joined by "
              "similarity; joins in a thread of their own with --threaded_mapping). full, scism "
              "and submap make at most --max_iterations iterations per adjustment.");
DEFINE_int32(full_ba_interval, 5,
             "--mapping=ptam: a full adjustment every this many keyframes (0: never); with "
             "--threaded_mapping, once due, when no keyframe waits and it can finish an "
             "iteration before the next.");
DEFINE_int32(local_min_keyframes, 14,
             "--mapping=scism: the local map grows to at least this many keyframes (|K_L|min).");
DEFINE_int32(local_max_keyframes, 40,
             "--mapping=scism: while the bulk map is adjusted, the local map grows in place up "
             "to this many keyframes, then its partition moves (|K_L|max).");
DEFINE_int32(local_rebuild_max_keyframes, 80,
             "--mapping=scism: a rebuilt local map never grows by a generation that takes it "
             "past this many keyframes, even below --local_min_keyframes (0: no bound).");
DEFINE_int32(local_min_measurements, 30,
             "--mapping=scism: a local keyframe with fewer local measurements than this is held "
             "constant in the local adjustment (0: none).");
DEFINE_bool(retain_bulk_measurements, false,
            "--mapping=scism: keep the local map's measurements of bulk landmarks in the local "
            "problem, the bulk held constant (the paper's remedy for scale drift; the two "
            "problems are then no longer conditionally independent).");
DEFINE_bool(retain_local_measurements, false,
            "--mapping=scism: keep the measurements that cross the partition and involve bulk "
            "parameters in the bulk problem, the local map held constant (with "
            "--retain_bulk_measurements: each problem minimises every measurement of its "
            "parameters, the other's held; no longer conditionally independent).");
DEFINE_bool(complete_bulk, false,
            "--mapping=scism: the bulk problem adjusts the whole map (every inlier "
            "measurement, the local map free) and only its bulk side is kept; with "
            "--retain_bulk_measurements the local map then fits itself to it (implies "
            "--retain_local_measurements; no longer conditionally independent).");
DEFINE_int32(bulk_nice, 10,
             "--mapping=scism, threaded: added to the bulk adjustment thread's nice value (0 to "
             "19; 0: the tracker's priority), so that the background bulk takes what the "
             "tracker and the local adjustment leave of the cores.");
DEFINE_int32(local_iterations_before_new_keyframe, 2,
             "--mapping=scism with --threaded_mapping: a new keyframe ends a running local "
             "adjustment at the end of an iteration once it has run this many (its values and "
             "outliers kept), so that the next, with the new keyframe, starts sooner (0: never).");
DEFINE_int32(bulk_every, 1,
             "--mapping=scism without --threaded_mapping: a bulk adjustment counts as finished "
             "after this many local ones (the sequential stand-in for a bulk that takes longer).");
DEFINE_int32(checkpoint_every, 0,
             "Every this many keyframes, wait for the mapping, then measure the total cost of "
             "the map and of one complete adjustment of a copy of it (checkpoints.csv; 0: off).");
DEFINE_bool(checkpoint_live, false,
            "--checkpoint_every with --threaded_mapping: measure the map as the mapping threads "
            "have it at that moment, without waiting for them to finish.");
DEFINE_bool(stop_on_missing_image, false, "Stop at an unreadable image instead of skipping it.");
DEFINE_bool(progress, true,
            "Progress on stderr: on a terminal one updating line, otherwise a line every 5 s; "
            "and a summary at the end.");
DEFINE_bool(verbose, false, "A line on stderr for every frame (instead of the progress line).");
DEFINE_bool(print_report, false, "Also print report.json on stdout.");
DEFINE_double(coarse_radius, 0.0,
              "Coarse tracking stage search radius, level-0 pixels (0: adaptive, from the "
              "last frames' prediction errors).");
DEFINE_double(fine_radius, 0.0, "Fine tracking stage search radius, level-0 pixels (0: adaptive).");
DEFINE_double(
    good_fraction, 0.2,
    "Tracking is good (keyframes allowed) when this share of the searched landmarks is found.");
DEFINE_bool(threaded_mapping, false,
            "Map keyframes in a mapping thread while tracking goes on, as PTAM does. Off by "
            "default, so that a run is deterministic (each keyframe mapped right after its "
            "frame).");
DEFINE_bool(wait_for_mapper, true,
            "With --threaded_mapping: hold the next frame while three keyframes wait to be "
            "mapped or the newest one's landmarks are being triangulated (offline; false drops "
            "keyframes instead and tracks beside the triangulation, as a live system must).");
DEFINE_int32(keyframe_search_budget, 3000,
             "Landmarks searched again in each new keyframe (0: only those the tracker found).");
DEFINE_int32(new_landmarks_per_keyframe, 400,
             "At most this many landmarks triangulated in each new keyframe.");
DEFINE_int32(final_ba_threads, 2,
             "With --threaded_mapping, the final adjustment's threads (a fixed count: nothing "
             "else runs then).");
DEFINE_int32(triangulation_threads, 2,
             "Threads of each new keyframe's epipolar scans (the same landmarks with any number).");
DEFINE_double(lost_fraction, 0.08, "Tracking is lost below this share.");
DEFINE_double(outlier_sigma, 3.0,
              "The mapping's adjustments leave out the measurements beyond this many sigma "
              "after a short first solve, solve on without them and flag them outliers (0: off, "
              "the robust loss alone).");
DEFINE_string(matcher, "both",
              "How landmarks are found: patch (PTAM's warped patches), descriptor (ORB) or both "
              "(patches verified by descriptors, descriptors where patches find nothing).");
DEFINE_double(max_dt, 0.02, "Ground-truth association tolerance, seconds.");
DEFINE_int32(forget_pose_frames, 0,
             "Measures relocalisation: at this many frames spread evenly over the sequence (from "
             "a tenth in), the tracker forgets its pose first; relocalisations.csv lists how each "
             "was placed.");
DEFINE_double(
    new_segment_after, 1.0,
    "Seconds (of the frames' timestamps) without a frame placed, once lost, after which "
    "a new segment initialises again (the older ones still try to relocalise each frame).");
DEFINE_bool(join_segments, true,
            "Segments that meet are joined into one map (frontend/segmented_slam.h); false keeps "
            "every segment apart.");
DEFINE_string(load_map, "",
              "A map.rbamap of an earlier run to start from instead of initialising: the "
              "sequence is localised against it (its first frames relocalised, then tracked in "
              "the saved map's world frame and scale) and the map grows with it. The camera "
              "must be the map's.");
DEFINE_bool(refine_trajectory, true,
            "After the final adjustment, place every tracked frame again in the finished map: "
            "its pose optimised against the final positions of the landmarks it was tracked "
            "with (frontend/trajectory_refiner.h); false keeps each frame's pose as it was "
            "tracked.");
DEFINE_bool(place_unplaced, true,
            "After the run, place the frames no segment placed (before the initialisation, or "
            "lost) in the largest map by their descriptors, the map left as it is; they join "
            "trajectory.txt (frames_placed_afterwards in the report).");
DEFINE_bool(export_bal, false, "Also write the map as a BAL problem, map_bal.txt.");
DEFINE_bool(colmap_all_frames, false,
            "The COLMAP model in colmap/ holds every tracked frame as an image (without points), "
            "not only the keyframes.");

namespace rba {
namespace {

int Fail(const std::string& message) {
  std::cerr << "rba_reconstruct: " << message << "\n";
  return 1;
}

const char* SignalName(int signal) { return signal == SIGINT ? "SIGINT" : "SIGTERM"; }

// Every name this tool writes into --out (and removes when a run does not write it).
std::vector<std::string> OutputNames() {
  std::vector<std::string> names = RunOutputNames();
  names.insert(names.end(),
               {"adjustments.csv", "insertions.csv", "checkpoints.csv", "relocalisations.csv",
                "report.html", "report.json", kSegmentTrajectoryPattern});
  return names;
}

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t i = std::min(v.size() - 1, static_cast<size_t>(q * (v.size() - 1) + 0.5));
  return v[i];
}

// Length of the ground truth's path between two times, metres.
double PathLength(const Trajectory& ground_truth, double first, double last) {
  double length = 0.0;
  const StampedPose* previous = nullptr;
  for (const StampedPose& pose : ground_truth) {
    if (pose.timestamp < first || pose.timestamp > last) continue;
    if (previous != nullptr) {
      length += (pose.T_world_camera.t - previous->T_world_camera.t).norm();
    }
    previous = &pose;
  }
  return length;
}

// The --mapping strategy for SlamSystem (null: its default, PTAM's from SlamOptions); false
// with the flag at fault in *error.
bool MappingFromFlags(const SlamOptions& slam, MapAdjusterFactory* factory, std::string* error) {
  *factory = nullptr;
  if (FLAGS_mapping == "ptam") return true;
  if (FLAGS_mapping == "full") {
    const BundleAdjusterOptions ba = slam.ba;
    *factory = [ba](Map* map, std::mutex* map_mutex) -> std::unique_ptr<MapAdjuster> {
      return std::make_unique<FullMapAdjuster>(map, map_mutex, ba);
    };
    return true;
  }
  if (FLAGS_mapping == "scism") {
    if (FLAGS_local_min_keyframes < 1) {
      *error =
          "--local_min_keyframes must be >= 1, got " + std::to_string(FLAGS_local_min_keyframes);
      return false;
    }
    if (FLAGS_local_max_keyframes < FLAGS_local_min_keyframes) {
      *error = "--local_max_keyframes must be >= --local_min_keyframes (" +
               std::to_string(FLAGS_local_min_keyframes) + "), got " +
               std::to_string(FLAGS_local_max_keyframes);
      return false;
    }
    ScismMapperOptions scism;
    scism.schedule.partition.min_local_keyframes = FLAGS_local_min_keyframes;
    scism.schedule.max_local_keyframes = FLAGS_local_max_keyframes;
    scism.ba = slam.ba;
    scism.sequential_bulk_locals = FLAGS_bulk_every;
    scism.local_iterations_before_new_keyframe = FLAGS_local_iterations_before_new_keyframe;
    scism.bulk_nice = FLAGS_bulk_nice;
    scism.schedule.min_keyframe_measurements = FLAGS_local_min_measurements;
    scism.schedule.retain_bulk_measurements = FLAGS_retain_bulk_measurements;
    scism.schedule.retain_local_measurements = FLAGS_retain_local_measurements;
    scism.schedule.complete_bulk = FLAGS_complete_bulk;
    scism.schedule.max_rebuilt_local_keyframes = FLAGS_local_rebuild_max_keyframes;
    if (!scism.Check(error)) return false;
    *factory = [scism](Map* map, std::mutex* map_mutex) -> std::unique_ptr<MapAdjuster> {
      return std::make_unique<ScismMapAdjuster>(map, map_mutex, scism);
    };
    return true;
  }
  if (FLAGS_mapping == "submap") {
    SubmapOptions submap;
    submap.ba = slam.ba;
    if (!submap.Check(error)) return false;
    *factory = [submap](Map* map, std::mutex* map_mutex) -> std::unique_ptr<MapAdjuster> {
      return std::make_unique<SubmapAdjuster>(map, map_mutex, submap);
    };
    return true;
  }
  *error = "--mapping must be ptam, full, scism or submap, got '" + FLAGS_mapping + "'";
  return false;
}

int Run() {
  // Every flag is checked before the dataset is opened, and the dataset before anything is
  // written.
  std::string error;
  if (FLAGS_path.empty()) return Fail("--path is required");
  if (FLAGS_out.empty()) return Fail("--out is required");
  if (FLAGS_frame != "relative" && FLAGS_frame != "global") {
    return Fail("--frame must be relative or global, got '" + FLAGS_frame + "'");
  }
  SlamOptions options;
  if (!SolverOptionsFromFlags(&options.ba, &error)) return Fail(error);
  options.ba.outlier_sigma = FLAGS_outlier_sigma;
  if (!options.ba.Check(&error)) return Fail("--outlier_sigma: " + error);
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
  options.new_landmarks_per_keyframe = FLAGS_new_landmarks_per_keyframe;
  options.triangulation_threads = FLAGS_triangulation_threads;
  options.final_ba_threads = FLAGS_final_ba_threads;
  options.keep_frame_records = FLAGS_refine_trajectory;
  if (!ParseLandmarkMatcher(FLAGS_matcher, &options.matcher)) {
    return Fail("--matcher must be patch, descriptor or both, got '" + FLAGS_matcher + "'");
  }
  options.threaded_mapping = FLAGS_threaded_mapping;
  options.wait_for_mapper = FLAGS_wait_for_mapper;
  if (!options.Check(&error)) return Fail(error);
  if (!(FLAGS_max_dt >= 0.0) || !std::isfinite(FLAGS_max_dt)) {
    return Fail("--max_dt must be finite and >= 0, got " + std::to_string(FLAGS_max_dt));
  }
  if (FLAGS_forget_pose_frames < 0) {
    return Fail("--forget_pose_frames must be >= 0, got " +
                std::to_string(FLAGS_forget_pose_frames));
  }
  if (FLAGS_checkpoint_every < 0) {
    return Fail("--checkpoint_every must be >= 0, got " + std::to_string(FLAGS_checkpoint_every));
  }
  MapAdjusterFactory adjuster_factory;
  if (!MappingFromFlags(options, &adjuster_factory, &error)) return Fail(error);
  SegmentedSlamOptions segment_options;
  segment_options.new_segment_after_seconds = FLAGS_new_segment_after;
  segment_options.join_segments = FLAGS_join_segments;
  if (!segment_options.Check(&error)) return Fail("--new_segment_after: " + error);

  DatasetOptions dataset_options;
  dataset_options.type = FLAGS_dataset;
  dataset_options.path = FLAGS_path;
  dataset_options.calibration_file = FLAGS_calibration;
  dataset_options.first_frame = FLAGS_first_frame;
  dataset_options.last_frame = FLAGS_last_frame;
  dataset_options.step = FLAGS_step;
  dataset_options.ground_truth_file = FLAGS_groundtruth;
  dataset_options.ground_truth_time = FLAGS_groundtruth_time;
  std::unique_ptr<Dataset> dataset;
  if (!OpenDataset(dataset_options, &dataset, &error)) {
    if (error.find("a calibration is needed") != std::string::npos) {
      error += " (--calibration=FILE: rba's, OpenCV's or ROS's YAML; see README)";
    }
    return Fail(error);
  }
  SavedMap loaded_map;  // --load_map's (its names name the loaded keyframes in the outputs).
  if (!FLAGS_load_map.empty()) {
    if (!ReadSavedMap(FLAGS_load_map, &loaded_map, &error)) return Fail("--load_map: " + error);
    const cv::Size size = loaded_map.keyframe_images[0].size();
    if (size.width != dataset->width() || size.height != dataset->height()) {
      return Fail("--load_map: " + FLAGS_load_map + " holds " + std::to_string(size.width) + "x" +
                  std::to_string(size.height) + " keyframe images, the sequence's frames are " +
                  std::to_string(dataset->width()) + "x" + std::to_string(dataset->height()));
    }
  }
  OutputSet output_set(FLAGS_out, OutputNames());
  if (!output_set.CheckWritable(&error)) return Fail("--out: " + error);

  if (FLAGS_progress || FLAGS_verbose) {
    std::fprintf(stderr, "%s\n", dataset->description().c_str());
  }
  ProgressLine progress(FLAGS_progress && !FLAGS_verbose ? stderr : nullptr,
                        isatty(fileno(stderr)) != 0);
  ReconstructionRecord record;  // For report.html.
  RunTally tally;
  const auto wall_start = std::chrono::steady_clock::now();
  // One map per segment (frontend/segmented_slam.h); trajectory.txt holds the largest's.
  const std::unique_ptr<SegmentedSlam> segmented =
      SegmentedSlam::Create(dataset->camera(), options, adjuster_factory, segment_options, &error);
  if (segmented == nullptr) return Fail(error);
  if (!FLAGS_load_map.empty()) {
    Map map = loaded_map.contents.map;
    if (!segmented->LoadMap(std::move(map), loaded_map.keyframe_images, &error)) {
      return Fail("--load_map: " + FLAGS_load_map + ": " + error);
    }
    loaded_map.keyframe_images.clear();  // Kept by the map now.
  }
  std::map<double, std::string> name_at;  // Every frame's name by its timestamp.
  std::map<double, size_t> frame_at;      // And its index in the dataset.
  std::vector<double> tracking_ms, tracking_cpu_ms, decode_ms;
  // Every frame's decoding and tracking (initialisation attempts included; the mapping and the
  // waits for it excluded): what the run would take without its mapping.
  double decode_and_tracking_ms = 0.0;
  // The same with the tracking's CPU time instead of its wall time: without the moments the
  // tracker waited for a core that the mapping threads held.
  double decode_and_tracking_cpu_ms = 0.0;
  // With --threaded_mapping, the frames' waits (for the map's lock, of which for the lock alone)
  // and the tracker's share of keyframe insertions.
  double wait_ms = 0.0, lock_wait_ms = 0.0, keyframe_ms = 0.0;
  // --forget_pose_frames: the frames at which the pose is forgotten, and what happened there.
  std::set<size_t> forget_at;
  for (int k = 0; k < FLAGS_forget_pose_frames; ++k) {
    const size_t first = dataset->size() / 10;
    forget_at.insert(first + (dataset->size() - first) * k / FLAGS_forget_pose_frames);
  }
  std::string relocalisations =
      "frame,timestamp,relocalised,by_descriptors,found,attempted,descriptor_ms,"
      "descriptor_matches,descriptor_inliers\n";
  int frames_relocalised = 0;
  int tracked = 0, skipped = 0, lost = 0;
  size_t frames_processed = 0;                        // Read or skipped, before an interrupt.
  int frames_after_init = 0, tracked_after_init = 0;  // Frames after the initialising one.
  std::string last_message;
  cv::Mat image;
  // --checkpoint_every: keyframes, measurements, the cost as the mapping left it, the cost
  // after a complete adjustment of a copy, its time (the paper's Fig. 12b).
  std::string checkpoints =
      "keyframes,inlier_measurements,excluded_measurements,total_cost,complete_cost,gap_percent,"
      "complete_ms\n";
  for (size_t i = 0; i < dataset->size(); ++i) {
    if (InterruptSignal() != 0) {
      std::fprintf(stderr,
                   "rba_reconstruct: %s: stopping after %zu of %zu frames; finishing the mapping "
                   "and writing the outputs for them (a second signal exits at once)\n",
                   SignalName(InterruptSignal()), i, dataset->size());
      break;
    }
    frames_processed = i + 1;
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
    name_at[dataset->timestamp(i)] = dataset->name(i);
    frame_at[dataset->timestamp(i)] = i;
    const bool forgotten = forget_at.count(i) != 0 && segmented->current_system()->initialised();
    if (forgotten) segmented->ForgetPose();
    const FrameResult r =
        segmented->ProcessFrame(image, dataset->timestamp(i), static_cast<int>(i)).frame;
    SlamSystem& slam = *segmented->current_system();  // The segment that has the frame.
    if (r.relocalised) ++frames_relocalised;
    if (forgotten) {
      char row[200];
      std::snprintf(row, sizeof(row), "%zu,%.9f,%d,%d,%d,%d,%.3f,%d,%d\n", i, dataset->timestamp(i),
                    r.relocalised ? 1 : 0, r.relocalised_by_descriptors ? 1 : 0, r.found,
                    r.attempted, r.relocalisation_ms, r.relocalisation_matches,
                    r.relocalisation_inliers);
      relocalisations += row;
    }
    decode_and_tracking_ms += decode_ms.back() + r.tracking_ms;
    decode_and_tracking_cpu_ms += decode_ms.back() + r.tracking_cpu_ms;
    wait_ms += r.wait_ms;
    lock_wait_ms += r.lock_wait_ms;
    keyframe_ms += r.mapping_ms;
    if (slam.initialised()) {
      tracking_ms.push_back(r.tracking_ms);
      tracking_cpu_ms.push_back(r.tracking_cpu_ms);
    }
    if (slam.initialised() && !r.initialised_here) {
      ++frames_after_init;
      if (r.tracked) ++tracked_after_init;
    }
    record.frames.push_back({i, r.tracked, r.state == TrackingState::kLost, r.new_keyframe, r.found,
                             r.attempted, r.tracking_ms, r.mapping_ms});
    // Sequential mapping only: the map is not being adjusted now.
    if (r.new_keyframe && !FLAGS_threaded_mapping && ReprojectionDue(slam.map().num_keyframes())) {
      record.reprojection_px.emplace_back(i, ComputeReprojectionStats(slam.map()).rms_px);
    }
    tally.lost_at_end = slam.initialised() && !r.tracked;
    if (r.tracked) tally.last_tracked_frame = static_cast<int>(i);
    if (r.tracked) {
      ++tracked;
    } else if (r.state == TrackingState::kLost) {
      ++lost;
    }
    if (!r.message.empty()) last_message = r.message;
    const auto elapsed = std::chrono::steady_clock::now() - wall_start;
    progress.Update(std::chrono::duration<double>(elapsed).count(), i + 1, dataset->size(),
                    TrackingStateName(r.state), r.map_keyframes);
    if (FLAGS_checkpoint_every > 0 && r.new_keyframe &&
        r.map_keyframes % FLAGS_checkpoint_every == 0) {
      AdjustmentSummary summary;
      if (!slam.CheckpointAdjustment(&summary, &error, !FLAGS_checkpoint_live)) {
        return Fail("checkpoint: " + error);
      }
      char row[256];
      std::snprintf(row, sizeof(row), "%zu,%d,%zu,%.9g,%.9g,%.6g,%.3f\n",
                    slam.map_counts().keyframes, summary.num_residuals,
                    slam.mapping_stats().excluded_measurements, summary.initial_cost,
                    summary.final_cost,
                    100.0 * (summary.initial_cost - summary.final_cost) /
                        std::max(summary.final_cost, 1e-300),
                    1e3 * (summary.setup_seconds + summary.solve_seconds));
      checkpoints += row;
    }
    if (FLAGS_verbose) {
      // Under the map's lock: with --threaded_mapping the mapping thread appends meanwhile.
      const SlamSystem::MapCounts counts = slam.map_counts();
      std::fprintf(stderr,
                   "frame %zu/%zu %s: %d/%d found, radii %.0f/%.0f px, %.1f ms track, %.1f ms map, "
                   "%.1f ms cpu, %zu keyframes, %zu landmarks%s%s\n",
                   i + 1, dataset->size(), TrackingStateName(r.state), r.found, r.attempted,
                   r.coarse_radius_px, r.fine_radius_px, r.tracking_ms, r.mapping_ms,
                   r.tracking_cpu_ms, counts.keyframes, counts.landmarks,
                   r.message.empty() ? "" : ": ", r.message.c_str());
    }
  }
  // The largest map's outputs and account (its mapping's, once it has finished and before the
  // final adjustments); initialisation is the first segment's.
  const int largest = std::max(segmented->Largest(), 0);
  SlamSystem& slam = *segmented->segments()[largest].slam;
  const SlamSystem& first_slam = *segmented->segments()[0].slam;
  progress.Finish();
  // Where the wall time after the last frame goes: the mapping catching up, then the final
  // adjustments (the report's mapping_tail_seconds and final_adjustment_seconds).
  const auto frames_done = std::chrono::steady_clock::now();
  slam.WaitForMapping(/*complete_adjustment_next=*/true);  // The final adjustment follows.
  const auto mapping_done = std::chrono::steady_clock::now();
  const MapAdjusterStats mapping = slam.mapping_stats();
  std::vector<AdjustmentSummary> final_summaries;
  if (!segmented->FinalAdjustment(&final_summaries, &error)) {
    std::cerr << "rba_reconstruct: final adjustment failed: " << error << "\n";
  }
  const auto final_done = std::chrono::steady_clock::now();
  const AdjustmentSummary& final_summary = final_summaries[largest];
  // Every tracked frame placed again in its finished map (frontend/trajectory_refiner.h).
  TrajectoryRefinement refinement;
  if (FLAGS_refine_trajectory) refinement = segmented->RefineTrajectories();
  Trajectory trajectory = segmented->segments()[largest].trajectory;
  // Frames no segment placed (before the initialisation, lost), placed now in the largest map
  // as it is after its final adjustment (frontend/frame_placer.h).
  int placed_afterwards = 0;
  const auto place_start = std::chrono::steady_clock::now();
  if (FLAGS_place_unplaced && slam.initialised() && InterruptSignal() == 0) {
    std::set<int> placed;
    for (const Segment& segment : segmented->segments()) {
      placed.insert(segment.frame_indices.begin(), segment.frame_indices.end());
    }
    // Decoded in order (a video reads forwards), placed options.finishing_threads at a time,
    // each by a placer of its own on the map, which none changes.
    const size_t batch = static_cast<size_t>(options.finishing_threads);
    std::vector<std::unique_ptr<FramePlacer>> placers;
    for (size_t b = 0; b < batch; ++b) placers.push_back(std::make_unique<FramePlacer>(options));
    std::vector<size_t> frames;
    std::vector<cv::Mat> images(batch);
    std::vector<Rigid3d> poses(batch);
    std::vector<char> ok(batch, 0);
    auto place_batch = [&] {
      std::vector<std::thread> threads;
      for (size_t b = 1; b < frames.size(); ++b) {
        threads.emplace_back(
            [&, b] { ok[b] = placers[b]->Place(slam.frontend_map(), images[b], &poses[b]); });
      }
      if (!frames.empty()) ok[0] = placers[0]->Place(slam.frontend_map(), images[0], &poses[0]);
      for (std::thread& thread : threads) thread.join();
      for (size_t b = 0; b < frames.size(); ++b) {
        if (!ok[b]) continue;
        trajectory.push_back({dataset->timestamp(frames[b]), poses[b]});
        ++placed_afterwards;
      }
      frames.clear();
    };
    for (size_t i = 0; i < frames_processed && InterruptSignal() == 0; ++i) {
      if (placed.count(static_cast<int>(i)) != 0 ||
          !dataset->LoadImage(i, &images[frames.size()], &error)) {
        continue;
      }
      frames.push_back(i);
      if (frames.size() == batch) place_batch();
    }
    if (InterruptSignal() == 0) place_batch();
    std::stable_sort(
        trajectory.begin(), trajectory.end(),
        [](const StampedPose& a, const StampedPose& b) { return a.timestamp < b.timestamp; });
  }
  const auto place_done = std::chrono::steady_clock::now();
  const double wall_seconds = std::chrono::duration<double>(place_done - wall_start).count();

  JsonReport report;
  report.Set("dataset", FLAGS_dataset);
  report.Set("path", FLAGS_path);
  report.Set("frame", FLAGS_frame);
  report.Set("threaded_mapping", FLAGS_threaded_mapping);
  report.Set("mapping", mapping.mapping);
  report.Set("matcher", FLAGS_matcher);
  report.Set("frames", dataset->size());
  report.Set("frames_processed", frames_processed);
  const int interrupt_signal = InterruptSignal();
  report.Set("interrupted", interrupt_signal != 0);
  report.Set("frames_skipped", skipped);
  report.Set("frames_tracked", tracked);
  report.Set("frames_lost", lost);
  report.Set("frames_relocalised", frames_relocalised);
  report.Set("frames_placed_afterwards", placed_afterwards);
  report.Set("refine_trajectory", FLAGS_refine_trajectory);
  report.Set("frames_refined", refinement.optimised);
  report.Set("refine_ms", refinement.milliseconds);
  report.Set("place_ms",
             std::chrono::duration<double, std::milli>(place_done - place_start).count());
  report.Set("largest_map_frames", trajectory.size());
  report.Set("initialised", first_slam.initialised());
  report.Set("init_frame", first_slam.init_frame());
  report.Set("init_message", first_slam.init_message());
  report.Set("loaded_map", FLAGS_load_map);
  report.Set("loaded_keyframes", first_slam.loaded_keyframes());
  report.Set("frames_after_init", frames_after_init);
  report.Set("tracked_after_init", tracked_after_init);
  size_t landmarks = 0;
  for (const Landmark& lm : slam.map().landmarks()) landmarks += lm.removed ? 0 : 1;
  report.Set("keyframes", slam.initialised() ? slam.map().num_keyframes() : 0);
  report.Set("landmarks", slam.initialised() ? landmarks : 0);
  report.Set("tracking_ms_median", Percentile(tracking_ms, 0.5));
  report.Set("tracking_ms_p95", Percentile(tracking_ms, 0.95));
  report.Set("tracking_cpu_ms_median", Percentile(tracking_cpu_ms, 0.5));
  report.Set("tracking_cpu_ms_p95", Percentile(tracking_cpu_ms, 0.95));
  report.Set("decode_ms_median", Percentile(decode_ms, 0.5));
  report.Set("ba_ms_median", Percentile(slam.ba_milliseconds(), 0.5));
  report.Set("ba_ms_max", Percentile(slam.ba_milliseconds(), 1.0));
  std::vector<double> insertion_ms;
  for (const SlamSystem::KeyframeInsertion& k : slam.insertions()) {
    insertion_ms.push_back(k.total_ms());
  }
  report.Set("insertion_ms_median", Percentile(insertion_ms, 0.5));
  report.Set("insertion_ms_p95", Percentile(insertion_ms, 0.95));
  // The strategy's foreground adjustments (ptam: every one; full: the complete ones; scism: the
  // local map's; submap: the active submap's) and its background ones (scism: the bulk map's;
  // submap: the joins), and SCISM's hand-over counts.
  report.Set("local_ba_ms_median", Percentile(mapping.local_ms, 0.5));
  report.Set("local_ba_ms_p95", Percentile(mapping.local_ms, 0.95));
  report.Set("local_ba_ms_max", Percentile(mapping.local_ms, 1.0));
  report.Set("bulk_ba_count", mapping.bulk_ms.size());
  report.Set("limbo_count", mapping.limbo_count);
  report.Set("adjustments_stopped", mapping.stopped);
  report.Set("excluded_measurements", mapping.excluded_measurements);
  report.Set("submaps", mapping.submaps);
  report.Set("wall_seconds", wall_seconds);
  report.Set("decode_and_tracking_seconds", 1e-3 * decode_and_tracking_ms);
  report.Set("decode_and_tracking_cpu_seconds", 1e-3 * decode_and_tracking_cpu_ms);
  report.Set("frames_seconds", std::chrono::duration<double>(frames_done - wall_start).count());
  report.Set("frames_wait_seconds", 1e-3 * wait_ms);
  report.Set("frames_lock_wait_seconds", 1e-3 * lock_wait_ms);
  report.Set("frames_keyframe_seconds", 1e-3 * keyframe_ms);
  report.Set("mapping_tail_seconds",
             std::chrono::duration<double>(mapping_done - frames_done).count());
  report.Set("final_adjustment_seconds",
             std::chrono::duration<double>(final_done - mapping_done).count());
  report.Set("final_adjustment_iterations", final_summary.iterations);
  report.Set("final_adjustment_solve_seconds", final_summary.solve_seconds);
  report.Set("final_adjustment_setup_seconds", final_summary.setup_seconds);
  report.Set("final_adjustment_residuals", final_summary.num_residuals);
  report.Set("final_adjustment_cpu_seconds", final_summary.solve_cpu_seconds);
  report.Set("wall_over_decode_and_tracking",
             decode_and_tracking_ms > 0 ? wall_seconds / (1e-3 * decode_and_tracking_ms) : 0.0);
  report.Set(
      "wall_over_decode_and_tracking_cpu",
      decode_and_tracking_cpu_ms > 0 ? wall_seconds / (1e-3 * decode_and_tracking_cpu_ms) : 0.0);
  if (dataset->size() > 1) {
    const double duration = dataset->timestamp(dataset->size() - 1) - dataset->timestamp(0);
    report.Set("sequence_seconds", duration);
    report.Set("real_time_factor", wall_seconds > 0 ? duration / wall_seconds : 0.0);
  }
  report.Set("rms_reprojection_px",
             slam.initialised() ? ComputeReprojectionStats(slam.map()).rms_px : 0.0);
  tally.frames = dataset->size();
  tally.processed = frames_processed;
  tally.tracked = tracked;
  tally.lost = lost;
  tally.initialised = slam.initialised();
  tally.init_message = slam.init_message();
  tally.last_message = last_message;
  tally.interrupted = interrupt_signal != 0;
  report.Set("message", RunOutcome(tally));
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
      record.has_alignment = true;
      record.alignment = ate.alignment;
      report.Set("ate_rmse_m", ate.rmse);
      report.Set("ate_matched", ate.matched);
      report.Set("ate_scale", ate.scale);
      report.Set("groundtruth_path_m", PathLength(dataset->ground_truth(), dataset->timestamp(0),
                                                  dataset->timestamp(dataset->size() - 1)));
    } else {
      std::cerr << "rba_reconstruct: no ATE: " << error << "\n";
    }
  }
  {
    AteOptions ate_options;
    ate_options.max_dt = FLAGS_max_dt;
    SetSegmentsReport(*segmented, largest, dataset->ground_truth(), ate_options, &report);
  }
  // A map built from noise is never written: without initialisation the outputs say so.
  RunOutputs outputs;
  outputs.trajectory = trajectory;
  MapFileContents map_file;
  if (slam.initialised()) {
    const Map& map = slam.map();
    outputs.keyframes = slam.KeyframeTrajectory();
    outputs.image_width = dataset->width();
    outputs.image_height = dataset->height();
    // The keyframes of a loaded map keep their names; the others are named by their frames.
    const size_t loaded = slam.loaded_keyframes();
    const std::vector<std::string>& saved_names = loaded_map.contents.keyframe_names;
    std::vector<std::string> keyframe_names;
    for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
      const auto it = name_at.find(map.keyframe(k).timestamp);
      if (k < loaded && k < saved_names.size()) {
        keyframe_names.push_back(saved_names[k]);
      } else if (k >= loaded && it != name_at.end()) {
        keyframe_names.push_back(it->second);
      } else {
        keyframe_names.push_back("keyframe_" + std::to_string(k));
      }
    }
    map_file = SavedMapContents(slam.frontend_map(), std::move(keyframe_names));
    outputs.map_file = &map_file;
    if (FLAGS_colmap_all_frames) {
      std::set<double> keyframe_times;
      for (const Keyframe& kf : map.keyframes()) keyframe_times.insert(kf.timestamp);
      for (size_t f = 0; f < trajectory.size(); ++f) {
        if (keyframe_times.count(trajectory[f].timestamp)) continue;
        outputs.colmap_frames.push_back(
            {name_at[trajectory[f].timestamp], trajectory[f].T_world_camera, 0});
      }
    }
    outputs.export_bal = FLAGS_export_bal;
    std::vector<size_t> keyframe_frames;
    for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
      const auto it = frame_at.find(map.keyframe(k).timestamp);
      keyframe_frames.push_back(it != frame_at.end() && k >= loaded ? it->second : SIZE_MAX);
    }
    if (!LandmarkColours(map, *dataset, keyframe_frames, {255, 255, 255}, &outputs.landmark_colours,
                         &error)) {
      std::cerr << "rba_reconstruct: map.ply not fully coloured: " << error << "\n";
    }
  }
  if (!AddRunOutputs(outputs, &output_set, &error) ||
      !AddSegmentTrajectories(*segmented, largest, &output_set, &error)) {
    return Fail(error);
  }
  record.title = "rba_reconstruct: " + FLAGS_path;
  record.description = dataset->description();
  record.trajectory = trajectory;
  record.ground_truth = dataset->ground_truth();
  record.adjustment_ms = mapping.local_ms;
  record.adjustment_map_keyframes = mapping.local_map_keyframes;
  if (slam.initialised()) {
    for (LandmarkId l = 0; l < slam.map().num_landmarks(); ++l) {
      if (!slam.map().landmark(l).removed)
        record.map_points.push_back(slam.map().PositionInRoot(l));
    }
    for (KeyframeId k = 0; k < slam.map().num_keyframes(); ++k) {
      record.keyframe_centres.push_back(slam.map().T_root_keyframe(k).t);
    }
    if (!FLAGS_threaded_mapping && !record.frames.empty()) {
      record.reprojection_px.emplace_back(record.frames.back().index,
                                          ComputeReprojectionStats(slam.map()).rms_px);
    }
  }
  record.reprojection_note = FLAGS_threaded_mapping
                                 ? "Not measured with --threaded_mapping (the map is adjusted in "
                                   "another thread while the frames are tracked)."
                                 : "Not measured: no map.";

  // Every foreground adjustment of the mapping, with the map's size when it ran (Fig. 12a).
  // (-1 where the strategy does not say.)
  std::string adjustments =
      "index,map_keyframes,local_ms,problem_keyframes,problem_residuals,local_cpu_ms,"
      "iterations\n";
  auto at = [](const auto& values, size_t a) -> double {
    return a < values.size() ? static_cast<double>(values[a]) : -1.0;
  };
  for (size_t a = 0; a < mapping.local_ms.size(); ++a) {
    char row[160];
    std::snprintf(row, sizeof(row), "%zu,%.0f,%.3f,%.0f,%.0f,%.3f,%.0f\n", a,
                  at(mapping.local_map_keyframes, a), mapping.local_ms[a],
                  at(mapping.local_problem_keyframes, a), at(mapping.local_problem_residuals, a),
                  at(mapping.local_cpu_ms, a), at(mapping.local_iterations, a));
    adjustments += row;
  }
  if (!output_set.Add("adjustments.csv", adjustments, &error)) return Fail(error);
  // Every keyframe's insertion by the mapping, in parts (with threaded mapping, "adjuster" is
  // only the hand-over: the adjustment itself is in adjustments.csv).
  std::string insertions =
      "keyframe,map_keyframes,descriptors_ms,search_ms,triangulate_ms,adjuster_ms,cull_ms,"
      "total_ms\n";
  for (const SlamSystem::KeyframeInsertion& k : slam.insertions()) {
    char row[192];
    std::snprintf(row, sizeof(row), "%u,%zu,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f\n",
                  static_cast<unsigned>(k.keyframe), k.map_keyframes, k.descriptors_ms, k.search_ms,
                  k.triangulate_ms, k.adjuster_ms, k.cull_ms, k.total_ms());
    insertions += row;
  }
  if (!output_set.Add("insertions.csv", insertions, &error)) return Fail(error);
  if (FLAGS_forget_pose_frames > 0 &&
      !output_set.Add("relocalisations.csv", relocalisations, &error)) {
    return Fail(error);
  }
  if (FLAGS_checkpoint_every > 0 && !output_set.Add("checkpoints.csv", checkpoints, &error)) {
    return Fail(error);
  }
  if (!output_set.Add("report.html", ReconstructionPage(record, report), &error)) {
    return Fail(error);
  }
  {
    const InterruptCommitGuard guard;
    if (!output_set.Commit("report.json", report, &error)) return Fail(error);
  }
  if (FLAGS_print_report) std::printf("%s", report.ToString().c_str());
  if (FLAGS_progress) {
    std::fprintf(stderr, "rba_reconstruct: summary\n%s",
                 ReportSummary(report, wall_seconds).c_str());
  }
  if (!slam.initialised()) {
    std::printf("not initialised: %s\n", slam.init_message().c_str());
  }
  std::string files;
  for (const std::string& name : output_set.names()) files += " " + name;
  std::printf("rba_reconstruct: wrote to %s:%s report.json\n", FLAGS_out.c_str(), files.c_str());
  if (interrupt_signal != 0) {
    std::fprintf(stderr,
                 "rba_reconstruct: interrupted by %s: wrote the outputs for %zu of %zu frames "
                 "to %s (\"interrupted\": true)\n",
                 SignalName(interrupt_signal), frames_processed, dataset->size(),
                 FLAGS_out.c_str());
    return 128 + interrupt_signal;
  }
  return 0;
}

}  // namespace
}  // namespace rba

int main(int argc, char** argv) {
  rba::InstallInterruptHandlers("rba_reconstruct");  // First, so that start-up is covered too.
  rba::ParseToolFlags(
      {"rba_reconstruct",
       "A monocular image sequence in, the camera trajectory and a 3D map out.\n"
       "  rba_reconstruct --dataset=folder --path=images/ --calibration=camera.yaml "
       "--out=DIR\n  (--dataset: tum, euroc, kitti, folder or video; README)",
       "OpenCV " CV_VERSION},
      &argc, &argv);
  google::InitGoogleLogging(argv[0]);
  if (argc > 1) return rba::Fail(std::string("unexpected argument '") + argv[1] + "'");
  return rba::Run();
}
