#include "rba/chain_reprojection_error.h"

#include <gtest/gtest.h>

#include <memory>
#include <random>

#include "rba/camera.h"

namespace rba {
namespace {

// One residual's inputs: landmark, keyframe blocks (twist, then intrinsics when optimised)
// and layout, with the chain oriented so that the landmark lands in front of the camera.
struct ChainCase {
  std::vector<double> intrinsics;  // Constant intrinsics (empty when optimised).
  Eigen::Vector3d landmark;
  std::vector<std::vector<double>> keyframe_blocks;
  ChainLayout layout;
  Eigen::Vector2d pixel;
  double sigma;

  std::vector<const double*> Blocks() const {
    std::vector<const double*> blocks = {landmark.data()};
    for (const auto& block : keyframe_blocks) blocks.push_back(block.data());
    return blocks;
  }
  std::vector<int> Sizes() const {
    std::vector<int> sizes = {3};
    sizes.insert(sizes.end(), keyframe_blocks.size(), layout.block_size);
    return sizes;
  }
};

template <typename Model>
std::vector<double> TestIntrinsics() {
  if (Model::kNumParams == PinholeRadTanModel::kNumParams) {
    return {480.0, 470.0, 320.0, 240.0, -0.2, 0.05, 0.001, -0.002, 0.01};
  }
  return {500.0, -0.05, 0.003};
}

template <typename Model>
ChainCase MakeCase(int length, int climbing, bool optimise_intrinsics, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  ChainCase c;
  const std::vector<double> intrinsics = TestIntrinsics<Model>();
  c.layout.block_size = optimise_intrinsics ? 6 + Model::kNumParams + 1 : 6;  // +1: padding.
  Rigid3d total = Rigid3d::Identity();
  for (int m = 0; m < length; ++m) {
    std::vector<double> block(c.layout.block_size, 0.0);
    for (int i = 0; i < 6; ++i) block[i] = (i < 3 ? 1.0 : 0.8) * u(rng);
    c.keyframe_blocks.push_back(block);
    c.layout.inverse.push_back(m < climbing);
    const Rigid3d link = ExpSE3(block.data());
    total = total * (c.layout.inverse.back() ? link.Inverse() : link);
  }
  if (optimise_intrinsics) {
    if (climbing > 0) {
      c.layout.intrinsics_block = 0;
    } else {  // The observer is the local root: an extra block carries its intrinsics.
      c.layout.intrinsics_block = length;
      c.keyframe_blocks.emplace_back(c.layout.block_size, 0.0);
      for (int i = 0; i < 6; ++i) c.keyframe_blocks.back()[i] = 0.3 * u(rng);  // Unused twist.
    }
    std::copy(intrinsics.begin(), intrinsics.end(),
              c.keyframe_blocks[c.layout.intrinsics_block].begin() + 6);
  } else {
    c.intrinsics = intrinsics;
  }
  const double depth = Model::kNumParams == PinholeRadTanModel::kNumParams ? 4.0 : -4.0;
  const Eigen::Vector3d p_observer(0.5 * u(rng), 0.5 * u(rng), depth);
  c.landmark = total.Inverse() * p_observer;
  c.pixel = Eigen::Vector2d(300.0 + 10 * u(rng), 200.0 + 10 * u(rng));
  c.sigma = 1.5;
  return c;
}

template <typename Model>
std::unique_ptr<ceres::CostFunction> Analytic(const ChainCase& c) {
  return std::unique_ptr<ceres::CostFunction>(
      ChainReprojectionCost<Model>::Create(c.pixel, c.sigma, c.layout, c.intrinsics));
}

template <typename Model>
std::unique_ptr<ceres::CostFunction> Automatic(const ChainCase& c) {
  return std::unique_ptr<ceres::CostFunction>(
      ChainReprojectionFunctor<Model>::Create(c.pixel, c.sigma, c.layout, c.intrinsics));
}

// Jacobians of `cost` by central differences of its own residuals.
std::vector<Eigen::MatrixXd> NumericJacobians(const ceres::CostFunction& cost, const ChainCase& c) {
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

std::vector<Eigen::MatrixXd> EvaluateJacobians(const ceres::CostFunction& cost, const ChainCase& c,
                                               Eigen::Vector2d* residual) {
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
    out.push_back(
        Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
            storage[b].data(), 2, sizes[b]));
  }
  return out;
}

template <typename Model>
class ChainReprojectionErrorTest : public ::testing::Test {};
using Models = ::testing::Types<PinholeRadTanModel, BalModel>;
TYPED_TEST_SUITE(ChainReprojectionErrorTest, Models);

// Chains of 0 to 5 links with the local root at every position (0 climbing links: the root is
// the observer; `length` climbing links: the root is the landmark's keyframe), with constant
// and with optimised intrinsics.
TYPED_TEST(ChainReprojectionErrorTest, JacobiansMatchNumericalDifferentiation) {
  using Model = TypeParam;
  int cases = 0;
  for (bool optimise_intrinsics : {false, true}) {
    for (int length = 0; length <= 5; ++length) {
      for (int climbing = 0; climbing <= length; ++climbing) {
        const ChainCase c =
            MakeCase<Model>(length, climbing, optimise_intrinsics, 100 * length + climbing);
        const auto analytic = Analytic<Model>(c);
        const auto automatic = Automatic<Model>(c);
        Eigen::Vector2d r_analytic, r_automatic;
        const auto J_analytic = EvaluateJacobians(*analytic, c, &r_analytic);
        const auto J_automatic = EvaluateJacobians(*automatic, c, &r_automatic);
        const auto J_numeric = NumericJacobians(*automatic, c);
        EXPECT_LT((r_analytic - r_automatic).norm(), 1e-9);
        Eigen::Vector2d r_only;  // The residual-only path of the analytic cost.
        ASSERT_TRUE(analytic->Evaluate(c.Blocks().data(), r_only.data(), nullptr));
        EXPECT_LT((r_only - r_analytic).norm(), 1e-12);
        for (size_t b = 0; b < J_numeric.size(); ++b) {
          const double scale = 1.0 + J_numeric[b].norm();
          const std::string where = "length " + std::to_string(length) + " climbing " +
                                    std::to_string(climbing) + " block " + std::to_string(b) +
                                    (optimise_intrinsics ? " optimised intrinsics" : "");
          EXPECT_LT((J_automatic[b] - J_numeric[b]).norm(), 1e-6 * scale) << "automatic, " << where;
          EXPECT_LT((J_analytic[b] - J_numeric[b]).norm(), 1e-6 * scale)
              << "analytic, " << where << "\n"
              << J_analytic[b] << "\nvs\n"
              << J_numeric[b];
          EXPECT_LT((J_analytic[b] - J_automatic[b]).norm(), 1e-9 * scale)
              << "analytic vs automatic, " << where;
        }
        ++cases;
      }
    }
  }
  EXPECT_EQ(cases, 42);
}

TYPED_TEST(ChainReprojectionErrorTest, LongChainsBeyondTheInlineBuffer) {
  using Model = TypeParam;
  const ChainCase c = MakeCase<Model>(11, 4, true, 99);
  Eigen::Vector2d r_analytic, r_automatic;
  const auto J_analytic = EvaluateJacobians(*Analytic<Model>(c), c, &r_analytic);
  const auto J_automatic = EvaluateJacobians(*Automatic<Model>(c), c, &r_automatic);
  EXPECT_LT((r_analytic - r_automatic).norm(), 1e-8);
  for (size_t b = 0; b < J_analytic.size(); ++b) {
    EXPECT_LT((J_analytic[b] - J_automatic[b]).norm(), 1e-8 * (1 + J_automatic[b].norm())) << b;
  }
}

// Chains within the cost's inline buffer of links and beyond it (11 links).
TYPED_TEST(ChainReprojectionErrorTest, PoseCacheGivesTheSameResidualAndJacobians) {
  using Model = TypeParam;
  for (const auto& [optimise_intrinsics, length] :
       {std::pair{false, 4}, std::pair{true, 4}, std::pair{false, 11}, std::pair{true, 11}}) {
    const ChainCase c = MakeCase<Model>(length, length / 2, optimise_intrinsics, 21);
    const auto plain = Analytic<Model>(c);
    auto cached = Analytic<Model>(c);
    PoseCache cache(c.keyframe_blocks.size());
    std::vector<const PoseCache::Entry*> links;
    for (int m = 0; m < c.layout.num_links(); ++m)
      links.push_back(cache.Add(c.keyframe_blocks[m].data()));
    static_cast<ChainReprojectionCost<Model>*>(cached.get())->UsePoseCache(links);
    cache.PrepareForEvaluation(/*evaluate_jacobians=*/true, /*new_evaluation_point=*/true);
    Eigen::Vector2d r_plain, r_cached;
    const auto J_plain = EvaluateJacobians(*plain, c, &r_plain);
    const auto J_cached = EvaluateJacobians(*cached, c, &r_cached);
    EXPECT_LT((r_plain - r_cached).norm(), 1e-12);
    for (size_t b = 0; b < J_plain.size(); ++b) {
      EXPECT_LT((J_plain[b] - J_cached[b]).norm(), 1e-12 * (1 + J_plain[b].norm())) << b;
    }
    Eigen::Vector2d r_only;
    ASSERT_TRUE(cached->Evaluate(c.Blocks().data(), r_only.data(), nullptr));
    EXPECT_LT((r_only - r_plain).norm(), 1e-12);
  }
}

TYPED_TEST(ChainReprojectionErrorTest, NullJacobianBlocksAreSkipped) {
  using Model = TypeParam;
  const ChainCase c = MakeCase<Model>(3, 1, false, 5);
  const auto analytic = Analytic<Model>(c);
  Eigen::Vector2d full_residual;
  const auto full = EvaluateJacobians(*analytic, c, &full_residual);
  // Only the second link requested, as Ceres does when the others are constant.
  std::vector<double> twist_jacobian(12, 0.0);
  std::vector<double*> jacobians = {nullptr, nullptr, twist_jacobian.data(), nullptr};
  Eigen::Vector2d residual;
  ASSERT_TRUE(analytic->Evaluate(c.Blocks().data(), residual.data(), jacobians.data()));
  EXPECT_EQ(residual, full_residual);
  const Eigen::Matrix<double, 2, 6, Eigen::RowMajor> J(twist_jacobian.data());
  EXPECT_LT((J - full[2]).norm(), 1e-15);
}

TYPED_TEST(ChainReprojectionErrorTest, PointBehindTheCameraFailsWhenAsked) {
  using Model = TypeParam;
  ChainCase c = MakeCase<Model>(2, 1, false, 9);
  std::vector<double*> jacobians(1 + c.keyframe_blocks.size(), nullptr);
  std::vector<double> landmark_jacobian(6);
  jacobians[0] = landmark_jacobian.data();
  Eigen::Vector2d residual;
  for (bool reject : {false, true}) {
    c.layout.reject_behind_camera = reject;
    for (const auto& cost : {Analytic<Model>(c), Automatic<Model>(c)}) {
      EXPECT_TRUE(cost->Evaluate(c.Blocks().data(), residual.data(), nullptr));
      EXPECT_TRUE(cost->Evaluate(c.Blocks().data(), residual.data(), jacobians.data()));
    }
  }
  // The same landmark mirrored through the observer's centre: behind it.
  ChainCase behind = c;
  Rigid3d total = Rigid3d::Identity();
  for (size_t m = 0; m < c.keyframe_blocks.size(); ++m) {
    const Rigid3d link = ExpSE3(c.keyframe_blocks[m].data());
    total = total * (c.layout.inverse[m] ? link.Inverse() : link);
  }
  behind.landmark = total.Inverse() * (-(total * c.landmark));
  for (bool reject : {false, true}) {
    behind.layout.reject_behind_camera = reject;
    for (const auto& cost : {Analytic<Model>(behind), Automatic<Model>(behind)}) {
      EXPECT_EQ(cost->Evaluate(behind.Blocks().data(), residual.data(), nullptr), !reject);
      EXPECT_EQ(cost->Evaluate(behind.Blocks().data(), residual.data(), jacobians.data()), !reject);
    }
  }
}

}  // namespace
}  // namespace rba
