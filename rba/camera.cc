#include "rba/camera.h"

#include <glog/logging.h>

#include <Eigen/LU>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>

namespace rba {

const char* CameraModelName(CameraModel model) {
  switch (model) {
    case CameraModel::kPinholeRadTan:
      return "pinhole_radtan";
    case CameraModel::kBal:
      return "bal";
  }
  return "unknown";
}

bool Camera::Project(const Eigen::Vector3d& p_camera, Eigen::Vector2d* pixel) const {
  switch (model) {
    case CameraModel::kPinholeRadTan:
      CHECK_EQ(params.size(), size_t{PinholeRadTanModel::kNumParams});
      PinholeRadTanModel::Project(params.data(), p_camera, pixel->data());
      return PinholeRadTanModel::InFront(p_camera);
    case CameraModel::kBal:
      CHECK_EQ(params.size(), size_t{BalModel::kNumParams});
      BalModel::Project(params.data(), p_camera, pixel->data());
      return BalModel::InFront(p_camera);
  }
  return false;
}

bool Camera::Unproject(const Eigen::Vector2d& pixel, Eigen::Vector2d* normalized) const {
  CHECK(model == CameraModel::kPinholeRadTan) << "Unproject is for the pinhole model";
  const double* k = params.data();
  // Distorted normalised coordinates, then solve distort(x) = xd for x.
  const Eigen::Vector2d xd((pixel.x() - k[2]) / k[0], (pixel.y() - k[3]) / k[1]);
  Eigen::Vector2d x = xd;
  for (int iteration = 0; iteration < 20; ++iteration) {
    double uv[2];
    double J[6];
    PinholeRadTanModel::ProjectWithJacobians(k, Eigen::Vector3d(x.x(), x.y(), 1.0), uv, J, nullptr);
    // With p = (x, y, 1), d uv / d(x, y) is the first two columns of J.
    Eigen::Matrix2d A;
    A << J[0], J[1], J[3], J[4];
    const Eigen::Vector2d r(uv[0] - pixel.x(), uv[1] - pixel.y());
    if (r.squaredNorm() < 1e-18) break;
    const Eigen::Vector2d step = A.partialPivLu().solve(r);
    if (!step.allFinite()) return false;
    x -= step;
  }
  Eigen::Vector2d check;
  if (!Project(Eigen::Vector3d(x.x(), x.y(), 1.0), &check) || (check - pixel).norm() > 1e-6) {
    return false;
  }
  *normalized = x;
  return true;
}

bool Camera::Check(std::string* error) const {
  const size_t expected = model == CameraModel::kPinholeRadTan
                              ? size_t{PinholeRadTanModel::kNumParams}
                              : size_t{BalModel::kNumParams};
  if (params.size() != expected) {
    *error = std::string("a ") + CameraModelName(model) + " camera has " +
             std::to_string(expected) + " parameters, got " + std::to_string(params.size());
    return false;
  }
  for (size_t i = 0; i < params.size(); ++i) {
    if (!std::isfinite(params[i])) {
      *error = "camera parameter " + std::to_string(i) + " is not finite";
      return false;
    }
  }
  const int focal_count = model == CameraModel::kPinholeRadTan ? 2 : 1;
  for (int i = 0; i < focal_count; ++i) {
    if (!(params[i] > 0.0)) {
      *error = std::string("the focal length ") +
               (model == CameraModel::kBal ? "f" : (i == 0 ? "fx" : "fy")) +
               " must be positive, got " + std::to_string(params[i]);
      return false;
    }
  }
  return true;
}

bool Camera::CheckDistortionOverImage(int width, int height, std::string* error) const {
  CHECK(model == CameraModel::kPinholeRadTan)
      << "CheckDistortionOverImage is for the pinhole model";
  if (!Check(error)) return false;
  const double* k = params.data();
  // d(xd, yd) / d(x, y) at a normalised point: the distortion's own Jacobian.
  auto distortion_jacobian = [k](const Eigen::Vector2d& x) {
    double uv[2];
    double J[6];
    PinholeRadTanModel::ProjectWithJacobians(k, Eigen::Vector3d(x.x(), x.y(), 1.0), uv, J, nullptr);
    Eigen::Matrix2d A;
    A << J[0] / k[0], J[1] / k[0], J[3] / k[1], J[4] / k[1];
    return A;
  };
  auto describe = [](const Eigen::Vector2d& pixel) {
    return "pixel (" + std::to_string(static_cast<int>(pixel.x())) + ", " +
           std::to_string(static_cast<int>(pixel.y())) + ")";
  };
  constexpr int kGrid = 16;   // Cells per side: (kGrid + 1)^2 pixels, the border included.
  constexpr int kSteps = 24;  // Points along each ray from the principal point.
  for (int gy = 0; gy <= kGrid; ++gy) {
    for (int gx = 0; gx <= kGrid; ++gx) {
      const Eigen::Vector2d pixel((width - 1) * gx / static_cast<double>(kGrid),
                                  (height - 1) * gy / static_cast<double>(kGrid));
      Eigen::Vector2d x;
      if (!Unproject(pixel, &x)) {
        *error = "the distortion (k1, k2, p1, p2, k3) cannot be undone at " + describe(pixel) +
                 " of the " + std::to_string(width) + "x" + std::to_string(height) + " image";
        return false;
      }
      for (int s = 1; s <= kSteps; ++s) {
        const Eigen::Matrix2d A = distortion_jacobian(x * (s / static_cast<double>(kSteps)));
        const Eigen::JacobiSVD<Eigen::Matrix2d> svd(A);
        const double largest = svd.singularValues()(0);
        const double smallest = svd.singularValues()(1);
        const double stretch = std::max(largest, 1.0 / std::max(smallest, 1e-300));
        if (!(A.determinant() > 0.0) || !(stretch <= kMaxDistortionStretch)) {
          const std::string what = A.determinant() > 0.0
                                       ? "stretches the image " + std::to_string(stretch) +
                                             " times (at most " +
                                             std::to_string(kMaxDistortionStretch) + " is taken)"
                                       : std::string("folds the image");
          *error = "the distortion (k1, k2, p1, p2, k3) " + what + " on the way to " +
                   describe(pixel) + " of the " + std::to_string(width) + "x" +
                   std::to_string(height) +
                   " image: outside the range a radial-tangential model is valid in";
          return false;
        }
      }
    }
  }
  return true;
}

void PinholeRadTanModel::ProjectWithJacobians(const double* k, const Eigen::Vector3d& p, double* uv,
                                              double* d_uv_d_p, double* d_uv_d_params) {
  const double iz = 1.0 / p(2);
  const double x = p(0) * iz;
  const double y = p(1) * iz;
  const double r2 = x * x + y * y;
  const double radial = 1.0 + r2 * (k[4] + r2 * (k[5] + k[8] * r2));
  const double xd = x * radial + 2.0 * k[6] * x * y + k[7] * (r2 + 2.0 * x * x);
  const double yd = y * radial + k[6] * (r2 + 2.0 * y * y) + 2.0 * k[7] * x * y;
  uv[0] = k[0] * xd + k[2];
  uv[1] = k[1] * yd + k[3];
  if (d_uv_d_p != nullptr) {
    const double dradial_dr2 = k[4] + r2 * (2.0 * k[5] + 3.0 * k[8] * r2);
    // d(xd, yd) / d(x, y).
    const double a = radial + 2.0 * x * x * dradial_dr2 + 2.0 * k[6] * y + 6.0 * k[7] * x;
    const double b = 2.0 * x * y * dradial_dr2 + 2.0 * k[6] * x + 2.0 * k[7] * y;
    const double c = 2.0 * x * y * dradial_dr2 + 2.0 * k[6] * x + 2.0 * k[7] * y;
    const double d = radial + 2.0 * y * y * dradial_dr2 + 6.0 * k[6] * y + 2.0 * k[7] * x;
    // d(x, y) / dp = [iz, 0, -x iz; 0, iz, -y iz].
    d_uv_d_p[0] = k[0] * a * iz;
    d_uv_d_p[1] = k[0] * b * iz;
    d_uv_d_p[2] = -k[0] * (a * x + b * y) * iz;
    d_uv_d_p[3] = k[1] * c * iz;
    d_uv_d_p[4] = k[1] * d * iz;
    d_uv_d_p[5] = -k[1] * (c * x + d * y) * iz;
  }
  if (d_uv_d_params != nullptr) {
    double* du = d_uv_d_params;
    double* dv = d_uv_d_params + kNumParams;
    du[0] = xd, du[1] = 0.0, du[2] = 1.0, du[3] = 0.0;
    dv[0] = 0.0, dv[1] = yd, dv[2] = 0.0, dv[3] = 1.0;
    du[4] = k[0] * x * r2, dv[4] = k[1] * y * r2;
    du[5] = k[0] * x * r2 * r2, dv[5] = k[1] * y * r2 * r2;
    du[6] = k[0] * 2.0 * x * y, dv[6] = k[1] * (r2 + 2.0 * y * y);
    du[7] = k[0] * (r2 + 2.0 * x * x), dv[7] = k[1] * 2.0 * x * y;
    du[8] = k[0] * x * r2 * r2 * r2, dv[8] = k[1] * y * r2 * r2 * r2;
  }
}

void BalModel::ProjectWithJacobians(const double* k, const Eigen::Vector3d& p, double* uv,
                                    double* d_uv_d_p, double* d_uv_d_params) {
  const double iz = 1.0 / p(2);
  const double x = -p(0) * iz;
  const double y = -p(1) * iz;
  const double r2 = x * x + y * y;
  const double distortion = 1.0 + r2 * (k[1] + k[2] * r2);
  uv[0] = k[0] * distortion * x;
  uv[1] = k[0] * distortion * y;
  if (d_uv_d_p != nullptr) {
    const double dd_dr2 = k[1] + 2.0 * k[2] * r2;
    const double a = k[0] * (distortion + 2.0 * x * x * dd_dr2);
    const double b = k[0] * 2.0 * x * y * dd_dr2;
    const double d = k[0] * (distortion + 2.0 * y * y * dd_dr2);
    // d(x, y) / dp = [-iz, 0, -x iz; 0, -iz, -y iz].
    d_uv_d_p[0] = -a * iz;
    d_uv_d_p[1] = -b * iz;
    d_uv_d_p[2] = -(a * x + b * y) * iz;
    d_uv_d_p[3] = -b * iz;
    d_uv_d_p[4] = -d * iz;
    d_uv_d_p[5] = -(b * x + d * y) * iz;
  }
  if (d_uv_d_params != nullptr) {
    double* du = d_uv_d_params;
    double* dv = d_uv_d_params + kNumParams;
    du[0] = distortion * x, dv[0] = distortion * y;
    du[1] = k[0] * r2 * x, dv[1] = k[0] * r2 * y;
    du[2] = k[0] * r2 * r2 * x, dv[2] = k[0] * r2 * r2 * y;
  }
}

}  // namespace rba
