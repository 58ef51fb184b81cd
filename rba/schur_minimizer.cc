#include "rba/schur_minimizer.h"

#include <ceres/cost_function.h>
#include <ceres/loss_function.h>
#include <ceres/manifold.h>
#include <glog/logging.h>

#include <Eigen/Cholesky>
#include <Eigen/CholmodSupport>
#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <functional>
#include <limits>
#include <memory>
#include <mutex>
#include <thread>
#include <type_traits>
#include <unordered_map>

#include "rba/huge_page_allocator.h"

namespace rba {
namespace {

using Clock = std::chrono::steady_clock;
using HugeVector = std::vector<double, HugePageAllocator<double>>;

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

std::string Format(const char* format, double a, double b) {
  char text[256];
  std::snprintf(text, sizeof(text), format, a, b);
  return text;
}

// A fixed set of threads for the minimiser's loops, kept for one Minimize: ForEachPart(fn) runs
// fn(part) for every part in [0, size()), part 0 on the calling thread, and returns when all
// have finished.
class Workers {
 public:
  explicit Workers(int num_threads) {
    for (int part = 1; part < num_threads; ++part)
      threads_.emplace_back([this, part] { Run(part); });
  }
  ~Workers() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    start_.notify_all();
    for (std::thread& thread : threads_) thread.join();
  }
  Workers(const Workers&) = delete;
  Workers& operator=(const Workers&) = delete;

  int size() const { return static_cast<int>(threads_.size()) + 1; }

  void ForEachPart(const std::function<void(int)>& fn) {
    if (threads_.empty()) {
      fn(0);
      return;
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      task_ = &fn;
      pending_ = threads_.size();
      ++generation_;
    }
    start_.notify_all();
    fn(0);
    std::unique_lock<std::mutex> lock(mutex_);
    done_.wait(lock, [this] { return pending_ == 0; });
    task_ = nullptr;
  }

 private:
  void Run(int part) {
    uint64_t seen = 0;
    for (;;) {
      const std::function<void(int)>* task = nullptr;
      {
        std::unique_lock<std::mutex> lock(mutex_);
        start_.wait(lock, [&] { return stop_ || generation_ != seen; });
        if (stop_) return;
        seen = generation_;
        task = task_;
      }
      (*task)(part);
      std::lock_guard<std::mutex> lock(mutex_);
      if (--pending_ == 0) done_.notify_one();
    }
  }

  std::vector<std::thread> threads_;
  std::mutex mutex_;
  std::condition_variable start_, done_;
  const std::function<void(int)>* task_ = nullptr;
  size_t pending_ = 0;
  uint64_t generation_ = 0;
  bool stop_ = false;
};

// [0, n) in `parts` contiguous ranges of about equal weight (weight(i) >= 0): bounds[p] to
// bounds[p + 1] is part p's.
template <typename Weight>
std::vector<int> SplitByWeight(int n, int parts, Weight weight) {
  double total = 0.0;
  for (int i = 0; i < n; ++i) total += weight(i);
  std::vector<int> bounds(1, 0);
  double sum = 0.0;
  for (int i = 0; i < n && static_cast<int>(bounds.size()) < parts; ++i) {
    sum += weight(i);
    if (sum >= total * bounds.size() / parts) bounds.push_back(i + 1);
  }
  while (static_cast<int>(bounds.size()) <= parts) bounds.push_back(n);
  bounds.back() = n;
  return bounds;
}

// to += from over the lower triangle (row >= column) of two n x n column-major matrices.
void AddLowerTriangle(const double* from, Eigen::Index n, double* to) {
  for (Eigen::Index j = 0; j < n; ++j) {
    for (Eigen::Index i = j; i < n; ++i) to[i + j * n] += from[i + j * n];
  }
}

// Where the camera-camera blocks of U and S are stored: for DENSE_SCHUR a dimension x dimension
// column-major matrix; for SPARSE_SCHUR one D x D column-major block per nonzero block of the
// lower triangle, block column by block column. Either way block (a, b), a >= b, starts at
// Offset(a, b) and its columns are `stride` apart; only the lower triangle of a diagonal block
// is formed.
template <int D>
struct CameraBlockLayout {
  bool sparse = false;
  Eigen::Index dimension = 0;
  Eigen::Index stride = 0;
  // Sparse: block column b's blocks are [column_begin[b], column_begin[b + 1]), their block rows
  // in block_row, ascending (the diagonal first).
  std::vector<int> column_begin, block_row;
  std::vector<Eigen::Index> diagonal;  // Per camera: the offset of its diagonal block.

  size_t size() const {
    return sparse ? size_t(D) * D * block_row.size() : size_t(dimension) * dimension;
  }
  Eigen::Index Offset(int a, int b) const {
    if (!sparse) return D * a + D * b * dimension;
    const auto first = block_row.begin() + column_begin[b];
    const auto last = block_row.begin() + column_begin[b + 1];
    const auto it = std::lower_bound(first, last, a);
    CHECK(it != last && *it == a) << "block (" << a << ", " << b << ") is not in S's structure";
    return Eigen::Index(D) * D * (it - block_row.begin());
  }
  // to += from, for two matrices of this layout (the lower triangle).
  void Add(const double* from, double* to) const {
    if (!sparse) return AddLowerTriangle(from, dimension, to);
    const size_t n = size();
    for (size_t k = 0; k < n; ++k) to[k] += from[k];
  }
};

// S -= A B^T for D x 3 column-major A and B into the D x D block at S (column stride
// `stride`): the inner loop runs down A's contiguous columns and S's, which the compiler
// vectorises; Eigen's lazy product of the same is about a third slower here. kLower: only the
// lower triangle, for a diagonal block of S (the factorisation reads no more).
template <int D, bool kLower>
inline void SubtractProductTransposed(const double* A, const double* B, double* S,
                                      Eigen::Index stride) {
  for (int j = 0; j < D; ++j) {
    const double b0 = B[j], b1 = B[D + j], b2 = B[2 * D + j];
    double* column = S + j * stride;
    for (int i = kLower ? j : 0; i < D; ++i) {
      column[i] -= A[i] * b0 + A[D + i] * b1 + A[2 * D + i] * b2;
    }
  }
}

// U += Fb^T Fa for 2 x D row-major Fb and Fa into the D x D block at U (column stride
// `stride`), in the same column-wise way, over the columns that can be nonzero: Fa's
// [kLoA, kLoA + kNA) and Fb's [kLoB, kLoB + kNB). kLower (with Fb = Fa): the lower triangle.
template <int D, int kLoB, int kNB, int kLoA, int kNA, bool kLower>
inline void AddProductTransposed2(const double* Fb, const double* Fa, double* U,
                                  Eigen::Index stride) {
  static_assert(!kLower || (kLoA == kLoB && kNA == kNB), "a diagonal block is square");
  for (int j = kLoA; j < kLoA + kNA; ++j) {
    const double a0 = Fa[j], a1 = Fa[D + j];
    double* column = U + j * stride;
    for (int i = kLower ? j : kLoB; i < kLoB + kNB; ++i) {
      column[i] += Fb[i] * a0 + Fb[D + i] * a1;
    }
  }
}

// Which columns of a 2 x D camera Jacobian block can be nonzero, found at each evaluation. A
// 9-value camera block is a pose (6) and intrinsics (3): in rba's relative frame a chain link
// that is not the observer has zero intrinsics columns, and an observer that is the local root
// zero pose columns, so that most of the relative frame's extra camera blocks are narrow.
enum ColumnClass : unsigned char { kAllColumns, kPoseColumns, kIntrinsicsColumns };
constexpr int kPoseSize = 6;

template <int D>
ColumnClass ClassifyColumns(const double* F) {
  if constexpr (D > kPoseSize) {
    // Sums of magnitudes, without branches (a value that is not finite counts as nonzero).
    double pose = 0.0, intrinsics = 0.0;
    for (int j = 0; j < kPoseSize; ++j) pose += std::abs(F[j]) + std::abs(F[D + j]);
    for (int j = kPoseSize; j < D; ++j) intrinsics += std::abs(F[j]) + std::abs(F[D + j]);
    if (!(intrinsics != 0.0)) return kPoseColumns;
    if (!(pose != 0.0)) return kIntrinsicsColumns;
  }
  return kAllColumns;
}

// Calls f(lo, n) with the column range [lo, lo + n) of `columns` as compile-time constants.
template <int D, typename F>
inline void WithColumns(ColumnClass columns, F&& f) {
  if constexpr (D > kPoseSize) {
    if (columns == kPoseColumns) {
      return f(std::integral_constant<int, 0>(), std::integral_constant<int, kPoseSize>());
    }
    if (columns == kIntrinsicsColumns) {
      return f(std::integral_constant<int, kPoseSize>(),
               std::integral_constant<int, D - kPoseSize>());
    }
  }
  f(std::integral_constant<int, 0>(), std::integral_constant<int, D>());
}

// One residual block: its cost and loss, and its parameter blocks in the cost's order, each a
// landmark (the eliminated block), a camera, or held constant.
struct Residual {
  const ceres::CostFunction* cost = nullptr;
  const ceres::LossFunction* loss = nullptr;
  int landmark = -1;     // Index of its non-constant landmark, or -1.
  int first_slot = 0;    // Into the slot arrays: slot_* [first_slot, first_slot + num_slots).
  int num_slots = 0;     // Its parameter blocks.
  int first_camera = 0;  // Into camera_slot_*: its non-constant camera blocks.
  int num_cameras = 0;
  size_t jacobian = 0;       // Offset of its Jacobian: E (2x3, if a landmark), then 2xD per camera.
  int index_in_problem = 0;  // Its place in the problem's GetResidualBlocks.
};

// The part of the Jacobian's normal equations that does not depend on the damping, and the
// damping's diagonal, for one evaluation point.
template <int D>
struct Normal {
  // Column-major D x 3, so that the products below run down contiguous columns.
  using MatrixD3 = Eigen::Matrix<double, D, 3>;
  std::vector<Eigen::Matrix3d> V;                         // Per landmark: sum of E^T E.
  std::vector<Eigen::Vector3d> g_point;                   // Per landmark: sum of E^T r.
  std::vector<MatrixD3, HugePageAllocator<MatrixD3>> WT;  // Per (landmark, camera) pair: F^T E.
  // Camera-camera J^T J, U, its lower triangle only, in the minimiser's CameraBlockLayout.
  HugeVector u_storage;
  Eigen::VectorXd g_camera;            // Sum of F^T r.
  std::vector<double> point_diagonal;  // Column squared norms, 3 per landmark.
  Eigen::VectorXd camera_diagonal;     // Column squared norms of the camera columns.
};

template <int D>
class Minimizer {
 public:
  using RowMajor2D = Eigen::Matrix<double, 2, D, Eigen::RowMajor>;
  using RowMajor23 = Eigen::Matrix<double, 2, 3, Eigen::RowMajor>;
  using MatrixD3 = Eigen::Matrix<double, D, 3>;
  using VectorD = Eigen::Matrix<double, D, 1>;

  Minimizer(const ceres::Solver::Options& options, ceres::EvaluationCallback* callback)
      : options_(options), callback_(callback) {}

  // The structure, from the problem; false with the reason if it does not fit.
  bool Build(const SchurProblem& problem, const std::vector<double*>& landmark_blocks,
             const SchurMinimizerLimits& limits, std::string* why_not);
  void Minimize(ceres::Solver::Summary* summary);

 private:
  // Residuals (and Jacobians, corrected for the loss, in the tangent spaces) at the values the
  // parameter blocks hold: the cost, or false if a cost function failed or returned a value that
  // is not finite.
  // With jacobians, into r_ and jacobian_; without, the residuals into candidate_r_.
  bool Evaluate(bool jacobians, double* cost);
  // Residuals [begin, end) of Evaluate; their cost added to *cost.
  bool EvaluateRange(bool jacobians, int begin, int end, double* cost);
  void FormNormalEquations();
  // fn(part, begin, end) for each part's range of `bounds`, the parts in parallel.
  template <typename F>
  void ForParts(const std::vector<int>& bounds, F&& fn);
  // The damped step at the current point for `radius`; false if the reduced system is not
  // positive definite.
  bool SolveStep(double radius);
  // The offset in U's and S's storage of block (pair_camera_[q], pair_camera_[p]) of landmark i's
  // pairs q > p (indices into pair_camera_).
  Eigen::Index PairOffset(int i, int q, int p) const {
    if (!layout_.sparse) return D * pair_camera_[q] + D * pair_camera_[p] * layout_.dimension;
    const int lq = q - pair_begin_[i], lp = p - pair_begin_[i];
    return Eigen::Index(D) * D * pair_block_[pair_table_begin_[i] + lq * (lq - 1) / 2 + lp];
  }
  // Sparse: S's structure from the landmarks' pairs and the residuals without one, the pairs'
  // blocks, and the scalar pattern CHOLMOD factors (analysed once).
  void BuildSparseStructure();
  // Sparse: factors S (in s_storage_) and solves for step_camera_; false if S is not positive
  // definite.
  bool SolveSparse();
  // -(r . J delta + |J delta|^2 / 2): the decrease of the linear model's cost.
  double ModelCostChange();
  double GradientMaxNorm() const;

  ceres::Solver::Options options_;
  ceres::EvaluationCallback* callback_;
  // The loops over residuals and landmarks run in parts, one per thread; parts other than the
  // first accumulate their sums of U, S and the gradients in buffers of their own, added in
  // part order (so that a thread count gives the same result every run).
  std::unique_ptr<Workers> workers_;
  std::vector<int> residual_bounds_;  // Parts of residuals_ (Evaluate, ModelCostChange).
  std::vector<int> landmark_bounds_;  // Parts of the landmarks (the normal equations, the step).
  std::vector<HugeVector> part_u_, part_s_;         // Per part > 0: its U and S terms.
  std::vector<Eigen::VectorXd> part_g_, part_rhs_;  // Per part > 0: its g_camera and rhs terms.
  std::vector<std::vector<Eigen::Matrix<double, D, 3>>> part_yt_;  // Per part: YT scratch.
  std::vector<double> part_sum_;
  std::vector<char> part_ok_;

  std::vector<double*> landmarks_, cameras_;
  std::vector<const ceres::Manifold*> camera_manifold_;  // Null: Euclidean.
  std::vector<Residual> residuals_;
  std::vector<double*> slot_block_;      // Per slot: its parameter block.
  std::vector<int> camera_slot_index_;   // Per residual camera: its slot (cost's block order).
  std::vector<int> camera_slot_camera_;  // Per residual camera: the camera.
  std::vector<int> camera_slot_pair_;    // Per residual camera: its (landmark, camera) pair.
  std::vector<char> camera_slot_first_;  // Per residual camera: the first to add to its pair.
  // Per residual camera: the columns of its Jacobian block that can be nonzero (Evaluate).
  std::vector<ColumnClass> camera_slot_columns_;
  // Per landmark: its pairs [pair_begin_[i], pair_begin_[i + 1]), cameras ascending.
  std::vector<int> pair_begin_, pair_camera_;
  // Per landmark: its residuals [residual_begin_[i], residual_begin_[i + 1]) (residuals_ is
  // sorted by landmark; those without one come before residual_begin_[0]).
  std::vector<int> residual_begin_;
  // The order Evaluate visits residuals_ in: the problem's own (the order the residual blocks
  // were added, usually that of their cost objects in memory), not the landmarks' order, in
  // which each cost object would be a cache miss.
  std::vector<int> evaluation_order_;
  int num_residual_rows_ = 0;
  int num_parameters_ = 0;  // Non-constant, the landmarks' and the cameras'.

  HugeVector jacobian_;              // Per residual, at residual.jacobian.
  std::vector<double> r_;            // 2 per residual, corrected for the loss.
  std::vector<double> candidate_r_;  // The same at a candidate point (not kept).

  Normal<D> normal_;
  // The last step (tangent): per landmark 3, per camera D.
  std::vector<Eigen::Vector3d> step_point_;
  Eigen::VectorXd step_camera_;
  CameraBlockLayout<D> layout_;               // Of U and S.
  std::vector<Eigen::Index> diagonal_index_;  // Per camera parameter: its diagonal entry's offset.
  // Sparse: per landmark, the block index of each of its pairs' blocks q > p, at
  // pair_table_begin_[i] + lq (lq - 1) / 2 + lp for its pairs' local indices lq > lp.
  std::vector<int64_t> pair_table_begin_;
  std::vector<int> pair_block_;
  // Scratch of SolveStep.
  HugeVector s_storage_;  // The damped reduced camera system (dense: factored in place).
  // Sparse: S's lower triangle, scalar by scalar, and its factorisation (CHOLMOD, as Ceres'
  // SPARSE_SCHUR with SuiteSparse), analysed once.
  Eigen::SparseMatrix<double> s_sparse_;
  std::unique_ptr<Eigen::CholmodDecomposition<Eigen::SparseMatrix<double>, Eigen::Lower>> cholmod_;
  Eigen::VectorXd rhs_;
  std::vector<Eigen::Matrix3d> V_inverse_;
  std::vector<Eigen::Vector3d> V_inverse_g_;
  Eigen::VectorXd camera_damping_;
  std::vector<double> saved_;  // The values of the current point while a candidate is tried.

  double jacobian_seconds_ = 0.0, residual_seconds_ = 0.0, linear_seconds_ = 0.0;
  int jacobian_evaluations_ = 0, residual_evaluations_ = 0, linear_solves_ = 0;
};

template <int D>
bool Minimizer<D>::Build(const SchurProblem& problem, const std::vector<double*>& landmark_blocks,
                         const SchurMinimizerLimits& limits, std::string* why_not) {
  // What each parameter block is, found once per block: a landmark (its index, >= 0), held
  // constant (kConstant) or a camera (kFirstCamera - its index).
  constexpr int kConstant = -1, kFirstCamera = -2;
  std::vector<const double*> constant = problem.constant_blocks;
  std::sort(constant.begin(), constant.end());
  auto is_constant = [&constant](const double* block) {
    return std::binary_search(constant.begin(), constant.end(), block);
  };
  std::vector<std::pair<const double*, const ceres::Manifold*>> manifolds = problem.manifolds;
  std::sort(manifolds.begin(), manifolds.end());
  auto manifold_of = [&manifolds](const double* block) -> const ceres::Manifold* {
    const auto it =
        std::lower_bound(manifolds.begin(), manifolds.end(), block,
                         [](const auto& entry, const double* b) { return entry.first < b; });
    return it != manifolds.end() && it->first == block ? it->second : nullptr;
  };
  std::unordered_map<const double*, int> kind_of;
  kind_of.reserve(2 * landmark_blocks.size());
  for (double* block : landmark_blocks) {
    if (is_constant(block)) {
      kind_of.emplace(block, kConstant);
      continue;
    }
    if (manifold_of(block) != nullptr) {
      *why_not = "a landmark block is not a plain 3-vector";
      return false;
    }
    kind_of.emplace(block, static_cast<int>(landmarks_.size()));
    landmarks_.push_back(block);
  }

  residuals_.resize(problem.residuals.size());
  size_t jacobian_size = 0;
  for (size_t k = 0; k < problem.residuals.size(); ++k) {
    Residual& residual = residuals_[k];
    const SchurProblem::ResidualBlock& block_of = problem.residuals[k];
    residual.index_in_problem = static_cast<int>(k);
    residual.cost = block_of.cost;
    residual.loss = block_of.loss;
    if (residual.cost->num_residuals() != 2) {
      *why_not = "a residual block is not a 2-vector";
      return false;
    }
    const std::vector<int32_t>& sizes = residual.cost->parameter_block_sizes();
    residual.first_slot = static_cast<int>(slot_block_.size());
    residual.num_slots = static_cast<int>(sizes.size());
    residual.first_camera = static_cast<int>(camera_slot_index_.size());
    for (size_t s = 0; s < sizes.size(); ++s) {
      double* block = problem.blocks[block_of.first_block + s];
      slot_block_.push_back(block);
      auto kind = kind_of.find(block);
      if (kind == kind_of.end()) {  // A block not seen before, not a landmark.
        int code = kConstant;
        if (!is_constant(block)) {
          const ceres::Manifold* manifold = manifold_of(block);
          if (sizes[s] != D || (manifold != nullptr &&
                                (manifold->AmbientSize() != D || manifold->TangentSize() != D))) {
            *why_not = "camera blocks of different sizes";
            return false;
          }
          code = kFirstCamera - static_cast<int>(cameras_.size());
          cameras_.push_back(block);
          camera_manifold_.push_back(manifold);
        }
        kind = kind_of.emplace(block, code).first;
      }
      if (kind->second == kConstant) continue;
      if (kind->second >= 0) {
        if (sizes[s] != 3) {
          *why_not = "a landmark block is not a plain 3-vector";
          return false;
        }
        if (residual.landmark >= 0) {
          *why_not = "a residual block has two landmark blocks";
          return false;
        }
        residual.landmark = kind->second;
        continue;
      }
      if (sizes[s] != D) {  // A camera block given another size by another cost.
        *why_not = "camera blocks of different sizes";
        return false;
      }
      camera_slot_index_.push_back(static_cast<int>(s));
      camera_slot_camera_.push_back(kFirstCamera - kind->second);
    }
    residual.num_cameras = static_cast<int>(camera_slot_index_.size()) - residual.first_camera;
  }
  // Grouped by landmark (those without one first), so that the normal equations are formed
  // one landmark at a time.
  std::stable_sort(residuals_.begin(), residuals_.end(),
                   [](const Residual& a, const Residual& b) { return a.landmark < b.landmark; });
  residual_begin_.assign(landmarks_.size() + 1, static_cast<int>(residuals_.size()));
  for (size_t k = residuals_.size(); k-- > 0;) {
    Residual& residual = residuals_[k];
    if (residual.landmark >= 0) residual_begin_[residual.landmark] = static_cast<int>(k);
  }
  for (size_t i = landmarks_.size(); i-- > 0;) {
    residual_begin_[i] = std::min(residual_begin_[i], residual_begin_[i + 1]);
  }
  for (Residual& residual : residuals_) {
    residual.jacobian = jacobian_size;
    jacobian_size += (residual.landmark >= 0 ? 6 : 0) + 2 * D * residual.num_cameras;
  }
  const int dimension = static_cast<int>(cameras_.size()) * D;
  layout_.sparse = options_.linear_solver_type == ceres::SPARSE_SCHUR && dimension > 0;
  layout_.dimension = dimension;
  layout_.stride = layout_.sparse ? D : dimension;
  if (!layout_.sparse && dimension > limits.max_dimension) {
    *why_not = "the reduced camera system has " + std::to_string(dimension) +
               " rows, more than the dense limit of " + std::to_string(limits.max_dimension);
    return false;
  }
  num_residual_rows_ = 2 * static_cast<int>(residuals_.size());
  num_parameters_ = 3 * static_cast<int>(landmarks_.size()) + dimension;

  // The (landmark, camera) pairs, cameras ascending per landmark.
  std::vector<std::vector<int>> cameras_of(landmarks_.size());
  for (const Residual& residual : residuals_) {
    if (residual.landmark < 0) continue;
    for (int c = 0; c < residual.num_cameras; ++c) {
      cameras_of[residual.landmark].push_back(camera_slot_camera_[residual.first_camera + c]);
    }
  }
  pair_begin_.assign(1, 0);
  for (std::vector<int>& list : cameras_of) {
    std::sort(list.begin(), list.end());
    list.erase(std::unique(list.begin(), list.end()), list.end());
    pair_camera_.insert(pair_camera_.end(), list.begin(), list.end());
    pair_begin_.push_back(static_cast<int>(pair_camera_.size()));
  }
  camera_slot_pair_.assign(camera_slot_camera_.size(), -1);
  for (const Residual& residual : residuals_) {
    if (residual.landmark < 0) continue;
    const auto begin = pair_camera_.begin() + pair_begin_[residual.landmark];
    const auto end = pair_camera_.begin() + pair_begin_[residual.landmark + 1];
    for (int c = residual.first_camera; c < residual.first_camera + residual.num_cameras; ++c) {
      camera_slot_pair_[c] = static_cast<int>(std::lower_bound(begin, end, camera_slot_camera_[c]) -
                                              pair_camera_.begin());
    }
  }

  camera_slot_first_.assign(camera_slot_camera_.size(), 0);
  std::vector<char> pair_seen(pair_camera_.size(), 0);
  for (const Residual& residual : residuals_) {  // In the order FormNormalEquations visits.
    if (residual.landmark < 0) continue;
    for (int c = residual.first_camera; c < residual.first_camera + residual.num_cameras; ++c) {
      if (!pair_seen[camera_slot_pair_[c]])
        camera_slot_first_[c] = pair_seen[camera_slot_pair_[c]] = 1;
    }
  }
  camera_slot_columns_.assign(camera_slot_camera_.size(), kAllColumns);
  evaluation_order_.resize(residuals_.size());
  for (size_t k = 0; k < residuals_.size(); ++k) {
    evaluation_order_[residuals_[k].index_in_problem] = static_cast<int>(k);
  }
  jacobian_.resize(jacobian_size);
  r_.resize(num_residual_rows_);
  candidate_r_.resize(num_residual_rows_);
  const size_t num_pairs = pair_camera_.size();
  if (layout_.sparse) BuildSparseStructure();
  layout_.diagonal.resize(cameras_.size());
  for (size_t c = 0; c < cameras_.size(); ++c) {
    layout_.diagonal[c] = layout_.Offset(static_cast<int>(c), static_cast<int>(c));
  }
  diagonal_index_.resize(dimension);
  for (int j = 0; j < dimension; ++j) {
    diagonal_index_[j] = layout_.diagonal[j / D] + (j % D) * (1 + layout_.stride);
  }
  normal_.V.resize(landmarks_.size());
  normal_.g_point.resize(landmarks_.size());
  normal_.WT.resize(num_pairs);
  normal_.u_storage.resize(layout_.size());
  s_storage_.resize(layout_.size());
  normal_.g_camera.resize(dimension);
  normal_.point_diagonal.resize(3 * landmarks_.size());
  normal_.camera_diagonal.resize(dimension);
  step_point_.resize(landmarks_.size());
  step_camera_.resize(dimension);
  V_inverse_.resize(landmarks_.size());
  V_inverse_g_.resize(landmarks_.size());
  int most_pairs = 0;
  for (size_t i = 0; i < landmarks_.size(); ++i) {
    most_pairs = std::max(most_pairs, pair_begin_[i + 1] - pair_begin_[i]);
  }
  // Threads: one per limits.min_residuals_per_thread residuals, at most options.num_threads, so
  // that a part's work outweighs waking a thread.
  const int parts =
      std::clamp(static_cast<int>(residuals_.size()) / std::max(1, limits.min_residuals_per_thread),
                 1, std::max(1, options_.num_threads));
  workers_ = std::make_unique<Workers>(parts);
  residual_bounds_ =
      SplitByWeight(static_cast<int>(residuals_.size()), parts, [](int) { return 1.0; });
  landmark_bounds_ = SplitByWeight(static_cast<int>(landmarks_.size()), parts, [&](int i) {
    const double pairs = pair_begin_[i + 1] - pair_begin_[i];
    return (residual_begin_[i + 1] - residual_begin_[i]) + pairs * pairs;
  });
  part_u_.resize(parts);
  part_s_.resize(parts);
  part_g_.resize(parts);
  part_rhs_.resize(parts);
  for (int p = 1; p < parts; ++p) {
    part_u_[p].resize(layout_.size());
    part_s_[p].resize(layout_.size());
    part_g_[p].resize(dimension);
    part_rhs_[p].resize(dimension);
  }
  part_yt_.assign(parts, std::vector<MatrixD3>(most_pairs));
  part_sum_.resize(parts);
  part_ok_.resize(parts);
  VLOG(1) << "schur minimiser: " << residuals_.size() << " residuals, "
          << camera_slot_camera_.size() << " camera Jacobian blocks, " << landmarks_.size()
          << " landmarks, " << pair_camera_.size() << " landmark-camera pairs, " << cameras_.size()
          << " cameras of " << D << ", S of " << dimension
          << (layout_.sparse ? ", sparse with " + std::to_string(layout_.block_row.size()) +
                                   " blocks in its lower triangle"
                             : std::string(", dense"))
          << ", " << parts << " thread(s)";
  return true;
}

template <int D>
void Minimizer<D>::BuildSparseStructure() {
  const int num_cameras = static_cast<int>(cameras_.size());
  // Per block column b, the block rows a >= b that are nonzero: the diagonal, every pair of a
  // landmark's cameras, every pair of cameras of a residual without a landmark (the cameras of
  // a residual with one are among its landmark's pairs).
  std::vector<std::vector<int>> rows_of(num_cameras);
  for (int c = 0; c < num_cameras; ++c) rows_of[c].push_back(c);
  const int num_landmarks = static_cast<int>(landmarks_.size());
  for (int i = 0; i < num_landmarks; ++i) {
    for (int q = pair_begin_[i]; q < pair_begin_[i + 1]; ++q) {
      for (int p = pair_begin_[i]; p < q; ++p) rows_of[pair_camera_[p]].push_back(pair_camera_[q]);
    }
  }
  for (int k = 0; k < residual_begin_[0]; ++k) {
    const Residual& residual = residuals_[k];
    for (int a = 0; a < residual.num_cameras; ++a) {
      for (int b = 0; b < residual.num_cameras; ++b) {
        const int ca = camera_slot_camera_[residual.first_camera + a];
        const int cb = camera_slot_camera_[residual.first_camera + b];
        if (cb > ca) rows_of[ca].push_back(cb);
      }
    }
  }
  layout_.column_begin.assign(1, 0);
  layout_.block_row.clear();
  for (std::vector<int>& rows : rows_of) {
    std::sort(rows.begin(), rows.end());
    rows.erase(std::unique(rows.begin(), rows.end()), rows.end());
    layout_.block_row.insert(layout_.block_row.end(), rows.begin(), rows.end());
    layout_.column_begin.push_back(static_cast<int>(layout_.block_row.size()));
    std::vector<int>().swap(rows);
  }
  // The pairs' blocks, found once.
  pair_table_begin_.assign(1, 0);
  for (int i = 0; i < num_landmarks; ++i) {
    const int64_t m = pair_begin_[i + 1] - pair_begin_[i];
    pair_table_begin_.push_back(pair_table_begin_.back() + m * (m - 1) / 2);
  }
  pair_block_.resize(pair_table_begin_.back());
  for (int i = 0; i < num_landmarks; ++i) {
    int64_t entry = pair_table_begin_[i];
    for (int q = pair_begin_[i]; q < pair_begin_[i + 1]; ++q) {
      for (int p = pair_begin_[i]; p < q; ++p) {
        pair_block_[entry++] =
            static_cast<int>(layout_.Offset(pair_camera_[q], pair_camera_[p]) / (D * D));
      }
    }
  }
  // The scalar lower triangle, column by column: each block column's D columns, down its
  // blocks (the diagonal block's lower triangle, then whole blocks); SolveSparse copies the
  // values in the same order.
  const int dimension = num_cameras * D;
  int64_t nonzeros = 0;
  for (int b = 0; b < num_cameras; ++b) {
    const int blocks = layout_.column_begin[b + 1] - layout_.column_begin[b];
    nonzeros += int64_t(D) * (D + 1) / 2 + int64_t(D) * D * (blocks - 1);
  }
  CHECK_LE(nonzeros, std::numeric_limits<int>::max())
      << "S has too many nonzeros for CHOLMOD's int";
  s_sparse_.resize(dimension, dimension);
  s_sparse_.resizeNonZeros(nonzeros);
  int* outer = s_sparse_.outerIndexPtr();
  int* inner = s_sparse_.innerIndexPtr();
  int k = 0;
  for (int b = 0; b < num_cameras; ++b) {
    for (int j = 0; j < D; ++j) {
      outer[D * b + j] = k;
      for (int block = layout_.column_begin[b]; block < layout_.column_begin[b + 1]; ++block) {
        const int a = layout_.block_row[block];
        for (int i = a == b ? j : 0; i < D; ++i) inner[k++] = D * a + i;
      }
    }
  }
  outer[dimension] = k;
  std::fill_n(s_sparse_.valuePtr(), nonzeros, 0.0);
  cholmod_ =
      std::make_unique<Eigen::CholmodDecomposition<Eigen::SparseMatrix<double>, Eigen::Lower>>();
  cholmod_->cholmod().print = 0;  // A matrix that is not positive definite is a failed step.
  cholmod_->analyzePattern(s_sparse_);
}

template <int D>
bool Minimizer<D>::SolveSparse() {
  double* value = s_sparse_.valuePtr();
  const int num_cameras = static_cast<int>(cameras_.size());
  for (int b = 0; b < num_cameras; ++b) {
    for (int j = 0; j < D; ++j) {
      for (int block = layout_.column_begin[b]; block < layout_.column_begin[b + 1]; ++block) {
        const double* column = s_storage_.data() + size_t(D) * D * block + D * j;
        for (int i = layout_.block_row[block] == b ? j : 0; i < D; ++i) *value++ = column[i];
      }
    }
  }
  cholmod_->factorize(s_sparse_);
  if (cholmod_->info() != Eigen::Success) return false;
  step_camera_ = -cholmod_->solve(rhs_);
  return cholmod_->info() == Eigen::Success && step_camera_.allFinite();
}

template <int D>
template <typename F>
void Minimizer<D>::ForParts(const std::vector<int>& bounds, F&& fn) {
  const std::function<void(int)> task = [&](int part) { fn(part, bounds[part], bounds[part + 1]); };
  workers_->ForEachPart(task);
}

template <int D>
bool Minimizer<D>::Evaluate(bool jacobians, double* cost) {
  const auto start = Clock::now();
  ForParts(residual_bounds_, [&](int part, int begin, int end) {
    part_sum_[part] = 0.0;
    part_ok_[part] = EvaluateRange(jacobians, begin, end, &part_sum_[part]);
  });
  double total = 0.0;
  bool ok = true;
  for (size_t part = 0; part < part_sum_.size(); ++part) {
    total += part_sum_[part];
    ok = ok && part_ok_[part];
  }
  const double seconds = SecondsSince(start);
  if (jacobians) {
    jacobian_seconds_ += seconds;
    ++jacobian_evaluations_;
  } else {
    residual_seconds_ += seconds;
    ++residual_evaluations_;
  }
  *cost = total;
  return ok && std::isfinite(total);
}

template <int D>
bool Minimizer<D>::EvaluateRange(bool jacobians, int begin, int end, double* cost) {
  double total = 0.0;
  double* pointers[64];
  double ambient[2 * D];
  std::vector<double*> heap_pointers;
  double* residuals = jacobians ? r_.data() : candidate_r_.data();
  bool ok = true;
  for (int position = begin; position < end && ok; ++position) {
    const int k = evaluation_order_[position];
    const Residual& residual = residuals_[k];
    double* r = residuals + 2 * k;
    const double* const* values = slot_block_.data() + residual.first_slot;
    double** J = nullptr;
    if (jacobians) {
      J = pointers;
      if (residual.num_slots > 64) {
        heap_pointers.resize(residual.num_slots);
        J = heap_pointers.data();
      }
      std::fill_n(J, residual.num_slots, nullptr);
      double* out = jacobian_.data() + residual.jacobian;
      if (residual.landmark >= 0) {
        for (int s = 0; s < residual.num_slots; ++s) {
          if (slot_block_[residual.first_slot + s] == landmarks_[residual.landmark]) J[s] = out;
        }
        out += 6;
      }
      for (int c = 0; c < residual.num_cameras; ++c) {
        J[camera_slot_index_[residual.first_camera + c]] = out + 2 * D * c;
      }
    }
    if (!residual.cost->Evaluate(values, r, J) || !std::isfinite(r[0]) || !std::isfinite(r[1])) {
      ok = false;
      break;
    }
    const double squared_norm = r[0] * r[0] + r[1] * r[1];
    if (residual.loss == nullptr) {
      total += 0.5 * squared_norm;
    } else {
      double rho[3];
      residual.loss->Evaluate(squared_norm, rho);
      total += 0.5 * rho[0];
      // Ceres' Corrector: the robustified Gauss-Newton model of Triggs et al.
      const double sqrt_rho1 = std::sqrt(std::max(rho[1], 0.0));
      double residual_scaling = sqrt_rho1;
      double alpha_squared_norm = 0.0;
      if (squared_norm > 0.0 && rho[2] > 0.0 && rho[1] > 0.0) {
        const double alpha = 1.0 - std::sqrt(1.0 + 2.0 * squared_norm * rho[2] / rho[1]);
        residual_scaling = sqrt_rho1 / (1.0 - alpha);
        alpha_squared_norm = alpha / squared_norm;
      }
      if (jacobians) {
        double* block = jacobian_.data() + residual.jacobian;
        // The landmark's 2x3 and each camera's 2xD are row-major blocks one after the other.
        auto correct = [&](double* M, int cols) {
          for (int col = 0; col < cols; ++col) {
            const double rt_j = r[0] * M[col] + r[1] * M[cols + col];
            M[col] = sqrt_rho1 * (M[col] - alpha_squared_norm * r[0] * rt_j);
            M[cols + col] = sqrt_rho1 * (M[cols + col] - alpha_squared_norm * r[1] * rt_j);
          }
        };
        if (residual.landmark >= 0) {
          correct(block, 3);
          block += 6;
        }
        for (int c = 0; c < residual.num_cameras; ++c) correct(block + 2 * D * c, D);
      }
      r[0] *= residual_scaling;
      r[1] *= residual_scaling;
    }
    if (jacobians) {
      // Into the tangent spaces: J_tangent = J_ambient * PlusJacobian.
      double* block = jacobian_.data() + residual.jacobian + (residual.landmark >= 0 ? 6 : 0);
      for (int c = 0; c < residual.num_cameras; ++c) {
        const int camera = camera_slot_camera_[residual.first_camera + c];
        const ceres::Manifold* manifold = camera_manifold_[camera];
        if (manifold == nullptr) continue;
        Eigen::Matrix<double, D, D, Eigen::RowMajor> plus_jacobian;
        if (!manifold->PlusJacobian(cameras_[camera], plus_jacobian.data())) {
          ok = false;
          break;
        }
        Eigen::Map<RowMajor2D> F(block + 2 * D * c);
        std::copy_n(F.data(), 2 * D, ambient);
        F = Eigen::Map<const RowMajor2D>(ambient) * plus_jacobian;
      }
      for (int c = 0; c < residual.num_cameras; ++c) {
        camera_slot_columns_[residual.first_camera + c] = ClassifyColumns<D>(block + 2 * D * c);
      }
    }
  }
  *cost += total;
  return ok;
}

template <int D>
void Minimizer<D>::FormNormalEquations() {
  Normal<D>& n = normal_;
  ForParts(landmark_bounds_, [&](int part, int begin, int end) {
    // Part 0 adds into U and g_camera, the others into their own buffers.
    double* U_data = part == 0 ? n.u_storage.data() : part_u_[part].data();
    Eigen::VectorXd& g_camera = part == 0 ? n.g_camera : part_g_[part];
    std::fill_n(U_data, layout_.size(), 0.0);
    g_camera.setZero();
    const Eigen::Index stride = layout_.stride;
    // The camera-camera part of residual k, over the columns of its blocks that can be nonzero.
    auto add_cameras = [&](const Residual& residual, const double* F, const double* r_data) {
      const Eigen::Map<const Eigen::Vector2d> r(r_data);
      for (int a = 0; a < residual.num_cameras; ++a) {
        const int ca = camera_slot_camera_[residual.first_camera + a];
        const double* Fa = F + 2 * D * a;
        WithColumns<D>(camera_slot_columns_[residual.first_camera + a], [&](auto lo_a, auto n_a) {
          constexpr int kLoA = decltype(lo_a)::value, kNA = decltype(n_a)::value;
          g_camera.template segment<kNA>(D * ca + kLoA).noalias() +=
              Eigen::Map<const RowMajor2D>(Fa).template middleCols<kNA>(kLoA).transpose() * r;
          // The lower triangle of U: of its own diagonal block, and the blocks below.
          AddProductTransposed2<D, kLoA, kNA, kLoA, kNA, true>(
              Fa, Fa, U_data + layout_.diagonal[ca], stride);
          for (int b = 0; b < residual.num_cameras; ++b) {
            const int cb = camera_slot_camera_[residual.first_camera + b];
            if (cb < ca || b == a) continue;
            // Block (cb, ca): through the landmark's pairs if it has one (found once).
            const int pair_a = camera_slot_pair_[residual.first_camera + a];
            const int pair_b = camera_slot_pair_[residual.first_camera + b];
            double* U = U_data + (residual.landmark >= 0 && cb != ca
                                      ? PairOffset(residual.landmark, pair_b, pair_a)
                                      : layout_.Offset(cb, ca));
            WithColumns<D>(camera_slot_columns_[residual.first_camera + b], [&](auto lo_b,
                                                                                auto n_b) {
              constexpr int kLoB = decltype(lo_b)::value;
              constexpr int kNB = decltype(n_b)::value;
              AddProductTransposed2<D, kLoB, kNB, kLoA, kNA, false>(F + 2 * D * b, Fa, U, stride);
            });
          }
        });
      }
    };
    if (part == 0) {  // The residuals without a landmark.
      for (int k = 0; k < residual_begin_[0]; ++k) {
        const Residual& residual = residuals_[k];
        add_cameras(residual, jacobian_.data() + residual.jacobian, &r_[2 * k]);
      }
    }
    for (int i = begin; i < end; ++i) {
      Eigen::Matrix3d V = Eigen::Matrix3d::Zero();
      Eigen::Vector3d g = Eigen::Vector3d::Zero();
      for (int k = residual_begin_[i]; k < residual_begin_[i + 1]; ++k) {
        const Residual& residual = residuals_[k];
        const Eigen::Map<const Eigen::Vector2d> r(&r_[2 * k]);
        const double* block = jacobian_.data() + residual.jacobian;
        const Eigen::Map<const RowMajor23> E(block);
        V.noalias() += E.transpose() * E;
        g.noalias() += E.transpose() * r;
        for (int c = 0; c < residual.num_cameras; ++c) {
          const Eigen::Map<const RowMajor2D> F(block + 6 + 2 * D * c);
          const int slot = residual.first_camera + c;
          MatrixD3& WT = n.WT[camera_slot_pair_[slot]];
          WithColumns<D>(camera_slot_columns_[slot], [&](auto lo, auto size) {
            constexpr int kLo = decltype(lo)::value, kN = decltype(size)::value;
            const auto product = F.template middleCols<kN>(kLo).transpose().lazyProduct(E);
            if (camera_slot_first_[slot]) {  // Assigned, not zeroed then added to: fewer stores.
              if (kN < D) WT.setZero();
              WT.template middleRows<kN>(kLo).noalias() = product;
            } else {
              WT.template middleRows<kN>(kLo).noalias() += product;
            }
          });
        }
        add_cameras(residual, block + 6, &r_[2 * k]);
      }
      n.V[i] = V;
      n.g_point[i] = g;
      for (int j = 0; j < 3; ++j) n.point_diagonal[3 * i + j] = V(j, j);
    }
  });
  for (size_t part = 1; part < part_u_.size(); ++part) {
    layout_.Add(part_u_[part].data(), n.u_storage.data());
    n.g_camera += part_g_[part];
  }
  for (size_t j = 0; j < diagonal_index_.size(); ++j) {
    n.camera_diagonal[j] = n.u_storage[diagonal_index_[j]];
  }
}

template <int D>
bool Minimizer<D>::SolveStep(double radius) {
  const auto start = Clock::now();
  ++linear_solves_;
  const Normal<D>& n = normal_;
  const double min_diagonal = options_.min_lm_diagonal;
  const double max_diagonal = options_.max_lm_diagonal;
  // Ceres' Levenberg-Marquardt damping on the Jacobi-scaled problem (columns scaled by
  // 1 / (1 + |column|)): diag(J_s^T J_s) clamped, over the radius; in unscaled variables that
  // is the clamped scaled diagonal over the square of the column's scale.
  auto damping = [&](double diagonal) {
    if (!options_.jacobi_scaling) return std::clamp(diagonal, min_diagonal, max_diagonal) / radius;
    const double scale = 1.0 / (1.0 + std::sqrt(diagonal));
    const double scaled = scale * scale * diagonal;
    return std::clamp(scaled, min_diagonal, max_diagonal) / (radius * scale * scale);
  };
  const int dimension = static_cast<int>(n.g_camera.size());
  const Eigen::Index stride = layout_.stride;
  std::copy(n.u_storage.begin(), n.u_storage.end(), s_storage_.begin());
  rhs_ = n.g_camera;
  camera_damping_.resize(dimension);
  for (int j = 0; j < dimension; ++j) {
    camera_damping_[j] = damping(n.camera_diagonal[j]);
    s_storage_[diagonal_index_[j]] += camera_damping_[j];
  }
  ForParts(landmark_bounds_, [&](int part, int begin, int end) {
    // Part 0 subtracts from S and rhs_, the others into their own buffers.
    double* S = part == 0 ? s_storage_.data() : part_s_[part].data();
    Eigen::VectorXd& rhs = part == 0 ? rhs_ : part_rhs_[part];
    if (part > 0) {
      std::fill_n(S, layout_.size(), 0.0);
      rhs.setZero();
    }
    std::vector<MatrixD3>& YT = part_yt_[part];  // (V^-1 W)^T of one landmark's pairs.
    part_ok_[part] = true;
    for (int i = begin; i < end; ++i) {
      Eigen::Matrix3d V = n.V[i];
      for (int j = 0; j < 3; ++j) V(j, j) += damping(n.point_diagonal[3 * i + j]);
      const Eigen::LLT<Eigen::Matrix3d> llt(V);
      if (llt.info() != Eigen::Success) {
        part_ok_[part] = false;
        return;
      }
      V_inverse_[i] = llt.solve(Eigen::Matrix3d::Identity());
      V_inverse_g_[i] = V_inverse_[i] * n.g_point[i];
      const int first = pair_begin_[i], last = pair_begin_[i + 1];
      for (int p = first; p < last; ++p) {
        // (V^-1 W)^T: V is symmetric.
        YT[p - first].noalias() = n.WT[p].lazyProduct(V_inverse_[i]);
        rhs.template segment<D>(D * pair_camera_[p]).noalias() -= n.WT[p] * V_inverse_g_[i];
      }
      for (int q = first; q < last; ++q) {
        const int cb = pair_camera_[q];
        for (int p = first; p < q; ++p) {
          SubtractProductTransposed<D, false>(n.WT[q].data(), YT[p - first].data(),
                                              S + PairOffset(i, q, p), stride);
        }
        SubtractProductTransposed<D, true>(n.WT[q].data(), YT[q - first].data(),
                                           S + layout_.diagonal[cb], stride);
      }
    }
  });
  for (size_t part = 0; part < part_ok_.size(); ++part) {
    if (!part_ok_[part]) {
      linear_seconds_ += SecondsSince(start);
      return false;
    }
  }
  for (size_t part = 1; part < part_s_.size(); ++part) {
    layout_.Add(part_s_[part].data(), s_storage_.data());
    rhs_ += part_rhs_[part];
  }
  bool ok = false;
  if (layout_.sparse) {
    ok = SolveSparse();
  } else {
    // In place: a copy of S each step would be fresh pages for every factorisation.
    Eigen::Map<Eigen::MatrixXd> S(s_storage_.data(), dimension, dimension);
    const Eigen::LLT<Eigen::Ref<Eigen::MatrixXd>, Eigen::Lower> llt(S);
    ok = llt.info() == Eigen::Success;
    if (ok) {
      step_camera_ = -llt.solve(rhs_);
      ok = step_camera_.allFinite();
    }
  }
  if (ok) {
    ForParts(landmark_bounds_, [&](int, int begin, int end) {
      for (int i = begin; i < end; ++i) {
        Eigen::Vector3d w_delta = Eigen::Vector3d::Zero();
        for (int p = pair_begin_[i]; p < pair_begin_[i + 1]; ++p) {
          w_delta.noalias() +=
              n.WT[p].transpose() * step_camera_.template segment<D>(D * pair_camera_[p]);
        }
        // delta_i = -V^-1 (g_i + W delta_c).
        step_point_[i] = -V_inverse_g_[i] - V_inverse_[i] * w_delta;
      }
    });
  }
  linear_seconds_ += SecondsSince(start);
  return ok;
}

template <int D>
double Minimizer<D>::ModelCostChange() {
  ForParts(residual_bounds_, [&](int part, int begin, int end) {
    double change = 0.0;
    for (int k = begin; k < end; ++k) {
      const Residual& residual = residuals_[k];
      const double* block = jacobian_.data() + residual.jacobian;
      Eigen::Vector2d J_delta = Eigen::Vector2d::Zero();
      if (residual.landmark >= 0) {
        J_delta.noalias() += Eigen::Map<const RowMajor23>(block) * step_point_[residual.landmark];
        block += 6;
      }
      for (int c = 0; c < residual.num_cameras; ++c) {
        const int camera = camera_slot_camera_[residual.first_camera + c];
        J_delta.noalias() += Eigen::Map<const RowMajor2D>(block + 2 * D * c) *
                             step_camera_.template segment<D>(D * camera);
      }
      const Eigen::Map<const Eigen::Vector2d> r(&r_[2 * k]);
      change -= r.dot(J_delta) + 0.5 * J_delta.squaredNorm();
    }
    part_sum_[part] = change;
  });
  double change = 0.0;
  for (double part : part_sum_) change += part;
  return change;
}

template <int D>
double Minimizer<D>::GradientMaxNorm() const {
  double norm = normal_.g_camera.size() > 0 ? normal_.g_camera.cwiseAbs().maxCoeff() : 0.0;
  for (const Eigen::Vector3d& g : normal_.g_point) norm = std::max(norm, g.cwiseAbs().maxCoeff());
  return norm;
}

template <int D>
void Minimizer<D>::Minimize(ceres::Solver::Summary* summary) {
  const auto start = Clock::now();
  ceres::Solver::Summary& s = *summary;
  s.minimizer_type = ceres::TRUST_REGION;
  s.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  s.linear_solver_type_given = options_.linear_solver_type;
  s.linear_solver_type_used = layout_.sparse ? ceres::SPARSE_SCHUR : ceres::DENSE_SCHUR;
  s.sparse_linear_algebra_library_type = options_.sparse_linear_algebra_library_type;
  s.num_threads_given = options_.num_threads;
  s.num_threads_used = workers_->size();
  s.num_parameter_blocks = static_cast<int>(landmarks_.size() + cameras_.size());
  s.num_parameters = num_parameters_;
  s.num_effective_parameters = num_parameters_;
  s.num_residual_blocks = static_cast<int>(residuals_.size());
  s.num_residuals = num_residual_rows_;
  s.num_parameter_blocks_reduced = s.num_parameter_blocks;
  s.num_parameters_reduced = s.num_parameters;
  s.num_effective_parameters_reduced = s.num_effective_parameters;
  s.num_residual_blocks_reduced = s.num_residual_blocks;
  s.num_residuals_reduced = s.num_residuals;
  s.schur_structure_given = s.schur_structure_used = "2,3," + std::to_string(D);
  s.iterations.clear();

  // The non-constant parameters, flat: landmarks then cameras.
  auto save = [this] {
    saved_.resize(num_parameters_);
    double* out = saved_.data();
    for (double* block : landmarks_) out = std::copy_n(block, 3, out);
    for (double* block : cameras_) out = std::copy_n(block, D, out);
  };
  auto restore = [this] {
    const double* in = saved_.data();
    for (double* block : landmarks_) {
      std::copy_n(in, 3, block);
      in += 3;
    }
    for (double* block : cameras_) {
      std::copy_n(in, D, block);
      in += D;
    }
  };
  auto finish = [&](ceres::TerminationType type, const std::string& message) {
    s.termination_type = type;
    s.message = message;
    s.jacobian_evaluation_time_in_seconds = jacobian_seconds_;
    s.residual_evaluation_time_in_seconds = residual_seconds_;
    s.linear_solver_time_in_seconds = linear_seconds_;
    s.num_jacobian_evaluations = jacobian_evaluations_;
    s.num_residual_evaluations = residual_evaluations_;
    s.num_linear_solves = linear_solves_;
    s.minimizer_time_in_seconds = SecondsSince(start);
    s.total_time_in_seconds = s.preprocessor_time_in_seconds + s.minimizer_time_in_seconds;
  };
  auto run_callbacks = [&](const ceres::IterationSummary& it) -> bool {
    for (ceres::IterationCallback* callback : options_.callbacks) {
      const ceres::CallbackReturnType result = (*callback)(it);
      if (result == ceres::SOLVER_TERMINATE_SUCCESSFULLY) {
        finish(ceres::USER_SUCCESS, "User callback returned SOLVER_TERMINATE_SUCCESSFULLY.");
        return false;
      }
      if (result == ceres::SOLVER_ABORT) {
        finish(ceres::USER_FAILURE, "User callback returned SOLVER_ABORT.");
        return false;
      }
    }
    return true;
  };
  auto norm_of_parameters = [this] {
    double sum = 0.0;
    for (double* block : landmarks_) sum += Eigen::Map<const Eigen::Vector3d>(block).squaredNorm();
    for (double* block : cameras_) sum += Eigen::Map<const VectorD>(block).squaredNorm();
    return std::sqrt(sum);
  };

  double cost = 0.0;
  if (callback_ != nullptr) callback_->PrepareForEvaluation(true, true);
  if (!Evaluate(true, &cost)) {
    finish(ceres::FAILURE, "Residual and Jacobian evaluation failed.");
    return;
  }
  s.initial_cost = cost;
  s.final_cost = cost;
  FormNormalEquations();

  ceres::IterationSummary it;
  it.iteration = 0;
  it.cost = cost;
  it.gradient_max_norm = GradientMaxNorm();
  it.gradient_norm = std::sqrt(normal_.g_camera.squaredNorm() + [&] {
    double sum = 0.0;
    for (const Eigen::Vector3d& g : normal_.g_point) sum += g.squaredNorm();
    return sum;
  }());
  it.trust_region_radius = options_.initial_trust_region_radius;
  it.step_is_valid = false;
  it.step_is_successful = false;
  it.iteration_time_in_seconds = SecondsSince(start);
  it.cumulative_time_in_seconds = it.iteration_time_in_seconds + s.preprocessor_time_in_seconds;
  s.iterations.push_back(it);
  if (it.gradient_max_norm <= options_.gradient_tolerance) {
    finish(ceres::CONVERGENCE, Format("Gradient tolerance reached. Gradient max norm: %e <= %e",
                                      it.gradient_max_norm, options_.gradient_tolerance));
    return;
  }
  if (!run_callbacks(it)) return;

  double radius = options_.initial_trust_region_radius;
  double decrease_factor = 2.0;
  int invalid_steps = 0;
  double x_norm = norm_of_parameters();
  int successful = 0, unsuccessful = 0;
  for (;;) {
    if (it.iteration >= options_.max_num_iterations) {
      finish(ceres::NO_CONVERGENCE, "Maximum number of iterations reached. Number of iterations: " +
                                        std::to_string(it.iteration) + ".");
      break;
    }
    if (SecondsSince(start) >= options_.max_solver_time_in_seconds) {
      finish(ceres::NO_CONVERGENCE,
             Format("Maximum solver time reached. Total solver time: %e >= %e.",
                    SecondsSince(start), options_.max_solver_time_in_seconds));
      break;
    }
    const auto iteration_start = Clock::now();
    it = ceres::IterationSummary();
    it.iteration = static_cast<int>(s.iterations.size());
    it.trust_region_radius = radius;
    it.linear_solver_iterations = 1;
    bool valid = SolveStep(radius);
    it.step_solver_time_in_seconds = SecondsSince(iteration_start);
    const double model_cost_change = valid ? ModelCostChange() : 0.0;
    valid = valid && model_cost_change > 0.0;
    it.step_is_valid = valid;
    double candidate_cost = std::numeric_limits<double>::max();
    bool accept = false;
    if (!valid) {
      ++invalid_steps;
      if (invalid_steps > options_.max_num_consecutive_invalid_steps) {
        finish(ceres::FAILURE,
               "Number of consecutive invalid steps more than "
               "Solver::Options::max_num_consecutive_invalid_steps: " +
                   std::to_string(options_.max_num_consecutive_invalid_steps));
        break;
      }
      radius /= decrease_factor;
      decrease_factor *= 2.0;
    } else {
      invalid_steps = 0;
      // The candidate x + delta, written into the parameter blocks.
      save();
      double step_squared = 0.0;
      for (size_t i = 0; i < landmarks_.size(); ++i) {
        Eigen::Map<Eigen::Vector3d> point(landmarks_[i]);
        point += step_point_[i];
        step_squared += step_point_[i].squaredNorm();
      }
      for (size_t c = 0; c < cameras_.size(); ++c) {
        const VectorD delta = step_camera_.template segment<D>(D * c);
        const double* x = saved_.data() + 3 * landmarks_.size() + D * c;
        Eigen::Map<VectorD> camera(cameras_[c]);
        if (camera_manifold_[c] == nullptr ||
            !camera_manifold_[c]->Plus(x, delta.data(), cameras_[c])) {
          camera = Eigen::Map<const VectorD>(x) + delta;
        }
        step_squared += (camera - Eigen::Map<const VectorD>(x)).squaredNorm();
      }
      it.step_norm = std::sqrt(step_squared);
      if (it.step_norm <= (x_norm + options_.parameter_tolerance) * options_.parameter_tolerance) {
        restore();
        if (callback_ != nullptr) callback_->PrepareForEvaluation(false, true);
        finish(ceres::CONVERGENCE,
               Format("Parameter tolerance reached. Relative step_norm: %e <= %e.",
                      it.step_norm / (x_norm + options_.parameter_tolerance),
                      options_.parameter_tolerance));
        break;
      }
      if (callback_ != nullptr) callback_->PrepareForEvaluation(false, true);
      if (!Evaluate(false, &candidate_cost)) candidate_cost = std::numeric_limits<double>::max();
      it.cost_change = cost - candidate_cost;
      if (std::fabs(it.cost_change) <= options_.function_tolerance * cost) {
        restore();
        if (callback_ != nullptr) callback_->PrepareForEvaluation(false, true);
        it.cost = cost;
        finish(ceres::CONVERGENCE,
               Format("Function tolerance reached. |cost_change|/cost: %e <= %e",
                      std::fabs(it.cost_change) / cost, options_.function_tolerance));
        break;
      }
      it.relative_decrease = it.cost_change / model_cost_change;
      accept = it.relative_decrease > options_.min_relative_decrease;
      if (accept) {
        if (callback_ != nullptr) callback_->PrepareForEvaluation(true, false);
        double new_cost = 0.0;
        if (!Evaluate(true, &new_cost)) {
          finish(ceres::FAILURE, "Residual and Jacobian evaluation failed.");
          break;
        }
        cost = new_cost;
        FormNormalEquations();
        x_norm = norm_of_parameters();
        radius = radius / std::max(1.0 / 3.0, 1.0 - std::pow(2.0 * it.relative_decrease - 1.0, 3));
        radius = std::min(radius, options_.max_trust_region_radius);
        decrease_factor = 2.0;
      } else {
        restore();
        radius /= decrease_factor;
        decrease_factor *= 2.0;
      }
    }
    accept ? ++successful : ++unsuccessful;
    it.step_is_successful = accept;
    it.cost = cost;
    s.final_cost = cost;
    if (accept) {
      it.gradient_max_norm = GradientMaxNorm();
      double sum = normal_.g_camera.squaredNorm();
      for (const Eigen::Vector3d& g : normal_.g_point) sum += g.squaredNorm();
      it.gradient_norm = std::sqrt(sum);
    } else {
      it.gradient_max_norm = s.iterations.back().gradient_max_norm;
      it.gradient_norm = s.iterations.back().gradient_norm;
    }
    it.iteration_time_in_seconds = SecondsSince(iteration_start);
    it.cumulative_time_in_seconds = SecondsSince(start) + s.preprocessor_time_in_seconds;
    s.iterations.push_back(it);
    s.num_successful_steps = successful;
    s.num_unsuccessful_steps = unsuccessful;
    if (!run_callbacks(it)) break;
    if (accept && it.gradient_max_norm <= options_.gradient_tolerance) {
      finish(ceres::CONVERGENCE, Format("Gradient tolerance reached. Gradient max norm: %e <= %e",
                                        it.gradient_max_norm, options_.gradient_tolerance));
      break;
    }
    if (radius < options_.min_trust_region_radius) {
      finish(ceres::CONVERGENCE, Format("Minimum trust region radius reached. Trust region radius: "
                                        "%e <= %e",
                                        radius, options_.min_trust_region_radius));
      break;
    }
  }
  s.num_successful_steps = successful;
  s.num_unsuccessful_steps = unsuccessful;
}

template <int D>
bool Run(const ceres::Solver::Options& options, const std::vector<double*>& landmark_blocks,
         ceres::EvaluationCallback* callback, const SchurMinimizerLimits& limits,
         const SchurProblem& problem, ceres::Solver::Summary* summary, std::string* why_not) {
  const auto start = Clock::now();
  auto minimizer = std::make_unique<Minimizer<D>>(options, callback);
  if (!minimizer->Build(problem, landmark_blocks, limits, why_not)) return false;
  *summary = ceres::Solver::Summary();
  summary->preprocessor_time_in_seconds = SecondsSince(start);
  minimizer->Minimize(summary);
  return true;
}

}  // namespace

void SchurProblem::AddResidualBlock(const ceres::CostFunction* cost,
                                    const ceres::LossFunction* loss,
                                    const std::vector<double*>& parameter_blocks) {
  CHECK_EQ(parameter_blocks.size(), cost->parameter_block_sizes().size());
  residuals.push_back({cost, loss, static_cast<int>(blocks.size())});
  blocks.insert(blocks.end(), parameter_blocks.begin(), parameter_blocks.end());
}

bool SchurProblem::Read(const ceres::Problem& problem, std::string* why_not) {
  *this = SchurProblem();
  std::vector<double*> parameter_blocks;
  problem.GetParameterBlocks(&parameter_blocks);
  for (double* block : parameter_blocks) {
    if (problem.IsParameterBlockConstant(block)) {
      constant_blocks.push_back(block);
      continue;
    }
    for (int i = 0; i < problem.ParameterBlockSize(block); ++i) {
      if (problem.GetParameterLowerBound(block, i) > -std::numeric_limits<double>::max() ||
          problem.GetParameterUpperBound(block, i) < std::numeric_limits<double>::max()) {
        *why_not = "a parameter block has bounds";
        return false;
      }
    }
    if (const ceres::Manifold* manifold = problem.GetManifold(block)) {
      manifolds.emplace_back(block, manifold);
    }
  }
  std::vector<ceres::ResidualBlockId> ids;
  problem.GetResidualBlocks(&ids);
  residuals.reserve(ids.size());
  std::vector<double*> residual_blocks;
  for (ceres::ResidualBlockId id : ids) {
    problem.GetParameterBlocksForResidualBlock(id, &residual_blocks);
    AddResidualBlock(problem.GetCostFunctionForResidualBlock(id),
                     problem.GetLossFunctionForResidualBlock(id), residual_blocks);
  }
  return true;
}

bool SchurMinimize(const ceres::Solver::Options& options,
                   const std::vector<double*>& landmark_blocks, ceres::EvaluationCallback* callback,
                   const SchurMinimizerLimits& limits, ceres::Problem* problem,
                   ceres::Solver::Summary* summary, std::string* why_not) {
  CHECK(problem != nullptr);
  CHECK(why_not != nullptr);
  SchurProblem read;
  if (!read.Read(*problem, why_not)) return false;
  return SchurMinimize(options, landmark_blocks, callback, limits, read, summary, why_not);
}

bool SchurMinimize(const ceres::Solver::Options& options,
                   const std::vector<double*>& landmark_blocks, ceres::EvaluationCallback* callback,
                   const SchurMinimizerLimits& limits, const SchurProblem& problem,
                   ceres::Solver::Summary* summary, std::string* why_not) {
  CHECK(summary != nullptr);
  CHECK(why_not != nullptr);
  if (options.minimizer_type != ceres::TRUST_REGION ||
      options.trust_region_strategy_type != ceres::LEVENBERG_MARQUARDT) {
    *why_not = "only Levenberg-Marquardt";
    return false;
  }
  if (options.use_inner_iterations || options.use_nonmonotonic_steps) {
    *why_not = "no inner iterations or non-monotonic steps";
    return false;
  }
  if (options.linear_solver_type != ceres::DENSE_SCHUR &&
      options.linear_solver_type != ceres::SPARSE_SCHUR) {
    *why_not = std::string("DENSE_SCHUR or SPARSE_SCHUR only, not ") +
               ceres::LinearSolverTypeToString(options.linear_solver_type);
    return false;
  }
  if (options.linear_solver_type == ceres::SPARSE_SCHUR &&
      options.sparse_linear_algebra_library_type != ceres::SUITE_SPARSE) {
    *why_not = "SPARSE_SCHUR with SuiteSparse only";
    return false;
  }
  // The camera block size: that of the first non-constant block that is not a landmark.
  std::vector<const double*> skipped(landmark_blocks.begin(), landmark_blocks.end());
  skipped.insert(skipped.end(), problem.constant_blocks.begin(), problem.constant_blocks.end());
  std::sort(skipped.begin(), skipped.end());
  int camera_size = 0;
  for (const SchurProblem::ResidualBlock& residual : problem.residuals) {
    const std::vector<int32_t>& sizes = residual.cost->parameter_block_sizes();
    for (size_t s = 0; s < sizes.size() && camera_size == 0; ++s) {
      const double* block = problem.blocks[residual.first_block + s];
      if (!std::binary_search(skipped.begin(), skipped.end(), block)) camera_size = sizes[s];
    }
    if (camera_size != 0) break;
  }
  switch (camera_size) {
    case 0:  // No camera to solve for: any size serves.
    case 6:
      return Run<6>(options, landmark_blocks, callback, limits, problem, summary, why_not);
    case 9:
      return Run<9>(options, landmark_blocks, callback, limits, problem, summary, why_not);
    default:
      *why_not = "camera blocks of size " + std::to_string(camera_size) + " (6 or 9 only)";
      return false;
  }
}

}  // namespace rba
