// The final refinement of an offline run's trajectory: every tracked frame placed again in the
// finished map. During the run a frame's pose is the one the tracker found against the map as
// it was at that moment; the later adjustments move its keyframes and landmarks. Each tracked
// frame keeps what it was tracked with (a TrackedFrameRecord: its keyframe, its pose relative to
// it, and the landmarks found in it, 16 bytes a match), and after the final adjustment its pose is
// optimised again, motion only, against those landmarks' final positions by the tracker's
// robust pose optimiser (frontend/pose_optimizer.h), starting from its pose relative to its
// keyframe as the adjustment left it. A frame that became a keyframe takes the keyframe's
// adjusted pose; a frame left with too few landmarks (culled since) keeps its pose relative to
// its keyframe.
#ifndef FRONTEND_TRAJECTORY_REFINER_H_
#define FRONTEND_TRAJECTORY_REFINER_H_

#include <cstdint>
#include <vector>

#include "frontend/pose_optimizer.h"
#include "rba/camera.h"
#include "rba/map.h"
#include "rba/se3.h"
#include "rba/stamped_pose.h"

namespace rba {

struct FrameMatch {  // A landmark found in a tracked frame.
  LandmarkId landmark = kInvalidLandmark;
  float x = 0.0f, y = 0.0f;  // Level-0 pixel.
  uint8_t level = 0;         // Pyramid level it was found at (sigma 2^level).
};

struct TrackedFrameRecord {
  double timestamp = 0.0;
  KeyframeId keyframe = kInvalidKeyframe;  // The keyframe the frame became (else invalid).
  KeyframeId latest = kInvalidKeyframe;    // Tracked relative to this keyframe,
  Rigid3d T_camera_latest;                 // at this pose.
  std::vector<FrameMatch> matches;         // The landmarks found in it (the tracker's inliers).
};

struct TrajectoryRefinerOptions {
  PoseOptimizerOptions pose;
  // A frame is re-optimised only with at least this many of its landmarks still in the map;
  // the optimised pose is taken only with at least this many inliers.
  int min_matches = 25;
  // The records are refined in this many parts at once (each frame on its own: the same result
  // with any count). >= 1.
  int num_threads = 1;
};

struct TrajectoryRefinement {
  Trajectory poses;   // Per record, in order: camera to root, in the map as it is.
  int keyframes = 0;  // Records that are keyframes (their adjusted pose).
  int optimised = 0;  // Records re-optimised.
  int anchored = 0;   // Records kept relative to their keyframe (too few landmarks left).
  double milliseconds = 0.0;
};

// Every record's pose in `map` as it is now (see above). Records must name keyframes and
// landmarks of `map` (a landmark kInvalidLandmark is skipped).
TrajectoryRefinement RefineTrajectory(const Map& map, const Camera& camera,
                                      const std::vector<TrackedFrameRecord>& records,
                                      const TrajectoryRefinerOptions& options);

}  // namespace rba

#endif  // FRONTEND_TRAJECTORY_REFINER_H_
