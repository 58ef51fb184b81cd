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
#include "frontend/orb_descriptors.h"
#include "frontend/patch_search.h"
#include "frontend/pose_optimizer.h"
#include "frontend/slam_options.h"
#include "frontend/two_view_initializer.h"
#include "rba/bundle_adjuster.h"
#include "rba/keyframe_tree.h"
#include "rba/map.h"
#include "rba/map_adjuster.h"
#include "rba/stamped_pose.h"

namespace rba {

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
    CornerDescriptors descriptors;  // Of the corners.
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
  struct LandmarkAppearance {  // A landmark's descriptor, from its newest keyframe view.
    OrbDescriptor descriptor;
    bool valid = false;
  };

  FrameResult TryInitialise(const cv::Mat& gray, double timestamp);
  void ResetInitialisation(const cv::Mat& gray, double timestamp);
  // Tracks the frame from a predicted pose (relative to the latest keyframe) with the given
  // search radii; on success updates the motion models, the radii and the pose, and may add a
  // keyframe; on failure changes nothing. descriptors: of the corners, null for patches only.
  bool Track(const ImagePyramid& pyramid, const std::vector<Corner>& corners,
             const std::vector<CornerGrid>& grids, const CornerDescriptors* descriptors,
             const Rigid3d& T_predicted, double coarse_radius, double fine_radius,
             FrameResult* result);
  double MaxCoarseRadius() const;  // The adaptive radii's bounds for this image width.
  double MaxFineRadius() const;
  // Searches landmarks for a camera at T_camera_latest; appends what it found.
  // T_reference_keyframe: every keyframe's pose in the reference frame; T_camera_reference:
  // the camera in it.
  int SearchLandmarks(const ImagePyramid& pyramid, const std::vector<Corner>& corners,
                      const std::vector<CornerGrid>& grids,
                      const std::vector<Rigid3d>& T_reference_keyframe,
                      const Rigid3d& T_camera_reference, bool coarse, int budget, double radius,
                      const CornerDescriptors* descriptors,
                      const std::vector<LandmarkId>* candidates, std::vector<Found>* found);
  // The keyframes that share the most landmarks with `keyframe`, most first.
  std::vector<KeyframeId> CovisibleKeyframes(KeyframeId keyframe, size_t max_count) const;
  // The landmarks of `seed`, of its local_covisible_keyframes most covisible keyframes and of
  // half as many of theirs: the tracker's candidates, so that a frame costs the same however
  // large the map.
  void LocalLandmarks(KeyframeId seed, std::vector<LandmarkId>* landmarks);
  void RefreshLocalMap(KeyframeId seed);
  bool OptimizeCameraPose(const std::vector<Found>& found, Rigid3d* T_camera_latest,
                          std::vector<bool>* inlier);
  bool Relocalise(const ImagePyramid& pyramid);
  bool ShouldAddKeyframe(const Rigid3d& T_camera_latest, double median_depth,
                         double reference_share) const;
  // Median pixel distance between the inliers found and their projections at T_camera_latest.
  double MedianPredictionError(const std::vector<Found>& found, const std::vector<bool>& inlier,
                               const Rigid3d& T_camera_latest) const;
  // Both motion models take in the frame's pose T (relative to the latest keyframe).
  void UpdateMotionModels(const std::vector<Found>& found, const std::vector<bool>& inlier,
                          const Rigid3d& T);
  void ResetMotionModels(const Rigid3d& velocity);
  // The adaptive search radii after a frame (see SlamOptions::coarse_radius_px).
  void UpdateSearchRadii(bool tracked, double fraction, double prediction_error,
                         double coarse_error);
  void AddKeyframe(const ImagePyramid& pyramid, std::vector<Corner> corners,
                   const CornerDescriptors* descriptors, std::vector<CornerGrid> grids,
                   const Rigid3d& T_camera_latest, const std::vector<Found>& found,
                   FrameResult* result);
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
  // Computes the corners' descriptors unless given.
  KeyframeData MakeKeyframeData(const ImagePyramid& pyramid, std::vector<Corner> corners,
                                std::vector<CornerGrid> grids,
                                const CornerDescriptors* descriptors = nullptr) const;
  std::vector<CornerGrid> MakeGrids(const ImagePyramid& pyramid,
                                    const std::vector<Corner>& corners) const;
  LandmarkId AddLandmark(KeyframeId keyframe, const Eigen::Vector3d& p_keyframe,
                         const Eigen::Vector2d& pixel, int level);
  void AddMeasurement(LandmarkId landmark, KeyframeId keyframe, const Eigen::Vector2d& pixel,
                      int level);

  Camera camera_;
  SlamOptions options_;
  Map map_;
  std::vector<KeyframeData> keyframe_data_;
  std::vector<LandmarkSource> sources_;
  std::vector<LandmarkAppearance> appearances_;     // Per landmark.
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
  // Two motion models (T_current_previous per frame): a smoothed constant velocity, which
  // predicts a car's steady motion, and PTAM's damped velocity, which suits a hand's jerks; each
  // frame is predicted by the one whose recent prediction errors (pixels, smoothed) are smaller.
  Rigid3d constant_velocity_, damped_velocity_;
  double constant_velocity_error_ = 0.0, damped_velocity_error_ = 0.0;
  int frames_since_keyframe_ = 0;
  double camera_width_ = 0.0;   // Of the frames, pixels.
  double coarse_radius_ = 0.0;  // The adaptive search radii for the next frame.
  double fine_radius_ = 0.0;
  double typical_fraction_ = 0.0;  // Found / attempted of tracked frames, smoothed.
  int peak_found_ = 0;
  // The tracker's local map: the keyframe it grows from (the latest keyframe, or the one that
  // shared the most landmarks with the last frame) and its landmarks, rebuilt when either
  // changes or the map grows.
  KeyframeId tracking_seed_ = kInvalidKeyframe;
  KeyframeId local_seed_ = kInvalidKeyframe;
  size_t local_built_landmarks_ = 0, local_built_measurements_ = 0;
  std::vector<LandmarkId> local_landmarks_;
  std::vector<std::vector<LandmarkId>> keyframe_landmarks_;  // Per keyframe, its measurements'.
  std::vector<uint32_t> search_stamps_;  // Per landmark: marks of SearchLandmarks.
  uint32_t search_stamp_ = 0;  // The most landmarks found in a frame since the last keyframe.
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
