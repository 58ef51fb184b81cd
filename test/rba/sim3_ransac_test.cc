#include "rba/sim3_ransac.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

namespace rba {
namespace {

double RotationDegrees(const Eigen::Matrix3d& R) {
  return std::acos(std::clamp((R.trace() - 1.0) / 2.0, -1.0, 1.0)) * 180.0 / M_PI;
}

// Points of a 4 m scene in the source frame, their images under a known similarity (scale 2.5)
// with 1 mm of noise in the target frame, and a share of the correspondences replaced by
// points anywhere in the target scene (wrong matches).
struct Correspondences {
  std::vector<Eigen::Vector3d> source, target;
  std::vector<bool> outlier;
  Similarity3 truth;
};

Correspondences Make(int n, double outlier_share, uint64_t seed) {
  std::mt19937_64 rng(seed);
  auto uniform = [&rng](double a, double b) {
    return a + (b - a) * static_cast<double>(rng() >> 11) * 0x1.0p-53;
  };
  Correspondences c;
  c.truth.scale = 2.5;
  c.truth.R = Eigen::AngleAxisd(2.0, Eigen::Vector3d(0.3, -0.5, 0.8).normalized()).matrix();
  c.truth.t = Eigen::Vector3d(1.0, -4.0, 7.0);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d p(uniform(-2, 2), uniform(-2, 2), uniform(3, 7));
    c.source.push_back(p);
    const bool outlier = uniform(0, 1) < outlier_share;
    c.outlier.push_back(outlier);
    if (outlier) {
      c.target.push_back(c.truth * Eigen::Vector3d(uniform(-2, 2), uniform(-2, 2), uniform(3, 7)));
    } else {
      c.target.push_back(c.truth * p +
                         Eigen::Vector3d(uniform(-1, 1), uniform(-1, 1), uniform(-1, 1)) * 1e-3);
    }
  }
  return c;
}

TEST(Sim3RansacTest, FindsTheSimilarityAmongWrongMatches) {
  const Correspondences c = Make(200, 0.4, 3);
  Sim3RansacResult result;
  std::string error;
  ASSERT_TRUE(EstimateSim3Ransac(c.source, c.target, Sim3RansacOptions(), &result, &error))
      << error;
  EXPECT_NEAR(result.target_from_source.scale, 2.5, 2.5e-3);
  EXPECT_LT(RotationDegrees(result.target_from_source.R.transpose() * c.truth.R), 0.05);
  EXPECT_LT((result.target_from_source.t - c.truth.t).norm(), 0.02);
  EXPECT_LT(result.rms, 3e-3);
  // Every true correspondence is an inlier; a wrong one only if it falls near its point by
  // chance (none of these).
  std::vector<int> expected;
  for (int i = 0; i < 200; ++i) {
    if (!c.outlier[i]) expected.push_back(i);
  }
  EXPECT_EQ(result.inliers, expected);
}

TEST(Sim3RansacTest, SameSeedSameResult) {
  const Correspondences c = Make(100, 0.5, 5);
  Sim3RansacResult a, b;
  std::string error;
  ASSERT_TRUE(EstimateSim3Ransac(c.source, c.target, Sim3RansacOptions(), &a, &error)) << error;
  ASSERT_TRUE(EstimateSim3Ransac(c.source, c.target, Sim3RansacOptions(), &b, &error)) << error;
  EXPECT_EQ(a.inliers, b.inliers);
  EXPECT_EQ(a.target_from_source.scale, b.target_from_source.scale);
}

TEST(Sim3RansacTest, RefusesWithAReason) {
  std::string error;
  Sim3RansacResult result;
  // Only wrong matches: no consensus.
  const Correspondences wrong = Make(60, 1.0, 7);
  EXPECT_FALSE(
      EstimateSim3Ransac(wrong.source, wrong.target, Sim3RansacOptions(), &result, &error));
  EXPECT_EQ(error.rfind("the best similarity has ", 0), 0u) << error;
  EXPECT_NE(error.find(" inliers of 60, need 10"), std::string::npos) << error;
  const Correspondences c = Make(10, 0.0, 9);
  EXPECT_FALSE(EstimateSim3Ransac({c.source[0], c.source[1]}, {c.target[0], c.target[1]},
                                  Sim3RansacOptions(), &result, &error));
  EXPECT_EQ(error, "need at least 3 correspondences, got 2");
  EXPECT_FALSE(EstimateSim3Ransac(c.source, {c.target[0]}, Sim3RansacOptions(), &result, &error));
  EXPECT_EQ(error, "source and target differ in size (10 and 1)");
  Sim3RansacOptions options;
  options.min_inliers = 2;
  EXPECT_FALSE(EstimateSim3Ransac(c.source, c.target, options, &result, &error));
  EXPECT_EQ(error, "min_inliers must be >= 3, got 2");
}

}  // namespace
}  // namespace rba
