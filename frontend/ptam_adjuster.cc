#include "frontend/ptam_adjuster.h"

#include <glog/logging.h>

#include <algorithm>
#include <chrono>
#include <utility>
#include <vector>

namespace rba {

bool PtamAdjusterOptions::Check(std::string* error) const {
  if (!ba.Check(error)) return false;
  if (local_ba_neighbours < 0) {
    *error = "local_ba_neighbours must be >= 0, got " + std::to_string(local_ba_neighbours);
  } else if (full_ba_interval < 0) {
    *error = "full_ba_interval must be >= 0 (0: never), got " + std::to_string(full_ba_interval);
  } else if (local_ba_iterations < 1) {
    *error = "local_ba_iterations must be >= 1, got " + std::to_string(local_ba_iterations);
  } else if (full_ba_iterations < 1) {
    *error = "full_ba_iterations must be >= 1, got " + std::to_string(full_ba_iterations);
  } else {
    return true;
  }
  return false;
}

PtamMapAdjuster::PtamMapAdjuster(Map* map, std::mutex* map_mutex,
                                 const PtamAdjusterOptions& options)
    : map_(map), mutex_(map_mutex), options_(options) {
  CHECK(map_ != nullptr);
  std::string error;
  CHECK(options_.Check(&error)) << error;
  stats_.mapping = "ptam";
}

void PtamMapAdjuster::Plan(KeyframeId keyframe, BundleAdjusterOptions* options,
                           ProblemSelection* selection) {
  CHECK_LT(keyframe, map_->num_keyframes());
  *options = options_.ba;
  *selection = ProblemSelection();
  ++keyframes_since_full_;
  if (options_.full_ba_interval > 0 && keyframes_since_full_ >= options_.full_ba_interval) {
    options->solver.max_num_iterations = options_.full_ba_iterations;
    keyframes_since_full_ = 0;
    return;
  }
  // Local: the new keyframe and its nearest neighbours (by camera centre); every other
  // keyframe that sees their landmarks is held constant.
  options->solver.max_num_iterations = options_.local_ba_iterations;
  const Map& map = *map_;
  const Eigen::Vector3d center = map.T_root_keyframe(keyframe).t;
  std::vector<std::pair<double, KeyframeId>> by_distance;
  for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
    if (k != keyframe) by_distance.emplace_back((map.T_root_keyframe(k).t - center).norm(), k);
  }
  std::sort(by_distance.begin(), by_distance.end());
  std::vector<char> local(map.num_keyframes(), 0);
  local[keyframe] = 1;
  const int neighbours = std::min<int>(options_.local_ba_neighbours, by_distance.size());
  for (int i = 0; i < neighbours; ++i) local[by_distance[i].second] = 1;
  // Every inlier measurement of the landmarks the local keyframes see, in the map's order.
  std::vector<LandmarkId> landmarks;
  for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
    if (!local[k]) continue;
    for (size_t i : map.keyframe_measurements(k)) {
      if (!map.measurements()[i].outlier) landmarks.push_back(map.measurements()[i].landmark);
    }
  }
  std::sort(landmarks.begin(), landmarks.end());
  landmarks.erase(std::unique(landmarks.begin(), landmarks.end()), landmarks.end());
  selection->all_measurements = false;
  for (LandmarkId landmark : landmarks) {
    for (size_t i : map.landmark_measurements(landmark)) {
      if (!map.measurements()[i].outlier) selection->measurements.push_back(i);
    }
  }
  std::sort(selection->measurements.begin(), selection->measurements.end());
  for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
    if (!local[k]) selection->constant_keyframes.push_back(k);
  }
}

void PtamMapAdjuster::OnKeyframeAdded(KeyframeId keyframe) {
  const auto start = std::chrono::steady_clock::now();
  auto elapsed_ms = [&start] {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
        .count();
  };
  BundleAdjusterOptions options;
  ProblemSelection selection;
  AdjustmentSummary summary;
  std::string error;
  if (mutex_ == nullptr) {
    Plan(keyframe, &options, &selection);
    if (!Adjust(options, selection, map_, &summary, &error)) {
      LOG(WARNING) << "PTAM adjustment after keyframe " << keyframe << " failed: " << error;
    }
    stats_.local_ms.push_back(elapsed_ms());
    stats_.local_map_keyframes.push_back(static_cast<int>(map_->num_keyframes()));
    stats_.local_problem_keyframes.push_back(summary.num_keyframes);
    stats_.local_problem_residuals.push_back(summary.num_residuals);
    stats_.local_cpu_ms.push_back(1e3 * summary.solve_cpu_seconds);
    return;
  }
  // Hand-over with the caller: the problem is chosen and its part of the map copied under the
  // mutex, solved without it, and its values written back under it. The caller only appends
  // keyframes, landmarks and measurements meanwhile (and flags outliers), so every id prepared
  // is still valid, and nothing else changes the values the problem optimises.
  PreparedAdjustment adjustment;
  int keyframes = 0;
  bool ok = false;
  {
    std::lock_guard<std::mutex> lock(*mutex_);
    Plan(keyframe, &options, &selection);
    keyframes = static_cast<int>(map_->num_keyframes());
    ok = adjustment.Prepare(options, selection, *map_, &error);
  }
  ok = ok && adjustment.Solve(&summary, &error);
  std::lock_guard<std::mutex> lock(*mutex_);
  if (ok) {
    adjustment.WriteBack(map_);
  } else {
    LOG(WARNING) << "PTAM adjustment after keyframe " << keyframe << " failed: " << error;
  }
  stats_.local_ms.push_back(elapsed_ms());
  stats_.local_map_keyframes.push_back(keyframes);
  stats_.local_problem_keyframes.push_back(summary.num_keyframes);
  stats_.local_problem_residuals.push_back(summary.num_residuals);
  stats_.local_cpu_ms.push_back(1e3 * summary.solve_cpu_seconds);
}

}  // namespace rba
