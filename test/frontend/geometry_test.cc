#include "frontend/geometry.h"

#include <gtest/gtest.h>

#include <cmath>

namespace rba {
namespace {

Rigid3d SomeMotion() {  // Frame b: 0.3 m to the side of a, turned by about 6 degrees.
  Vector6d xi;
  xi << 0.3, -0.05, 0.02, 0.02, -0.1, 0.03;
  return ExpSE3(xi);
}

// Noise-free rays through a known point meet at it (to rounding), whatever their lengths.
TEST(GeometryTest, MidpointTriangulationRecoversAKnownPoint) {
  const Rigid3d T_b_a = SomeMotion();
  for (const Eigen::Vector3d& p_a :
       {Eigen::Vector3d(0.2, -0.1, 2.0), Eigen::Vector3d(-1.0, 0.5, 5.0),
        Eigen::Vector3d(0.0, 0.0, 0.7)}) {
    const Eigen::Vector3d p_b = T_b_a * p_a;
    const MidpointTriangulation t = TriangulateMidpoint(3.0 * p_a, p_b / p_b.z(), T_b_a);
    ASSERT_TRUE(t.success);
    EXPECT_LT((t.point_a - p_a).norm(), 1e-9 * p_a.norm()) << p_a.transpose();
  }
}

// Parallel rays (a pure rotation, or the same direction from two centres) do not meet.
TEST(GeometryTest, MidpointTriangulationFailsOnParallelRays) {
  Rigid3d T_b_a = Rigid3d::Identity();
  T_b_a.t = Eigen::Vector3d(0.5, 0.0, 0.0);
  const Eigen::Vector3d ray(0.1, 0.2, 1.0);
  EXPECT_FALSE(TriangulateMidpoint(ray, ray, T_b_a).success);
  EXPECT_FALSE(TriangulateMidpoint(ray, 2.0 * ray, T_b_a).success);
}

// The parallax is the angle at the point between the two camera centres.
TEST(GeometryTest, MidpointTriangulationParallaxIsTheAngleBetweenTheRays) {
  // Centres 2 m apart, the point 1 m in front of their midpoint: 2 atan(1) = 90 degrees.
  Rigid3d T_b_a = Rigid3d::Identity();
  T_b_a.t = Eigen::Vector3d(-2.0, 0.0, 0.0);  // Centre of b at x = 2 in a.
  const Eigen::Vector3d p_a(1.0, 0.0, 1.0);
  const MidpointTriangulation t = TriangulateMidpoint(p_a, T_b_a * p_a, T_b_a);
  ASSERT_TRUE(t.success);
  EXPECT_NEAR(t.parallax_deg, 90.0, 1e-9);
  EXPECT_LT((t.point_a - p_a).norm(), 1e-12);
}

// The warp is the derivative of the camera pixel with respect to the source pixel for points on
// the fronto-parallel plane through p_source: compared with central differences.
TEST(GeometryTest, PatchWarpIsTheDerivativeOfTheProjection) {
  const Camera camera = Camera::PinholeRadTan(450.0, 440.0, 319.5, 239.5, -0.05, 0.01, 1e-3, -2e-3);
  const Rigid3d T_camera_source = SomeMotion();
  const Eigen::Vector3d p_source(0.3, -0.2, 2.5);
  // The source pixel as a function of the plane coordinates, inverted numerically: move on the
  // plane z = const so that the source pixel moves by one unit in each axis.
  auto camera_pixel_of_source_pixel = [&](const Eigen::Vector2d& uv_source) {
    Eigen::Vector2d normalized;
    EXPECT_TRUE(camera.Unproject(uv_source, &normalized));
    const Eigen::Vector3d X = p_source.z() * Eigen::Vector3d(normalized.x(), normalized.y(), 1.0);
    Eigen::Vector2d uv;
    EXPECT_TRUE(camera.Project(T_camera_source * X, &uv));
    return uv;
  };
  Eigen::Vector2d uv0;
  ASSERT_TRUE(camera.Project(p_source, &uv0));
  Eigen::Matrix2d numerical;
  const double h = 1e-3;
  for (int j = 0; j < 2; ++j) {
    const Eigen::Vector2d step = h * Eigen::Vector2d::Unit(j);
    numerical.col(j) =
        (camera_pixel_of_source_pixel(uv0 + step) - camera_pixel_of_source_pixel(uv0 - step)) /
        (2 * h);
  }
  const Eigen::Matrix2d warp = PatchWarp(camera, p_source, T_camera_source);
  EXPECT_LT((warp - numerical).norm(), 1e-5 * numerical.norm()) << warp << "\n" << numerical;
  // The identity for the same view.
  EXPECT_LT((PatchWarp(camera, p_source, Rigid3d::Identity()) - Eigen::Matrix2d::Identity()).norm(),
            1e-12);
}

TEST(GeometryTest, MedianIsTheMiddleElement) {
  EXPECT_EQ(Median({}), 0.0);
  EXPECT_EQ(Median({3.0, 1.0, 2.0}), 2.0);
  EXPECT_EQ(Median({4.0, 1.0, 3.0, 2.0}), 3.0);
}

// The small blurry image has PTAM's size and zero mean, and two frames of the same view are
// closer than frames of different views.
TEST(GeometryTest, SmallBlurryImageIsSmallAndZeroMean) {
  cv::Mat gray(480, 640, CV_8U);
  cv::randu(gray, 0, 255);
  const cv::Mat small = SmallBlurryImage(gray);
  EXPECT_EQ(small.cols, 40);
  EXPECT_EQ(small.rows, 30);
  EXPECT_EQ(small.type(), CV_32F);
  EXPECT_NEAR(cv::mean(small)[0], 0.0, 1e-3);
  cv::Mat brighter = gray + 10, other(480, 640, CV_8U);
  cv::randu(other, 0, 255);
  cv::Mat half = gray.clone();
  half(cv::Rect(0, 0, 320, 480)).setTo(0);
  EXPECT_LT(cv::norm(small, SmallBlurryImage(brighter), cv::NORM_L2SQR),
            cv::norm(small, SmallBlurryImage(half), cv::NORM_L2SQR));
}

}  // namespace
}  // namespace rba
