// The reprojection error of a landmark through a chain of parent-child transforms (paper,
// eq. 4): for landmark i stored in keyframe k and measured in keyframe j,
//
//   p_j = L_0 * L_1 * ... * L_{n-1} * X_k,    r = (project(intrinsics, p_j) - z_ij) / sigma_ij,
//
// where the links L_m climb from j to the local root (the lowest common ancestor of j and k;
// L = exp(xi)^-1) and descend from it to k (L = exp(xi)). The local root carries no parameters.
// Residual in units of sigma (pixels / sigma).
//
// Parameter blocks: the landmark (3, in k's coordinates), then one keyframe block per link in
// chain order. A keyframe block is the keyframe's twist [rho; phi] (6), followed, when the
// intrinsics are optimised, by the keyframe camera's intrinsics (Model::kNumParams, padded to
// the layout's block size). With optimised intrinsics the observer's block must be present:
// it is link 0 when the observer climbs to the local root; when the observer is the local root
// it is appended after the links and only its intrinsics enter this residual. Constant
// intrinsics are held by value in the cost instead. One block kind per keyframe keeps a single
// camera block size in the problem, which lets Ceres use its specialised Schur eliminators.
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

#include <ceres/cost_function.h>
#include <ceres/dynamic_autodiff_cost_function.h>
#include <glog/logging.h>

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <iterator>
#include <memory>
#include <vector>

#include "rba/pose_cache.h"
#include "rba/se3.h"

namespace rba {

// Which parameter blocks a residual has and where its intrinsics are.
struct ChainLayout {
  std::vector<bool> inverse;  // Per link: an inverse (climbing) link.
  int block_size = 6;         // Size of every keyframe block.
  // Keyframe block (0-based, after the landmark) whose tail holds the observer's intrinsics,
  // or -1 when the intrinsics are constant and held by the cost.
  int intrinsics_block = -1;
  // Report a point behind the observing camera as a failed evaluation, so that Ceres rejects
  // the step that put it there (a point far along its ray can otherwise jump through infinity
  // to a large negative depth in one Gauss-Newton step, where it projects almost as well).
  bool reject_behind_camera = false;

  int num_links() const { return static_cast<int>(inverse.size()); }
  int num_keyframe_blocks() const { return std::max(num_links(), intrinsics_block + 1); }
};

namespace internal {

template <typename Model>
void CheckLayout(const ChainLayout& layout, const std::vector<double>& constant_intrinsics) {
  if (layout.intrinsics_block < 0) {
    CHECK_EQ(layout.block_size, 6);
    CHECK_EQ(constant_intrinsics.size(), size_t{Model::kNumParams});
  } else {
    CHECK_GE(layout.block_size, 6 + Model::kNumParams);
    // The observer is link 0 (climbing) or an extra block after the links.
    CHECK(layout.intrinsics_block == layout.num_links() ||
          (layout.intrinsics_block == 0 && layout.num_links() > 0 && layout.inverse[0]));
  }
}

// A cost's per-link values, fixed at construction: inline for chains of up to N links (an
// adjustment makes a cost per residual, tens of thousands of them: no heap allocation each),
// on the heap beyond.
template <typename T, int N>
class LinkArray {
 public:
  template <typename Iterator>
  void Assign(Iterator begin, Iterator end) {
    size_ = static_cast<int>(std::distance(begin, end));
    if (size_ > N) {
      heap_.assign(begin, end);
    } else {
      std::copy(begin, end, inline_.begin());
    }
  }
  T operator[](int i) const { return size_ > N ? heap_[i] : inline_[i]; }
  int size() const { return size_; }
  bool empty() const { return size_ == 0; }

 private:
  std::array<T, N> inline_{};
  std::vector<T> heap_;
  int size_ = 0;
};

}  // namespace internal

template <typename Model>
class ChainReprojectionFunctor {
 public:
  ChainReprojectionFunctor(const Eigen::Vector2d& pixel, double sigma, ChainLayout layout,
                           std::vector<double> constant_intrinsics)
      : pixel_(pixel),
        inv_sigma_(1.0 / sigma),
        layout_(std::move(layout)),
        constant_intrinsics_(std::move(constant_intrinsics)) {
    internal::CheckLayout<Model>(layout_, constant_intrinsics_);
  }

  template <typename T>
  bool operator()(T const* const* parameters, T* residuals) const {
    Vector3<T> p(parameters[0][0], parameters[0][1], parameters[0][2]);
    for (int m = layout_.num_links() - 1; m >= 0; --m) {
      const Rigid3<T> link = ExpSE3(parameters[1 + m]);
      p = layout_.inverse[m] ? Vector3<T>(link.R.transpose() * (p - link.t)) : Vector3<T>(link * p);
    }
    T constant[Model::kNumParams];
    const T* intrinsics = constant;
    if (layout_.intrinsics_block >= 0) {
      intrinsics = parameters[1 + layout_.intrinsics_block] + 6;
    } else {
      for (int i = 0; i < Model::kNumParams; ++i) constant[i] = T(constant_intrinsics_[i]);
    }
    if (layout_.reject_behind_camera && !Model::InFront(p)) return false;
    T uv[2];
    Model::Project(intrinsics, p, uv);
    residuals[0] = (uv[0] - pixel_(0)) * inv_sigma_;
    residuals[1] = (uv[1] - pixel_(1)) * inv_sigma_;
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector2d& pixel, double sigma,
                                     const ChainLayout& layout,
                                     const std::vector<double>& constant_intrinsics) {
    auto* cost = new ceres::DynamicAutoDiffCostFunction<ChainReprojectionFunctor, 8>(
        new ChainReprojectionFunctor(pixel, sigma, layout, constant_intrinsics));
    cost->AddParameterBlock(3);
    for (int b = 0; b < layout.num_keyframe_blocks(); ++b)
      cost->AddParameterBlock(layout.block_size);
    cost->SetNumResiduals(2);
    return cost;
  }

 private:
  Eigen::Vector2d pixel_;
  double inv_sigma_;
  ChainLayout layout_;
  std::vector<double> constant_intrinsics_;
};

template <typename Model>
class ChainReprojectionCost final : public ceres::CostFunction {
 public:
  ChainReprojectionCost(const Eigen::Vector2d& pixel, double sigma, const ChainLayout& layout,
                        const std::vector<double>& constant_intrinsics)
      : pixel_(pixel),
        inv_sigma_(1.0 / sigma),
        num_links_(layout.num_links()),
        block_size_(layout.block_size),
        intrinsics_block_(layout.intrinsics_block),
        reject_behind_camera_(layout.reject_behind_camera) {
    internal::CheckLayout<Model>(layout, constant_intrinsics);
    inverse_.Assign(layout.inverse.begin(), layout.inverse.end());
    if (intrinsics_block_ < 0) {
      std::copy(constant_intrinsics.begin(), constant_intrinsics.end(),
                constant_intrinsics_.begin());
    }
    set_num_residuals(2);
    std::vector<int32_t>* sizes = mutable_parameter_block_sizes();
    sizes->reserve(1 + num_keyframe_blocks());
    sizes->push_back(3);
    sizes->insert(sizes->end(), num_keyframe_blocks(), block_size_);
  }

  static ceres::CostFunction* Create(const Eigen::Vector2d& pixel, double sigma,
                                     const ChainLayout& layout,
                                     const std::vector<double>& constant_intrinsics) {
    return new ChainReprojectionCost(pixel, sigma, layout, constant_intrinsics);
  }

  // Read each link's exp(xi), inverse and left Jacobian from a PoseCache (one entry per link,
  // for the link's parameter block) instead of computing them per residual. The problem must
  // have the cache as its evaluation callback.
  void UsePoseCache(const std::vector<const PoseCache::Entry*>& links) {
    CHECK_EQ(static_cast<int>(links.size()), num_links_);
    cached_.Assign(links.begin(), links.end());
  }

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;

 private:
  // Chains of up to this many links are evaluated without heap allocation.
  static constexpr int kInlineLinks = 8;

  int num_keyframe_blocks() const { return std::max(num_links_, intrinsics_block_ + 1); }

  // The ChainLayout, held without allocation.
  Eigen::Vector2d pixel_;
  double inv_sigma_;
  int num_links_;
  int block_size_;
  int intrinsics_block_;
  bool reject_behind_camera_;
  internal::LinkArray<bool, kInlineLinks> inverse_;
  internal::LinkArray<const PoseCache::Entry*, kInlineLinks> cached_;  // Empty: from parameters.
  std::array<double, Model::kNumParams> constant_intrinsics_{};  // Unused with intrinsics_block_.
};

template <typename Model>
bool ChainReprojectionCost<Model>::Evaluate(double const* const* parameters, double* residuals,
                                            double** jacobians) const {
  using RowMajor23 = Eigen::Matrix<double, 2, 3, Eigen::RowMajor>;
  const int n = num_links_;
  const int stride = block_size_;

  const int ib = intrinsics_block_;
  const double* intrinsics = ib >= 0 ? parameters[1 + ib] + 6 : constant_intrinsics_.data();
  if (jacobians == nullptr) {
    // Residual only (every trial step): carry the point through the chain, store nothing.
    Eigen::Vector3d p(parameters[0][0], parameters[0][1], parameters[0][2]);
    for (int m = n - 1; m >= 0; --m) {
      if (!cached_.empty()) {
        const Rigid3d& A = inverse_[m] ? cached_[m]->T_inverse : cached_[m]->T;
        p = A.R * p + A.t;
        continue;
      }
      const Rigid3d link = ExpSE3(parameters[1 + m]);
      p = inverse_[m] ? Eigen::Vector3d(link.R.transpose() * (p - link.t))
                      : Eigen::Vector3d(link.R * p + link.t);
    }
    if (reject_behind_camera_ && !Model::InFront(p)) return false;
    double uv[2];
    Model::Project(intrinsics, p, uv);
    residuals[0] = (uv[0] - pixel_(0)) * inv_sigma_;
    residuals[1] = (uv[1] - pixel_(1)) * inv_sigma_;
    return true;
  }

  // The rotation R_m of each applied link A_m (exp(xi) or its inverse) and the point q_m it
  // receives: q_n = X_k, q_m = A_m * q_{m+1}, p_j = q_0. Fixed-size Eigen arrays are left
  // uninitialised; chains longer than kInlineLinks use the heap.
  Eigen::Matrix3d inline_rotations[kInlineLinks];
  Eigen::Vector3d inline_points[kInlineLinks + 1];
  std::vector<Eigen::Matrix3d> heap_rotations;
  std::vector<Eigen::Vector3d> heap_points;
  Eigen::Matrix3d* rotation = inline_rotations;
  Eigen::Vector3d* q = inline_points;
  if (n > kInlineLinks) {
    heap_rotations.resize(n);
    heap_points.resize(n + 1);
    rotation = heap_rotations.data();
    q = heap_points.data();
  }
  q[n] = Eigen::Vector3d(parameters[0][0], parameters[0][1], parameters[0][2]);
  for (int m = n - 1; m >= 0; --m) {
    if (!cached_.empty()) {
      const Rigid3d& A = inverse_[m] ? cached_[m]->T_inverse : cached_[m]->T;
      rotation[m] = A.R;
      q[m] = A.R * q[m + 1] + A.t;
      continue;
    }
    const Rigid3d link = ExpSE3(parameters[1 + m]);
    if (inverse_[m]) {
      rotation[m] = link.R.transpose();
      q[m] = rotation[m] * (q[m + 1] - link.t);
    } else {
      rotation[m] = link.R;
      q[m] = link.R * q[m + 1] + link.t;
    }
  }

  if (reject_behind_camera_ && !Model::InFront(q[0])) return false;
  double* d_intrinsics_out = ib >= 0 ? jacobians[1 + ib] : nullptr;
  double uv[2];
  RowMajor23 d_uv_d_p;
  double d_uv_d_intrinsics[2 * Model::kNumParams];
  Model::ProjectWithJacobians(intrinsics, q[0], uv, d_uv_d_p.data(),
                              d_intrinsics_out != nullptr ? d_uv_d_intrinsics : nullptr);
  residuals[0] = (uv[0] - pixel_(0)) * inv_sigma_;
  residuals[1] = (uv[1] - pixel_(1)) * inv_sigma_;

  // Keyframe blocks: twist columns from the chain, intrinsics columns for the observer's block,
  // zero elsewhere.
  for (int b = 0; b < num_keyframe_blocks(); ++b) {
    if (jacobians[1 + b] != nullptr && stride > 6) {
      for (int r = 0; r < 2; ++r) std::fill_n(jacobians[1 + b] + r * stride + 6, stride - 6, 0.0);
    }
  }
  if (n < num_keyframe_blocks() && jacobians[1 + n] != nullptr) {
    for (int r = 0; r < 2; ++r) std::fill_n(jacobians[1 + n] + r * stride, 6, 0.0);
  }
  if (d_intrinsics_out != nullptr) {
    for (int r = 0; r < 2; ++r) {
      for (int c = 0; c < Model::kNumParams; ++c) {
        d_intrinsics_out[r * stride + 6 + c] =
            d_uv_d_intrinsics[r * Model::kNumParams + c] * inv_sigma_;
      }
    }
  }

  // M = d r / d q_m, carried down the chain: M_0 = d r / d p_j, M_{m+1} = M_m * R(A_m).
  RowMajor23 M = d_uv_d_p * inv_sigma_;
  for (int m = 0; m < n; ++m) {
    const RowMajor23 M_next = M * rotation[m];
    double* J = jacobians[1 + m];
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
      Matrix6d computed;
      if (cached_.empty())
        computed = LeftJacobianSE3(Vector6d(Eigen::Map<const Vector6d>(parameters[1 + m])));
      const Matrix6d& Jl = cached_.empty() ? computed : cached_[m]->left_jacobian;
      Eigen::Map<Eigen::Matrix<double, 2, 6, Eigen::RowMajor>, 0, Eigen::OuterStride<>> d_xi(
          J, Eigen::OuterStride<>(stride));
      d_xi.leftCols<3>() = d_rho * Jl.topLeftCorner<3, 3>();
      d_xi.rightCols<3>() =
          d_rho * Jl.topRightCorner<3, 3>() + d_phi * Jl.bottomRightCorner<3, 3>();
    }
    M = M_next;
  }
  if (jacobians[0] != nullptr) {
    Eigen::Map<RowMajor23> d_landmark(jacobians[0]);
    d_landmark = M;
  }
  return true;
}

}  // namespace rba

#endif  // RBA_CHAIN_REPROJECTION_ERROR_H_
