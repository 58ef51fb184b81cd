// The tracker: a frame in, its pose and the landmarks found in it out. Two motion models
// predict the pose (the one with the smaller recent error first, then the other and no motion,
// with the widest windows), the landmarks of a covisibility-local map are searched in two
// stages (coarse, then fine) with adaptive radii and the pose optimised robustly; a lost camera
// is relocalised from the keyframe with the closest small blurry image, and when that fails from
// its corners' descriptors matched to the whole map (frontend/relocaliser.h). The tracker decides
// when a frame should become a keyframe; the keyframe inserter adds it and tells the tracker.
//
// It reads the frontend map and never writes it; the caller holds the map's lock (SlamSystem's
// mutex) through each call.
#ifndef FRONTEND_TRACKER_H_
#define FRONTEND_TRACKER_H_

#include <string>
#include <vector>

#include "frontend/frontend_map.h"
#include "frontend/landmark_search.h"
#include "frontend/slam_options.h"

namespace rba {

struct TrackedFrame {
  bool tracked = false;
  bool make_keyframe = false;          // Tracked, and the view calls for a keyframe.
  std::vector<FoundLandmark> inliers;  // The landmarks found, when tracked.
  // The image's descriptors if the tracker had them (given, or computed into the image's
  // lazy_descriptors), else null.
  const CornerDescriptors* descriptors = nullptr;
};

// A frame is poor when its found fraction is under this share of the sequence's usual one.
inline constexpr double kPoorShare = 0.6;

class Tracker {
 public:
  explicit Tracker(const SlamOptions& options);

  // Before the first frame: the adaptive radii start at their widest for this image width.
  void SetImageWidth(double width);
  // Starts tracking on a new map from keyframe `latest` (the camera at T_camera_latest from it),
  // with `velocity` (T_current_previous per frame) for both motion models.
  void Start(KeyframeId latest, const Rigid3d& velocity,
             const Rigid3d& T_camera_latest = Rigid3d::Identity());
  // Tracks a frame; fills the result's tracking fields (state, attempts, radii, counts,
  // message). keyframes_queued: keyframes waiting for the mapping thread (no keyframe while
  // three wait).
  TrackedFrame Track(const FrontendMap& map, const ImageFeatures& image, size_t keyframes_queued,
                     FrameResult* result);
  // The frame just tracked became keyframe `id` (already in the map): it is the new reference.
  void OnKeyframeAdded(KeyframeId id);

  TrackingState state() const { return state_; }
  // Forgets the pose: the next frame is relocalised as after a loss (a test hook, and how
  // relocalisation is measured).
  void ForgetPose() { state_ = TrackingState::kLost; }
  KeyframeId latest() const { return latest_; }
  // The camera relative to the latest keyframe, and every keyframe's pose in the latest one (as
  // of the last frame).
  const Rigid3d& T_camera_latest() const { return T_camera_latest_; }
  const std::vector<Rigid3d>& T_latest_keyframe() const { return T_latest_keyframe_; }

 private:
  // One attempt from a predicted pose (relative to the latest keyframe) with the given radii;
  // on success updates the motion models, the radii and the pose; on failure (or, unless
  // accept_poor, a poor frame) changes nothing.
  bool TrackFrom(const FrontendMap& map, const ImageFeatures& image, const Rigid3d& T_predicted,
                 double coarse_radius, double fine_radius, size_t keyframes_queued,
                 bool accept_poor, FrameResult* result, TrackedFrame* tracked);
  bool OptimizeCameraPose(const FrontendMap& map, const std::vector<FoundLandmark>& found,
                          Rigid3d* T_camera_latest, std::vector<bool>* inlier) const;
  bool Relocalise(const FrontendMap& map, const ImagePyramid& pyramid);
  // The predictions from the motion models and no motion, each with patches then (kBoth,
  // lazily) descriptors, until one tracks; fills *result and *tracked from the successful or
  // the first attempt. `current`'s descriptors may be computed on the way.
  bool TrackAttempts(const FrontendMap& map, ImageFeatures* current, size_t keyframes_queued,
                     FrameResult* result, TrackedFrame* tracked);
  // The descriptor relocaliser: on success the pose relative to the latest keyframe is set,
  // the motion models at rest and the tracking seed the keyframe that placed it.
  bool RelocaliseByDescriptors(const FrontendMap& map, ImageFeatures* current, FrameResult* result);
  void RefreshLocalMap(const FrontendMap& map, KeyframeId seed);
  bool ShouldAddKeyframe(const Map& map, const Rigid3d& T_camera_latest, double median_depth,
                         double reference_share, size_t keyframes_queued) const;
  // Median pixel distance between the inliers found and their projections at T_camera_latest.
  double MedianPredictionError(const FrontendMap& map, const std::vector<FoundLandmark>& found,
                               const std::vector<bool>& inlier,
                               const Rigid3d& T_camera_latest) const;
  // Both motion models take in the frame's pose T (relative to the latest keyframe).
  void UpdateMotionModels(const FrontendMap& map, const std::vector<FoundLandmark>& found,
                          const std::vector<bool>& inlier, const Rigid3d& T);
  void ResetMotionModels(const Rigid3d& velocity);
  // The adaptive search radii after a frame (see SlamOptions::coarse_radius_px).
  void UpdateSearchRadii(bool tracked, double fraction, double prediction_error,
                         double coarse_error);
  double MaxCoarseRadius() const;  // The adaptive radii's bounds for this image width.
  double MaxFineRadius() const;

  SlamOptions options_;
  LandmarkSearcher searcher_;
  Relocaliser relocaliser_;
  TrackingState state_ = TrackingState::kNotInitialised;
  KeyframeId latest_ = kInvalidKeyframe;
  Rigid3d T_camera_latest_;  // Current camera pose relative to the latest keyframe.
  // Two motion models (T_current_previous per frame): a smoothed constant velocity, which
  // predicts a car's steady motion, and PTAM's damped velocity, which suits a hand's jerks; each
  // frame is predicted by the one whose recent prediction errors (pixels, smoothed) are smaller.
  Rigid3d constant_velocity_, damped_velocity_;
  double constant_velocity_error_ = 0.0, damped_velocity_error_ = 0.0;
  // Frames tracked since the latest keyframe, the keyframe's own included (0 on a new map).
  int frames_since_keyframe_ = 0;
  double camera_width_ = 0.0;   // Of the frames, pixels.
  double coarse_radius_ = 0.0;  // The adaptive search radii for the next frame.
  double fine_radius_ = 0.0;
  double typical_fraction_ = 0.0;  // Found / attempted of tracked frames, smoothed.
  int peak_found_ = 0;             // The most landmarks found in a frame since the last keyframe.
  // The local map: the keyframe it grows from (the latest keyframe, or the one that shared the
  // most landmarks with the last frame) and its landmarks, rebuilt when either changes or the
  // map grows.
  KeyframeId tracking_seed_ = kInvalidKeyframe;
  KeyframeId local_seed_ = kInvalidKeyframe;
  size_t local_built_landmarks_ = 0, local_built_measurements_ = 0;
  std::vector<LandmarkId> local_landmarks_;
  CovisibilityScratch local_scratch_;
  std::vector<Rigid3d> T_latest_keyframe_;  // Per keyframe, refreshed every frame.
  std::vector<Rigid3d> T_root_keyframe_;    // ... from these (scratch of Track).
  std::vector<char> computed_;
  std::vector<KeyframeId> chain_;
};

}  // namespace rba

#endif  // FRONTEND_TRACKER_H_
