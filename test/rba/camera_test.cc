#include "rba/camera.h"

#include <random>

#include <gtest/gtest.h>

namespace rba {
namespace {

TEST(CameraTest, UnprojectInvertsProjectOverTheImage) {
  // The desk sequence's strong radial distortion (VAMR calibration).
  const Camera camera = Camera::PinholeRadTan(420.506712, 420.610940, 355.208298, 250.336787,
                                              -0.296681, 0.080857, 0.0, 0.0);
  for (double u = 0; u <= 752; u += 47) {
    for (double v = 0; v <= 480; v += 40) {
      Eigen::Vector2d x;
      ASSERT_TRUE(camera.Unproject(Eigen::Vector2d(u, v), &x)) << u << " " << v;
      Eigen::Vector2d back;
      ASSERT_TRUE(camera.Project(Eigen::Vector3d(x.x(), x.y(), 1.0), &back));
      EXPECT_LT((back - Eigen::Vector2d(u, v)).norm(), 1e-8) << u << " " << v;
    }
  }
}

TEST(CameraTest, ProjectionJacobiansMatchCentralDifferences) {
  const Camera pinhole = Camera::PinholeRadTan(480, 470, 320, 240, -0.2, 0.05, 0.001, -0.002);
  const Camera bal = Camera::Bal(500, -0.05, 0.003);
  const Eigen::Vector3d p_front(0.3, -0.2, 2.5);
  for (const Camera* camera : {&pinhole, &bal}) {
    const Eigen::Vector3d p = camera->model == CameraModel::kBal ? Eigen::Vector3d(-p_front) : p_front;
    const int n = static_cast<int>(camera->params.size());
    double uv[2], J_p[6], J_k[16];
    if (camera->model == CameraModel::kBal) {
      BalModel::ProjectWithJacobians(camera->params.data(), p, uv, J_p, J_k);
    } else {
      PinholeRadTanModel::ProjectWithJacobians(camera->params.data(), p, uv, J_p, J_k);
    }
    const double h = 1e-6;
    for (int c = 0; c < 3; ++c) {
      Eigen::Vector3d a = p, b = p;
      a(c) += h;
      b(c) -= h;
      Eigen::Vector2d ua, ub;
      camera->Project(a, &ua);
      camera->Project(b, &ub);
      for (int r = 0; r < 2; ++r) EXPECT_NEAR((ua(r) - ub(r)) / (2 * h), J_p[r * 3 + c], 1e-5);
    }
    for (int c = 0; c < n; ++c) {
      Camera a = *camera, b = *camera;
      const double step = h * std::max(1.0, std::abs(camera->params[c]));
      a.params[c] += step;
      b.params[c] -= step;
      Eigen::Vector2d ua, ub;
      a.Project(p, &ua);
      b.Project(p, &ub);
      for (int r = 0; r < 2; ++r) {
        EXPECT_NEAR((ua(r) - ub(r)) / (2 * step), J_k[r * n + c], 1e-5)
            << CameraModelName(camera->model) << " param " << c;
      }
    }
  }
}

}  // namespace
}  // namespace rba
