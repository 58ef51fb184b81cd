#include "rba/bundle_adjuster.h"

#include <ceres/ceres.h>
#include <glog/logging.h>

#include <chrono>
#include <cmath>
#include <memory>
#include <sstream>

#include "rba/chain_reprojection_error.h"
#include "rba/keyframe_tree.h"
#include "rba/linear_solver_choice.h"
#include "rba/pose_cache.h"
#include "rba/scale_anchor_manifold.h"

namespace rba {
namespace {

double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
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
                  std::vector<const PoseCache::Entry*> links) {
  switch (model) {
    case CameraModel::kPinholeRadTan:
      static_cast<ChainReprojectionCost<PinholeRadTanModel>*>(cost)->UsePoseCache(std::move(links));
      return;
    case CameraModel::kBal:
      static_cast<ChainReprojectionCost<BalModel>*>(cost)->UsePoseCache(std::move(links));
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
  if (known_first_keyframes < 0) {
    *error = "known_first_keyframes must be >= 0, got " + std::to_string(known_first_keyframes);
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

bool Adjust(const BundleAdjusterOptions& options, const ProblemSelection& selection, Map* map,
            AdjustmentSummary* summary, std::string* error) {
  CHECK(map != nullptr);
  CHECK(summary != nullptr);
  CHECK(error != nullptr);
  if (!options.Check(error)) return false;
  const auto setup_start = std::chrono::steady_clock::now();
  *summary = AdjustmentSummary();

  if (!CheckSelection(selection, *map, error)) return false;
  const KeyframeId num_known = static_cast<KeyframeId>(options.known_first_keyframes);
  if (num_known > map->num_keyframes()) {
    *error = "known_first_keyframes " + std::to_string(num_known) + " but the map has " +
             std::to_string(map->num_keyframes()) + " keyframes";
    return false;
  }
  std::vector<size_t> measurements;
  if (selection.all_measurements) {
    for (size_t m = 0; m < map->num_measurements(); ++m) {
      if (!map->measurements()[m].outlier) measurements.push_back(m);
    }
  } else {
    measurements = selection.measurements;
  }

  // With optimised intrinsics each keyframe's block carries its camera's intrinsics, so every
  // camera has exactly one keyframe.
  const size_t num_keyframes = map->num_keyframes();
  int block_size = 6;
  if (options.optimize_intrinsics) {
    std::vector<KeyframeId> owner(map->num_cameras(), kInvalidKeyframe);
    for (KeyframeId k = 0; k < num_keyframes; ++k) {
      const CameraId c = map->keyframe(k).camera;
      if (owner[c] != kInvalidKeyframe) {
        *error = "optimize_intrinsics needs one camera per keyframe; camera " + std::to_string(c) +
                 " is shared by keyframes " + std::to_string(owner[c]) + " and " +
                 std::to_string(k);
        return false;
      }
      owner[c] = k;
      block_size = std::max(block_size, 6 + static_cast<int>(map->camera(c).params.size()));
    }
  }

  // The problem's own copies of the parameters: per keyframe [twist, intrinsics if optimised].
  // One contiguous array, in keyframe order: Ceres orders parameter blocks within an elimination
  // group by address, so this keeps a solve's arithmetic, and its result, the same run to run.
  std::vector<double> storage(num_keyframes * block_size, 0.0);
  auto block_of = [&storage, block_size](KeyframeId k) { return storage.data() + k * block_size; };
  for (KeyframeId k = 0; k < num_keyframes; ++k) {
    const Keyframe& kf = map->keyframe(k);
    std::copy_n(kf.twist_parent_keyframe.data(), 6, block_of(k));
    if (options.optimize_intrinsics) {
      const std::vector<double>& params = map->camera(kf.camera).params;
      std::copy(params.begin(), params.end(), block_of(k) + 6);
    }
  }
  std::vector<Eigen::Vector3d> points(map->num_landmarks());
  for (LandmarkId i = 0; i < points.size(); ++i) points[i] = map->landmark(i).position;

  // Per-keyframe exp, inverse and left Jacobian, shared by the analytic residuals (Ceres'
  // evaluation callbacks are incompatible with inner iterations).
  const bool use_cache =
      options.jacobian == JacobianType::kAnalytic && !options.solver.use_inner_iterations;
  PoseCache cache(num_keyframes);
  std::vector<const PoseCache::Entry*> entry_of(num_keyframes, nullptr);
  ceres::Problem::Options problem_options;
  if (use_cache) problem_options.evaluation_callback = &cache;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  // Residual blocks are only added, never removed: skip the bookkeeping that removal needs.
  problem_options.enable_fast_removal = false;
  ceres::Problem problem(problem_options);
  const std::unique_ptr<ceres::LossFunction> loss = MakeLoss(options.loss, options.loss_scale);

  std::vector<char> keyframe_used(num_keyframes, 0);
  std::vector<char> landmark_used(map->num_landmarks(), 0);
  std::vector<double*> blocks;
  const std::vector<double> no_intrinsics;
  ChainLayout layout;
  layout.block_size = block_size;
  layout.reject_behind_camera = options.reject_behind_camera;
  std::vector<Rigid3d> T_root_keyframe;  // For the cheirality check at the start.
  if (options.reject_behind_camera) {
    T_root_keyframe.resize(num_keyframes);
    for (KeyframeId k = 0; k < num_keyframes; ++k) {
      const KeyframeId parent = map->keyframe(k).parent;
      // Parents are added before their children, so T_root_parent is ready.
      T_root_keyframe[k] =
          parent == kInvalidKeyframe
              ? Rigid3d::Identity()
              : T_root_keyframe[parent] * ExpSE3(map->keyframe(k).twist_parent_keyframe);
    }
  }
  for (size_t index : measurements) {
    const Measurement& z = map->measurements()[index];
    const Landmark& landmark = map->landmark(z.landmark);
    const Camera& camera = map->camera(map->keyframe(z.keyframe).camera);
    if (options.reject_behind_camera) {
      Eigen::Vector2d uv;
      const Eigen::Vector3d p = T_root_keyframe[z.keyframe].Inverse() *
                                (T_root_keyframe[landmark.reference] * landmark.position);
      if (!camera.Project(p, &uv)) {
        ++summary->behind_camera;
        continue;
      }
    }
    const std::vector<ChainLink> chain = Chain(*map, z.keyframe, landmark.reference);
    blocks.clear();
    layout.inverse.clear();
    blocks.push_back(points[z.landmark].data());
    for (const ChainLink& link : chain) {
      blocks.push_back(block_of(link.keyframe));
      layout.inverse.push_back(link.inverse);
      keyframe_used[link.keyframe] = 1;
    }
    layout.intrinsics_block = -1;
    if (options.optimize_intrinsics) {
      if (!chain.empty() && chain[0].keyframe == z.keyframe) {
        layout.intrinsics_block = 0;
      } else {  // The observer is the local root: its block joins for its intrinsics only.
        layout.intrinsics_block = static_cast<int>(chain.size());
        blocks.push_back(block_of(z.keyframe));
        keyframe_used[z.keyframe] = 1;
      }
    }
    ceres::CostFunction* cost =
        MakeCost(camera.model, options.jacobian, z, layout,
                 options.optimize_intrinsics ? no_intrinsics : camera.params);
    if (use_cache) {
      std::vector<const PoseCache::Entry*> links;
      for (const ChainLink& link : chain) {
        const PoseCache::Entry*& entry = entry_of[link.keyframe];
        if (entry == nullptr) entry = cache.Add(block_of(link.keyframe));
        links.push_back(entry);
      }
      UsePoseCache(cost, camera.model, std::move(links));
    }
    problem.AddResidualBlock(cost, loss.get(), blocks);
    landmark_used[z.landmark] = 1;
  }
  std::vector<KeyframeId> held = selection.constant_keyframes;
  for (KeyframeId k = 0; k < num_known; ++k) held.push_back(k);
  for (KeyframeId k : held) {
    if (keyframe_used[k]) {
      problem.SetParameterBlockConstant(block_of(k));
      keyframe_used[k] = 0;  // Not written back.
    }
  }
  for (LandmarkId i : selection.constant_landmarks) {
    if (landmark_used[i]) {
      problem.SetParameterBlockConstant(points[i].data());
      landmark_used[i] = 0;
    }
  }
  const KeyframeId anchor =
      selection.scale_anchor != kInvalidKeyframe ? selection.scale_anchor : ScaleAnchor(*map);
  if (options.fix_scale && num_known < 2 && anchor != kInvalidKeyframe && keyframe_used[anchor] &&
      map->keyframe(anchor).twist_parent_keyframe.head<3>().norm() > 0.0) {
    problem.SetManifold(block_of(anchor), new ScaleAnchorManifold(block_size));
  }

  ceres::Solver::Options solver_options = options.solver;
  std::vector<double*> landmark_blocks;
  std::vector<double*> keyframe_blocks;
  for (LandmarkId i = 0; i < points.size(); ++i) {
    if (problem.HasParameterBlock(points[i].data())) landmark_blocks.push_back(points[i].data());
  }
  for (KeyframeId k = 0; k < num_keyframes; ++k) {
    if (problem.HasParameterBlock(block_of(k))) keyframe_blocks.push_back(block_of(k));
  }
  FinalizeSolverOptions(problem, landmark_blocks, keyframe_blocks, options.automatic_linear_solver,
                        &solver_options);
  summary->setup_seconds = SecondsSince(setup_start);

  const auto solve_start = std::chrono::steady_clock::now();
  ceres::Solve(solver_options, &problem, &summary->ceres);
  summary->solve_seconds = SecondsSince(solve_start);
  const ceres::Solver::Summary& s = summary->ceres;
  summary->initial_cost = s.initial_cost;
  summary->final_cost = s.final_cost;
  // Ceres lists iteration 0 (the starting point) among its iterations.
  summary->iterations = s.iterations.empty() ? 0 : static_cast<int>(s.iterations.size()) - 1;
  summary->termination = s.message;
  summary->converged = s.termination_type == ceres::CONVERGENCE;
  summary->num_residuals = s.num_residual_blocks;
  if (!s.IsSolutionUsable()) {
    *error = "solve failed: " + s.message;
    return false;
  }

  // Write back. The root's twist is the identity by definition and is never written; with
  // optimised intrinsics its block carries its camera's values.
  for (KeyframeId k = 0; k < num_keyframes; ++k) {
    if (!keyframe_used[k]) continue;
    ++summary->num_keyframes;
    if (k != map->root()) {
      map->mutable_twist(k) = Eigen::Map<const Vector6d>(block_of(k));
    }
    if (options.optimize_intrinsics) {
      std::vector<double>& params = map->mutable_camera(map->keyframe(k).camera).params;
      std::copy_n(block_of(k) + 6, params.size(), params.begin());
    }
  }
  for (LandmarkId i = 0; i < points.size(); ++i) {
    if (landmark_used[i]) {
      map->mutable_position(i) = points[i];
      ++summary->num_landmarks;
    }
  }
  summary->rms_reprojection_px = ComputeReprojectionStats(*map, &measurements).rms_px;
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
