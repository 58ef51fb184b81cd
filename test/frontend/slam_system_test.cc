#include "frontend/slam_system.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <memory>
#include <mutex>
#include <opencv2/video/tracking.hpp>
#include <vector>

#include "frontend/dataset.h"
#include "frontend/ptam_adjuster.h"
#include "frontend/synthetic_renderer.h"
#include "rba/map_adjuster.h"
#include "rba/trajectory_io.h"
#include "test/support/data_dir.h"

namespace rba {
namespace {

struct RunStats {
  bool initialised = false;
  int frames = 0;
  int tracked = 0;
  int tracked_after_init = 0;
  int frames_after_init = 0;
  int init_frame = -1;  // Index of the frame that initialised.
  double ate_rmse = -1.0;
  double path_length = 0.0;  // Of the ground truth over the sequence's frames, metres.
  size_t keyframes = 0;
  std::string message;
  int frames_without_cpu_time = 0;     // Tracked frames whose tracking_cpu_ms is not positive.
  double max_cpu_over_wall_ms = -1e9;  // Of tracking_cpu_ms - tracking_ms over the frames.
};

// With `backward`, the frames are played last to first, each stamped with the time of the frame
// at its place in the forward order (the ground truth likewise): the camera moves backward.
RunStats RunSequence(const DatasetOptions& dataset_options, const SlamOptions& options,
                     bool backward = false) {
  RunStats stats;
  std::unique_ptr<Dataset> dataset;
  std::string error;
  EXPECT_TRUE(OpenDataset(dataset_options, &dataset, &error)) << error;
  if (dataset == nullptr) return stats;
  SlamSystem slam(dataset->camera(), options);
  Trajectory trajectory;
  cv::Mat image;
  const size_t n = dataset->size();
  for (size_t i = 0; i < n; ++i) {
    EXPECT_TRUE(dataset->LoadImage(backward ? n - 1 - i : i, &image, &error)) << error;
    const FrameResult r = slam.ProcessFrame(image, dataset->timestamp(i));
    ++stats.frames;
    if (r.tracked && !(r.tracking_cpu_ms > 0.0)) ++stats.frames_without_cpu_time;
    stats.max_cpu_over_wall_ms =
        std::max(stats.max_cpu_over_wall_ms, r.tracking_cpu_ms - r.tracking_ms);
    if (r.initialised_here) stats.init_frame = static_cast<int>(i);
    if (slam.initialised() && !r.initialised_here) ++stats.frames_after_init;
    if (r.tracked) {
      ++stats.tracked;
      if (!r.initialised_here) ++stats.tracked_after_init;
      trajectory.push_back({dataset->timestamp(i), r.T_world_camera});
    }
  }
  slam.WaitForMapping();
  stats.initialised = slam.initialised();
  stats.message = slam.init_message();
  stats.keyframes = slam.map().num_keyframes();
  Trajectory truth = dataset->ground_truth();
  if (backward && !truth.empty()) {
    // Frame i's pose (at timestamp(i), forward) goes to the played frame n - 1 - i's time.
    Trajectory played;
    for (const StampedPose& pose : truth) {
      for (size_t i = 0; i < n; ++i) {
        if (std::abs(pose.timestamp - dataset->timestamp(i)) < 1e-6) {
          played.push_back({dataset->timestamp(n - 1 - i), pose.T_world_camera});
        }
      }
    }
    std::sort(played.begin(), played.end(),
              [](const StampedPose& a, const StampedPose& b) { return a.timestamp < b.timestamp; });
    truth = std::move(played);
  }
  if (stats.initialised && trajectory.size() >= 3 && !truth.empty()) {
    AteResult ate;
    if (ComputeAte(trajectory, truth, AteOptions(), &ate, &error)) {
      stats.ate_rmse = ate.rmse;
    }
    const StampedPose* previous = nullptr;
    for (const StampedPose& pose : truth) {
      if (pose.timestamp < dataset->timestamp(0) ||
          pose.timestamp > dataset->timestamp(dataset->size() - 1)) {
        continue;
      }
      if (previous != nullptr) {
        stats.path_length += (pose.T_world_camera.t - previous->T_world_camera.t).norm();
      }
      previous = &pose;
    }
  }
  return stats;
}

// EuRoC V1_01 first 95 frames: the camera stands still (2 mm in all). A monocular system must
// not initialise, and must say why.
// An embedding program gets an error for bad options or a camera the frontend cannot use.
TEST(SlamSystemTest, CreateReturnsAnErrorForBadOptionsOrCamera) {
  const Camera camera = Camera::PinholeRadTan(420, 420, 376, 240, -0.3, 0.08);
  std::string error;
  SlamOptions options;
  options.lost_fraction = 2.0;
  EXPECT_EQ(SlamSystem::Create(camera, options, nullptr, &error), nullptr);
  EXPECT_EQ(error, "need 0 <= lost_fraction < good_fraction <= 1");
  EXPECT_EQ(SlamSystem::Create(Camera::Bal(500, 0, 0), SlamOptions(), nullptr, &error), nullptr);
  EXPECT_EQ(error, "the SLAM frontend needs a pinhole radial-tangential camera");
  EXPECT_EQ(SlamSystem::Create(Camera::PinholeRadTan(-420, 420, 376, 240), SlamOptions(), nullptr,
                               &error),
            nullptr);
  EXPECT_EQ(error, "the focal length fx must be positive, got -420.000000");
  PtamAdjusterOptions ptam;
  ptam.full_ba_interval = -1;
  Map map;
  EXPECT_EQ(CreateAdjuster<PtamMapAdjuster>(&map, nullptr, ptam, &error), nullptr);
  EXPECT_FALSE(error.empty());
  const std::unique_ptr<SlamSystem> slam =
      SlamSystem::Create(camera, SlamOptions(), nullptr, &error);
  ASSERT_NE(slam, nullptr) << error;
  EXPECT_FALSE(slam->initialised());
}

TEST(SlamSystemTest, StillCameraDoesNotInitialise) {
  const std::string path = test::DataPath("euroc/V1_01_easy_95f");
  RBA_REQUIRE_DATA_FILE(path + "/mav0/cam0/data.csv");
  DatasetOptions dataset_options;
  dataset_options.type = "euroc";
  dataset_options.path = path;
  const RunStats stats = RunSequence(dataset_options, SlamOptions());
  EXPECT_FALSE(stats.initialised);
  EXPECT_EQ(stats.tracked, 0);
  EXPECT_NE(stats.message.find("parallax"), std::string::npos) << stats.message;
}

// The handheld desk sequence (VAMR), first 200 frames: it initialises by itself, keeps
// tracking, and the Sim(3)-aligned trajectory error stays at a few centimetres (the scene is
// 0.3 m across, 0.46 m away; on all 736 frames: 94 percent tracked after initialisation,
// 1.8 cm).
void ExpectDeskTracked(const SlamOptions& options) {
  const std::string path = test::DataPath("vamr/desk_checkerboard_736");
  RBA_REQUIRE_DATA_FILE(path + "/rgb.txt");
  DatasetOptions dataset_options;
  dataset_options.type = "tum";
  dataset_options.path = path;
  dataset_options.last_frame = 199;
  const RunStats stats = RunSequence(dataset_options, options);
  ASSERT_TRUE(stats.initialised) << stats.message;
  EXPECT_GE(stats.keyframes, 5u);
  EXPECT_GE(stats.tracked_after_init, 0.9 * stats.frames_after_init);
  EXPECT_GT(stats.ate_rmse, 0.0);
  EXPECT_LT(stats.ate_rmse, 0.05);
  // The tracking thread's CPU time is measured over the tracking's span, so it is positive and
  // at most the span's wall time (with a little for the clocks' granularity).
  EXPECT_EQ(stats.frames_without_cpu_time, 0);
  EXPECT_LE(stats.max_cpu_over_wall_ms, 0.2);
}

TEST(SlamSystemTest, DeskSequenceInitialisesAndTracks) { ExpectDeskTracked(SlamOptions()); }

// Corners of a rendered frame with their exact camera-frame points from the renderer's depth.
void CornersWithDepth(const SyntheticRoom& room, const RenderOptions& render,
                      const Rigid3d& T_world_camera, const cv::Mat& image, size_t max_points,
                      std::vector<Eigen::Vector2d>* pixels, std::vector<Eigen::Vector3d>* points) {
  FeatureDetectorOptions detector;
  detector.num_levels = 1;
  std::vector<Corner> corners = DetectCorners(ImagePyramid::Build(image, 1), detector);
  std::sort(corners.begin(), corners.end(),
            [](const Corner& a, const Corner& b) { return a.score > b.score; });
  for (const Corner& c : corners) {
    if (pixels->size() >= max_points) break;
    const Eigen::Vector2d pixel = c.Level0();
    double depth;
    Eigen::Vector2d normalized;
    if (!room.Depth(T_world_camera, pixel, &depth) || !render.camera.Unproject(pixel, &normalized))
      continue;
    pixels->push_back(pixel);
    points->push_back(depth * Eigen::Vector3d(normalized.x(), normalized.y(), 1.0));
  }
}

double AngleDeg(const Eigen::Matrix3d& R) {
  return std::acos(std::clamp((R.trace() - 1.0) / 2.0, -1.0, 1.0)) * 180.0 / M_PI;
}

// The tracker against a correct map: seeded with the rendered first frame's corners at their
// exact depths, it follows the next 40 rendered frames and recovers each pose within 5 mm and
// 0.2 degrees (the room is metres across; the camera moves 1-2 cm per frame; measured: worst
// 0.9 mm and 0.015 degrees).
TEST(SlamSystemTest, TrackerRecoversRenderedPosesFromACorrectMap) {
  const RenderOptions render;
  const SyntheticRoom room(render);
  const Trajectory truth = MakeTrajectory(RenderScenario::kExplore, 41);
  const cv::Mat first = room.Render(truth[0].T_world_camera, 0);
  std::vector<Eigen::Vector2d> pixels;
  std::vector<Eigen::Vector3d> points;
  CornersWithDepth(room, render, truth[0].T_world_camera, first, 800, &pixels, &points);
  ASSERT_GE(pixels.size(), 300u);
  SlamOptions options;
  options.min_frames_between_keyframes = 1000;  // Track against the seeded map only.
  SlamSystem slam(render.camera, options);
  ASSERT_TRUE(slam.SeedMap(first, truth[0].timestamp, pixels, points));
  double worst_position = 0.0, worst_angle = 0.0;
  for (size_t i = 1; i < truth.size(); ++i) {
    const FrameResult r =
        slam.ProcessFrame(room.Render(truth[i].T_world_camera, i), truth[i].timestamp);
    ASSERT_TRUE(r.tracked) << "frame " << i << ": " << r.message;
    const Rigid3d expected = truth[0].T_world_camera.Inverse() * truth[i].T_world_camera;
    worst_position = std::max(worst_position, (r.T_world_camera.t - expected.t).norm());
    worst_angle = std::max(worst_angle, AngleDeg(r.T_world_camera.R.transpose() * expected.R));
  }
  std::printf("worst of 40 frames: %.2f mm, %.3f deg\n", worst_position * 1e3, worst_angle);
  EXPECT_LT(worst_position, 0.005);
  EXPECT_LT(worst_angle, 0.2);
}

// Lost and found: after frames from a view the map does not cover, the tracker says it is lost,
// and when the camera returns to where it was lost it relocalises (from the nearest keyframe's
// view) and tracks again.
TEST(SlamSystemTest, LostCameraRelocalises) {
  const RenderOptions render;
  const SyntheticRoom room(render);
  const Trajectory truth = MakeTrajectory(RenderScenario::kExplore, 11);
  const Trajectory elsewhere = MakeTrajectory(RenderScenario::kTurn90, 300);
  const cv::Mat first = room.Render(truth[0].T_world_camera, 0);
  std::vector<Eigen::Vector2d> pixels;
  std::vector<Eigen::Vector3d> points;
  CornersWithDepth(room, render, truth[0].T_world_camera, first, 800, &pixels, &points);
  SlamOptions options;
  options.min_frames_between_keyframes = 1000;
  SlamSystem slam(render.camera, options);
  ASSERT_TRUE(slam.SeedMap(first, 0.0, pixels, points));
  for (size_t i = 1; i <= 5; ++i) {
    ASSERT_TRUE(slam.ProcessFrame(room.Render(truth[i].T_world_camera, i), i).tracked) << i;
  }
  // Frames of another part of the room (the end of the 90-degree turn scenario).
  for (int i = 0; i < 3; ++i) {
    const FrameResult r =
        slam.ProcessFrame(room.Render(elsewhere[299 - i].T_world_camera, 100 + i), 6 + i);
    EXPECT_FALSE(r.tracked);
    EXPECT_EQ(r.state, TrackingState::kLost);
    EXPECT_NE(r.message.find("lost"), std::string::npos) << r.message;
  }
  // Back near the start.
  const FrameResult back = slam.ProcessFrame(room.Render(truth[6].T_world_camera, 6), 10);
  ASSERT_TRUE(back.tracked) << back.message;
  const Rigid3d expected = truth[0].T_world_camera.Inverse() * truth[6].T_world_camera;
  EXPECT_LT((back.T_world_camera.t - expected.t).norm(), 0.01);
}

// Initialisation on a rendered pair (frames 0 and 25 of the exploration, corners followed by
// Lucas-Kanade as the system does): the relative pose is recovered up to scale (measured:
// rotation 0.10 degrees, translation direction 0.22 degrees off).
TEST(SlamSystemTest, InitialisationOnARenderedPairRecoversTheRelativePose) {
  const RenderOptions render;
  const SyntheticRoom room(render);
  const Trajectory truth = MakeTrajectory(RenderScenario::kExplore, 26);
  cv::Mat previous = room.Render(truth[0].T_world_camera, 0);
  std::vector<Eigen::Vector2d> first_pixels;
  std::vector<Eigen::Vector3d> unused;
  CornersWithDepth(room, render, truth[0].T_world_camera, previous, 1000, &first_pixels, &unused);
  std::vector<cv::Point2f> tracked;
  for (const auto& p : first_pixels) tracked.emplace_back(p.x(), p.y());
  std::vector<bool> alive(tracked.size(), true);
  for (size_t i = 1; i < truth.size(); ++i) {
    const cv::Mat next = room.Render(truth[i].T_world_camera, i);
    std::vector<cv::Point2f> moved;
    std::vector<uchar> status;
    std::vector<float> err;
    cv::calcOpticalFlowPyrLK(previous, next, tracked, moved, status, err, cv::Size(21, 21), 3);
    for (size_t k = 0; k < tracked.size(); ++k) alive[k] = alive[k] && status[k];
    tracked = moved;
    previous = next;
  }
  std::vector<Eigen::Vector2d> a, b;
  for (size_t k = 0; k < tracked.size(); ++k) {
    if (!alive[k]) continue;
    a.push_back(first_pixels[k]);
    b.emplace_back(tracked[k].x, tracked[k].y);
  }
  ASSERT_GE(a.size(), 200u);
  const TwoViewResult result = InitializeTwoView(render.camera, a, b, TwoViewOptions());
  ASSERT_TRUE(result.success) << result.reason;
  const Rigid3d expected = truth[0].T_world_camera.Inverse() * truth.back().T_world_camera;
  EXPECT_LT(AngleDeg(result.T_first_second.R.transpose() * expected.R), 0.3);
  const double cosine = result.T_first_second.t.normalized().dot(expected.t.normalized());
  std::printf("rotation error %.3f deg, translation direction error %.3f deg (%s)\n",
              AngleDeg(result.T_first_second.R.transpose() * expected.R),
              std::acos(std::min(1.0, cosine)) * 180.0 / M_PI, result.model.c_str());
  EXPECT_GT(cosine, std::cos(3.0 * M_PI / 180.0))
      << "translation direction off by " << std::acos(std::min(1.0, cosine)) * 180 / M_PI << " deg";
}

// A whole shared sequence with the default options (the same for a hand and a car):
// initialised within 15 frames, at least 98 percent of the frames after initialisation tracked.
// `data` is the dataset's folder under the data directory, `marker` a file in it that must exist.
RunStats ExpectTrackedWithDefaults(const std::string& type, const std::string& data,
                                   const std::string& marker, bool backward = false) {
  const std::string path = test::DataPath(data);
  RunStats stats;
  if (!test::RequireDataFile(path + "/" + marker)) return stats;
  DatasetOptions dataset_options;
  dataset_options.type = type;
  dataset_options.path = path;
  stats = RunSequence(dataset_options, SlamOptions(), backward);
  EXPECT_TRUE(stats.initialised) << stats.message;
  EXPECT_LE(stats.init_frame, 15);
  EXPECT_GE(stats.tracked_after_init, 0.98 * stats.frames_after_init);
  EXPECT_GT(stats.ate_rmse, 0.0);
  return stats;
}

// KITTI 06, frames 0-50 (a car driving straight ahead, about 1 m per frame at 10 Hz): the ATE
// stays at a few centimetres over 60 m (measured: all 45 frames after initialisation, 2.6 cm;
// COLMAP 3.8 reaches 2.0 cm here in about 5 minutes).
TEST(SlamSystemTest, KittiForwardMotionIsTracked) {
  const RunStats stats =
      ExpectTrackedWithDefaults("kitti", "kitti/odometry_06_first51", "sequences/06/times.txt");
  if (stats.frames > 0) {
    EXPECT_LT(stats.ate_rmse, 0.06);
  }
}

// KITTI 06 played backward (a rear-view camera, or a car reversing): what the camera saw stays
// in view, shrinking, so that the share of the attempted landmarks it finds falls to 10-25 %
// while 100 or more are found; keyframes must still come as it moves on (before they did not:
// lost after frame 42 of 51). Measured: all 45 frames after initialisation, 5.4 cm over 60 m.
TEST(SlamSystemTest, KittiBackwardMotionIsTracked) {
  const RunStats stats = ExpectTrackedWithDefaults("kitti", "kitti/odometry_06_first51",
                                                   "sequences/06/times.txt", /*backward=*/true);
  if (stats.frames == 0) return;
  EXPECT_GT(stats.path_length, 40.0);
  EXPECT_LT(stats.ate_rmse, 0.005 * stats.path_length);
}

// KITTI 07, frames 0-159 (91 m of driving with two turns, 0.1 to 0.85 m per frame, parked cars
// close by on a straight): ATE below 0.5 percent of the path (measured: all 153 frames, 0.36 m,
// 0.40 percent; COLMAP 3.8 misplaces a stretch here: 3.87 m).
TEST(SlamSystemTest, KittiDrivingWithTurnsIsTracked) {
  const RunStats stats =
      ExpectTrackedWithDefaults("kitti", "kitti/odometry_07_first160", "sequences/07/times.txt");
  if (stats.frames == 0) return;
  EXPECT_GT(stats.path_length, 85.0);
  EXPECT_LT(stats.ate_rmse, 0.005 * stats.path_length);
}

// The whole desk sequence (736 frames of a hand over a desk, with fast turns and rolls): ATE a
// few centimetres (measured: 727 of 727, 3.3 cm; COLMAP on every 4th frame: 2.7 cm).
TEST(SlamSystemTest, WholeDeskSequenceIsTracked) {
  const RunStats stats = ExpectTrackedWithDefaults("tum", "vamr/desk_checkerboard_736", "rgb.txt");
  if (stats.frames > 0) {
    EXPECT_LT(stats.ate_rmse, 0.05);
  }
}

// The same desk frames with mapping in its own thread (PTAM's arrangement): tracking goes on
// while keyframes are mapped, with the same bounds as the sequential run.
TEST(SlamSystemTest, DeskSequenceWithAMappingThread) {
  SlamOptions options;
  options.threaded_mapping = true;
  ExpectDeskTracked(options);
}

// End to end on the built-in rendered room (explore, 200 frames, 1 grey level of noise): it
// initialises within the first frames, tracks every frame after that, and the Sim(3)-aligned
// trajectory error is below 2 cm over a 2-3 m path (measured: 0.8 cm on 300 frames).
TEST(SlamSystemTest, RenderedSequenceIsTrackedThroughout) {
  RenderOptions render;
  render.noise_sigma = 1.0;
  const SyntheticRoom room(render);
  const Trajectory truth = MakeTrajectory(RenderScenario::kExplore, 200);
  SlamSystem slam(render.camera, SlamOptions());
  Trajectory estimate;
  int after_init = 0, tracked_after_init = 0;
  for (size_t i = 0; i < truth.size(); ++i) {
    const FrameResult r =
        slam.ProcessFrame(room.Render(truth[i].T_world_camera, i), truth[i].timestamp);
    if (slam.initialised() && !r.initialised_here) {
      ++after_init;
      tracked_after_init += r.tracked ? 1 : 0;
    }
    if (r.tracked) estimate.push_back({truth[i].timestamp, r.T_world_camera});
  }
  ASSERT_TRUE(slam.initialised()) << slam.init_message();
  EXPECT_LT(slam.init_frame(), 30);
  EXPECT_EQ(tracked_after_init, after_init);
  AteResult ate;
  std::string error;
  ASSERT_TRUE(ComputeAte(estimate, truth, AteOptions(), &ate, &error)) << error;
  EXPECT_LT(ate.rmse, 0.02);
}

// The first 100 frames of the rendered exploration at 320 x 240 (1 grey level of noise),
// rendered once for the tests below.
struct RenderedSequence {
  RenderOptions render;
  Trajectory truth;
  std::vector<cv::Mat> images;
};

const RenderedSequence& RenderedExplore() {
  static const RenderedSequence* sequence = [] {
    auto* s = new RenderedSequence;
    s->render = DefaultRenderOptions(320, 240);
    s->render.noise_sigma = 1.0;
    const SyntheticRoom room(s->render);
    s->truth = MakeTrajectory(RenderScenario::kExplore, 100);
    for (size_t i = 0; i < s->truth.size(); ++i) {
      s->images.push_back(room.Render(s->truth[i].T_world_camera, i));
    }
    return s;
  }();
  return *sequence;
}

struct RenderedRun {
  bool initialised = false;
  int init_frame = -1;
  int after_init = 0;
  int tracked_after_init = 0;
  double ate_rmse = -1.0;
  size_t keyframes = 0;
  size_t adjuster_calls = 0;  // ba_milliseconds(), less the final adjustment.
  MapAdjusterStats stats;
};

// Runs the rendered sequence (null factory: the default, PTAM's), waits for the mapping and
// makes no final adjustment, so that the trajectory and the stats are the mapping's own.
RenderedRun RunRendered(const SlamOptions& options, MapAdjusterFactory factory) {
  const RenderedSequence& sequence = RenderedExplore();
  SlamSystem slam(sequence.render.camera, options, std::move(factory));
  RenderedRun run;
  Trajectory estimate;
  for (size_t i = 0; i < sequence.images.size(); ++i) {
    const FrameResult r = slam.ProcessFrame(sequence.images[i], sequence.truth[i].timestamp);
    if (slam.initialised() && !r.initialised_here) {
      ++run.after_init;
      run.tracked_after_init += r.tracked ? 1 : 0;
    }
    if (r.tracked) estimate.push_back({sequence.truth[i].timestamp, r.T_world_camera});
  }
  slam.WaitForMapping();
  run.initialised = slam.initialised();
  run.init_frame = slam.init_frame();
  run.keyframes = slam.map().num_keyframes();
  run.adjuster_calls = slam.ba_milliseconds().size();
  run.stats = slam.mapping_stats();
  AteResult ate;
  std::string error;
  if (run.initialised && ComputeAte(estimate, sequence.truth, AteOptions(), &ate, &error)) {
    run.ate_rmse = ate.rmse;
  }
  return run;
}

// With the mapping thread, the map's counts are read between frames through map_counts(), under
// the map's lock, as rba_reconstruct's progress line does (reading map() there races with the
// mapping thread's appends; scripts/tsan.sh runs this test under ThreadSanitizer): they never
// decrease and end at the map's own once the mapping is idle. Each frame's result carries the
// keyframe count as ProcessFrame left it (only the tracking thread adds keyframes).
TEST(SlamSystemTest, MapCountsAreReadUnderTheLockBesideTheMappingThread) {
  const RenderedSequence& sequence = RenderedExplore();
  SlamOptions options;
  options.threaded_mapping = true;
  SlamSystem slam(sequence.render.camera, options);
  SlamSystem::MapCounts last;
  for (size_t i = 0; i < sequence.images.size(); ++i) {
    const FrameResult r = slam.ProcessFrame(sequence.images[i], sequence.truth[i].timestamp);
    const SlamSystem::MapCounts counts = slam.map_counts();
    EXPECT_EQ(r.map_keyframes, counts.keyframes) << i;
    EXPECT_GE(counts.keyframes, last.keyframes) << i;
    EXPECT_GE(counts.landmarks, last.landmarks) << i;
    last = counts;
  }
  slam.WaitForMapping();
  ASSERT_TRUE(slam.initialised());
  const SlamSystem::MapCounts counts = slam.map_counts();
  EXPECT_EQ(counts.keyframes, slam.map().num_keyframes());
  EXPECT_EQ(counts.landmarks, slam.map().num_landmarks());
  EXPECT_GE(counts.keyframes, 4u);
}

// The frontend with a complete adjustment after every keyframe (FullMapAdjuster) instead of
// PTAM's: it tracks every frame after initialisation, and the trajectory error is below 2 cm
// (measured: 0.6 cm, with 6 keyframes).
TEST(SlamSystemTest, RenderedSequenceWithAFullMapAdjusterIsTracked) {
  SlamOptions options;
  const BundleAdjusterOptions ba = options.ba;
  const RenderedRun run =
      RunRendered(options, [ba](Map* map, std::mutex* mutex) -> std::unique_ptr<MapAdjuster> {
        return std::make_unique<FullMapAdjuster>(map, mutex, ba);
      });
  ASSERT_TRUE(run.initialised);
  EXPECT_LT(run.init_frame, 30);
  EXPECT_EQ(run.tracked_after_init, run.after_init);
  EXPECT_GT(run.ate_rmse, 0.0);
  EXPECT_LT(run.ate_rmse, 0.02);
  std::printf("full: %zu keyframes, ATE %.2f cm\n", run.keyframes, 100.0 * run.ate_rmse);
  // One complete adjustment for each keyframe after the two of the initial map.
  EXPECT_EQ(run.stats.mapping, "full");
  ASSERT_GE(run.keyframes, 4u);
  EXPECT_EQ(run.stats.local_ms.size(), run.keyframes - 2);
  EXPECT_EQ(run.adjuster_calls, run.keyframes - 2);
}

// What a frontend tells its adjuster, recorded by a test adjuster that adjusts as PTAM does
// meanwhile (so that tracking goes on as usual).
struct AdjusterLog {
  int built = 0;
  bool had_mutex = false;
  std::vector<KeyframeId> keyframes;  // As announced, in order.
  int flushes = 0;
};

class CountingAdjuster : public MapAdjuster {
 public:
  CountingAdjuster(Map* map, std::mutex* mutex, const SlamOptions& options, AdjusterLog* log)
      : log_(log), ptam_(map, mutex, PtamOptions(options)) {
    ++log_->built;
    log_->had_mutex = mutex != nullptr;
  }
  void OnKeyframeAdded(KeyframeId keyframe) override {
    log_->keyframes.push_back(keyframe);  // Only the mapping thread calls.
    ptam_.OnKeyframeAdded(keyframe);
  }
  void Flush() override {
    ++log_->flushes;
    ptam_.Flush();
  }
  MapAdjusterStats stats() const override { return ptam_.stats(); }

 private:
  static PtamAdjusterOptions PtamOptions(const SlamOptions& options) {
    PtamAdjusterOptions ptam;
    ptam.ba = options.ba;
    return ptam;
  }
  AdjusterLog* log_;
  PtamMapAdjuster ptam_;
};

// Every keyframe after the initial two reaches the adjuster exactly once, in order, whether
// mapped right after its frame (no mutex) or in the mapping thread (with the map's mutex), and
// WaitForMapping flushes it.
void ExpectEveryKeyframeAnnouncedOnce(bool threaded) {
  SlamOptions options;
  options.threaded_mapping = threaded;
  AdjusterLog log;
  const RenderedRun run = RunRendered(
      options, [&options, &log](Map* map, std::mutex* mutex) -> std::unique_ptr<MapAdjuster> {
        return std::make_unique<CountingAdjuster>(map, mutex, options, &log);
      });
  ASSERT_TRUE(run.initialised);
  EXPECT_EQ(log.built, 1);
  EXPECT_EQ(log.had_mutex, threaded);
  ASSERT_GE(run.keyframes, 4u);
  std::vector<KeyframeId> expected;
  for (KeyframeId k = 2; k < run.keyframes; ++k) expected.push_back(k);
  EXPECT_EQ(log.keyframes, expected);
  EXPECT_EQ(log.flushes, 1);
  EXPECT_EQ(run.adjuster_calls, expected.size());
  EXPECT_EQ(run.stats.mapping, "ptam");
  // Sequential: one adjustment per keyframe. Threaded: the keyframes that arrive while one
  // runs are adjusted together by the next.
  if (threaded) {
    EXPECT_GE(run.stats.local_ms.size(), 1u);
    EXPECT_LE(run.stats.local_ms.size(), expected.size());
  } else {
    EXPECT_EQ(run.stats.local_ms.size(), expected.size());
  }
  EXPECT_EQ(run.tracked_after_init, run.after_init);
}

TEST(SlamSystemTest, EveryKeyframeReachesTheAdjusterOnce) {
  ExpectEveryKeyframeAnnouncedOnce(/*threaded=*/false);
}

TEST(SlamSystemTest, EveryKeyframeReachesTheAdjusterOnceFromTheMappingThread) {
  ExpectEveryKeyframeAnnouncedOnce(/*threaded=*/true);
}

}  // namespace
}  // namespace rba
