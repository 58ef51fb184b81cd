// SE(3) as a 6-vector twist xi = [rho; phi] (rho: translational part, phi: rotation vector),
// with the exponential and logarithm maps, rigid transforms, and the left Jacobian.
//
// Everything that a cost functor needs is templated on the scalar so that it runs with
// ceres::Jet. Small-angle branches use Taylor series whose truncation error is below double
// precision, so automatic derivatives through them are exact to rounding.
//
// Conventions: a transform T_a_b maps b coordinates into a: p_a = R_a_b * p_b + t_a_b.
// exp(xi) = [R(phi), V(phi) rho; 0, 1], where V is the left Jacobian of SO(3).
#ifndef RBA_SE3_H_
#define RBA_SE3_H_

#include <Eigen/Core>
#include <cmath>

namespace rba {

template <typename T>
using Vector3 = Eigen::Matrix<T, 3, 1>;
template <typename T>
using Matrix3 = Eigen::Matrix<T, 3, 3>;
template <typename T>
using Vector6 = Eigen::Matrix<T, 6, 1>;
using Vector6d = Vector6<double>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

// Below this squared angle the maps switch to Taylor series (angle < 1e-2 rad).
inline constexpr double kSmallAngleSquared = 1e-4;

// [w]x, the cross-product matrix: Hat(w) * v == w.cross(v).
template <typename T>
Matrix3<T> Hat(const Vector3<T>& w) {
  Matrix3<T> m;
  m << T(0), -w(2), w(1), w(2), T(0), -w(0), -w(1), w(0), T(0);
  return m;
}

template <typename T>
Vector3<T> Vee(const Matrix3<T>& m) {
  return Vector3<T>(m(2, 1) - m(1, 2), m(0, 2) - m(2, 0), m(1, 0) - m(0, 1)) * T(0.5);
}

namespace internal {

// The coefficients of the SO(3) series: a = sin(t)/t, b = (1 - cos t)/t^2, c = (t - sin t)/t^3.
template <typename T>
void SO3Coefficients(const T& theta2, T* a, T* b, T* c) {
  using std::cos;
  using std::sin;
  using std::sqrt;
  if (theta2 > T(kSmallAngleSquared)) {
    const T theta = sqrt(theta2);
    const T s = sin(theta);
    const T co = cos(theta);
    *a = s / theta;
    *b = (T(1) - co) / theta2;
    *c = (theta - s) / (theta2 * theta);
  } else {
    const T theta4 = theta2 * theta2;
    *a = T(1) - theta2 / T(6) + theta4 / T(120) - theta4 * theta2 / T(5040);
    *b = T(0.5) - theta2 / T(24) + theta4 / T(720) - theta4 * theta2 / T(40320);
    *c = T(1.0 / 6.0) - theta2 / T(120) + theta4 / T(5040) - theta4 * theta2 / T(362880);
  }
}

}  // namespace internal

// Rotation matrix of a rotation vector (Rodrigues).
template <typename T>
Matrix3<T> ExpSO3(const Vector3<T>& phi) {
  T a, b, c;
  internal::SO3Coefficients(phi.squaredNorm(), &a, &b, &c);
  const Matrix3<T> W = Hat(phi);
  return Matrix3<T>::Identity() + a * W + b * (W * W);
}

// Left Jacobian of SO(3): exp(phi + d) ~= exp(J(phi) d) exp(phi). Also the V of exp(xi).
template <typename T>
Matrix3<T> LeftJacobianSO3(const Vector3<T>& phi) {
  T a, b, c;
  internal::SO3Coefficients(phi.squaredNorm(), &a, &b, &c);
  const Matrix3<T> W = Hat(phi);
  return Matrix3<T>::Identity() + b * W + c * (W * W);
}

// Rotation vector of a rotation matrix, valid on the whole range [0, pi], including near pi
// where the antisymmetric part vanishes and the axis is read from the symmetric part.
template <typename T>
Vector3<T> LogSO3(const Matrix3<T>& R) {
  using std::atan2;
  using std::sqrt;
  const Vector3<T> v = Vee(R);  // sin(theta) * axis
  const T s2 = v.squaredNorm();
  const T c = (R.trace() - T(1)) * T(0.5);
  if (c > T(0) && s2 < T(1e-12)) {
    // Near identity: theta / sin(theta) by its series in sin^2 (theta = asin(s)).
    return v * (T(1) + s2 / T(6) + T(3) * s2 * s2 / T(40));
  }
  const T s = sqrt(s2);
  const T theta = atan2(s, c);
  if (c > T(-0.99)) return v * (theta / s);
  // Near pi: (R + R^T)/2 = cos(theta) I + (1 - cos(theta)) n n^T.
  const Matrix3<T> B = ((R + R.transpose()) * T(0.5) - c * Matrix3<T>::Identity()) / (T(1) - c);
  int k = 0;
  if (B(1, 1) > B(k, k)) k = 1;
  if (B(2, 2) > B(k, k)) k = 2;
  Vector3<T> n = B.col(k) / sqrt(B(k, k));
  n.normalize();
  if (n.dot(v) < T(0)) n = -n;
  return n * theta;
}

// A rigid transform T_a_b: p_a = R * p_b + t.
template <typename T>
struct Rigid3 {
  Matrix3<T> R = Matrix3<T>::Identity();
  Vector3<T> t = Vector3<T>::Zero();

  static Rigid3 Identity() { return Rigid3(); }

  Vector3<T> operator*(const Vector3<T>& p) const { return R * p + t; }
  // T_a_c = T_a_b * T_b_c.
  Rigid3 operator*(const Rigid3& o) const { return {R * o.R, R * o.t + t}; }
  Rigid3 Inverse() const {
    Rigid3 inv;
    inv.R = R.transpose();
    inv.t = -(inv.R * t);
    return inv;
  }
  template <typename U>
  Rigid3<U> Cast() const {
    return {R.template cast<U>(), t.template cast<U>()};
  }
};

using Rigid3d = Rigid3<double>;

// exp(xi) for xi = [rho; phi].
template <typename T>
Rigid3<T> ExpSE3(const Vector6<T>& xi) {
  const Vector3<T> rho = xi.template head<3>();
  const Vector3<T> phi = xi.template tail<3>();
  T a, b, c;
  internal::SO3Coefficients(phi.squaredNorm(), &a, &b, &c);
  const Matrix3<T> W = Hat(phi);
  const Matrix3<T> W2 = W * W;
  Rigid3<T> out;
  out.R = Matrix3<T>::Identity() + a * W + b * W2;
  out.t = rho + b * (W * rho) + c * (W2 * rho);
  return out;
}

// exp(xi) with xi given as a raw array of 6 scalars (a Ceres parameter block).
template <typename T>
Rigid3<T> ExpSE3(const T* xi) {
  return ExpSE3(Vector6<T>(Eigen::Map<const Vector6<T>>(xi)));
}

// log(T) = [V(phi)^-1 t; phi].
template <typename T>
Vector6<T> LogSE3(const Rigid3<T>& transform) {
  const Vector3<T> phi = LogSO3(transform.R);
  const T theta2 = phi.squaredNorm();
  // V^-1 = I - W/2 + d W^2 with d = (1 - theta sin / (2 (1 - cos))) / theta^2.
  T d;
  if (theta2 > T(kSmallAngleSquared)) {
    using std::cos;
    using std::sin;
    using std::sqrt;
    const T theta = sqrt(theta2);
    d = (T(1) - theta * sin(theta) / (T(2) * (T(1) - cos(theta)))) / theta2;
  } else {
    d = T(1.0 / 12.0) + theta2 / T(720) + theta2 * theta2 / T(30240);
  }
  const Matrix3<T> W = Hat(phi);
  Vector6<T> xi;
  xi.template head<3>() = transform.t - T(0.5) * (W * transform.t) + d * (W * (W * transform.t));
  xi.template tail<3>() = phi;
  return xi;
}

// Left Jacobian of SE(3): exp(xi + d) ~= exp(J(xi) d) exp(xi), with the closed form of
// Barfoot and Furgale (2014): J = [Jso3, Q; 0, Jso3].
Matrix6d LeftJacobianSE3(const Vector6d& xi);

}  // namespace rba

#endif  // RBA_SE3_H_
