#include "rba/sim3_ransac.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <random>

namespace rba {
namespace {

// The correspondences within `threshold` under `similarity`, and their residuals' RMS.
std::vector<int> Inliers(const std::vector<Eigen::Vector3d>& source,
                         const std::vector<Eigen::Vector3d>& target, const Similarity3& similarity,
                         double threshold, double* rms) {
  std::vector<int> inliers;
  double sum = 0.0;
  for (size_t i = 0; i < source.size(); ++i) {
    const double squared = (target[i] - similarity * source[i]).squaredNorm();
    if (squared < threshold * threshold) {
      inliers.push_back(static_cast<int>(i));
      sum += squared;
    }
  }
  if (rms != nullptr) *rms = inliers.empty() ? 0.0 : std::sqrt(sum / inliers.size());
  return inliers;
}

bool Fit(const std::vector<Eigen::Vector3d>& source, const std::vector<Eigen::Vector3d>& target,
         const std::vector<int>& subset, Similarity3* similarity) {
  std::vector<Eigen::Vector3d> a, b;
  for (int i : subset) {
    a.push_back(source[i]);
    b.push_back(target[i]);
  }
  std::string ignored;
  return UmeyamaAlignment(a, b, /*with_scale=*/true, similarity, &ignored) &&
         std::isfinite(similarity->scale) && similarity->scale > 0.0;
}

}  // namespace

bool Sim3RansacOptions::Check(std::string* error) const {
  if (iterations < 1) {
    *error = "iterations must be >= 1, got " + std::to_string(iterations);
    return false;
  }
  if (!(inlier_ratio > 0.0) || !std::isfinite(inlier_ratio)) {
    *error = "inlier_ratio must be finite and > 0, got " + std::to_string(inlier_ratio);
    return false;
  }
  if (min_inliers < 3) {
    *error = "min_inliers must be >= 3, got " + std::to_string(min_inliers);
    return false;
  }
  return true;
}

bool EstimateSim3Ransac(const std::vector<Eigen::Vector3d>& source,
                        const std::vector<Eigen::Vector3d>& target,
                        const Sim3RansacOptions& options, Sim3RansacResult* result,
                        std::string* error) {
  if (!options.Check(error)) return false;
  if (source.size() != target.size()) {
    *error = "source and target differ in size (" + std::to_string(source.size()) + " and " +
             std::to_string(target.size()) + ")";
    return false;
  }
  const int n = static_cast<int>(source.size());
  if (n < 3) {
    *error = "need at least 3 correspondences, got " + std::to_string(n);
    return false;
  }
  // The target's size sets the inlier threshold and the smallest sample triangle.
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : target) centroid += p;
  centroid /= n;
  std::vector<double> spread;
  for (const Eigen::Vector3d& p : target) spread.push_back((p - centroid).norm());
  std::nth_element(spread.begin(), spread.begin() + n / 2, spread.end());
  const double size = spread[n / 2];
  const double threshold = options.inlier_ratio * size;

  std::mt19937_64 rng(options.seed);
  std::vector<int> best;
  for (int iteration = 0; iteration < options.iterations; ++iteration) {
    const int i = static_cast<int>(rng() % n);
    const int j = static_cast<int>(rng() % n);
    const int k = static_cast<int>(rng() % n);
    if (i == j || j == k || i == k) continue;
    // A nearly collinear sample fixes no rotation about its line.
    const double area = (target[j] - target[i]).cross(target[k] - target[i]).norm();
    if (area < 1e-2 * size * size) continue;
    Similarity3 hypothesis;
    if (!Fit(source, target, {i, j, k}, &hypothesis)) continue;
    std::vector<int> inliers = Inliers(source, target, hypothesis, threshold, nullptr);
    if (inliers.size() > best.size()) best = std::move(inliers);
  }
  if (static_cast<int>(best.size()) < options.min_inliers) {
    *error = "the best similarity has " + std::to_string(best.size()) + " inliers of " +
             std::to_string(n) + ", need " + std::to_string(options.min_inliers);
    return false;
  }
  // Refit on the consensus until it no longer changes (a few rounds).
  Similarity3 similarity;
  double rms = 0.0;
  for (int round = 0; round < 10; ++round) {
    if (!Fit(source, target, best, &similarity)) break;
    std::vector<int> inliers = Inliers(source, target, similarity, threshold, &rms);
    if (inliers == best) break;
    if (static_cast<int>(inliers.size()) < options.min_inliers) break;
    best = std::move(inliers);
  }
  if (!Fit(source, target, best, &similarity)) {
    *error = "the consensus of " + std::to_string(best.size()) + " points is degenerate";
    return false;
  }
  result->target_from_source = similarity;
  result->inliers = Inliers(source, target, similarity, threshold, &result->rms);
  if (static_cast<int>(result->inliers.size()) < options.min_inliers) {
    *error = "the refitted similarity has " + std::to_string(result->inliers.size()) +
             " inliers of " + std::to_string(n) + ", need " + std::to_string(options.min_inliers);
    return false;
  }
  return true;
}

}  // namespace rba
