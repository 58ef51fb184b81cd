#include "rba/scale_anchor_manifold.h"

#include <gtest/gtest.h>

#include <Eigen/Core>

namespace rba {
namespace {

TEST(ScaleAnchorManifoldTest, PlusKeepsTheNormOfRhoAndMovesTheRest) {
  const ScaleAnchorManifold manifold(9);
  const double x[9] = {0.3, -0.4, 1.2, 0.1, 0.2, -0.3, 500.0, -0.1, 0.01};
  const double delta[9] = {0.05, 0.02, -0.03, 0.01, -0.02, 0.03, 2.0, 0.01, -0.001};
  double y[9];
  ASSERT_TRUE(manifold.Plus(x, delta, y));
  const double norm_x = Eigen::Vector3d(x[0], x[1], x[2]).norm();
  EXPECT_NEAR(Eigen::Vector3d(y[0], y[1], y[2]).norm(), norm_x, 1e-15);
  EXPECT_NE(y[0], x[0]);
  for (int i = 3; i < 9; ++i) EXPECT_DOUBLE_EQ(y[i], x[i] + delta[i]) << i;
  // A step in the idle direction does nothing.
  const double idle[9] = {0, 0, 0.7, 0, 0, 0, 0, 0, 0};
  ASSERT_TRUE(manifold.Plus(x, idle, y));
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(y[i], x[i], 1e-15);
}

TEST(ScaleAnchorManifoldTest, PlusJacobianMatchesCentralDifferences) {
  const ScaleAnchorManifold manifold(6);
  const double x[6] = {0.3, -0.4, 1.2, 0.1, 0.2, -0.3};
  Eigen::Matrix<double, 6, 6, Eigen::RowMajor> J;
  ASSERT_TRUE(manifold.PlusJacobian(x, J.data()));
  const double h = 1e-6;
  for (int c = 0; c < 6; ++c) {
    double d[6] = {0, 0, 0, 0, 0, 0};
    double plus[6], minus[6];
    d[c] = h;
    manifold.Plus(x, d, plus);
    d[c] = -h;
    manifold.Plus(x, d, minus);
    for (int r = 0; r < 6; ++r) EXPECT_NEAR((plus[r] - minus[r]) / (2 * h), J(r, c), 1e-8);
  }
  // Rank 5: the third tangent direction is idle, with an exactly zero column, and the first
  // two are orthonormal and orthogonal to rho.
  EXPECT_EQ(J.col(2).norm(), 0.0);
  const Eigen::Vector3d rho(0.3, -0.4, 1.2);
  const Eigen::Matrix<double, 3, 2> B = J.block<3, 2>(0, 0);
  EXPECT_LT((B.transpose() * B - Eigen::Matrix2d::Identity()).norm(), 1e-15);
  EXPECT_LT((B.transpose() * rho).norm(), 1e-15);
}

TEST(ScaleAnchorManifoldTest, MinusUndoesATangentStep) {
  const ScaleAnchorManifold manifold(6);
  const double x[6] = {0.3, -0.4, 1.2, 0.1, 0.2, -0.3};
  const double delta[6] = {4e-5, 3e-5, 0.0, 0.01, 0.02, -0.01};  // The third is idle.
  double y[6], back[6];
  manifold.Plus(x, delta, y);
  manifold.Minus(y, x, back);
  for (int i = 3; i < 6; ++i) EXPECT_NEAR(back[i], delta[i], 1e-15);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(back[i], delta[i], 1e-9);  // Up to O(|delta|^2).
  const double zero[6] = {0, 0, 0, 0, 0, 0};
  EXPECT_FALSE(manifold.Plus(zero, delta, y));  // rho = 0 has no norm to keep.
}

}  // namespace
}  // namespace rba
