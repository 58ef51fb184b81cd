#include "rba/scale_anchor_manifold.h"

#include <glog/logging.h>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace rba {
namespace {

using RowMajorX = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// B = [u1, u2, 0]: an orthonormal basis of the plane orthogonal to rho, and a zero column for
// the radial direction. The zero column is exactly zero, so the Jacobian column that Ceres
// forms for that direction is exactly zero too and Levenberg-Marquardt's damping alone keeps
// its pivot positive.
Eigen::Matrix3d TangentBasis(const double* x) {
  const Eigen::Vector3d rho = Eigen::Vector3d(x[0], x[1], x[2]).normalized();
  Eigen::Vector3d axis = Eigen::Vector3d::Zero();
  int smallest = 0;
  for (int i = 1; i < 3; ++i) {
    if (std::abs(rho(i)) < std::abs(rho(smallest))) smallest = i;
  }
  axis(smallest) = 1.0;
  Eigen::Matrix3d B = Eigen::Matrix3d::Zero();
  B.col(0) = rho.cross(axis).normalized();
  B.col(1) = rho.cross(B.col(0));
  return B;
}

void BasisJacobian(const double* x, int size, double* jacobian) {
  Eigen::Map<RowMajorX> J(jacobian, size, size);
  J.setIdentity();
  J.topLeftCorner<3, 3>() = TangentBasis(x);
}

}  // namespace

ScaleAnchorManifold::ScaleAnchorManifold(int size) : size_(size) { CHECK_GE(size, 6); }

bool ScaleAnchorManifold::Plus(const double* x, const double* delta, double* x_plus_delta) const {
  const Eigen::Vector3d rho(x[0], x[1], x[2]);
  const double norm = rho.norm();
  if (!(norm > 0.0)) return false;
  const Eigen::Vector3d moved =
      rho + TangentBasis(x) * Eigen::Vector3d(delta[0], delta[1], delta[2]);
  const Eigen::Vector3d rho_new = moved * (norm / moved.norm());
  for (int i = 0; i < 3; ++i) x_plus_delta[i] = rho_new(i);
  for (int i = 3; i < size_; ++i) x_plus_delta[i] = x[i] + delta[i];
  return true;
}

bool ScaleAnchorManifold::PlusJacobian(const double* x, double* jacobian) const {
  BasisJacobian(x, size_, jacobian);
  return true;
}

bool ScaleAnchorManifold::Minus(const double* y, const double* x, double* y_minus_x) const {
  const Eigen::Vector3d d =
      TangentBasis(x).transpose() * Eigen::Vector3d(y[0] - x[0], y[1] - x[1], y[2] - x[2]);
  for (int i = 0; i < 3; ++i) y_minus_x[i] = d(i);
  for (int i = 3; i < size_; ++i) y_minus_x[i] = y[i] - x[i];
  return true;
}

bool ScaleAnchorManifold::MinusJacobian(const double* x, double* jacobian) const {
  BasisJacobian(x, size_, jacobian);
  Eigen::Map<RowMajorX> J(jacobian, size_, size_);
  J.topLeftCorner<3, 3>().transposeInPlace();
  return true;
}

}  // namespace rba
