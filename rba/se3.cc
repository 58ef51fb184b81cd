#include "rba/se3.h"

namespace rba {

Matrix6d LeftJacobianSE3(const Vector6d& xi) {
  const Eigen::Vector3d rho = xi.head<3>();
  const Eigen::Vector3d phi = xi.tail<3>();
  const double theta2 = phi.squaredNorm();
  // Q = P/2 + c1 (WP + PW + WPW) + c2 (WWP + PWW - 3 WPW) + c3 (WPWW + WWPW), P = [rho]x,
  // W = [phi]x, with c1 = (t - sin t)/t^3, c2 = (t^2 + 2 cos t - 2)/(2 t^4),
  // c3 = (2 t - 3 sin t + t cos t)/(2 t^5).
  double c1, c2, c3;
  if (theta2 > kSmallAngleSquared) {
    const double theta = std::sqrt(theta2);
    const double s = std::sin(theta);
    const double c = std::cos(theta);
    const double theta4 = theta2 * theta2;
    c1 = (theta - s) / (theta2 * theta);
    c2 = (theta2 + 2.0 * c - 2.0) / (2.0 * theta4);
    c3 = (2.0 * theta - 3.0 * s + theta * c) / (2.0 * theta4 * theta);
  } else {
    const double theta4 = theta2 * theta2;
    c1 = 1.0 / 6.0 - theta2 / 120.0 + theta4 / 5040.0;
    c2 = 1.0 / 24.0 - theta2 / 720.0 + theta4 / 40320.0;
    c3 = 1.0 / 120.0 - theta2 / 2520.0 + theta4 / 120960.0;
  }
  const Eigen::Matrix3d P = Hat(rho);
  const Eigen::Matrix3d W = Hat(phi);
  const Eigen::Matrix3d WP = W * P;
  const Eigen::Matrix3d PW = P * W;
  const Eigen::Matrix3d WPW = WP * W;
  const Eigen::Matrix3d Q = 0.5 * P + c1 * (WP + PW + WPW) + c2 * (W * WP + PW * W - 3.0 * WPW) +
                            c3 * (WPW * W + W * WPW);
  Matrix6d J = Matrix6d::Zero();
  const Eigen::Matrix3d Jso3 = LeftJacobianSO3(phi);
  J.topLeftCorner<3, 3>() = Jso3;
  J.topRightCorner<3, 3>() = Q;
  J.bottomRightCorner<3, 3>() = Jso3;
  return J;
}

}  // namespace rba
