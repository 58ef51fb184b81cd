#include "rba/scale_anchor_manifold.h"

#include <Eigen/Core>
#include <glog/logging.h>

namespace rba {
namespace {

using RowMajorX = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// P = I - rho rho^T / |rho|^2, the projection onto the plane orthogonal to rho.
Eigen::Matrix3d TangentProjection(const double* x) {
  const Eigen::Vector3d rho(x[0], x[1], x[2]);
  return Eigen::Matrix3d::Identity() - rho * rho.transpose() / rho.squaredNorm();
}

void ProjectionJacobian(const double* x, int size, double* jacobian) {
  Eigen::Map<RowMajorX> J(jacobian, size, size);
  J.setIdentity();
  J.topLeftCorner<3, 3>() = TangentProjection(x);
}

}  // namespace

ScaleAnchorManifold::ScaleAnchorManifold(int size) : size_(size) { CHECK_GE(size, 6); }

bool ScaleAnchorManifold::Plus(const double* x, const double* delta,
                               double* x_plus_delta) const {
  const Eigen::Vector3d rho(x[0], x[1], x[2]);
  const double norm = rho.norm();
  if (!(norm > 0.0)) return false;
  const Eigen::Vector3d moved = rho + TangentProjection(x) * Eigen::Vector3d(delta[0], delta[1], delta[2]);
  const Eigen::Vector3d rho_new = moved * (norm / moved.norm());
  for (int i = 0; i < 3; ++i) x_plus_delta[i] = rho_new(i);
  for (int i = 3; i < size_; ++i) x_plus_delta[i] = x[i] + delta[i];
  return true;
}

bool ScaleAnchorManifold::PlusJacobian(const double* x, double* jacobian) const {
  ProjectionJacobian(x, size_, jacobian);
  return true;
}

bool ScaleAnchorManifold::Minus(const double* y, const double* x, double* y_minus_x) const {
  const Eigen::Vector3d d = TangentProjection(x) * Eigen::Vector3d(y[0] - x[0], y[1] - x[1], y[2] - x[2]);
  for (int i = 0; i < 3; ++i) y_minus_x[i] = d(i);
  for (int i = 3; i < size_; ++i) y_minus_x[i] = y[i] - x[i];
  return true;
}

bool ScaleAnchorManifold::MinusJacobian(const double* x, double* jacobian) const {
  ProjectionJacobian(x, size_, jacobian);
  return true;
}

}  // namespace rba
