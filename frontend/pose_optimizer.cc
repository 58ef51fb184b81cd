#include "frontend/pose_optimizer.h"

#include <glog/logging.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>

namespace rba {

namespace {

// The cost of an observation behind the camera: that of a normalised error of 1000 (always an
// outlier), so that a step cannot lower the cost by pushing points behind the camera.
constexpr double kBehindError = 1e3;
constexpr int kMaxStepHalvings = 8;
// The median of the norm of a 2D standard Gaussian, sqrt(2 ln 2).
constexpr double kMedianOfUnitNorm2d = 1.1774100225154747;

template <typename Model>
bool ProjectWithPoseJacobian(const double* k, const Rigid3d& T, const Eigen::Vector3d& X,
                             double* uv, double* J) {
  const Eigen::Vector3d p = T * X;
  if (!Model::InFront(p)) {
    Model::Project(k, p, uv);
    return false;
  }
  double dp[6];
  Model::ProjectWithJacobians(k, p, uv, J != nullptr ? dp : nullptr, nullptr);
  if (J != nullptr) {
    // d p / d [rho; phi] = [I, -[p]x]; a row (a, b, c) times -[p]x.
    for (int r = 0; r < 2; ++r) {
      const double a = dp[3 * r], b = dp[3 * r + 1], c = dp[3 * r + 2];
      double* row = J + 6 * r;
      row[0] = a, row[1] = b, row[2] = c;
      row[3] = c * p.y() - b * p.z();
      row[4] = a * p.z() - c * p.x();
      row[5] = b * p.x() - a * p.y();
    }
  }
  return true;
}

// One observation linearised at a pose, with the sigma-normalised residual.
struct Linearisation {
  Eigen::Matrix<double, 2, 6, Eigen::RowMajor> J;
  Eigen::Vector2d r;  // (pi(T X) - z) / sigma.
  double e = 0;       // |r|
  bool valid = false;
};

class Robust {
 public:
  explicit Robust(const PoseOptimizerOptions& options) : options_(options) {}
  void SetScale(double scale) { c_ = options_.tukey_c * scale; }
  double Rho(double e) const {
    if (options_.loss == PoseRobustLoss::kHuber) {
      const double k = options_.huber_sigma;
      return e <= k ? 0.5 * e * e : k * (e - 0.5 * k);
    }
    const double c2 = c_ * c_ / 6.0;
    if (e >= c_) return c2;
    const double u = 1.0 - (e / c_) * (e / c_);
    return c2 * (1.0 - u * u * u);
  }
  double Weight(double e) const {
    if (options_.loss == PoseRobustLoss::kHuber) {
      return e <= options_.huber_sigma ? 1.0 : options_.huber_sigma / e;
    }
    if (e >= c_) return 0.0;
    const double u = 1.0 - (e / c_) * (e / c_);
    return u * u;
  }

 private:
  const PoseOptimizerOptions& options_;
  double c_ = 0;
};

template <typename Model>
class Optimizer {
 public:
  Optimizer(const Camera& camera, const std::vector<PoseObservation>& observations,
            const PoseOptimizerOptions& options)
      : k_(camera.params.data()),
        observations_(observations),
        options_(options),
        robust_(options),
        current_(observations.size()),
        candidate_(observations.size()),
        active_(observations.size(), 1) {
    CHECK_EQ(camera.params.size(), size_t{Model::kNumParams});
  }

  void Run(const Rigid3d& initial, PoseResult* result) {
    Rigid3d T = initial;
    Linearise(T, &current_);
    for (int round = 0; round < 2; ++round) {
      if (round == 1) {
        int count = 0;
        for (size_t i = 0; i < current_.size(); ++i) {
          active_[i] = current_[i].valid && current_[i].e <= options_.outlier_threshold;
          count += active_[i];
        }
        if (count < options_.min_inliers) break;
      }
      for (int iteration = 0; iteration < options_.max_iterations; ++iteration) {
        ++result->iterations;
        UpdateScale(current_);
        const double cost = Cost(current_);
        Matrix6d H;
        Vector6d g;
        NormalEquations(current_, &H, &g);
        const Eigen::LDLT<Matrix6d> ldlt(H);
        if (ldlt.info() != Eigen::Success) break;
        Vector6d d = -ldlt.solve(g);
        if (!d.allFinite()) break;
        bool accepted = false;
        for (int halving = 0; halving <= kMaxStepHalvings; ++halving, d *= 0.5) {
          const Rigid3d T_new = ExpSE3(d) * T;
          Linearise(T_new, &candidate_);
          if (Cost(candidate_) <= cost) {
            T = T_new;
            std::swap(current_, candidate_);
            accepted = true;
            break;
          }
        }
        if (!accepted || d.norm() < options_.step_tolerance) break;
      }
    }

    // Final classification, statistics and information at T.
    result->T_camera_reference = T;
    UpdateScale(current_);
    double squared_px = 0;
    result->num_inliers = 0;
    result->information.setZero();
    for (size_t i = 0; i < current_.size(); ++i) {
      const Linearisation& l = current_[i];
      const bool inlier = l.valid && l.e <= options_.outlier_threshold;
      result->inlier[i] = inlier;
      if (!inlier) continue;
      ++result->num_inliers;
      const double sigma = observations_[i].sigma;
      squared_px += l.e * l.e * sigma * sigma;
      result->information.noalias() += robust_.Weight(l.e) * (l.J.transpose() * l.J);
    }
    if (result->num_inliers > 0) result->rms_px = std::sqrt(squared_px / result->num_inliers);
    result->success =
        result->num_inliers >= options_.min_inliers && T.R.allFinite() && T.t.allFinite();
  }

 private:
  void Linearise(const Rigid3d& T, std::vector<Linearisation>* out) const {
    for (size_t i = 0; i < observations_.size(); ++i) {
      Linearisation& l = (*out)[i];
      const PoseObservation& o = observations_[i];
      double uv[2];
      l.valid = ProjectWithPoseJacobian<Model>(k_, T, o.point, uv, l.J.data());
      if (!l.valid) continue;
      const double inv_sigma = 1.0 / o.sigma;
      l.r = Eigen::Vector2d(uv[0] - o.pixel.x(), uv[1] - o.pixel.y()) * inv_sigma;
      l.J *= inv_sigma;
      l.e = l.r.norm();
    }
  }

  // Tukey's scale from the median error of the active observations; Huber has none.
  void UpdateScale(const std::vector<Linearisation>& lin) {
    if (options_.loss != PoseRobustLoss::kTukey) return;
    errors_.clear();
    for (size_t i = 0; i < lin.size(); ++i) {
      if (active_[i] && lin[i].valid) errors_.push_back(lin[i].e);
    }
    double scale = 1.0;
    if (!errors_.empty()) {
      auto middle = errors_.begin() + errors_.size() / 2;
      std::nth_element(errors_.begin(), middle, errors_.end());
      scale = std::max(1.0, *middle / kMedianOfUnitNorm2d);
    }
    robust_.SetScale(scale);
  }

  double Cost(const std::vector<Linearisation>& lin) const {
    double cost = 0;
    for (size_t i = 0; i < lin.size(); ++i) {
      if (active_[i]) cost += robust_.Rho(lin[i].valid ? lin[i].e : kBehindError);
    }
    return cost;
  }

  void NormalEquations(const std::vector<Linearisation>& lin, Matrix6d* H, Vector6d* g) const {
    H->setZero();
    g->setZero();
    for (size_t i = 0; i < lin.size(); ++i) {
      const Linearisation& l = lin[i];
      if (!active_[i] || !l.valid) continue;
      const double w = robust_.Weight(l.e);
      if (w == 0.0) continue;
      // The upper triangle of w J^T J and w J^T r, over the two rows of J.
      for (int r = 0; r < 2; ++r) {
        const double* a = l.J.data() + 6 * r;
        for (int i = 0; i < 6; ++i) {
          const double wa = w * a[i];
          for (int j = i; j < 6; ++j) (*H)(i, j) += wa * a[j];
          (*g)(i) += wa * l.r(r);
        }
      }
    }
    for (int i = 0; i < 6; ++i) {
      for (int j = 0; j < i; ++j) (*H)(i, j) = (*H)(j, i);
    }
  }

  const double* k_;
  const std::vector<PoseObservation>& observations_;
  const PoseOptimizerOptions& options_;
  Robust robust_;
  std::vector<Linearisation> current_;
  std::vector<Linearisation> candidate_;
  std::vector<char> active_;
  std::vector<double> errors_;
};

}  // namespace

bool PoseOptimizerOptions::Check(std::string* error) const {
  if (max_iterations < 1) {
    *error = "max_iterations must be >= 1, got " + std::to_string(max_iterations);
  } else if (!(huber_sigma > 0) || !(tukey_c > 0)) {
    *error = "huber_sigma and tukey_c must be positive";
  } else if (!(outlier_threshold > 0)) {
    *error = "outlier_threshold must be positive, got " + std::to_string(outlier_threshold);
  } else if (!(step_tolerance >= 0)) {
    *error = "step_tolerance must be >= 0";
  } else if (min_inliers < 3) {
    *error = "min_inliers must be >= 3 (a pose has 6 degrees of freedom), got " +
             std::to_string(min_inliers);
  } else {
    return true;
  }
  return false;
}

bool PoseJacobian(const Camera& camera, const Rigid3d& T_camera_reference,
                  const Eigen::Vector3d& point_reference, double* J_2x6, Eigen::Vector2d* pixel) {
  double uv[2];
  bool in_front = false;
  switch (camera.model) {
    case CameraModel::kPinholeRadTan:
      CHECK_EQ(camera.params.size(), size_t{PinholeRadTanModel::kNumParams});
      in_front = ProjectWithPoseJacobian<PinholeRadTanModel>(
          camera.params.data(), T_camera_reference, point_reference, uv, J_2x6);
      break;
    case CameraModel::kBal:
      CHECK_EQ(camera.params.size(), size_t{BalModel::kNumParams});
      in_front = ProjectWithPoseJacobian<BalModel>(camera.params.data(), T_camera_reference,
                                                   point_reference, uv, J_2x6);
      break;
  }
  if (pixel != nullptr) *pixel = Eigen::Vector2d(uv[0], uv[1]);
  return in_front;
}

PoseResult OptimizePose(const Camera& camera, const std::vector<PoseObservation>& observations,
                        const Rigid3d& initial_T_camera_reference,
                        const PoseOptimizerOptions& options) {
  std::string error;
  CHECK(options.Check(&error)) << error;
  PoseResult result;
  result.T_camera_reference = initial_T_camera_reference;
  result.inlier.assign(observations.size(), false);
  if (static_cast<int>(observations.size()) < options.min_inliers) return result;
  for (const PoseObservation& o : observations) CHECK_GT(o.sigma, 0.0);
  switch (camera.model) {
    case CameraModel::kPinholeRadTan:
      Optimizer<PinholeRadTanModel>(camera, observations, options)
          .Run(initial_T_camera_reference, &result);
      break;
    case CameraModel::kBal:
      Optimizer<BalModel>(camera, observations, options).Run(initial_T_camera_reference, &result);
      break;
  }
  return result;
}

}  // namespace rba
