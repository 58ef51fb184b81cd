#include "rba/bundle_adjuster.h"

#include <ceres/ceres.h>
#include <glog/logging.h>
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <sstream>

#include "rba/chain_reprojection_error.h"
#include "rba/keyframe_tree.h"
#include "rba/linear_solver_choice.h"
#include "rba/pose_cache.h"
#include "rba/scale_anchor_manifold.h"
#include "rba/schur_minimizer.h"

namespace rba {
namespace {

double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

double ThreadCpuSeconds() {
  timespec t;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

template <typename Model>
ceres::CostFunction* MakeCost(JacobianType type, const Measurement& z, const ChainLayout& layout,
                              const std::vector<double>& constant_intrinsics) {
  if (type == JacobianType::kAutomatic) {
    return ChainReprojectionFunctor<Model>::Create(z.pixel, z.sigma, layout, constant_intrinsics);
  }
  return ChainReprojectionCost<Model>::Create(z.pixel, z.sigma, layout, constant_intrinsics);
}

ceres::CostFunction* MakeCost(CameraModel model, JacobianType type, const Measurement& z,
                              const ChainLayout& layout,
                              const std::vector<double>& constant_intrinsics) {
  switch (model) {
    case CameraModel::kPinholeRadTan:
      return MakeCost<PinholeRadTanModel>(type, z, layout, constant_intrinsics);
    case CameraModel::kBal:
      return MakeCost<BalModel>(type, z, layout, constant_intrinsics);
  }
  LOG(FATAL) << "unknown camera model";
  return nullptr;
}

void UsePoseCache(ceres::CostFunction* cost, CameraModel model,
                  const std::vector<const PoseCache::Entry*>& links) {
  switch (model) {
    case CameraModel::kPinholeRadTan:
      static_cast<ChainReprojectionCost<PinholeRadTanModel>*>(cost)->UsePoseCache(links);
      return;
    case CameraModel::kBal:
      static_cast<ChainReprojectionCost<BalModel>*>(cost)->UsePoseCache(links);
      return;
  }
}

std::unique_ptr<ceres::LossFunction> MakeLoss(LossType type, double scale) {
  switch (type) {
    case LossType::kNone:
      return nullptr;
    case LossType::kHuber:
      return std::make_unique<ceres::HuberLoss>(scale);
    case LossType::kCauchy:
      return std::make_unique<ceres::CauchyLoss>(scale);
  }
  return nullptr;
}

}  // namespace

bool ParseLossType(const std::string& name, LossType* out) {
  if (name == "none")
    *out = LossType::kNone;
  else if (name == "huber")
    *out = LossType::kHuber;
  else if (name == "cauchy")
    *out = LossType::kCauchy;
  else
    return false;
  return true;
}

bool ParseJacobianType(const std::string& name, JacobianType* out) {
  if (name == "analytic")
    *out = JacobianType::kAnalytic;
  else if (name == "automatic")
    *out = JacobianType::kAutomatic;
  else
    return false;
  return true;
}

bool ParseMinimizerType(const std::string& name, MinimizerType* out) {
  if (name == "ceres")
    *out = MinimizerType::kCeres;
  else if (name == "schur")
    *out = MinimizerType::kSchur;
  else
    return false;
  return true;
}

const char* MinimizerTypeName(MinimizerType minimizer) {
  return minimizer == MinimizerType::kSchur ? "schur" : "ceres";
}

const char* LossTypeName(LossType loss) {
  switch (loss) {
    case LossType::kNone:
      return "none";
    case LossType::kHuber:
      return "huber";
    case LossType::kCauchy:
      return "cauchy";
  }
  return "unknown";
}

BundleAdjusterOptions::BundleAdjusterOptions() {
  solver.linear_solver_type = ceres::SPARSE_SCHUR;
  solver.max_num_iterations = 50;
  solver.num_threads = 1;
  solver.logging_type = ceres::SILENT;  // A library never prints; callers read the summary.
}

bool BundleAdjusterOptions::Check(std::string* error) const {
  if (!(loss_scale > 0.0) || !std::isfinite(loss_scale)) {
    *error = "loss_scale must be finite and > 0, got " + std::to_string(loss_scale);
    return false;
  }
  if (!(outlier_sigma >= 0.0) || !std::isfinite(outlier_sigma)) {
    *error = "outlier_sigma must be finite and >= 0 (0: off), got " + std::to_string(outlier_sigma);
    return false;
  }
  if (max_residual_removals < 0) {
    *error = "max_residual_removals must be >= 0, got " + std::to_string(max_residual_removals);
    return false;
  }
  if (known_first_keyframes < 0) {
    *error = "known_first_keyframes must be >= 0, got " + std::to_string(known_first_keyframes);
    return false;
  }
  if (min_iterations_before_stop < 0) {
    *error = "min_iterations_before_stop must be >= 0, got " +
             std::to_string(min_iterations_before_stop);
    return false;
  }
  std::string message;
  if (!solver.IsValid(&message)) {
    *error = "solver options: " + message;
    return false;
  }
  return true;
}

KeyframeId ScaleAnchor(const Map& map) {
  if (map.num_keyframes() == 0) return kInvalidKeyframe;
  const auto& children = map.keyframe(map.root()).children;
  if (children.empty()) return kInvalidKeyframe;
  return *std::min_element(children.begin(), children.end());
}

std::string AdjustmentSummary::BriefReport() const {
  std::ostringstream out;
  out << "cost " << initial_cost << " -> " << final_cost << ", " << iterations << " iterations, "
      << solve_seconds << " s, rms " << rms_reprojection_px << " px, " << num_keyframes
      << " keyframes, " << num_landmarks << " landmarks, " << num_residuals << " residuals";
  if (behind_camera > 0)
    out << " (" << behind_camera << " measurements behind their camera left out)";
  out << ": " << termination;
  return out.str();
}

namespace {

// Every index of the selection in range, and no list beside all_measurements.
bool CheckSelection(const ProblemSelection& selection, const Map& map, std::string* error) {
  auto out_of_range = [error](const char* what, size_t value, size_t size) {
    *error = std::string("selection: ") + what + " " + std::to_string(value) +
             " out of range [0, " + std::to_string(size) + ")";
    return false;
  };
  if (selection.all_measurements && !selection.measurements.empty()) {
    *error = "selection: " + std::to_string(selection.measurements.size()) +
             " measurements listed but all_measurements is true (set it false to adjust only "
             "the listed ones)";
    return false;
  }
  for (size_t m : selection.measurements) {
    if (m >= map.num_measurements()) {
      return out_of_range("measurement index", m, map.num_measurements());
    }
  }
  for (KeyframeId k : selection.constant_keyframes) {
    if (k >= map.num_keyframes()) return out_of_range("constant keyframe", k, map.num_keyframes());
  }
  for (LandmarkId i : selection.constant_landmarks) {
    if (i >= map.num_landmarks()) return out_of_range("constant landmark", i, map.num_landmarks());
  }
  if (selection.scale_anchor != kInvalidKeyframe && selection.scale_anchor >= map.num_keyframes()) {
    return out_of_range("scale_anchor keyframe", selection.scale_anchor, map.num_keyframes());
  }
  return true;
}

}  // namespace

bool PreparedAdjustment::Prepare(const BundleAdjusterOptions& options,
                                 const ProblemSelection& selection, const Map& map,
                                 std::string* error) {
  CHECK(error != nullptr);
  const auto start = std::chrono::steady_clock::now();
  *this = PreparedAdjustment();
  if (!options.Check(error)) return false;
  if (!CheckSelection(selection, map, error)) return false;
  const KeyframeId num_known = static_cast<KeyframeId>(options.known_first_keyframes);
  if (num_known > map.num_keyframes()) {
    *error = "known_first_keyframes " + std::to_string(num_known) + " but the map has " +
             std::to_string(map.num_keyframes()) + " keyframes";
    return false;
  }
  options_ = options;
  root_ = map.root();

  // With optimised intrinsics each keyframe's block carries its camera's intrinsics, so every
  // camera has exactly one keyframe.
  block_size_ = 6;
  if (options.optimize_intrinsics) {
    std::vector<KeyframeId> owner(map.num_cameras(), kInvalidKeyframe);
    for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
      const CameraId c = map.keyframe(k).camera;
      if (owner[c] != kInvalidKeyframe) {
        *error = "optimize_intrinsics needs one camera per keyframe; camera " + std::to_string(c) +
                 " is shared by keyframes " + std::to_string(owner[c]) + " and " +
                 std::to_string(k);
        return false;
      }
      owner[c] = k;
      block_size_ = std::max(block_size_, 6 + static_cast<int>(map.camera(c).params.size()));
    }
  }
  cameras_ = map.cameras();

  // The residuals with map ids first. The keyframes' ids are then sorted and replaced by local
  // indices here; the landmarks', the larger part, after the lock (Index, at the start of
  // Solve), from copies of their positions. Sorted ids keep Ceres' order of the parameter
  // blocks (by address within an elimination group) that of the map, so that a solve's
  // arithmetic, and its result, do not depend on what else the map holds.
  std::vector<int> local_of_keyframe(map.num_keyframes(), -1);  // Map id -> local index.
  auto use_keyframe = [&](KeyframeId k) {
    if (local_of_keyframe[k] < 0) {
      local_of_keyframe[k] = 0;
      keyframe_ids_.push_back(k);
    }
  };
  auto add = [&](const Measurement& z, size_t index) {
    Residual r;
    r.measurement = index;
    r.landmark = static_cast<int>(z.landmark);
    r.observer = static_cast<int>(z.keyframe);
    r.pixel = z.pixel;
    r.sigma = z.sigma;
    r.camera = map.keyframe(z.keyframe).camera;
    r.first_link = static_cast<int>(links_.size());
    for (const ChainLink& link : Chain(map, z.keyframe, map.landmark(z.landmark).reference)) {
      links_.push_back({static_cast<int>(link.keyframe), link.inverse});
      use_keyframe(link.keyframe);
    }
    r.num_links = static_cast<int>(links_.size()) - r.first_link;
    use_keyframe(z.keyframe);
    residual_points_.push_back(map.landmark(z.landmark).position);
    residuals_.push_back(r);
  };
  if (selection.all_measurements) {
    for (size_t m = 0; m < map.num_measurements(); ++m) {
      if (!map.measurements()[m].outlier) add(map.measurements()[m], m);
    }
  } else {
    residuals_.reserve(selection.measurements.size());
    residual_points_.reserve(selection.measurements.size());
    for (size_t m : selection.measurements) add(map.measurements()[m], m);
  }
  std::sort(keyframe_ids_.begin(), keyframe_ids_.end());
  for (size_t k = 0; k < keyframe_ids_.size(); ++k) {
    local_of_keyframe[keyframe_ids_[k]] = static_cast<int>(k);
  }
  auto local_keyframe = [&](KeyframeId id) { return local_of_keyframe[id]; };
  for (Residual& r : residuals_) r.observer = local_keyframe(static_cast<KeyframeId>(r.observer));
  for (Link& link : links_) link.keyframe = local_keyframe(static_cast<KeyframeId>(link.keyframe));
  constant_landmarks_ = selection.constant_landmarks;
  indexed_ = false;

  // The problem's own copies of the parameters, one contiguous array in id order.
  storage_.assign(keyframe_ids_.size() * block_size_, 0.0);
  for (size_t k = 0; k < keyframe_ids_.size(); ++k) {
    const Keyframe& kf = map.keyframe(keyframe_ids_[k]);
    std::copy_n(kf.twist_parent_keyframe.data(), 6, block(static_cast<int>(k)));
    if (options.optimize_intrinsics) {
      const std::vector<double>& params = map.camera(kf.camera).params;
      std::copy(params.begin(), params.end(), block(static_cast<int>(k)) + 6);
    }
  }

  keyframe_held_.assign(keyframe_ids_.size(), 0);
  for (KeyframeId k : selection.constant_keyframes) {
    const int local = local_keyframe(k);
    if (local >= 0) keyframe_held_[local] = 1;
  }
  for (size_t k = 0; k < keyframe_ids_.size() && keyframe_ids_[k] < num_known; ++k) {
    keyframe_held_[k] = 1;
  }
  const KeyframeId anchor =
      selection.scale_anchor != kInvalidKeyframe ? selection.scale_anchor : ScaleAnchor(map);
  if (options.fix_scale && num_known < 2 && anchor != kInvalidKeyframe) {
    scale_anchor_ = local_keyframe(anchor);
  }
  prepare_seconds_ = SecondsSince(start);
  return true;
}

void PreparedAdjustment::Index() {
  if (indexed_) return;
  indexed_ = true;
  // Each landmark's residuals together (stable: a landmark's in the selection's order), so that
  // the solver's passes over the residuals (the cost objects, allocated in this order) and over
  // the landmarks visit memory in one order; landmarks numbered in increasing map id.
  std::vector<int> order(residuals_.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
  std::stable_sort(order.begin(), order.end(), [this](int a, int b) {
    return static_cast<uint32_t>(residuals_[a].landmark) <
           static_cast<uint32_t>(residuals_[b].landmark);
  });
  std::vector<Residual> sorted(residuals_.size());
  landmark_ids_.clear();
  points_.clear();
  for (size_t i = 0; i < order.size(); ++i) {
    Residual r = residuals_[order[i]];
    const LandmarkId id = static_cast<LandmarkId>(static_cast<uint32_t>(r.landmark));
    if (landmark_ids_.empty() || landmark_ids_.back() != id) {
      landmark_ids_.push_back(id);
      points_.push_back(residual_points_[order[i]]);
    }
    r.landmark = static_cast<int>(landmark_ids_.size()) - 1;
    sorted[i] = r;
  }
  residuals_ = std::move(sorted);
  residual_points_ = std::vector<Eigen::Vector3d>();
  landmark_held_.assign(landmark_ids_.size(), 0);
  for (LandmarkId i : constant_landmarks_) {
    const auto it = std::lower_bound(landmark_ids_.begin(), landmark_ids_.end(), i);
    if (it != landmark_ids_.end() && *it == i) landmark_held_[it - landmark_ids_.begin()] = 1;
  }
}

Eigen::Vector3d PreparedAdjustment::PointInObserver(const Residual& r,
                                                    const std::vector<Rigid3d>& T,
                                                    const std::vector<Rigid3d>& T_inverse) const {
  // p_observer = L[0] * ... * L[n-1] * X: apply the links from the last.
  Eigen::Vector3d p = points_[r.landmark];
  for (int l = r.first_link + r.num_links - 1; l >= r.first_link; --l) {
    const Link& link = links_[l];
    p = (link.inverse ? T_inverse[link.keyframe] : T[link.keyframe]) * p;
  }
  return p;
}

namespace {

// Ends a Ceres solve at the end of an iteration once *stop reads true and min_iterations have
// run, counting those of the solves before (set_iterations_before).
class StopCallback : public ceres::IterationCallback {
 public:
  StopCallback(const std::atomic<bool>* stop, int min_iterations)
      : stop_(stop), min_iterations_(min_iterations) {}
  void set_iterations_before(int iterations) { iterations_before_ = iterations; }
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& summary) override {
    return iterations_before_ + summary.iteration >= min_iterations_ &&
                   stop_->load(std::memory_order_relaxed)
               ? ceres::SOLVER_TERMINATE_SUCCESSFULLY
               : ceres::SOLVER_CONTINUE;
  }

 private:
  const std::atomic<bool>* stop_;
  int min_iterations_;
  int iterations_before_ = 0;
};

}  // namespace

bool PreparedAdjustment::Solve(AdjustmentSummary* summary, std::string* error) {
  CHECK(summary != nullptr);
  CHECK(error != nullptr);
  CHECK(!solved_) << "PreparedAdjustment::Solve runs once per Prepare";
  solved_ = true;
  const auto setup_start = std::chrono::steady_clock::now();
  const double cpu_start = ThreadCpuSeconds();
  *summary = AdjustmentSummary();
  Index();
  const size_t num_keyframes = keyframe_ids_.size();

  std::vector<Rigid3d> T(num_keyframes), T_inverse(num_keyframes);
  auto update_transforms = [&] {
    for (size_t k = 0; k < num_keyframes; ++k) {
      T[k] = ExpSE3<double>(block(static_cast<int>(k)));
      T_inverse[k] = T[k].Inverse();
    }
  };
  if (options_.reject_behind_camera) update_transforms();

  // Per-keyframe exp, inverse and left Jacobian, shared by the analytic residuals (Ceres'
  // evaluation callbacks are incompatible with inner iterations).
  const bool use_cache =
      options_.jacobian == JacobianType::kAnalytic && !options_.solver.use_inner_iterations;
  PoseCache cache(num_keyframes);
  std::vector<const PoseCache::Entry*> entry_of(num_keyframes, nullptr);
  // The cost objects are the adjustment's own, declared before any problem so that they
  // outlive it: a problem that owns them keeps a reference count per cost in a std::map, one
  // insertion per residual and one erasure each at its destruction.
  // Per residual: its cost, or null if left out.
  std::vector<std::unique_ptr<ceres::CostFunction>> costs(residuals_.size());
  const std::unique_ptr<ceres::LossFunction> loss = MakeLoss(options_.loss, options_.loss_scale);
  const auto anchor_manifold = std::make_unique<ScaleAnchorManifold>(block_size_);

  keyframe_optimised_.assign(num_keyframes, 0);
  landmark_optimised_.assign(points_.size(), 0);
  outlier_measurements_.clear();
  std::vector<char> in_problem(residuals_.size(), 0);  // Per residual: 0 if left out.
  std::vector<double*> blocks;
  std::vector<const PoseCache::Entry*> cached_links;
  const std::vector<double> no_intrinsics;
  ChainLayout layout;
  layout.block_size = block_size_;
  layout.reject_behind_camera = options_.reject_behind_camera;
  // Residual r's parameter blocks, in its cost's order, and the cost's chain layout.
  auto parameter_blocks = [&](const Residual& r) {
    blocks.clear();
    layout.inverse.clear();
    blocks.push_back(points_[r.landmark].data());
    for (int l = r.first_link; l < r.first_link + r.num_links; ++l) {
      blocks.push_back(block(links_[l].keyframe));
      layout.inverse.push_back(links_[l].inverse);
    }
    layout.intrinsics_block = -1;
    if (options_.optimize_intrinsics) {
      if (r.num_links > 0 && links_[r.first_link].keyframe == r.observer) {
        layout.intrinsics_block = 0;
      } else {  // The observer is the local root: its block joins for its intrinsics only.
        layout.intrinsics_block = r.num_links;
        blocks.push_back(block(r.observer));
      }
    }
  };
  for (size_t i = 0; i < residuals_.size(); ++i) {
    const Residual& r = residuals_[i];
    const Camera& camera = cameras_[r.camera];
    if (options_.reject_behind_camera) {
      Eigen::Vector2d uv;
      if (!camera.Project(PointInObserver(r, T, T_inverse), &uv)) {
        ++summary->behind_camera;
        continue;
      }
    }
    parameter_blocks(r);
    for (int l = r.first_link; l < r.first_link + r.num_links; ++l) {
      keyframe_optimised_[links_[l].keyframe] = 1;
    }
    if (layout.intrinsics_block == r.num_links) keyframe_optimised_[r.observer] = 1;
    Measurement z;
    z.pixel = r.pixel;
    z.sigma = r.sigma;
    ceres::CostFunction* cost =
        MakeCost(camera.model, options_.jacobian, z, layout,
                 options_.optimize_intrinsics ? no_intrinsics : camera.params);
    if (use_cache) {
      cached_links.clear();
      for (int l = r.first_link; l < r.first_link + r.num_links; ++l) {
        const PoseCache::Entry*& entry = entry_of[links_[l].keyframe];
        if (entry == nullptr) entry = cache.Add(block(links_[l].keyframe));
        cached_links.push_back(entry);
      }
      UsePoseCache(cost, camera.model, cached_links);
    }
    costs[i].reset(cost);
    in_problem[i] = 1;
    landmark_optimised_[r.landmark] = 1;
  }
  for (size_t k = 0; k < num_keyframes; ++k) {
    if (keyframe_held_[k] && keyframe_optimised_[k]) keyframe_optimised_[k] = 0;  // Not written.
  }
  for (size_t i = 0; i < points_.size(); ++i) {
    if (landmark_held_[i] && landmark_optimised_[i]) landmark_optimised_[i] = 0;
  }
  const bool anchored = scale_anchor_ >= 0 && keyframe_optimised_[scale_anchor_] &&
                        Eigen::Map<const Eigen::Vector3d>(block(scale_anchor_)).norm() > 0.0;

  // The problem as the Schur minimiser reads it, from the residuals in it: their costs and
  // blocks, the held blocks constant, the scale anchor's manifold; the blocks of each kind in
  // it. A ceres::Problem is built from it only for ceres::Solve (the Schur minimiser does not
  // need one: building and destroying it was about a third of a local adjustment's time).
  SchurProblem described;
  std::vector<double*> landmark_blocks;
  std::vector<double*> keyframe_blocks;
  std::vector<double*> free_keyframe_blocks;
  int dimension = 0;  // Of the reduced camera system.
  std::vector<char> keyframe_in(num_keyframes), landmark_in(points_.size());
  auto describe = [&] {
    described = SchurProblem();
    described.residuals.reserve(residuals_.size());
    described.blocks.reserve(residuals_.size() + links_.size());
    keyframe_in.assign(num_keyframes, 0);
    landmark_in.assign(points_.size(), 0);
    for (size_t i = 0; i < residuals_.size(); ++i) {
      if (!in_problem[i]) continue;
      const Residual& r = residuals_[i];
      parameter_blocks(r);
      described.AddResidualBlock(costs[i].get(), loss.get(), blocks);
      landmark_in[r.landmark] = 1;
      for (int l = r.first_link; l < r.first_link + r.num_links; ++l) {
        keyframe_in[links_[l].keyframe] = 1;
      }
      if (layout.intrinsics_block == r.num_links) keyframe_in[r.observer] = 1;
    }
    landmark_blocks.clear();
    keyframe_blocks.clear();
    free_keyframe_blocks.clear();
    dimension = 0;
    for (size_t k = 0; k < num_keyframes; ++k) {
      if (!keyframe_in[k]) continue;
      double* b = block(static_cast<int>(k));
      keyframe_blocks.push_back(b);
      if (keyframe_held_[k]) {
        described.constant_blocks.push_back(b);
      } else {
        free_keyframe_blocks.push_back(b);
        dimension += block_size_;
      }
    }
    for (size_t i = 0; i < points_.size(); ++i) {
      if (!landmark_in[i]) continue;
      double* b = points_[i].data();
      landmark_blocks.push_back(b);
      if (landmark_held_[i]) described.constant_blocks.push_back(b);
    }
    if (anchored && keyframe_in[scale_anchor_]) {
      described.manifolds.emplace_back(block(scale_anchor_), anchor_manifold.get());
    }
  };
  describe();
  ceres::Solver::Options solver_options = options_.solver;
  if (options_.automatic_linear_solver) {
    const LinearSolverChoice choice =
        ChooseLinearSolver(described, landmark_blocks, free_keyframe_blocks, dimension);
    solver_options.linear_solver_type = choice.type;
    solver_options.preconditioner_type = choice.preconditioner;
  }
  summary->setup_seconds = prepare_seconds_ + SecondsSince(setup_start);
  summary->num_residuals = static_cast<int>(described.residuals.size());
  if (options_.stop != nullptr && options_.min_iterations_before_stop == 0 &&
      options_.stop->load()) {
    // Stopped during the set-up: nothing solved, nothing to write back.
    keyframe_optimised_.assign(num_keyframes, 0);
    landmark_optimised_.assign(points_.size(), 0);
    summary->stopped = true;
    summary->solve_cpu_seconds = ThreadCpuSeconds() - cpu_start;
    summary->termination = "stopped before the first iteration";
    return true;
  }

  // For ceres::Solve only: the problem, built from `described` when first needed.
  ceres::Problem::Options problem_options;
  if (use_cache) problem_options.evaluation_callback = &cache;
  problem_options.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  // Residual blocks are removed only to leave outliers out (outlier_sigma), and never with
  // Ceres' fast removal: its hash sets, one for the problem and one per parameter block, cost
  // on every insertion and query and at the problem's destruction (on the long rendered path's
  // final adjustment of 550,000 residuals, 1.4 s of its 5.3 s). Without them each removal is a
  // linear search of the residual blocks: up to options_.max_residual_removals of them are
  // removed so, and beyond that the problem is built again without its outliers.
  std::unique_ptr<ceres::Problem> problem;
  std::vector<ceres::ResidualBlockId> block_of;  // Per residual, in `problem`.
  auto build_ceres_problem = [&] {
    problem = std::make_unique<ceres::Problem>(problem_options);
    block_of.assign(residuals_.size(), nullptr);
    for (size_t i = 0; i < residuals_.size(); ++i) {
      if (!in_problem[i]) continue;
      parameter_blocks(residuals_[i]);
      block_of[i] = problem->AddResidualBlock(costs[i].get(), loss.get(), blocks);
    }
    for (const double* b : described.constant_blocks) {
      problem->SetParameterBlockConstant(const_cast<double*>(b));
    }
    for (const auto& [b, manifold] : described.manifolds) {
      problem->SetManifold(const_cast<double*>(b), const_cast<ceres::Manifold*>(manifold));
    }
    if (!options_.solver.linear_solver_ordering) {
      solver_options.linear_solver_ordering.reset();
      SetSchurOrdering(landmark_blocks, keyframe_blocks, &solver_options);
    }
  };
  // The cameras at the current values: with optimize_intrinsics each camera's intrinsics as
  // solved, from its keyframe's block.
  std::vector<Camera> solved_cameras;
  auto current_cameras = [&]() -> const std::vector<Camera>& {
    if (!options_.optimize_intrinsics) return cameras_;
    solved_cameras = cameras_;
    for (const Residual& r : residuals_) {
      std::vector<double>& params = solved_cameras[r.camera].params;
      std::copy_n(block(r.observer) + 6, params.size(), params.begin());
    }
    return solved_cameras;
  };

  StopCallback stop_callback(options_.stop, options_.min_iterations_before_stop);
  if (options_.stop != nullptr) solver_options.callbacks.push_back(&stop_callback);
  auto stopped = [&] {
    return options_.stop != nullptr && options_.stop->load() &&
           summary->ceres.termination_type == ceres::USER_SUCCESS;
  };

  // rba's minimiser where it applies (MinimizerType::kSchur), Ceres' otherwise.
  const bool try_schur = options_.minimizer == MinimizerType::kSchur &&
                         (solver_options.linear_solver_type == ceres::DENSE_SCHUR ||
                          solver_options.linear_solver_type == ceres::SPARSE_SCHUR);
  auto solve = [&](ceres::Solver::Summary* out) {
    if (try_schur) {
      std::string why_not;
      SchurMinimizerLimits limits;
      limits.max_dimension = kDenseMaxFilledDimension;
      if (SchurMinimize(solver_options, landmark_blocks, use_cache ? &cache : nullptr, limits,
                        described, out, &why_not)) {
        summary->minimizer = MinimizerType::kSchur;
        return;
      }
      VLOG(1) << "Schur minimiser not used: " << why_not;
    }
    summary->minimizer = MinimizerType::kCeres;
    if (!problem) build_ceres_problem();
    ceres::Solve(solver_options, problem.get(), out);
  };

  const auto solve_start = std::chrono::steady_clock::now();
  // With outlier_sigma, a short first solve finds the outliers (a quarter of the iterations:
  // they stand out long before convergence) and the second one, without them, finishes.
  const bool find_outliers = options_.outlier_sigma > 0.0;
  const int max_iterations = solver_options.max_num_iterations;
  if (find_outliers) {
    solver_options.max_num_iterations = std::min(max_iterations, std::max(2, max_iterations / 4));
  }
  solve(&summary->ceres);
  summary->solves = 1;
  int iterations = 0;
  // Ceres lists iteration 0 (the starting point) among its iterations.
  auto count_iterations = [&iterations](const ceres::Solver::Summary& s) {
    iterations += s.iterations.empty() ? 0 : static_cast<int>(s.iterations.size()) - 1;
  };
  count_iterations(summary->ceres);
  solver_options.max_num_iterations = max_iterations;
  stop_callback.set_iterations_before(iterations);
  const double initial_cost = summary->ceres.initial_cost;
  const bool stopped_first = stopped();
  if (find_outliers && summary->ceres.IsSolutionUsable() && (!stopped_first || iterations > 0)) {
    // Leave out the measurements beyond outlier_sigma at the solution (or where a stop left
    // it), and solve again unless stopped.
    update_transforms();
    const std::vector<Camera>& cameras = current_cameras();
    std::vector<size_t> outliers;
    for (size_t i = 0; i < residuals_.size(); ++i) {
      if (!in_problem[i]) continue;
      const Residual& r = residuals_[i];
      Eigen::Vector2d uv;
      if (cameras[r.camera].Project(PointInObserver(r, T, T_inverse), &uv) &&
          (uv - r.pixel).norm() <= options_.outlier_sigma * r.sigma) {
        continue;
      }
      outliers.push_back(i);
      outlier_measurements_.push_back(r.measurement);
    }
    summary->outliers = static_cast<int>(outlier_measurements_.size());
    const bool converged = summary->ceres.termination_type == ceres::CONVERGENCE;
    const int inliers =
        static_cast<int>(described.residuals.size()) - static_cast<int>(outliers.size());
    if (!stopped_first && (!outliers.empty() || !converged) && inliers > 0) {
      for (size_t i : outliers) in_problem[i] = 0;
      // The same problem without them, its residuals in the same order, with the linear
      // solver chosen for the first. A ceres::Problem loses them one by one, or is built again.
      const bool keep_ceres_problem =
          problem && outliers.size() <= static_cast<size_t>(options_.max_residual_removals);
      if (keep_ceres_problem) {
        for (size_t i : outliers) problem->RemoveResidualBlock(block_of[i]);
      } else {
        problem.reset();
      }
      describe();  // A kept ceres::Problem keeps its ordering (all its blocks stay).
      solve(&summary->ceres);
      summary->solves = 2;
      count_iterations(summary->ceres);
    }
  }
  summary->solve_seconds = SecondsSince(solve_start);
  summary->solve_cpu_seconds = ThreadCpuSeconds() - cpu_start;
  const ceres::Solver::Summary& s = summary->ceres;
  summary->initial_cost = initial_cost;
  summary->final_cost = s.final_cost;
  summary->iterations = iterations;
  summary->termination = s.message;
  summary->converged = s.termination_type == ceres::CONVERGENCE;
  summary->stopped = stopped();
  summary->num_residuals = s.num_residual_blocks;
  if (!s.IsSolutionUsable()) {
    *error = "solve failed: " + s.message;
    keyframe_optimised_.assign(num_keyframes, 0);
    landmark_optimised_.assign(points_.size(), 0);
    outlier_measurements_.clear();
    return false;
  }
  for (char used : keyframe_optimised_) summary->num_keyframes += used;
  for (char used : landmark_optimised_) summary->num_landmarks += used;

  // The final reprojection error over every prepared measurement, behind the camera or not.
  update_transforms();
  double sum_squared_px = 0.0;
  const std::vector<Camera>& cameras = current_cameras();
  for (const Residual& r : residuals_) {
    Eigen::Vector2d uv = Eigen::Vector2d::Zero();
    cameras[r.camera].Project(PointInObserver(r, T, T_inverse), &uv);
    sum_squared_px += (uv - r.pixel).squaredNorm();
  }
  if (!residuals_.empty())
    summary->rms_reprojection_px = std::sqrt(sum_squared_px / residuals_.size());
  return true;
}

void PreparedAdjustment::WriteBack(Map* map) const {
  CHECK(map != nullptr);
  // The root's twist is the identity by definition and is never written; with optimised
  // intrinsics its block carries its camera's values.
  for (size_t k = 0; k < keyframe_optimised_.size(); ++k) {
    if (!keyframe_optimised_[k]) continue;
    const KeyframeId id = keyframe_ids_[k];
    const double* values = storage_.data() + k * block_size_;
    if (id != root_) map->mutable_twist(id) = Eigen::Map<const Vector6d>(values);
    if (options_.optimize_intrinsics) {
      std::vector<double>& params = map->mutable_camera(map->keyframe(id).camera).params;
      std::copy_n(values + 6, params.size(), params.begin());
    }
  }
  for (size_t i = 0; i < landmark_optimised_.size(); ++i) {
    if (landmark_optimised_[i]) map->mutable_position(landmark_ids_[i]) = points_[i];
  }
  for (size_t m : outlier_measurements_) map->mutable_measurement(m).outlier = true;
}

std::vector<KeyframeId> PreparedAdjustment::optimised_keyframes() const {
  std::vector<KeyframeId> ids;
  for (size_t k = 0; k < keyframe_optimised_.size(); ++k) {
    if (keyframe_optimised_[k]) ids.push_back(keyframe_ids_[k]);
  }
  return ids;
}

std::vector<LandmarkId> PreparedAdjustment::optimised_landmarks() const {
  std::vector<LandmarkId> ids;
  for (size_t i = 0; i < landmark_optimised_.size(); ++i) {
    if (landmark_optimised_[i]) ids.push_back(landmark_ids_[i]);
  }
  return ids;
}

bool Adjust(const BundleAdjusterOptions& options, const ProblemSelection& selection, Map* map,
            AdjustmentSummary* summary, std::string* error) {
  CHECK(map != nullptr);
  CHECK(summary != nullptr);
  CHECK(error != nullptr);
  *summary = AdjustmentSummary();
  PreparedAdjustment adjustment;
  if (!adjustment.Prepare(options, selection, *map, error)) return false;
  if (!adjustment.Solve(summary, error)) return false;
  adjustment.WriteBack(map);
  return true;
}

ReprojectionStats ComputeReprojectionStats(const Map& map,
                                           const std::vector<size_t>* measurements) {
  ReprojectionStats stats;
  auto add = [&](const Measurement& z) {
    const Landmark& landmark = map.landmark(z.landmark);
    const Eigen::Vector3d p = map.T_a_b(z.keyframe, landmark.reference) * landmark.position;
    Eigen::Vector2d uv;
    if (!map.camera(map.keyframe(z.keyframe).camera).Project(p, &uv)) ++stats.behind_camera;
    stats.sum_squared_px += (uv - z.pixel).squaredNorm();
    ++stats.count;
  };
  if (measurements != nullptr) {
    for (size_t m : *measurements) add(map.measurements()[m]);
  } else {
    for (const Measurement& z : map.measurements()) {
      if (!z.outlier) add(z);
    }
  }
  if (stats.count > 0) stats.rms_px = std::sqrt(stats.sum_squared_px / stats.count);
  return stats;
}

}  // namespace rba
