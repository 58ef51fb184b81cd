#include "rba/se3.h"

#include <ceres/jet.h>
#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace rba {
namespace {

constexpr double kPi = 3.14159265358979323846;

Vector6d Twist(const Eigen::Vector3d& rho, const Eigen::Vector3d& phi) {
  Vector6d xi;
  xi << rho, phi;
  return xi;
}

// Rotations near identity, of moderate size, and near pi (the fixtures Sophus uses).
std::vector<Vector6d> TwistFixtures() {
  std::vector<Vector6d> out;
  const Eigen::Vector3d rho(0.3, -1.2, 0.7);
  const Eigen::Vector3d axis = Eigen::Vector3d(1, 2, -0.5).normalized();
  for (double angle : {0.0, 1e-12, 1e-8, 1e-5, 1e-3, 9.9e-3, 1.01e-2, 0.5, 2.0, kPi - 1e-2,
                       kPi - 1e-5, kPi - 1e-9, kPi}) {
    out.push_back(Twist(rho, axis * angle));
  }
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < 20; ++i) {
    Eigen::Vector3d phi(u(rng), u(rng), u(rng));
    phi *= 3.0 * std::abs(u(rng)) / std::max(phi.norm(), 1e-3);
    out.push_back(Twist(Eigen::Vector3d(u(rng), u(rng), u(rng)) * 3.0, phi));
  }
  return out;
}

// Reference exponential: the matrix exponential of the 4x4 twist matrix by a long Taylor series
// with scaling and squaring, independent of the closed forms under test.
Eigen::Matrix4d MatrixExp(const Vector6d& xi) {
  Eigen::Matrix4d A = Eigen::Matrix4d::Zero();
  A.topLeftCorner<3, 3>() = Hat(Eigen::Vector3d(xi.tail<3>()));
  A.topRightCorner<3, 1>() = xi.head<3>();
  const int squarings = 10;
  A /= std::pow(2.0, squarings);
  Eigen::Matrix4d term = Eigen::Matrix4d::Identity();
  Eigen::Matrix4d sum = Eigen::Matrix4d::Identity();
  for (int k = 1; k < 30; ++k) {
    term = term * A / k;
    sum += term;
  }
  for (int i = 0; i < squarings; ++i) sum = sum * sum;
  return sum;
}

TEST(Se3Test, ExpMatchesMatrixExponential) {
  for (const Vector6d& xi : TwistFixtures()) {
    const Rigid3d T = ExpSE3(xi);
    const Eigen::Matrix4d ref = MatrixExp(xi);
    EXPECT_LT((T.R - ref.topLeftCorner<3, 3>()).norm(), 1e-12) << xi.transpose();
    EXPECT_LT((T.t - ref.topRightCorner<3, 1>()).norm(), 1e-11) << xi.transpose();
    EXPECT_LT((T.R.transpose() * T.R - Eigen::Matrix3d::Identity()).norm(), 1e-14);
  }
}

TEST(Se3Test, LogInvertsExp) {
  for (const Vector6d& xi : TwistFixtures()) {
    const Vector6d back = LogSE3(ExpSE3(xi));
    // At exactly pi the axis sign is ambiguous: compare the transforms there.
    const Rigid3d a = ExpSE3(xi);
    const Rigid3d b = ExpSE3(back);
    EXPECT_LT((a.R - b.R).norm(), 1e-9) << xi.transpose();
    EXPECT_LT((a.t - b.t).norm(), 1e-8) << xi.transpose();
    if (xi.tail<3>().norm() < kPi - 1e-6) {
      EXPECT_LT((back - xi).norm(), 1e-9) << xi.transpose() << " vs " << back.transpose();
    }
  }
}

TEST(Se3Test, LogNearPiKeepsTheAxis) {
  const Eigen::Vector3d axis = Eigen::Vector3d(-0.3, 0.9, 0.2).normalized();
  for (double eps : {1e-3, 1e-6, 1e-9}) {
    const Eigen::Vector3d phi = axis * (kPi - eps);
    const Eigen::Vector3d back = LogSO3(ExpSO3(phi));
    EXPECT_LT((back - phi).norm(), 1e-7) << eps;
  }
}

TEST(Se3Test, CompositionAndInverse) {
  const auto fixtures = TwistFixtures();
  for (size_t i = 0; i + 1 < fixtures.size(); ++i) {
    const Rigid3d a = ExpSE3(fixtures[i]);
    const Rigid3d b = ExpSE3(fixtures[i + 1]);
    const Eigen::Vector3d p(0.4, -2.0, 5.0);
    EXPECT_LT(((a * b) * p - a * (b * p)).norm(), 1e-12);
    EXPECT_LT((a.Inverse() * (a * p) - p).norm(), 1e-12);
    const Rigid3d identity = a * a.Inverse();
    EXPECT_LT((identity.R - Eigen::Matrix3d::Identity()).norm(), 1e-14);
    EXPECT_LT(identity.t.norm(), 1e-14);
    // exp(-xi) is the inverse of exp(xi).
    const Rigid3d inv = ExpSE3(Vector6d(-fixtures[i]));
    EXPECT_LT((inv.R - a.Inverse().R).norm(), 1e-12);
    EXPECT_LT((inv.t - a.Inverse().t).norm(), 1e-11);
  }
}

TEST(Se3Test, LeftJacobianIsTheFirstOrderPerturbation) {
  // exp(xi + d) ~= exp(J d) exp(xi): compare log(exp(xi + h e_i) exp(xi)^-1) / h with J e_i.
  for (const Vector6d& xi : TwistFixtures()) {
    if (xi.tail<3>().norm() > kPi - 0.1) continue;  // The twist chart is singular at 2 pi.
    const Matrix6d J = LeftJacobianSE3(xi);
    const double h = 1e-6;
    for (int i = 0; i < 6; ++i) {
      Vector6d d = Vector6d::Zero();
      d(i) = h;
      const Vector6d plus = LogSE3(ExpSE3(Vector6d(xi + d)) * ExpSE3(xi).Inverse());
      const Vector6d minus = LogSE3(ExpSE3(Vector6d(xi - d)) * ExpSE3(xi).Inverse());
      const Vector6d numeric = (plus - minus) / (2 * h);
      EXPECT_LT((numeric - J.col(i)).norm(), 1e-7 * (1 + J.col(i).norm()))
          << "xi " << xi.transpose() << " column " << i;
    }
  }
}

TEST(Se3Test, RunsWithJetAndDifferentiatesExp) {
  using Jet = ceres::Jet<double, 6>;
  for (const Vector6d& xi : TwistFixtures()) {
    Vector6<Jet> xj;
    for (int i = 0; i < 6; ++i) xj(i) = Jet(xi(i), i);
    const Eigen::Vector3d p(1.0, -0.5, 2.0);
    const Vector3<Jet> q = ExpSE3(xj) * p.cast<Jet>();
    const double h = 1e-6;
    for (int i = 0; i < 6; ++i) {
      Vector6d d = Vector6d::Zero();
      d(i) = h;
      const Eigen::Vector3d numeric =
          (ExpSE3(Vector6d(xi + d)) * p - ExpSE3(Vector6d(xi - d)) * p) / (2 * h);
      for (int r = 0; r < 3; ++r) {
        EXPECT_NEAR(q(r).v(i), numeric(r), 1e-7 * (1 + std::abs(numeric(r)))) << xi.transpose();
      }
    }
  }
}

}  // namespace
}  // namespace rba
