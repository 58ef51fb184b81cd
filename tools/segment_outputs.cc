#include "tools/segment_outputs.h"

#include <vector>

namespace rba {

void SetSegmentsReport(const SegmentedSlam& slam, int largest, const Trajectory& ground_truth,
                       const AteOptions& ate_options, JsonReport* report) {
  std::vector<JsonReport> objects;
  for (const Segment& segment : slam.segments()) {
    // A segment still initialising at the end (only ever the last one) is no map.
    if (segment.trajectory.empty()) continue;
    JsonReport object;
    object.Set("first_frame", segment.first_frame);
    object.Set("last_frame", segment.last_frame);
    object.Set("frames", segment.trajectory.size());
    object.Set("keyframes", segment.slam->initialised() ? segment.slam->map().num_keyframes() : 0);
    if (segment.joined_to >= 0) {
      object.Set("joined_to", segment.joined_to);
      object.Set("joined_at_frame", segment.joined_at_frame);
    } else {
      object.SetNull("joined_to");
      object.SetNull("joined_at_frame");
    }
    AteResult ate;
    std::string error;
    if (!ground_truth.empty() && segment.trajectory.size() >= 3 &&
        ComputeAte(segment.trajectory, ground_truth, ate_options, &ate, &error)) {
      object.Set("ate_rmse_m", ate.rmse);
    } else {
      object.SetNull("ate_rmse_m");
    }
    objects.push_back(object);
  }
  report->Set("segment_count", objects.size());
  report->Set("largest_segment", largest);
  report->Set("segments", objects);
}

bool AddSegmentTrajectories(const SegmentedSlam& slam, int largest, OutputSet* set,
                            std::string* error) {
  for (size_t s = 0; s < slam.segments().size(); ++s) {
    const Segment& segment = slam.segments()[s];
    if (static_cast<int>(s) == largest || segment.trajectory.empty() || segment.joined_to >= 0) {
      continue;
    }
    if (!set->Add("trajectory_segment_" + std::to_string(s) + ".txt",
                  TumTrajectoryToString(segment.trajectory), error)) {
      return false;
    }
  }
  return true;
}

}  // namespace rba
