#include "rba/camera.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>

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

TEST(CameraTest, CheckRefusesParametersThatDoNotFitTheModel) {
  std::string error;
  EXPECT_TRUE(Camera::PinholeRadTan(500, 500, 320, 240).Check(&error)) << error;
  EXPECT_TRUE(Camera::Bal(500, -0.1, 0.01).Check(&error)) << error;
  EXPECT_FALSE(Camera::Bal(-500, 0, 0).Check(&error));
  EXPECT_EQ(error, "the focal length f must be positive, got -500.000000");
  EXPECT_FALSE(Camera::PinholeRadTan(500, 0, 320, 240).Check(&error));
  EXPECT_EQ(error, "the focal length fy must be positive, got 0.000000");
  EXPECT_FALSE(Camera::PinholeRadTan(500, 500, NAN, 240).Check(&error));
  EXPECT_EQ(error, "camera parameter 2 is not finite");
  Camera short_camera{CameraModel::kBal, {500, 0}};
  EXPECT_FALSE(short_camera.Check(&error));
  EXPECT_EQ(error, "a bal camera has 3 parameters, got 2");
}

TEST(CameraTest, DistortionOverTheImageIsCheckedForFoldsAndStretch) {
  std::string error;
  // Real calibrations pass: the desk's strong barrel distortion and EuRoC's cam0.
  EXPECT_TRUE(
      Camera::PinholeRadTan(420.506712, 420.610940, 355.208298, 250.336787, -0.296681, 0.080857)
          .CheckDistortionOverImage(752, 480, &error))
      << error;
  EXPECT_TRUE(Camera::PinholeRadTan(458.654, 457.296, 367.215, 248.375, -0.28340811, 0.07395907,
                                    0.00019359, 1.76187114e-05)
                  .CheckDistortionOverImage(752, 480, &error))
      << error;
  EXPECT_TRUE(Camera::PinholeRadTan(718.856, 718.856, 607.1928, 185.2157)
                  .CheckDistortionOverImage(1241, 376, &error))
      << error;
  // k1 = 1e6: the image is a fraction of a degree, stretched about 190 times at its corners.
  EXPECT_FALSE(
      Camera::PinholeRadTan(420, 420, 355, 250, 1e6).CheckDistortionOverImage(752, 480, &error));
  EXPECT_NE(error.find("stretches the image"), std::string::npos) << error;
  // A barrel distortion that turns back before the image's corners: they have no ray.
  EXPECT_FALSE(
      Camera::PinholeRadTan(300, 300, 376, 240, -0.5).CheckDistortionOverImage(752, 480, &error));
  EXPECT_NE(error.find("cannot be undone at pixel (0, 0)"), std::string::npos) << error;
}

TEST(CameraTest, ProjectionJacobiansMatchCentralDifferences) {
  const Camera pinhole = Camera::PinholeRadTan(480, 470, 320, 240, -0.2, 0.05, 0.001, -0.002, 0.01);
  const Camera bal = Camera::Bal(500, -0.05, 0.003);
  const Eigen::Vector3d p_front(0.3, -0.2, 2.5);
  for (const Camera* camera : {&pinhole, &bal}) {
    const Eigen::Vector3d p =
        camera->model == CameraModel::kBal ? Eigen::Vector3d(-p_front) : p_front;
    const int n = static_cast<int>(camera->params.size());
    double uv[2], J_p[6], J_k[2 * PinholeRadTanModel::kNumParams];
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
