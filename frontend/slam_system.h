// A PTAM-style monocular SLAM frontend on the relative-frame map (paper, section 3): automatic
// two-view initialisation, frame-by-frame tracking against the map, keyframe selection, and new
// landmarks by epipolar search against the spatially nearest keyframe, in the relative or the
// global frame.
//
// The map is adjusted through the MapAdjuster seam (rba/map_adjuster.h): the system grows the
// map and tells an adjuster about each new keyframe; the strategy is the adjuster's. A caller
// picks it with a MapAdjusterFactory; without one it is PTAM's (frontend/ptam_adjuster.h: a
// local adjustment of the new keyframe and its nearest neighbours, and periodic full ones, from
// the fields of SlamOptions below). split_map/ provides SCISM and submapping, the tools choose.
// The keyframes of the initial map (two-view or seeded) are not announced; every later keyframe
// is announced once, in order, after its keyframe search and triangulation.
//
// Frames are processed in order by ProcessFrame. With threaded_mapping, new keyframes are
// mapped (searched for existing landmarks, new landmarks triangulated, handed to the adjuster)
// in a mapping thread while tracking goes on, as PTAM does; the adjuster is then built with the
// map's mutex (it may run threads of its own) and the hand-over is described beside the mutex
// below; the map may then already hold the keyframes queued behind the one announced (the
// tracker adds a keyframe to the map when it makes it; the mapping thread announces it once it
// is searched and triangulated). Without it, each keyframe is mapped right after the frame that
// made it and the adjuster is sequential, so a run is deterministic when the adjuster is (the
// tests' mode).
#ifndef FRONTEND_SLAM_SYSTEM_H_
#define FRONTEND_SLAM_SYSTEM_H_

#include <condition_variable>
#include <deque>
#include <memory>
#include <mutex>
#include <opencv2/core.hpp>
#include <string>
#include <thread>
#include <vector>

#include "frontend/corner_grid.h"
#include "frontend/feature_detector.h"
#include "frontend/patch_search.h"
#include "frontend/pose_optimizer.h"
#include "frontend/two_view_initializer.h"
#include "rba/bundle_adjuster.h"
#include "rba/keyframe_tree.h"
#include "rba/map.h"
#include "rba/map_adjuster.h"
#include "rba/stamped_pose.h"

namespace rba {

struct SlamOptions {
  FeatureDetectorOptions detector;
  PatchSearchOptions patch;
  PoseOptimizerOptions pose;
  TwoViewOptions two_view;
  ParentRuleOptions tree;
  BundleAdjusterOptions ba;
  bool global_frame = false;  // Keep the map as a star tree (global-frame BA) instead.

  // Initialisation: corners of a reference frame followed by pyramidal Lucas-Kanade.
  int init_corners = 1000;
  int init_min_tracks = 80;
  int init_max_frames = 90;  // Frames after which the reference frame is renewed.
  int init_min_frames = 5;   // Frames between the reference and the first attempt.

  // Tracking.
  int coarse_features = 60;
  int fine_features = 1000;
  double coarse_radius_px = 40;  // Search radius of the coarse stage, level-0 pixels.
  double fine_radius_px = 8.0;   // Search radius of the fine stage, level-0 pixels.
  double good_fraction = 0.2;    // Found / attempted at or above this: tracking is good.
  double lost_fraction = 0.08;   // Below this (or too few found): tracking is lost.
  int min_found = 25;

  // Keyframes.
  int min_frames_between_keyframes = 10;
  double keyframe_translation_ratio = 0.08;  // Of the median scene depth.
  int new_landmarks_per_keyframe = 400;
  // Landmarks searched again in a new keyframe, beyond those the tracker found (0: none). On
  // long forward motion (KITTI) the old landmarks' patches mislead more than they help.
  int keyframe_search_budget = 3000;
  // Map new keyframes (search, triangulation, bundle adjustment) in a thread of their own, as
  // PTAM does; false maps them right after the frame that made them (deterministic).
  bool threaded_mapping = false;
  // With threaded_mapping: before tracking a frame, wait while three keyframes are queued (or
  // two wait for a threaded adjuster's foreground adjustment, MapAdjuster::KeyframesBehind),
  // so that an offline run (frames faster than real time) never loses keyframes to a busy
  // mapper. A live system sets it false and drops keyframes instead, as PTAM does.
  bool wait_for_mapper = true;
  // PTAM's adjustments (frontend/ptam_adjuster.h), when no adjuster factory is given.
  int local_ba_neighbours = 4;
  int full_ba_interval = 5;  // A full adjustment every this many keyframes (0: never).
  int local_ba_iterations = 10;
  int full_ba_iterations = 15;  // FinalAdjustment makes max(this, 30) iterations.

  bool Check(std::string* error) const;
};

enum class TrackingState { kNotInitialised, kTracking, kLost };
const char* TrackingStateName(TrackingState state);

struct FrameResult {
  TrackingState state = TrackingState::kNotInitialised;
  bool tracked = false;  // A pose was estimated for this frame.
  bool new_keyframe = false;
  bool initialised_here = false;
  Rigid3d T_world_camera;  // When tracked.
  int attempted = 0;       // Fine-stage landmarks searched and found.
  int found = 0;
  double tracking_ms = 0.0;  // Tracking only (no image decoding, no mapping).
  double mapping_ms = 0.0;   // Keyframe insertion and adjustments after this frame.
  double ba_ms = 0.0;        // Of which in the adjuster (sequential mapping only).
  std::string message;       // Why not initialised, lost, etc.
};

class SlamSystem {
 public:
  // `adjuster_factory` builds the mapping strategy on the system's map (with its mutex when
  // options.threaded_mapping, null otherwise); null: PTAM's, from `options`. CHECK-fails on
  // invalid options.
  SlamSystem(const Camera& camera, const SlamOptions& options,
             MapAdjusterFactory adjuster_factory = nullptr);
  // Stops the mapping thread, then the adjuster (and its threads), before the map goes.
  ~SlamSystem();
  SlamSystem(const SlamSystem&) = delete;
  SlamSystem& operator=(const SlamSystem&) = delete;

  FrameResult ProcessFrame(const cv::Mat& gray, double timestamp);

  // Starts from a known map instead of two-view initialisation: `gray` becomes the root
  // keyframe, with a landmark at each given point (camera coordinates of that frame, metric)
  // measured at its pixel. For tests of the tracker against a correct map, and for callers that
  // know depth (stereo, RGB-D, a known target). False if the system is already initialised or
  // fewer than 6 points are given.
  bool SeedMap(const cv::Mat& gray, double timestamp, const std::vector<Eigen::Vector2d>& pixels,
               const std::vector<Eigen::Vector3d>& points_camera);

  // Waits for the mapping (WaitForMapping), then makes a last full adjustment (call at the
  // end of a sequence); false with a message on failure.
  bool FinalAdjustment(AdjustmentSummary* summary, std::string* error);
  // The same complete adjustment on a copy, the map left as it is (after the wait): the gap
  // between summary->initial_cost and final_cost is what the mapping has left undone so far.
  // For measurements during a run (the paper's Fig. 12b); with threaded mapping the wait
  // lets every running adjustment finish first, unless wait_for_mapping is false: the map is
  // then copied as the mapping threads have it at this moment (between two of their writes),
  // while they go on.
  bool CheckpointAdjustment(AdjustmentSummary* summary, std::string* error,
                            bool wait_for_mapping = true);
  // Waits for the mapping thread to map every queued keyframe and then for the adjuster to
  // finish (MapAdjuster::Flush), so that every result is in the map. The accessors below are
  // for when no frame is being processed and the mapping is idle (after this call).
  void WaitForMapping();

  bool initialised() const { return initialised_; }
  const Map& map() const { return map_; }
  // Keyframe poses in the world (root) frame, with their frames' timestamps.
  Trajectory KeyframeTrajectory() const;
  // Wall time of each adjuster call (OnKeyframeAdded; with threaded_mapping, in the mapping
  // thread) and of each FinalAdjustment, milliseconds.
  const std::vector<double>& ba_milliseconds() const { return ba_ms_; }
  // The adjuster's own account (strategy, foreground and background adjustment times, ...).
  MapAdjusterStats mapping_stats() const;
  std::string init_message() const { return init_message_; }
  int init_frame() const { return init_frame_; }

 private:
  struct KeyframeData {
    ImagePyramid pyramid;
    std::vector<Corner> corners;
    std::vector<CornerGrid> grids;  // One per level.
    cv::Mat small_blurry;           // For relocalisation (zero-mean, 40x30, blurred).
  };
  struct LandmarkSource {  // Where the landmark's patch is read from.
    KeyframeId keyframe = kInvalidKeyframe;
    Eigen::Vector2d pixel;
    int level = 0;
  };
  struct Found {  // A landmark found in the current frame.
    LandmarkId landmark;
    Eigen::Vector2d pixel;
    int level;
  };

  FrameResult TryInitialise(const cv::Mat& gray, double timestamp);
  void ResetInitialisation(const cv::Mat& gray, double timestamp);
  bool Track(const ImagePyramid& pyramid, const std::vector<Corner>& corners,
             const std::vector<CornerGrid>& grids, FrameResult* result);
  // Searches landmarks for a camera at T_camera_latest; appends what it found.
  // T_reference_keyframe: every keyframe's pose in the reference frame; T_camera_reference:
  // the camera in it.
  int SearchLandmarks(const ImagePyramid& pyramid, const std::vector<Corner>& corners,
                      const std::vector<CornerGrid>& grids,
                      const std::vector<Rigid3d>& T_reference_keyframe,
                      const Rigid3d& T_camera_reference, bool coarse, int budget, double radius,
                      std::vector<Found>* found);
  bool OptimizeCameraPose(const std::vector<Found>& found, Rigid3d* T_camera_latest,
                          std::vector<bool>* inlier);
  bool Relocalise(const ImagePyramid& pyramid);
  bool ShouldAddKeyframe(const Rigid3d& T_camera_latest, double median_depth) const;
  void AddKeyframe(const ImagePyramid& pyramid, std::vector<Corner> corners,
                   std::vector<CornerGrid> grids, const Rigid3d& T_camera_latest,
                   const std::vector<Found>& found, FrameResult* result);
  int TriangulateNewLandmarks(KeyframeId new_keyframe, double median_depth);
  KeyframeId NearestKeyframe(KeyframeId keyframe) const;
  struct MappingJob {
    KeyframeId keyframe;
    double median_depth;  // Of the landmarks tracked in it: sets the triangulation's depth range.
  };
  // Keyframe search, triangulation, adjustment (through the adjuster) and culling of a new
  // keyframe. With `lock` (the mapping thread), the adjuster is called with it released.
  void MapKeyframe(const MappingJob& job, std::unique_lock<std::mutex>* lock, FrameResult* result);
  void MappingLoop();
  bool CompleteAdjustment(bool write_back, bool wait_for_mapping, AdjustmentSummary* summary,
                          std::string* error);
  void FlagOutliersAndCull();
  KeyframeData MakeKeyframeData(const ImagePyramid& pyramid, std::vector<Corner> corners,
                                std::vector<CornerGrid> grids) const;
  std::vector<CornerGrid> MakeGrids(const ImagePyramid& pyramid,
                                    const std::vector<Corner>& corners) const;
  LandmarkId AddLandmark(KeyframeId keyframe, const Eigen::Vector3d& p_keyframe,
                         const Eigen::Vector2d& pixel, int level);
  void AddMeasurement(LandmarkId landmark, KeyframeId keyframe, const Eigen::Vector2d& pixel,
                      int level);
  // Affine map d(camera pixel) / d(source pixel) for a landmark at p_source in the source
  // keyframe seen by a camera at T_camera_source.
  Eigen::Matrix2d PatchWarp(const Eigen::Vector3d& p_source, const Rigid3d& T_camera_source) const;

  Camera camera_;
  SlamOptions options_;
  Map map_;
  std::vector<KeyframeData> keyframe_data_;
  std::vector<LandmarkSource> sources_;
  std::vector<std::vector<KeyframeId>> observers_;  // Per landmark.

  bool initialised_ = false;
  int frame_index_ = -1;
  double current_timestamp_ = 0.0;
  int init_frame_ = -1;
  std::string init_message_ = "no frame yet";
  std::string last_init_failure_;
  // Initialisation tracks.
  cv::Mat init_reference_, init_previous_;
  double init_reference_timestamp_ = 0.0;
  int init_reference_frame_ = 0;
  std::vector<cv::Point2f> init_reference_points_, init_previous_points_;

  // Tracking state.
  TrackingState state_ = TrackingState::kNotInitialised;
  KeyframeId latest_ = kInvalidKeyframe;
  Rigid3d T_camera_latest_;  // Current camera pose relative to the latest keyframe.
  Rigid3d velocity_;         // T_previous_current of the last two frames.
  int frames_since_keyframe_ = 0;
  std::vector<Rigid3d> T_latest_keyframe_;  // Per keyframe, refreshed every frame.
  std::vector<double> ba_ms_;

  // The mapping thread and its hand-over with the tracker. One mutex guards all the state
  // above; the tracker holds it while it tracks a frame (not while it detects corners), the
  // mapping thread while it searches, triangulates and culls, never while it calls the
  // adjuster. A threaded adjuster takes it itself to copy a problem and to write the results
  // back (rba/map_adjuster.h), never while a solve runs.
  mutable std::mutex mutex_;
  std::condition_variable queue_changed_;
  std::deque<MappingJob> queue_;
  bool mapping_busy_ = false;
  bool stop_ = false;
  // Declared after the map and the mutex, so destroyed before them (the destructor stops the
  // mapping thread first).
  std::unique_ptr<MapAdjuster> adjuster_;
  std::thread mapper_;
};

}  // namespace rba

#endif  // FRONTEND_SLAM_SYSTEM_H_
