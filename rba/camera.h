// Camera models: a point in camera coordinates to a pixel, templated for ceres::Jet, each with a
// hand-derived Jacobian for the analytic cost functions (checked against autodiff in tests).
//
//  - PinholeRadTan: params [fx, fy, cx, cy, k1, k2, p1, p2, k3] (OpenCV's order and model with
//    five distortion coefficients); the camera looks down +z; x = X/Z, y = Y/Z, r2 = x^2 + y^2,
//    radial = 1 + k1 r2 + k2 r2^2 + k3 r2^3,
//    xd = x radial + 2 p1 x y + p2 (r2 + 2 x^2), yd = y radial + p1 (r2 + 2 y^2) + 2 p2 x y,
//    pixel = [fx xd + cx, fy yd + cy].
//  - Bal (Snavely): params [f, k1, k2]; the camera looks down -z; p = -P / P_z,
//    pixel = f (1 + k1 |p|^2 + k2 |p|^4) p, relative to the image centre.
#ifndef RBA_CAMERA_H_
#define RBA_CAMERA_H_

#include <Eigen/Core>
#include <string>
#include <vector>

#include "rba/se3.h"

namespace rba {

enum class CameraModel { kPinholeRadTan, kBal };

const char* CameraModelName(CameraModel model);

struct Camera {
  CameraModel model = CameraModel::kPinholeRadTan;
  std::vector<double> params;

  static Camera PinholeRadTan(double fx, double fy, double cx, double cy, double k1 = 0,
                              double k2 = 0, double p1 = 0, double p2 = 0, double k3 = 0) {
    return {CameraModel::kPinholeRadTan, {fx, fy, cx, cy, k1, k2, p1, p2, k3}};
  }
  static Camera Bal(double f, double k1, double k2) { return {CameraModel::kBal, {f, k1, k2}}; }

  // Projects a point in camera coordinates; false if it is not in front of the camera.
  bool Project(const Eigen::Vector3d& p_camera, Eigen::Vector2d* pixel) const;
  // The normalised image point (x, y) with [x, y, 1] along the ray of a pixel, undoing the
  // distortion by Gauss-Newton; false if it does not converge (far outside the valid field).
  // Pinhole model only (CHECK).
  bool Unproject(const Eigen::Vector2d& pixel, Eigen::Vector2d* normalized) const;

  // The parameters fit the model: their count, all finite, the focal length(s) positive. False
  // with the parameter at fault in *error.
  bool Check(std::string* error) const;
  // Pinhole model: the distortion is usable over a width x height image. At a grid of pixels
  // over the image (its border included) the distortion can be undone, and along the ray from
  // the principal point to each of them it neither folds (the Jacobian of the distortion keeps
  // a positive determinant) nor stretches or shrinks the image locally by more than
  // kMaxDistortionStretch: beyond that the polynomial is used far outside the field it was
  // fitted on (a calibration with k1 = 1e6, a sign error), and tracking would follow garbage.
  // False with the pixel and the stretch found in *error.
  bool CheckDistortionOverImage(int width, int height, std::string* error) const;
  static constexpr double kMaxDistortionStretch = 10.0;
};

struct PinholeRadTanModel {
  static constexpr int kNumParams = 9;

  template <typename T>
  static bool InFront(const Vector3<T>& p) {
    return p(2) > T(0);
  }

  template <typename T>
  static void Project(const T* k, const Vector3<T>& p, T* uv) {
    const T x = p(0) / p(2);
    const T y = p(1) / p(2);
    const T r2 = x * x + y * y;
    const T radial = T(1) + r2 * (k[4] + r2 * (k[5] + k[8] * r2));
    const T xd = x * radial + T(2) * k[6] * x * y + k[7] * (r2 + T(2) * x * x);
    const T yd = y * radial + k[6] * (r2 + T(2) * y * y) + T(2) * k[7] * x * y;
    uv[0] = k[0] * xd + k[2];
    uv[1] = k[1] * yd + k[3];
  }

  // Jacobians are row-major 2x3 and 2xkNumParams; either may be null.
  static void ProjectWithJacobians(const double* k, const Eigen::Vector3d& p, double* uv,
                                   double* d_uv_d_p, double* d_uv_d_params);
};

struct BalModel {
  static constexpr int kNumParams = 3;

  template <typename T>
  static bool InFront(const Vector3<T>& p) {
    return p(2) < T(0);
  }

  template <typename T>
  static void Project(const T* k, const Vector3<T>& p, T* uv) {
    const T x = -p(0) / p(2);
    const T y = -p(1) / p(2);
    const T r2 = x * x + y * y;
    const T distortion = T(1) + r2 * (k[1] + k[2] * r2);
    uv[0] = k[0] * distortion * x;
    uv[1] = k[0] * distortion * y;
  }

  static void ProjectWithJacobians(const double* k, const Eigen::Vector3d& p, double* uv,
                                   double* d_uv_d_p, double* d_uv_d_params);
};

}  // namespace rba

#endif  // RBA_CAMERA_H_
