// Whether a join of two segments (frontend/segmented_slam.h) put them where they belong: the
// issue's "no wrong join" measure. The older segment's own frames are aligned to the truth
// (Sim(3), Umeyama); the newer segment's frames, where the join put them in the older one's
// world, moved by that alignment, are compared with the truth. A right join leaves only the
// segments' own drift; a wrong one puts the newer segment elsewhere in the room.
#ifndef RBA_TEST_SUPPORT_JOIN_ERROR_H_
#define RBA_TEST_SUPPORT_JOIN_ERROR_H_

#include <cmath>
#include <set>
#include <string>
#include <vector>

#include "frontend/segmented_slam.h"
#include "rba/trajectory_io.h"

namespace rba {
namespace test {

// Length of the path through the truth's positions.
inline double PathLength(const Trajectory& truth) {
  double length = 0.0;
  for (size_t i = 1; i < truth.size(); ++i) {
    length += (truth[i].T_world_camera.t - truth[i - 1].T_world_camera.t).norm();
  }
  return length;
}

// The rms distance from the truth of the frames of segment `newer` (joined into another) in
// the joined trajectory, aligned with the older segment's own frames. False
// with a message when the older segment has too few frames of its own to align.
inline bool JoinError(const SegmentedSlam& slam, int newer, const Trajectory& truth, double* rmse,
                      std::string* error) {
  const Segment& from = slam.segments()[newer];
  const Segment& into = slam.segments()[from.joined_to];
  const std::set<int> newer_frames(from.frame_indices.begin(), from.frame_indices.end());
  // The older segment's own frames and the newer one's (it holds both after the join).
  Trajectory own, joined;
  for (size_t i = 0; i < into.trajectory.size(); ++i) {
    (newer_frames.count(into.frame_indices[i]) == 0 ? own : joined).push_back(into.trajectory[i]);
  }
  AteResult aligned;
  if (!ComputeAte(own, truth, AteOptions(), &aligned, error)) return false;
  Trajectory moved;
  for (const StampedPose& pose : joined) moved.push_back(aligned.alignment * pose);
  const std::vector<TimestampMatch> matches = Associate(moved, truth, AteOptions().max_dt);
  if (matches.empty()) {
    *error = "no frame of the joined segment matches the truth";
    return false;
  }
  double sum = 0.0;
  for (const TimestampMatch& m : matches) {
    sum += (moved[m.estimate_index].T_world_camera.t - truth[m.groundtruth_index].T_world_camera.t)
               .squaredNorm();
  }
  *rmse = std::sqrt(sum / matches.size());
  return true;
}

}  // namespace test
}  // namespace rba

#endif  // RBA_TEST_SUPPORT_JOIN_ERROR_H_
