#include "frontend/pose_optimizer.h"

#include <gtest/gtest.h>

#include <Eigen/LU>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

namespace rba {
namespace {

// The EuRoC cam0 calibration (752 x 480, strong radial distortion).
Camera EurocCamera() {
  return Camera::PinholeRadTan(458.654, 457.296, 367.215, 248.375, -0.28340811, 0.07395907,
                               0.00019359, 1.76187114e-05);
}

double AngleDegrees(const Eigen::Matrix3d& R) {
  return LogSO3(Eigen::Matrix3d(R)).norm() * 180.0 / M_PI;
}

Rigid3d Perturbed(const Rigid3d& T, double translation, double degrees, std::mt19937* rng) {
  std::normal_distribution<double> normal;
  Vector6d d;
  const Eigen::Vector3d u = Eigen::Vector3d(normal(*rng), normal(*rng), normal(*rng)).normalized();
  const Eigen::Vector3d w = Eigen::Vector3d(normal(*rng), normal(*rng), normal(*rng)).normalized();
  d << translation * u, degrees * M_PI / 180.0 * w;
  return ExpSE3(d) * T;
}

struct Problem {
  Rigid3d T_camera_reference;
  std::vector<PoseObservation> observations;
  std::vector<bool> is_outlier;
};

// Points 2 to 6 m in front of the camera over the image, in a reference frame the camera is
// posed in by a known transform; pixels with Gaussian noise (sigma per axis, pixels) and a
// fraction replaced by gross outliers (uniform over the image, at least 20 px off). Every second
// observation claims sigma 2 (a level-1 measurement) and has twice the noise.
Problem MakeProblem(const Camera& camera, int n, double noise, double outlier_fraction,
                    uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 752), v(0, 480), depth(2, 6), unit(0, 1);
  std::normal_distribution<double> normal;
  Problem problem;
  Vector6d xi;
  xi << 0.3, -0.2, 0.5, 0.2, -0.4, 0.1;
  problem.T_camera_reference = ExpSE3(xi);
  const Rigid3d T_reference_camera = problem.T_camera_reference.Inverse();
  while (static_cast<int>(problem.observations.size()) < n) {
    Eigen::Vector2d pixel(u(rng), v(rng)), x;
    if (!camera.Unproject(pixel, &x)) continue;
    const Eigen::Vector3d p_camera = depth(rng) * Eigen::Vector3d(x.x(), x.y(), 1.0);
    PoseObservation o;
    o.point = T_reference_camera * p_camera;
    o.sigma = problem.observations.size() % 2 == 0 ? 1.0 : 2.0;
    o.pixel = pixel + noise * o.sigma * Eigen::Vector2d(normal(rng), normal(rng));
    const bool outlier = unit(rng) < outlier_fraction;
    if (outlier) {
      do {
        o.pixel = Eigen::Vector2d(u(rng), v(rng));
      } while ((o.pixel - pixel).norm() < 20);
    }
    problem.observations.push_back(o);
    problem.is_outlier.push_back(outlier);
  }
  return problem;
}

TEST(PoseOptimizerTest, JacobianMatchesCentralDifferences) {
  const Camera pinhole = EurocCamera();
  const Camera bal = Camera::Bal(500, -0.05, 0.003);
  std::mt19937 rng(3);
  const Rigid3d T = Perturbed(Rigid3d(), 0.5, 30, &rng);
  for (const Camera* camera : {&pinhole, &bal}) {
    const double sign = camera->model == CameraModel::kBal ? -1.0 : 1.0;  // BAL looks down -z.
    for (const Eigen::Vector3d& p_camera :
         {Eigen::Vector3d(0.3, -0.2, 2.5), Eigen::Vector3d(-1.0, 0.7, 1.5),
          Eigen::Vector3d(0.0, 0.0, 4.0)}) {
      const Eigen::Vector3d point =
          T.Inverse() * Eigen::Vector3d(p_camera.x(), p_camera.y(), sign * p_camera.z());
      double J[12];
      Eigen::Vector2d pixel;
      ASSERT_TRUE(PoseJacobian(*camera, T, point, J, &pixel));
      Eigen::Vector2d expected;
      camera->Project(T * point, &expected);
      EXPECT_LT((pixel - expected).norm(), 1e-12);
      const double h = 1e-6;
      for (int k = 0; k < 6; ++k) {
        Vector6d d = Vector6d::Zero();
        d(k) = h;
        Eigen::Vector2d plus, minus;
        camera->Project(ExpSE3(d) * T * point, &plus);
        camera->Project(ExpSE3(Vector6d(-d)) * T * point, &minus);
        const Eigen::Vector2d numeric = (plus - minus) / (2 * h);
        for (int r = 0; r < 2; ++r) {
          EXPECT_NEAR(J[6 * r + k], numeric(r), 1e-6 * std::max(1.0, std::abs(numeric(r))))
              << CameraModelName(camera->model) << " row " << r << " column " << k;
        }
      }
      double unused[12];
      EXPECT_FALSE(PoseJacobian(*camera, T, T.Inverse() * Eigen::Vector3d(0, 0, -sign), unused));
    }
  }
}

TEST(PoseOptimizerTest, NoiseFreeIsExact) {
  const Camera camera = EurocCamera();
  const Problem problem = MakeProblem(camera, 100, 0.0, 0.0, 11);
  std::mt19937 rng(12);
  const Rigid3d start = Perturbed(problem.T_camera_reference, 0.1, 5, &rng);
  for (PoseRobustLoss loss : {PoseRobustLoss::kHuber, PoseRobustLoss::kTukey}) {
    PoseOptimizerOptions options;
    options.loss = loss;
    const PoseResult result = OptimizePose(camera, problem.observations, start, options);
    ASSERT_TRUE(result.success);
    const Rigid3d error = result.T_camera_reference * problem.T_camera_reference.Inverse();
    EXPECT_LT(error.t.norm(), 1e-8);
    EXPECT_LT(LogSO3(error.R).norm(), 1e-8);
    EXPECT_EQ(result.num_inliers, 100);
    EXPECT_LT(result.rms_px, 1e-6);
    std::printf("%s: noise-free error %.1e m, %.1e rad after %d iterations\n",
                loss == PoseRobustLoss::kHuber ? "Huber" : "Tukey", error.t.norm(),
                LogSO3(error.R).norm(), result.iterations);
  }
}

TEST(PoseOptimizerTest, RecoversPoseAndFlagsOutliers) {
  const Camera camera = EurocCamera();
  for (PoseRobustLoss loss : {PoseRobustLoss::kHuber, PoseRobustLoss::kTukey}) {
    for (uint32_t seed = 0; seed < 5; ++seed) {
      const Problem problem = MakeProblem(camera, 200, 0.5, 0.2, 100 + seed);
      std::mt19937 rng(seed);
      const Rigid3d start = Perturbed(problem.T_camera_reference, 0.1, 5, &rng);
      PoseOptimizerOptions options;
      options.loss = loss;
      const PoseResult result = OptimizePose(camera, problem.observations, start, options);
      ASSERT_TRUE(result.success);
      const Rigid3d error = result.T_camera_reference * problem.T_camera_reference.Inverse();
      int outliers = 0, flagged = 0, inliers_rejected = 0;
      for (size_t i = 0; i < problem.observations.size(); ++i) {
        outliers += problem.is_outlier[i];
        flagged += problem.is_outlier[i] && !result.inlier[i];
        inliers_rejected += !problem.is_outlier[i] && !result.inlier[i];
      }
      std::printf(
          "%s seed %u: error %.2f mm %.4f deg, %d of %d outliers flagged, %d inliers "
          "rejected, rms %.3f px, %d iterations\n",
          loss == PoseRobustLoss::kHuber ? "Huber" : "Tukey", seed, 1e3 * error.t.norm(),
          AngleDegrees(error.R), flagged, outliers, inliers_rejected, result.rms_px,
          result.iterations);
      EXPECT_LT(error.t.norm(), 0.01);
      EXPECT_LT(AngleDegrees(error.R), 0.2);
      EXPECT_GE(flagged, 0.95 * outliers);
      EXPECT_LE(inliers_rejected, 0.02 * (200 - outliers));
      EXPECT_EQ(result.num_inliers, std::count(result.inlier.begin(), result.inlier.end(), true));
      // The measurement noise is 0.5 px per axis for sigma 1 and 1 px for sigma 2.
      EXPECT_GT(result.rms_px, 0.5);
      EXPECT_LT(result.rms_px, 1.5);
    }
  }
}

// The information J^T W J is the inverse covariance of the estimate when the sigmas are the
// noise and the weights are all 1 (least squares, a Huber threshold no error reaches).
TEST(PoseOptimizerTest, InformationIsTheInverseCovariance) {
  const Camera camera = EurocCamera();
  PoseOptimizerOptions options;
  options.huber_sigma = 100;
  options.outlier_threshold = 100;
  const int trials = 300;
  Matrix6d covariance = Matrix6d::Zero();
  Matrix6d information = Matrix6d::Zero();
  for (int trial = 0; trial < trials; ++trial) {
    // Two scenes, with new noise each trial.
    Problem noisy = MakeProblem(camera, 50, 0.0, 0.0, 1000 + trial % 2);
    std::mt19937 rng(5000 + trial);
    std::normal_distribution<double> normal;
    for (PoseObservation& o : noisy.observations) {
      o.pixel += o.sigma * Eigen::Vector2d(normal(rng), normal(rng));
    }
    const PoseResult result =
        OptimizePose(camera, noisy.observations, noisy.T_camera_reference, options);
    ASSERT_TRUE(result.success);
    const Vector6d d = LogSE3(result.T_camera_reference * noisy.T_camera_reference.Inverse());
    covariance += d * d.transpose() / trials;
    information += result.information / trials;
  }
  const Matrix6d predicted = information.inverse();
  for (int k = 0; k < 6; ++k) {
    const double ratio = std::sqrt(covariance(k, k) / predicted(k, k));
    EXPECT_GT(ratio, 0.85) << k;
    EXPECT_LT(ratio, 1.15) << k;
  }
}

TEST(PoseOptimizerTest, TooFewObservationsFail) {
  const Camera camera = EurocCamera();
  const Problem problem = MakeProblem(camera, 5, 0.0, 0.0, 7);
  const PoseResult result =
      OptimizePose(camera, problem.observations, problem.T_camera_reference, {});
  EXPECT_FALSE(result.success);
  EXPECT_EQ(result.inlier.size(), 5u);
  const Problem six = MakeProblem(camera, 6, 0.0, 0.0, 7);
  EXPECT_TRUE(OptimizePose(camera, six.observations, six.T_camera_reference, {}).success);
  // All behind the camera: no inliers.
  Problem behind = MakeProblem(camera, 20, 0.0, 0.0, 8);
  Rigid3d turned = behind.T_camera_reference;
  turned.R = ExpSO3(Eigen::Vector3d(0, M_PI, 0)) * turned.R;
  turned.t = ExpSO3(Eigen::Vector3d(0, M_PI, 0)) * turned.t;
  const PoseResult lost = OptimizePose(camera, behind.observations, turned, {});
  EXPECT_FALSE(lost.success);
  EXPECT_EQ(lost.num_inliers, 0);
}

TEST(PoseOptimizerTest, OptionsCheck) {
  PoseOptimizerOptions options;
  std::string error;
  EXPECT_TRUE(options.Check(&error));
  options.max_iterations = 0;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_EQ(error, "max_iterations must be >= 1, got 0");
  options = PoseOptimizerOptions();
  options.huber_sigma = -1;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_EQ(error, "huber_sigma and tukey_c must be positive");
  options = PoseOptimizerOptions();
  options.min_inliers = 2;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_EQ(error, "min_inliers must be >= 3 (a pose has 6 degrees of freedom), got 2");
}

// A thousand points with 10% outliers from a perturbed start: the pose is recovered, the
// outliers flagged, within a few Gauss-Newton iterations (16 measured). Its time per call is a
// benchmark's matter, not a test's.
TEST(PoseOptimizerTest, AThousandPointsWithOutliersConverge) {
  const Camera camera = EurocCamera();
  const Problem problem = MakeProblem(camera, 1000, 0.5, 0.1, 21);
  std::mt19937 rng(22);
  const Rigid3d start = Perturbed(problem.T_camera_reference, 0.02, 1, &rng);
  const PoseResult result = OptimizePose(camera, problem.observations, start, {});
  ASSERT_TRUE(result.success);
  EXPECT_LE(result.iterations, 25);
  EXPECT_LT((result.T_camera_reference.t - problem.T_camera_reference.t).norm(), 5e-3);
  int flagged = 0, outliers = 0;
  for (size_t i = 0; i < problem.observations.size(); ++i) {
    outliers += problem.is_outlier[i];
    flagged += problem.is_outlier[i] && !result.inlier[i];
  }
  EXPECT_GT(outliers, 50);
  EXPECT_GE(flagged, 0.95 * outliers);
}

}  // namespace
}  // namespace rba
