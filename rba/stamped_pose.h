// A timestamped camera pose: the unit of trajectories, estimated or ground truth.
#ifndef RBA_STAMPED_POSE_H_
#define RBA_STAMPED_POSE_H_

#include <vector>

#include "rba/se3.h"

namespace rba {

struct StampedPose {
  double timestamp = 0.0;  // Seconds (or the frame number where a dataset has no times).
  Rigid3d T_world_camera;  // Camera to world: p_world = T_world_camera * p_camera.
};

using Trajectory = std::vector<StampedPose>;

}  // namespace rba

#endif  // RBA_STAMPED_POSE_H_
