// The similarity between two maps from points they share, for joining the segments of a run
// (issue 11): RANSAC over 3D-3D correspondences, each hypothesis the Umeyama fit of three of
// them, then the largest consensus refitted on its inliers until they no longer change.
//
// Monocular maps have no metric scale, so the inlier threshold is a share of the target
// points' size (their median distance from their centroid), not a distance.
#ifndef RBA_SIM3_RANSAC_H_
#define RBA_SIM3_RANSAC_H_

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "rba/trajectory_io.h"

namespace rba {

struct Sim3RansacOptions {
  int iterations = 300;
  // An inlier is within this share of the target points' median distance from their centroid.
  double inlier_ratio = 0.05;
  int min_inliers = 10;  // Fewer in the best consensus: no similarity.
  uint64_t seed = 1;     // The samples are drawn from std::mt19937_64 with this seed.
  bool Check(std::string* error) const;
};

struct Sim3RansacResult {
  Similarity3 target_from_source;
  std::vector<int> inliers;  // Indices of the correspondences, ascending.
  double rms = 0.0;          // Of the inliers' residuals |target - S * source|, target units.
};

// source[i] and target[i] are the same point in two frames. True with the similarity and its
// inliers; false with a message when the options are invalid, the sizes differ, there are
// fewer than 3 correspondences or no hypothesis gathers min_inliers.
bool EstimateSim3Ransac(const std::vector<Eigen::Vector3d>& source,
                        const std::vector<Eigen::Vector3d>& target,
                        const Sim3RansacOptions& options, Sim3RansacResult* result,
                        std::string* error);

}  // namespace rba

#endif  // RBA_SIM3_RANSAC_H_
