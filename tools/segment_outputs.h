// rba_reconstruct's account of a run in segments (frontend/segmented_slam.h): report.json's
// "segments" (one object per segment: first_frame, last_frame, frames, keyframes, joined_to,
// joined_at_frame, ate_rmse_m) and trajectory_segment_N.txt, the frames of each segment outside
// the largest map (which trajectory.txt holds).
#ifndef TOOLS_SEGMENT_OUTPUTS_H_
#define TOOLS_SEGMENT_OUTPUTS_H_

#include <string>

#include "frontend/segmented_slam.h"
#include "rba/stamped_pose.h"
#include "rba/trajectory_io.h"
#include "tools/json_report.h"
#include "tools/output_set.h"

namespace rba {

// The pattern of the names AddSegmentTrajectories may add (for OutputSet's known outputs).
inline constexpr const char* kSegmentTrajectoryPattern = "trajectory_segment_*.txt";

// Sets "segments", "segment_count" and "largest_segment" (the segment of trajectory.txt), for
// every segment that placed a frame (a last one still initialising is left out). Each
// segment's ate_rmse_m (Sim(3)-aligned, its own frames) is null without ground truth or with
// fewer than 3 frames matched.
void SetSegmentsReport(const SegmentedSlam& slam, int largest, const Trajectory& ground_truth,
                       const AteOptions& ate_options, JsonReport* report);

// Adds trajectory_segment_N.txt (TUM format, the segment's own world frame, as tracked) for
// every segment N other than `largest` that placed a frame and was never joined.
bool AddSegmentTrajectories(const SegmentedSlam& slam, int largest, OutputSet* set,
                            std::string* error);

}  // namespace rba

#endif  // TOOLS_SEGMENT_OUTPUTS_H_
