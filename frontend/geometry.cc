#include "frontend/geometry.h"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

namespace rba {

MidpointTriangulation TriangulateMidpoint(const Eigen::Vector3d& ray_a,
                                          const Eigen::Vector3d& ray_b, const Rigid3d& T_b_a) {
  // Closest points s1 d1 and o2 + s2 d2 of the two lines, in frame a.
  MidpointTriangulation out;
  const Eigen::Vector3d d1 = ray_a.normalized();
  const Eigen::Vector3d d2 = (T_b_a.R.transpose() * ray_b).normalized();
  const Eigen::Vector3d o2 = T_b_a.Inverse().t;
  const Eigen::Vector3d w = -o2;
  const double a = d1.dot(d1), b = d1.dot(d2), c = d2.dot(d2), d = d1.dot(w), e = d2.dot(w);
  const double denom = a * c - b * b;
  if (std::abs(denom) < 1e-9) return out;
  const double s1 = (b * e - c * d) / denom;
  const double s2 = (a * e - b * d) / denom;
  out.point_a = 0.5 * (s1 * d1 + (o2 + s2 * d2));
  out.parallax_deg = std::acos(std::clamp(d1.dot(d2), -1.0, 1.0)) * 180.0 / M_PI;
  out.success = true;
  return out;
}

Eigen::Matrix2d PatchWarp(const Camera& camera, const Eigen::Vector3d& p_source,
                          const Rigid3d& T_camera_source) {
  // A fronto-parallel patch in the source view: X(a) = p_source + [a1, a2, 0].
  double uv[2];
  Eigen::Matrix<double, 2, 3, Eigen::RowMajor> J_source, J_camera;
  PinholeRadTanModel::ProjectWithJacobians(camera.params.data(), p_source, uv, J_source.data(),
                                           nullptr);
  const Eigen::Vector3d p_camera = T_camera_source * p_source;
  PinholeRadTanModel::ProjectWithJacobians(camera.params.data(), p_camera, uv, J_camera.data(),
                                           nullptr);
  const Eigen::Matrix2d d_source = J_source.leftCols<2>();
  const Eigen::Matrix2d d_camera = J_camera * T_camera_source.R.leftCols<2>();
  return d_camera * d_source.inverse();
}

double Median(std::vector<double> values) {
  if (values.empty()) return 0.0;
  std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
  return values[values.size() / 2];
}

cv::Mat SmallBlurryImage(const cv::Mat& gray) {
  cv::Mat small, blurred, out;
  cv::resize(gray, small, cv::Size(40, 30), 0, 0, cv::INTER_AREA);
  small.convertTo(small, CV_32F);
  cv::GaussianBlur(small, blurred, cv::Size(0, 0), 2.5);
  out = blurred - cv::mean(blurred)[0];
  return out;
}

}  // namespace rba
