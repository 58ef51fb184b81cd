// Trajectories on disk (TUM, KITTI, EuRoC) and their evaluation against ground truth: nearest-
// timestamp association, Umeyama alignment in Sim(3) or SE(3), the absolute trajectory error
// (ATE) and the relative pose error (RPE).
//
// Formats:
//  - TUM: one pose a line, "timestamp tx ty tz qx qy qz qw" (camera to world, Hamilton
//    quaternion), separated by blanks or commas; '#' starts a comment.
//  - KITTI odometry: poses/NN.txt, one line per frame of 12 numbers, the 3x4 row-major
//    camera-to-world matrix [R | t]; times.txt beside image_0/ with one time (s) per line.
//  - EuRoC ASL ground truth: state_groundtruth_estimate0/data.csv, comma separated,
//    "timestamp_ns, px, py, pz, qw, qx, qy, qz, ..." (the body (IMU) frame in the world).
//
// Every reader returns false on failure and sets *error (if not null) to
// "<path>:<line>: <what was wrong>" with the 1-based line number, or "<path>: <what>" when the
// problem is the whole file (missing, unreadable, a count that does not match). A file without
// poses (only comments) gives an empty trajectory. The output is written only on success.
// Rotations read from files are normalised (quaternions) or projected onto SO(3) (KITTI
// matrices, printed with 7 digits); a quaternion whose norm is not within 1e-2 of 1, or a
// matrix with |R^T R - I| above 1e-2 or det <= 0, is rejected.
#ifndef RBA_TRAJECTORY_IO_H_
#define RBA_TRAJECTORY_IO_H_

#include <Eigen/Core>
#include <cstddef>
#include <string>
#include <vector>

#include "rba/se3.h"
#include "rba/stamped_pose.h"

namespace rba {

// ---------------------------------------------------------------------------------------------
// Reading and writing.

bool ReadTumTrajectory(const std::string& path, Trajectory* trajectory, std::string* error);

// Writes "timestamp tx ty tz qx qy qz qw" lines (17 significant digits, so that reading the
// file back gives the same doubles up to the quaternion round trip) under a '#' header, through
// a temporary file beside `path` renamed over it, so that a failure leaves no partial file
// (rba/atomic_file.h).
bool WriteTumTrajectory(const std::string& path, const Trajectory& trajectory, std::string* error);
// The text WriteTumTrajectory writes.
std::string TumTrajectoryToString(const Trajectory& trajectory);

// KITTI poses; the timestamps come from `times_path` (which must have as many lines as there
// are poses), or are the frame numbers 0, 1, 2, ... when `times_path` is empty.
bool ReadKittiTrajectory(const std::string& poses_path, const std::string& times_path,
                         Trajectory* trajectory, std::string* error);

// The times of a KITTI times.txt, one per line, in seconds.
bool ReadKittiTimes(const std::string& path, std::vector<double>* times, std::string* error);

// Writes KITTI poses (12 numbers a line, 17 significant digits; timestamps are not written),
// atomically like WriteTumTrajectory.
bool WriteKittiPoses(const std::string& path, const Trajectory& trajectory, std::string* error);

// EuRoC ground truth as body poses T_world_body, timestamps in seconds (ns / 1e9). Columns
// after qz are ignored; a line with fewer than 8 columns is an error.
bool ReadEurocGroundTruth(const std::string& path, Trajectory* T_world_body, std::string* error);

// Camera poses from body poses: T_world_camera = T_world_body * T_body_camera, where
// T_body_camera is EuRoC's T_BS of the camera (the sensor in the body frame).
Trajectory BodyToCameraTrajectory(const Trajectory& T_world_body, const Rigid3d& T_body_camera);

// ---------------------------------------------------------------------------------------------
// Association and alignment.

struct TimestampMatch {
  size_t estimate_index = 0;
  size_t groundtruth_index = 0;
};

// One-to-one association by nearest timestamp, as TUM's associate.py: all pairs closer than
// max_dt (inclusive) are considered in increasing order of |dt|, and a pair is taken when
// neither pose is taken yet. The result is sorted by estimate timestamp. The inputs need not
// be sorted.
std::vector<TimestampMatch> Associate(const Trajectory& estimate, const Trajectory& groundtruth,
                                      double max_dt);

// A similarity p' = scale * R * p + t (scale 1 for a rigid transform).
struct Similarity3 {
  double scale = 1.0;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();

  Eigen::Vector3d operator*(const Eigen::Vector3d& p) const { return scale * (R * p) + t; }
  // The pose T_world_camera moved by the similarity: rotation R * R_c, position applied.
  StampedPose operator*(const StampedPose& pose) const;
};

// The similarity (with_scale) or rigid transform (scale 1) that minimises
// sum_i |target_i - S * source_i|^2, in closed form (Umeyama 1991). False (and *error) if the
// sizes differ, there are fewer than 2 points, or, with scale, the source points coincide.
bool UmeyamaAlignment(const std::vector<Eigen::Vector3d>& source,
                      const std::vector<Eigen::Vector3d>& target, bool with_scale,
                      Similarity3* target_from_source, std::string* error);

// Umeyama on the camera positions of matched poses: the similarity that maps the estimate onto
// the ground truth (groundtruth ~= S * estimate).
bool AlignTrajectories(const Trajectory& estimate, const Trajectory& groundtruth,
                       const std::vector<TimestampMatch>& matches, bool with_scale,
                       Similarity3* groundtruth_from_estimate, std::string* error);

// Every pose of a trajectory moved by a similarity.
Trajectory TransformTrajectory(const Similarity3& similarity, const Trajectory& trajectory);

// ---------------------------------------------------------------------------------------------
// Errors.

struct AteOptions {
  double max_dt = 0.02;    // Association tolerance, seconds.
  bool with_scale = true;  // Sim(3) (monocular) or SE(3) alignment.
  // Pair the i-th estimated pose with the i-th ground truth pose (both in file order) instead of
  // by timestamp: for trajectories whose clocks differ but whose poses are frame for frame.
  bool by_index = false;
  // Fail when fewer than this share of the estimated poses find a ground truth pose: a few
  // chance matches of two different clocks give a small, meaningless ATE.
  double min_matched_fraction = 0.0;
};

struct AteResult {
  // Statistics of |p_groundtruth - S * p_estimate| over the matched poses, metres.
  double rmse = 0.0;
  double mean = 0.0;
  double median = 0.0;
  double max = 0.0;
  size_t matched = 0;
  double scale = 1.0;     // alignment.scale.
  Similarity3 alignment;  // groundtruth_from_estimate.
  std::vector<TimestampMatch> matches;
  std::vector<double> errors;  // Per match, in the order of `matches`.
};

// Associates, aligns and measures. False (and *error) when fewer than 2 poses (or fewer than
// min_matched_fraction of them) match, saying the time spans of both, or the alignment is
// degenerate.
bool ComputeAte(const Trajectory& estimate, const Trajectory& groundtruth,
                const AteOptions& options, AteResult* result, std::string* error);

struct RpeOptions {
  // The pairs compared: (i, i + delta_frames) in the sequence of matched poses, or, when
  // delta_metres > 0, (i, j) with j the first matched pose after i at which the ground truth has
  // travelled at least delta_metres along its path.
  int delta_frames = 1;
  double delta_metres = 0.0;
};

struct RpeResult {
  // Translational error |t(E)| of E = (G_i^-1 G_j)^-1 (P_i^-1 P_j), metres, and its rotation
  // angle, degrees; G ground truth, P estimate.
  double translation_rmse = 0.0;
  double translation_mean = 0.0;
  double translation_max = 0.0;
  double rotation_rmse_deg = 0.0;
  size_t pairs = 0;
};

// RPE over the matched poses (in the order of `matches`, which Associate sorts by time). The
// estimate must already carry the metric scale: pass it through TransformTrajectory with the
// ATE alignment first (RPE is invariant to the rigid part, not to the scale). False (and
// *error) if the options are invalid or no pair exists.
bool ComputeRpe(const Trajectory& estimate, const Trajectory& groundtruth,
                const std::vector<TimestampMatch>& matches, const RpeOptions& options,
                RpeResult* result, std::string* error);

// Scale drift along a trajectory: the matched poses (in the order of `matches`) cut into
// consecutive windows of `window` poses (the last one may be shorter, but has at least 2).
struct ScaleWindow {
  size_t first = 0;  // Index into `matches` of the window's first pose.
  size_t count = 0;
  double groundtruth_time = 0.0;  // Of the first pose.
  // Umeyama Sim(3) scale that maps the window's estimated positions onto the ground truth's.
  double scale = 1.0;
  // Path length of the estimate over the window / that of the ground truth: the spacing of
  // the poses, relative to the truth (with keyframes, the keyframe spacing).
  double spacing_ratio = 1.0;
};

// False (and *error) if window < 2 or fewer than 2 poses match; a window whose positions
// coincide gets scale NaN.
bool ComputeScaleProfile(const Trajectory& estimate, const Trajectory& groundtruth,
                         const std::vector<TimestampMatch>& matches, size_t window,
                         std::vector<ScaleWindow>* profile, std::string* error);

}  // namespace rba

#endif  // RBA_TRAJECTORY_IO_H_
