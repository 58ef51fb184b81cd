// The reprojection error of a landmark through a chain of parent-child transforms (paper,
// eq. 4): for landmark i stored in keyframe k and measured in keyframe j,
//
//   p_j = L_0 * L_1 * ... * L_{n-1} * X_k,    r = (project(intrinsics, p_j) - z_ij) / sigma_ij,
//
// where the links L_m climb from j to the local root (the lowest common ancestor of j and k;
// L = exp(xi)^-1) and descend from it to k (L = exp(xi)). The local root carries no parameters.
// Residual in units of sigma (pixels / sigma).
//
// Parameter blocks, in order: the observing camera's intrinsics (Model::kNumParams values,
// optionally padded with unused entries to intrinsics_block_size, so that an optimised
// intrinsics block can be as large as a twist and Ceres sees one camera block size), the
// landmark (3, in k's coordinates), then one twist [rho; phi] (6) per link, in chain order.
// A global-frame problem is the same residual with a single inverse link (the star tree).
//
// Two implementations of the same residual:
//  - ChainReprojectionFunctor: templated, for automatic differentiation (any chain length,
//    through ceres::DynamicAutoDiffCostFunction). The reference for the analytic one.
//  - ChainReprojectionCost: hand-derived Jacobians in the paper's generator form (eqs. 5-10):
//    the derivative with respect to a link's twist is the chain with an SE(3) generator inserted
//    at that link, times the left Jacobian of SE(3) that maps a twist increment to a left
//    perturbation.
#ifndef RBA_CHAIN_REPROJECTION_ERROR_H_
#define RBA_CHAIN_REPROJECTION_ERROR_H_

#include <memory>
#include <vector>

#include <ceres/cost_function.h>
#include <ceres/dynamic_autodiff_cost_function.h>
#include <Eigen/Core>
#include <glog/logging.h>

#include "rba/se3.h"

namespace rba {

template <typename Model>
class ChainReprojectionFunctor {
 public:
  // inverse[m] says whether link m is an inverse (climbing) link.
  ChainReprojectionFunctor(const Eigen::Vector2d& pixel, double sigma, std::vector<bool> inverse)
      : pixel_(pixel), inv_sigma_(1.0 / sigma), inverse_(std::move(inverse)) {}

  template <typename T>
  bool operator()(T const* const* parameters, T* residuals) const {
    Vector3<T> p(parameters[1][0], parameters[1][1], parameters[1][2]);
    for (int m = static_cast<int>(inverse_.size()) - 1; m >= 0; --m) {
      const Rigid3<T> link = ExpSE3(parameters[2 + m]);
      p = inverse_[m] ? Vector3<T>(link.R.transpose() * (p - link.t)) : Vector3<T>(link * p);
    }
    T uv[2];
    Model::Project(parameters[0], p, uv);
    residuals[0] = (uv[0] - pixel_(0)) * inv_sigma_;
    residuals[1] = (uv[1] - pixel_(1)) * inv_sigma_;
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector2d& pixel, double sigma,
                                     const std::vector<bool>& inverse,
                                     int intrinsics_block_size = Model::kNumParams) {
    auto* cost = new ceres::DynamicAutoDiffCostFunction<ChainReprojectionFunctor, 8>(
        new ChainReprojectionFunctor(pixel, sigma, inverse));
    cost->AddParameterBlock(intrinsics_block_size);
    cost->AddParameterBlock(3);
    for (size_t m = 0; m < inverse.size(); ++m) cost->AddParameterBlock(6);
    cost->SetNumResiduals(2);
    return cost;
  }

 private:
  Eigen::Vector2d pixel_;
  double inv_sigma_;
  std::vector<bool> inverse_;
};

template <typename Model>
class ChainReprojectionCost final : public ceres::CostFunction {
 public:
  ChainReprojectionCost(const Eigen::Vector2d& pixel, double sigma, std::vector<bool> inverse,
                        int intrinsics_block_size = Model::kNumParams)
      : pixel_(pixel),
        inv_sigma_(1.0 / sigma),
        inverse_(std::move(inverse)),
        intrinsics_block_size_(intrinsics_block_size) {
    CHECK_GE(intrinsics_block_size, Model::kNumParams);
    set_num_residuals(2);
    std::vector<int32_t>* sizes = mutable_parameter_block_sizes();
    sizes->push_back(intrinsics_block_size);
    sizes->push_back(3);
    sizes->insert(sizes->end(), inverse_.size(), 6);
  }

  static ceres::CostFunction* Create(const Eigen::Vector2d& pixel, double sigma,
                                     const std::vector<bool>& inverse,
                                     int intrinsics_block_size = Model::kNumParams) {
    return new ChainReprojectionCost(pixel, sigma, inverse, intrinsics_block_size);
  }

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;

 private:
  // Chains of up to this many links are evaluated without heap allocation.
  static constexpr int kInlineLinks = 8;

  Eigen::Vector2d pixel_;
  double inv_sigma_;
  std::vector<bool> inverse_;
  int intrinsics_block_size_;
};

template <typename Model>
bool ChainReprojectionCost<Model>::Evaluate(double const* const* parameters, double* residuals,
                                            double** jacobians) const {
  using RowMajor23 = Eigen::Matrix<double, 2, 3, Eigen::RowMajor>;
  const int n = static_cast<int>(inverse_.size());

  // The applied transform A_m of each link (exp(xi) or its inverse) and the point q_m it
  // receives: q_n = X_k, q_m = A_m * q_{m+1}, p_j = q_0.
  Rigid3d inline_links[kInlineLinks];
  Eigen::Vector3d inline_points[kInlineLinks + 1];
  std::vector<Rigid3d> heap_links;
  std::vector<Eigen::Vector3d> heap_points;
  Rigid3d* applied = inline_links;
  Eigen::Vector3d* q = inline_points;
  if (n > kInlineLinks) {
    heap_links.resize(n);
    heap_points.resize(n + 1);
    applied = heap_links.data();
    q = heap_points.data();
  }
  q[n] = Eigen::Vector3d(parameters[1][0], parameters[1][1], parameters[1][2]);
  for (int m = n - 1; m >= 0; --m) {
    const Rigid3d link = ExpSE3(parameters[2 + m]);
    applied[m] = inverse_[m] ? link.Inverse() : link;
    q[m] = applied[m] * q[m + 1];
  }

  double uv[2];
  RowMajor23 d_uv_d_p;
  double d_uv_d_intrinsics[2 * Model::kNumParams];
  const bool want_jacobians = jacobians != nullptr;
  Model::ProjectWithJacobians(parameters[0], q[0], uv,
                              want_jacobians ? d_uv_d_p.data() : nullptr,
                              want_jacobians && jacobians[0] != nullptr ? d_uv_d_intrinsics
                                                                        : nullptr);
  residuals[0] = (uv[0] - pixel_(0)) * inv_sigma_;
  residuals[1] = (uv[1] - pixel_(1)) * inv_sigma_;
  if (!want_jacobians) return true;

  if (jacobians[0] != nullptr) {
    for (int r = 0; r < 2; ++r) {
      double* row = jacobians[0] + r * intrinsics_block_size_;
      for (int c = 0; c < intrinsics_block_size_; ++c) {
        row[c] = c < Model::kNumParams ? d_uv_d_intrinsics[r * Model::kNumParams + c] * inv_sigma_
                                       : 0.0;
      }
    }
  }
  // M = d r / d q_m, carried down the chain: M_0 = d r / d p_j, M_{m+1} = M_m * R(A_m).
  RowMajor23 M = d_uv_d_p * inv_sigma_;
  for (int m = 0; m < n; ++m) {
    const RowMajor23 M_next = M * applied[m].R;
    double* J = jacobians[2 + m];
    if (J != nullptr) {
      // d r / d(left perturbation delta = [rho; phi]) of this link's exp(xi):
      //   forward: r(.. exp(delta) A q_{m+1}):   [M, -M [q_m]x]
      //   inverse: r(.. A exp(-delta) q_{m+1}):  [-M_next, M_next [q_{m+1}]x]
      RowMajor23 d_rho;
      RowMajor23 d_phi;
      if (inverse_[m]) {
        d_rho = -M_next;
        d_phi = M_next * Hat(q[m + 1]);
      } else {
        d_rho = M;
        d_phi = -M * Hat(q[m]);
      }
      // Chain rule through exp(xi + d) ~= exp(Jl(xi) d) exp(xi), Jl = [Jso3, Q; 0, Jso3].
      const Vector6d xi = Eigen::Map<const Vector6d>(parameters[2 + m]);
      const Matrix6d Jl = LeftJacobianSE3(xi);
      Eigen::Map<Eigen::Matrix<double, 2, 6, Eigen::RowMajor>> d_xi(J);
      d_xi.leftCols<3>() = d_rho * Jl.topLeftCorner<3, 3>();
      d_xi.rightCols<3>() = d_rho * Jl.topRightCorner<3, 3>() + d_phi * Jl.bottomRightCorner<3, 3>();
    }
    M = M_next;
  }
  if (jacobians[1] != nullptr) {
    Eigen::Map<RowMajor23> d_landmark(jacobians[1]);
    d_landmark = M;
  }
  return true;
}

}  // namespace rba

#endif  // RBA_CHAIN_REPROJECTION_ERROR_H_
