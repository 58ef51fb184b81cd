// A camera pose from 2D-3D matches, for frame-to-frame tracking against a fixed map:
// iteratively reweighted Gauss-Newton on the reprojection errors normalised by each
// measurement's sigma, with a robust weight (Huber, or Tukey with a median-based scale), and
// analytic Jacobians by left perturbation T_camera_reference <- exp(d) T_camera_reference,
// d = [rho; phi] (rba/se3.h).
//
// Two rounds (as in ORB-SLAM's motion-only BA): the first over all observations, then the
// observations whose normalised error exceeds outlier_threshold are set aside and the second
// round runs over the rest; inliers are classified again at the final pose (a set-aside
// observation that fits then is an inlier again). Each round stops after max_iterations or when
// the step is below step_tolerance; a step that increases the robust cost is halved (up to 8
// times) before it is taken.
#ifndef FRONTEND_POSE_OPTIMIZER_H_
#define FRONTEND_POSE_OPTIMIZER_H_

#include <Eigen/Core>
#include <string>
#include <vector>

#include "rba/camera.h"
#include "rba/se3.h"

namespace rba {

struct PoseObservation {
  Eigen::Vector3d point;  // In the reference frame.
  Eigen::Vector2d pixel;  // Measured (distorted) level-0 pixel.
  double sigma = 1.0;     // Measurement standard deviation in pixels (2^level).
};

enum class PoseRobustLoss { kHuber, kTukey };

struct PoseOptimizerOptions {
  int max_iterations = 10;  // Gauss-Newton iterations per round.
  PoseRobustLoss loss = PoseRobustLoss::kHuber;
  // Huber threshold on the sigma-normalised error e = |z - pi(T X)| / sigma (dimensionless, in
  // units of sigma): weight 1 below, huber_sigma / e above.
  double huber_sigma = 1.0;
  // Tukey: weight (1 - (e / (c s))^2)^2 below c s, 0 above, with c = tukey_c and the scale s
  // re-estimated at every iteration as max(1, median(e) / 1.1774) (the median of the norm of a
  // 2D unit Gaussian is 1.1774), so that it starts wide from a poor initial pose.
  double tukey_c = 4.685;
  // An observation is an outlier when e > outlier_threshold (sqrt of the 95% chi-square
  // quantile with 2 degrees of freedom, 5.991).
  double outlier_threshold = 2.447;
  double step_tolerance = 1e-10;  // Stop when |d| (reference units and radians) is below.
  int min_inliers = 6;            // Fewer observations or final inliers: success = false.
  bool Check(std::string* error) const;
};

struct PoseResult {
  bool success = false;
  Rigid3d T_camera_reference;
  std::vector<bool> inlier;  // Per observation, at the final pose (false when behind the camera).
  int num_inliers = 0;
  double rms_px = 0;  // sqrt(mean over inliers of |z - pi(T X)|^2), pixels.
  // J^T W J over the inliers at the solution, J of the sigma-normalised residuals with respect
  // to d (left perturbation [rho; phi]) and W the robust weights: the inverse covariance of d.
  Eigen::Matrix<double, 6, 6> information = Eigen::Matrix<double, 6, 6>::Zero();
  int iterations = 0;  // Gauss-Newton iterations over both rounds.
};

PoseResult OptimizePose(const Camera& camera, const std::vector<PoseObservation>& observations,
                        const Rigid3d& initial_T_camera_reference,
                        const PoseOptimizerOptions& options);

// The projection of a reference-frame point and its Jacobian (row-major 2x6) with respect to the
// left perturbation d of T_camera_reference: d pi(exp(d) T X) / d d at d = 0, which is
// d pi / d p * [I, -[T X]x]. `pixel` may be null. False if the point is not in front.
bool PoseJacobian(const Camera& camera, const Rigid3d& T_camera_reference,
                  const Eigen::Vector3d& point_reference, double* J_2x6,
                  Eigen::Vector2d* pixel = nullptr);

}  // namespace rba

#endif  // FRONTEND_POSE_OPTIMIZER_H_
