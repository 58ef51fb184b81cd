// Micro-benchmark of one Evaluate() of the chain reprojection residual: the analytic
// ChainReprojectionCost against the automatic ChainReprojectionFunctor (through
// ceres::DynamicAutoDiffCostFunction), per chain length, camera model and evaluation kind.
//
// Benchmarks are named <model>/<implementation>/<evaluation>/links:<n>:
//  - model: Pinhole (PinholeRadTan, constant intrinsics held by the cost, 6-value keyframe
//    blocks); Bal (optimised intrinsics in the tail of the observer's 9-value keyframe block,
//    the observer climbing to the local root: intrinsics in link 0); BalRootObserver (Bal with
//    the observer at the local root: every link descends and the observer's block is appended
//    after the links, only its intrinsics entering the residual).
//  - implementation: Analytic | Automatic.
//  - evaluation: Jacobians (residual and every Jacobian) | Residual (jacobians == nullptr).
//  - n: number of links in the chain. A chain of n links climbs ceil(n / 2) links from the
//    observer and descends the other floor(n / 2) to the landmark's reference keyframe (except
//    BalRootObserver, which only descends). n = 1 is the global-frame residual.
//
// The inputs are deterministic (fixed seed, one draw per chain shape): twists with translation
// N(0, 0.3^2) m and rotation N(0, 0.15^2) rad per axis, a landmark 2-8 m in front of the
// observer within a +-26 degree field of view, carried back through the chain into its
// reference frame, and a measured pixel a few pixels off the projection. Before timing, each
// benchmark checks that both implementations give the same residual and Jacobians.
//
//   chain_cost_benchmark [--benchmark_filter=Pinhole] [--benchmark_repetitions=3]
#include <benchmark/benchmark.h>
#include <ceres/cost_function.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "rba/camera.h"
#include "rba/chain_reprojection_error.h"
#include "rba/se3.h"

namespace rba {
namespace {

enum class Shape {
  kClimbThenDescend,  // Observer climbs ceil(n/2) links, then the chain descends.
  kObserverIsRoot,    // Every link descends from the observer.
};

// One residual's inputs in the block layout of ChainLayout, with room for every Jacobian.
struct ChainCase {
  ChainLayout layout;
  std::vector<double> constant_intrinsics;
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
  double sigma = 1.0;
  std::vector<std::vector<double>> blocks;  // Landmark, then the keyframe blocks.
  std::vector<std::vector<double>> jacobian_storage;
  std::vector<const double*> parameters;
  std::vector<double*> jacobians;
};

template <typename Model>
struct ModelTraits;

template <>
struct ModelTraits<PinholeRadTanModel> {
  static constexpr bool kOptimizeIntrinsics = false;
  static constexpr double kForward = 1.0;  // The camera looks down +z.
  static std::vector<double> Intrinsics() {
    return {500.0, 500.0, 320.0, 240.0, -0.1, 0.01, 0.0005, -0.0003, 0.0};
  }
};

template <>
struct ModelTraits<BalModel> {
  static constexpr bool kOptimizeIntrinsics = true;
  static constexpr double kForward = -1.0;  // The camera looks down -z.
  static std::vector<double> Intrinsics() { return {500.0, -0.05, 0.002}; }
};

template <typename Model>
ChainCase MakeCase(int num_links, Shape shape) {
  using Traits = ModelTraits<Model>;
  // One stream per chain shape, so that every benchmark of a shape sees the same numbers.
  std::mt19937_64 rng(0x5eed0000u + 16u * static_cast<unsigned>(num_links) +
                      static_cast<unsigned>(shape));
  std::normal_distribution<double> translation(0.0, 0.3);
  std::normal_distribution<double> rotation(0.0, 0.15);
  std::uniform_real_distribution<double> depth(2.0, 8.0);
  std::uniform_real_distribution<double> lateral(-0.5, 0.5);
  std::normal_distribution<double> pixel_offset(0.0, 2.0);

  ChainCase c;
  const int num_up = shape == Shape::kObserverIsRoot ? 0 : num_links - num_links / 2;
  for (int m = 0; m < num_links; ++m) c.layout.inverse.push_back(m < num_up);
  const std::vector<double> intrinsics = Traits::Intrinsics();
  if (Traits::kOptimizeIntrinsics) {
    c.layout.block_size = 6 + Model::kNumParams;
    c.layout.intrinsics_block = num_up > 0 ? 0 : num_links;
  } else {
    c.layout.block_size = 6;
    c.layout.intrinsics_block = -1;
    c.constant_intrinsics = intrinsics;
  }

  // Keyframe blocks: a twist, then (optimised intrinsics) that keyframe's camera.
  const int num_blocks = c.layout.num_keyframe_blocks();
  std::vector<std::vector<double>> keyframe_blocks(num_blocks);
  for (std::vector<double>& block : keyframe_blocks) {
    block.assign(c.layout.block_size, 0.0);
    for (int i = 0; i < 3; ++i) block[i] = translation(rng);
    for (int i = 3; i < 6; ++i) block[i] = rotation(rng);
    if (Traits::kOptimizeIntrinsics) std::copy(intrinsics.begin(), intrinsics.end(), &block[6]);
  }

  // The landmark in the observer's frame, then back through the chain:
  // X_k = L_{n-1}^-1 * ... * L_0^-1 * p_j.
  const double z = depth(rng);
  const Eigen::Vector3d p_observer(lateral(rng) * z, lateral(rng) * z, Traits::kForward * z);
  Eigen::Vector3d x = p_observer;
  for (int m = 0; m < num_links; ++m) {
    const Rigid3d link = ExpSE3(keyframe_blocks[m].data());
    x = c.layout.inverse[m] ? link * x : link.Inverse() * x;
  }
  double uv[2];
  const double* k = Traits::kOptimizeIntrinsics ? &keyframe_blocks[c.layout.intrinsics_block][6]
                                                : intrinsics.data();
  Model::Project(k, p_observer, uv);
  c.pixel = Eigen::Vector2d(uv[0] + pixel_offset(rng), uv[1] + pixel_offset(rng));
  c.sigma = 1.5;

  c.blocks.push_back({x(0), x(1), x(2)});
  for (std::vector<double>& block : keyframe_blocks) c.blocks.push_back(std::move(block));
  for (const std::vector<double>& block : c.blocks) {
    c.parameters.push_back(block.data());
    c.jacobian_storage.emplace_back(2 * block.size(), 0.0);
  }
  for (std::vector<double>& storage : c.jacobian_storage) c.jacobians.push_back(storage.data());
  return c;
}

template <typename Model>
std::unique_ptr<ceres::CostFunction> MakeCost(const ChainCase& c, bool analytic) {
  if (analytic) {
    return std::unique_ptr<ceres::CostFunction>(
        ChainReprojectionCost<Model>::Create(c.pixel, c.sigma, c.layout, c.constant_intrinsics));
  }
  return std::unique_ptr<ceres::CostFunction>(
      ChainReprojectionFunctor<Model>::Create(c.pixel, c.sigma, c.layout, c.constant_intrinsics));
}

// Largest difference between the two implementations' residuals and Jacobians, relative to
// the largest magnitude; +inf if an evaluation fails. Overwrites c's Jacobian storage.
template <typename Model>
double MaxRelativeDifference(ChainCase& c) {
  std::vector<std::vector<double>> results;
  for (bool analytic : {true, false}) {
    const std::unique_ptr<ceres::CostFunction> cost = MakeCost<Model>(c, analytic);
    std::vector<double> values(2);
    if (!cost->Evaluate(c.parameters.data(), values.data(), c.jacobians.data())) return INFINITY;
    for (const std::vector<double>& storage : c.jacobian_storage) {
      values.insert(values.end(), storage.begin(), storage.end());
    }
    results.push_back(std::move(values));
  }
  double scale = 1e-12;
  double difference = 0.0;
  for (size_t i = 0; i < results[0].size(); ++i) {
    scale = std::max(scale, std::abs(results[1][i]));
    difference = std::max(difference, std::abs(results[0][i] - results[1][i]));
  }
  return difference / scale;
}

template <typename Model>
void BM_ChainEvaluate(benchmark::State& state, Shape shape, bool analytic, bool with_jacobians) {
  ChainCase c = MakeCase<Model>(static_cast<int>(state.range(0)), shape);
  const double difference = MaxRelativeDifference<Model>(c);
  if (!(difference < 1e-9)) {
    state.SkipWithError(("analytic and automatic differ: " + std::to_string(difference)).c_str());
    return;
  }
  const std::unique_ptr<ceres::CostFunction> cost = MakeCost<Model>(c, analytic);
  double residuals[2];
  double** jacobians = with_jacobians ? c.jacobians.data() : nullptr;
  const double* const* parameters = c.parameters.data();
  for (auto _ : state) {
    benchmark::DoNotOptimize(cost->Evaluate(parameters, residuals, jacobians));
    benchmark::DoNotOptimize(residuals);
    benchmark::ClobberMemory();
  }
}

template <typename Model>
void RegisterFamily(const std::string& model_name, Shape shape, int min_links) {
  for (bool with_jacobians : {true, false}) {
    for (bool analytic : {true, false}) {
      const std::string name = model_name + (analytic ? "/Analytic" : "/Automatic") +
                               (with_jacobians ? "/Jacobians" : "/Residual");
      benchmark::internal::Benchmark* b =
          benchmark::RegisterBenchmark(name.c_str(), [=](benchmark::State& state) {
            BM_ChainEvaluate<Model>(state, shape, analytic, with_jacobians);
          });
      b->ArgName("links")->DenseRange(min_links, 6)->Arg(10);
    }
  }
}

}  // namespace
}  // namespace rba

int main(int argc, char** argv) {
  using rba::Shape;
  rba::RegisterFamily<rba::PinholeRadTanModel>("Pinhole", Shape::kClimbThenDescend, 0);
  rba::RegisterFamily<rba::BalModel>("Bal", Shape::kClimbThenDescend, 0);
  rba::RegisterFamily<rba::BalModel>("BalRootObserver", Shape::kObserverIsRoot, 1);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
