// The options of the SLAM frontend (frontend/slam_system.h) and what it reports per frame,
// shared by its parts: the initialiser, the tracker, the keyframe inserter.
#ifndef FRONTEND_SLAM_OPTIONS_H_
#define FRONTEND_SLAM_OPTIONS_H_

#include <string>

#include "frontend/feature_detector.h"
#include "frontend/orb_descriptors.h"
#include "frontend/patch_search.h"
#include "frontend/pose_optimizer.h"
#include "frontend/ptam_adjuster.h"
#include "frontend/relocaliser.h"
#include "frontend/two_view_initializer.h"
#include "rba/bundle_adjuster.h"
#include "rba/keyframe_tree.h"
#include "rba/se3.h"

namespace rba {

// How landmarks are found in an image: PTAM's warped patches, ORB descriptors (each landmark's
// from its newest keyframe view, matched within the projected window), or both (patches
// first, a match whose descriptor disagrees rejected, descriptors where the patch finds
// nothing).
enum class LandmarkMatcher { kPatch, kDescriptor, kBoth };
const char* LandmarkMatcherName(LandmarkMatcher matcher);
bool ParseLandmarkMatcher(const std::string& name, LandmarkMatcher* out);

struct SlamOptions {
  FeatureDetectorOptions detector;
  OrbDescriptorOptions orb;
  // A lost camera is placed by its descriptors (after PTAM's small-blurry-image try) when
  // descriptor_relocalisation is set.
  bool descriptor_relocalisation = true;
  RelocaliserOptions relocaliser;
  LandmarkMatcher matcher = LandmarkMatcher::kBoth;
  // With kBoth, a patch match is rejected when its corner's descriptor is farther than this
  // (Hamming bits of 256) from the landmark's.
  int max_verify_distance = 80;
  PatchSearchOptions patch;
  PoseOptimizerOptions pose;
  TwoViewOptions two_view;
  ParentRuleOptions tree;
  // The mapping's adjustments: measurements beyond 3 sigma after a short first solve are left
  // out and flagged (BundleAdjusterOptions::outlier_sigma).
  BundleAdjusterOptions ba = [] {
    BundleAdjusterOptions ba;
    ba.outlier_sigma = 3.0;
    return ba;
  }();
  bool global_frame = false;  // Keep the map as a star tree (global-frame BA) instead.

  // Initialisation: corners of a reference frame followed by pyramidal Lucas-Kanade.
  int init_corners = 1000;
  int init_min_tracks = 80;
  int init_max_frames = 90;  // Frames after which the reference frame is renewed.
  int init_min_frames = 5;   // Frames between the reference and the first attempt.

  // Tracking.
  int coarse_features = 60;
  int fine_features = 1000;
  // Search radii of the two stages, level-0 pixels. 0 (the default): adaptive, a few times the
  // median error of each stage's prediction in the last frame (the motion model's for the
  // coarse stage, the coarse pose's for the fine one), doubled after a poor or lost frame, at
  // least the min_ below and at most a sixth (coarse) or a thirtieth (fine) of the image width.
  // > 0: fixed at that radius.
  double coarse_radius_px = 0.0;
  double fine_radius_px = 0.0;
  double min_coarse_radius_px = 20.0;
  double min_fine_radius_px = 6.0;
  double good_fraction = 0.2;   // Found / attempted at or above this: tracking is good.
  double lost_fraction = 0.08;  // Below this (or too few found): tracking is lost.
  int min_found = 25;

  // Keyframes.
  // A keyframe is added after good tracking (good_fraction, or at least 2 min_found inliers),
  // with fewer than three keyframes queued, when the camera is keyframe_translation_ratio of
  // the median scene depth from every keyframe, or when the landmarks found fall under
  // keyframe_reference_share of the most found in a frame since the last keyframe and it is at
  // least keyframe_min_translation_ratio of the depth away (the view has moved on: a car's
  // forward motion, a hand's turn with a little translation; in a turn with almost none,
  // waiting for more baseline loses the camera).
  int min_frames_between_keyframes = 1;
  double keyframe_translation_ratio = 0.08;
  double keyframe_reference_share = 0.5;
  double keyframe_min_translation_ratio = 0.01;
  int new_landmarks_per_keyframe = 400;
  // Threads of a keyframe's epipolar scans (KeyframeInserter::MatchNewLandmarks): the same new
  // landmarks with any number; with threaded mapping the tracker waits for them (wait_for_mapper).
  int triangulation_threads = 2;
  // Landmarks searched again in a new keyframe, beyond those the tracker found (0: none). On
  // long forward motion (KITTI) the old landmarks' patches mislead more than they help.
  int keyframe_search_budget = 3000;
  double keyframe_search_radius_px = 8.0;  // Level-0 pixels around each projection.
  // The tracker searches the landmarks of the keyframe nearest in covisibility, of this many of
  // its most covisible keyframes and of half as many of each of theirs (not the whole map).
  int local_covisible_keyframes = 10;
  // Map new keyframes (search, triangulation, bundle adjustment) in a thread of their own, as
  // PTAM does; false maps them right after the frame that made them (deterministic).
  bool threaded_mapping = false;
  // With threaded_mapping: before tracking a frame, wait while three keyframes are queued (or
  // two wait for a threaded adjuster's foreground adjustment, MapAdjuster::KeyframesBehind),
  // so that an offline run (frames faster than real time) never loses keyframes to a busy
  // mapper, and while the mapping thread triangulates a keyframe's new landmarks (which it does
  // without the map's lock), so that the frame sees them. A live system sets it false and
  // drops keyframes instead, as PTAM does, and tracks beside the triangulation.
  bool wait_for_mapper = true;
  // Keep every tracked frame's record (its keyframe, its pose relative to it and the landmarks
  // found in it, 16 bytes a landmark) for the final refinement of the trajectory
  // (frontend/trajectory_refiner.h, SlamSystem::RefinedTrajectory).
  bool keep_frame_records = true;
  // PTAM's adjustments (frontend/ptam_adjuster.h), when no adjuster factory is given.
  int local_ba_neighbours = 4;
  int full_ba_interval = 5;  // A full adjustment every this many keyframes (0: never).
  int local_ba_iterations = 10;
  int full_ba_iterations = 15;  // FinalAdjustment makes max(this, 30) iterations.
  // With threaded_mapping, FinalAdjustment's threads (at least ba.solver.num_threads): nothing
  // else runs then, and a threaded run's result depends on its threads' timing anyway. A fixed
  // count, not the machine's; sequential runs keep ba's (and stay repeatable bit for bit).
  int final_ba_threads = 2;
  // The final refinement of the trajectory (RefinedTrajectory) and the placing of frames left
  // unplaced run in this many threads: each frame on its own, so the same result with any
  // count, sequential runs included.
  int finishing_threads = 2;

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
  double tracking_ms = 0.0;  // Tracking only (no image decoding, no mapping, no waits).
  // The same span in the tracking thread's CPU time: what the tracking itself costs, apart from
  // the time the thread waited for a core (a busy machine, the hypervisor).
  double tracking_cpu_ms = 0.0;
  double wait_ms = 0.0;           // For the map's lock and a busy mapper (threaded mapping).
  double lock_wait_ms = 0.0;      // Of it, for the lock alone.
  double mapping_ms = 0.0;        // Keyframe insertion and adjustments after this frame.
  double ba_ms = 0.0;             // Of which in the adjuster (sequential mapping only).
  double coarse_radius_px = 0.0;  // The search radii used for this frame.
  double fine_radius_px = 0.0;
  double reference_share = 0.0;  // Found now / the most found since the last keyframe.
  int tracking_attempts = 0;     // Predictions tried (motion models, then none).
  // Lost before this frame and tracked in it: placed by the small blurry image's keyframe
  // (PTAM's relocaliser) or by the descriptors (frontend/relocaliser.h).
  bool relocalised = false;
  bool relocalised_by_descriptors = false;
  double relocalisation_ms = 0.0;  // The descriptor relocaliser's time, when it ran,
  int relocalisation_matches = 0;  // its descriptor matches over the map
  int relocalisation_inliers = 0;  // and the inliers of its pose (0: none found).
  std::string message;             // Why not initialised, lost, etc.
  // Keyframes in the map once the frame is done, read under the lock ProcessFrame holds (a
  // caller showing progress needs no lock of its own, which would wait for the mapping).
  size_t map_keyframes = 0;
};

// PTAM's adjustments from the fields of SlamOptions that describe them.
PtamAdjusterOptions PtamOptionsFrom(const SlamOptions& options);

}  // namespace rba

#endif  // FRONTEND_SLAM_OPTIONS_H_
