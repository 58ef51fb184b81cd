#include "rba/chain_reprojection_error.h"

#include <memory>
#include <random>

#include <gtest/gtest.h>

#include "rba/camera.h"

namespace rba {
namespace {

// One residual's inputs: intrinsics, landmark and link twists, with the chain oriented so that
// the landmark lands in front of the camera.
struct ChainCase {
  std::vector<double> intrinsics;
  Eigen::Vector3d landmark;
  std::vector<Vector6d> twists;
  std::vector<bool> inverse;
  Eigen::Vector2d pixel;
  double sigma;

  std::vector<const double*> Blocks() const {
    std::vector<const double*> blocks = {intrinsics.data(), landmark.data()};
    for (const Vector6d& xi : twists) blocks.push_back(xi.data());
    return blocks;
  }
  std::vector<int> Sizes() const {
    std::vector<int> sizes = {static_cast<int>(intrinsics.size()), 3};
    sizes.insert(sizes.end(), twists.size(), 6);
    return sizes;
  }
};

template <typename Model>
ChainCase MakeCase(int length, int climbing, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  ChainCase c;
  if (Model::kNumParams == PinholeRadTanModel::kNumParams) {
    c.intrinsics = {480.0, 470.0, 320.0, 240.0, -0.2, 0.05, 0.001, -0.002};
  } else {
    c.intrinsics = {500.0, -0.05, 0.003};
  }
  Rigid3d total = Rigid3d::Identity();
  for (int m = 0; m < length; ++m) {
    Vector6d xi;
    xi << u(rng), u(rng), u(rng), 0.8 * u(rng), 0.8 * u(rng), 0.8 * u(rng);
    c.twists.push_back(xi);
    c.inverse.push_back(m < climbing);
    const Rigid3d link = ExpSE3(xi);
    total = total * (c.inverse.back() ? link.Inverse() : link);
  }
  const double depth = Model::kNumParams == PinholeRadTanModel::kNumParams ? 4.0 : -4.0;
  const Eigen::Vector3d p_observer(0.5 * u(rng), 0.5 * u(rng), depth);
  c.landmark = total.Inverse() * p_observer;
  c.pixel = Eigen::Vector2d(300.0 + 10 * u(rng), 200.0 + 10 * u(rng));
  c.sigma = 1.5;
  return c;
}

// Jacobians of `cost` by central differences of its own residuals.
std::vector<Eigen::MatrixXd> NumericJacobians(const ceres::CostFunction& cost,
                                              const ChainCase& c) {
  std::vector<std::vector<double>> values;
  values.resize(c.Blocks().size());
  const std::vector<int> sizes = c.Sizes();
  const auto blocks = c.Blocks();
  for (size_t b = 0; b < blocks.size(); ++b) values[b].assign(blocks[b], blocks[b] + sizes[b]);
  std::vector<Eigen::MatrixXd> out;
  for (size_t b = 0; b < values.size(); ++b) {
    Eigen::MatrixXd J(2, sizes[b]);
    for (int i = 0; i < sizes[b]; ++i) {
      const double x = values[b][i];
      const double h = 1e-6 * std::max(1.0, std::abs(x));
      double r_plus[2], r_minus[2];
      std::vector<const double*> ptrs;
      for (auto& v : values) ptrs.push_back(v.data());
      values[b][i] = x + h;
      cost.Evaluate(ptrs.data(), r_plus, nullptr);
      values[b][i] = x - h;
      cost.Evaluate(ptrs.data(), r_minus, nullptr);
      values[b][i] = x;
      J(0, i) = (r_plus[0] - r_minus[0]) / (2 * h);
      J(1, i) = (r_plus[1] - r_minus[1]) / (2 * h);
    }
    out.push_back(J);
  }
  return out;
}

std::vector<Eigen::MatrixXd> EvaluateJacobians(const ceres::CostFunction& cost,
                                               const ChainCase& c, Eigen::Vector2d* residual) {
  const std::vector<int> sizes = c.Sizes();
  std::vector<std::vector<double>> storage;
  std::vector<double*> jacobians;
  for (int s : sizes) {
    storage.emplace_back(2 * s, 0.0);
    jacobians.push_back(storage.back().data());
  }
  EXPECT_TRUE(cost.Evaluate(c.Blocks().data(), residual->data(), jacobians.data()));
  std::vector<Eigen::MatrixXd> out;
  for (size_t b = 0; b < sizes.size(); ++b) {
    out.push_back(Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
        storage[b].data(), 2, sizes[b]));
  }
  return out;
}

template <typename Model>
class ChainReprojectionErrorTest : public ::testing::Test {};
using Models = ::testing::Types<PinholeRadTanModel, BalModel>;
TYPED_TEST_SUITE(ChainReprojectionErrorTest, Models);

// Chains of 1 to 5 links with the local root at every position (0 climbing links: the root is
// the observer; `length` climbing links: the root is the landmark's keyframe).
TYPED_TEST(ChainReprojectionErrorTest, JacobiansMatchNumericalDifferentiation) {
  using Model = TypeParam;
  int cases = 0;
  for (int length = 0; length <= 5; ++length) {
    for (int climbing = 0; climbing <= length; ++climbing) {
      const ChainCase c = MakeCase<Model>(length, climbing, 100 * length + climbing);
      std::unique_ptr<ceres::CostFunction> analytic(
          ChainReprojectionCost<Model>::Create(c.pixel, c.sigma, c.inverse));
      std::unique_ptr<ceres::CostFunction> automatic(
          ChainReprojectionFunctor<Model>::Create(c.pixel, c.sigma, c.inverse));
      Eigen::Vector2d r_analytic, r_automatic;
      const auto J_analytic = EvaluateJacobians(*analytic, c, &r_analytic);
      const auto J_automatic = EvaluateJacobians(*automatic, c, &r_automatic);
      const auto J_numeric = NumericJacobians(*automatic, c);
      EXPECT_LT((r_analytic - r_automatic).norm(), 1e-9);
      for (size_t b = 0; b < J_numeric.size(); ++b) {
        const double scale = 1.0 + J_numeric[b].norm();
        EXPECT_LT((J_automatic[b] - J_numeric[b]).norm(), 1e-6 * scale)
            << "automatic, length " << length << " climbing " << climbing << " block " << b;
        EXPECT_LT((J_analytic[b] - J_numeric[b]).norm(), 1e-6 * scale)
            << "analytic, length " << length << " climbing " << climbing << " block " << b
            << "\n" << J_analytic[b] << "\nvs\n" << J_numeric[b];
        EXPECT_LT((J_analytic[b] - J_automatic[b]).norm(), 1e-9 * scale)
            << "analytic vs automatic, length " << length << " block " << b;
      }
      ++cases;
    }
  }
  EXPECT_EQ(cases, 21);
}

TYPED_TEST(ChainReprojectionErrorTest, LongChainsBeyondTheInlineBuffer) {
  using Model = TypeParam;
  const ChainCase c = MakeCase<Model>(11, 4, 99);
  std::unique_ptr<ceres::CostFunction> analytic(
      ChainReprojectionCost<Model>::Create(c.pixel, c.sigma, c.inverse));
  std::unique_ptr<ceres::CostFunction> automatic(
      ChainReprojectionFunctor<Model>::Create(c.pixel, c.sigma, c.inverse));
  Eigen::Vector2d r_analytic, r_automatic;
  const auto J_analytic = EvaluateJacobians(*analytic, c, &r_analytic);
  const auto J_automatic = EvaluateJacobians(*automatic, c, &r_automatic);
  EXPECT_LT((r_analytic - r_automatic).norm(), 1e-8);
  for (size_t b = 0; b < J_analytic.size(); ++b) {
    EXPECT_LT((J_analytic[b] - J_automatic[b]).norm(), 1e-8 * (1 + J_automatic[b].norm())) << b;
  }
}

TYPED_TEST(ChainReprojectionErrorTest, NullJacobianBlocksAreSkipped) {
  using Model = TypeParam;
  const ChainCase c = MakeCase<Model>(3, 1, 5);
  std::unique_ptr<ceres::CostFunction> analytic(
      ChainReprojectionCost<Model>::Create(c.pixel, c.sigma, c.inverse));
  Eigen::Vector2d full_residual;
  const auto full = EvaluateJacobians(*analytic, c, &full_residual);
  // Only the second twist requested, as Ceres does when the others are constant.
  std::vector<double> twist_jacobian(12, 0.0);
  std::vector<double*> jacobians = {nullptr, nullptr, nullptr, twist_jacobian.data(), nullptr};
  Eigen::Vector2d residual;
  ASSERT_TRUE(analytic->Evaluate(c.Blocks().data(), residual.data(), jacobians.data()));
  EXPECT_EQ(residual, full_residual);
  const Eigen::Matrix<double, 2, 6, Eigen::RowMajor> J(twist_jacobian.data());
  EXPECT_LT((J - full[3]).norm(), 1e-15);
}

}  // namespace
}  // namespace rba
