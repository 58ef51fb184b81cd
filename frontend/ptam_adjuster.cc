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
  if (mutex_ != nullptr) worker_ = std::thread([this] { Worker(); });
}

PtamMapAdjuster::~PtamMapAdjuster() {
  if (mutex_ == nullptr) return;
  {
    std::lock_guard<std::mutex> lock(*mutex_);
    stop_ = true;
  }
  changed_.notify_all();
  worker_.join();
}

void PtamMapAdjuster::Plan(KeyframeId keyframe, bool full, BundleAdjusterOptions* options,
                           ProblemSelection* selection) {
  CHECK_LT(keyframe, map_->num_keyframes());
  *options = options_.ba;
  *selection = ProblemSelection();
  if (full) {
    options->solver.max_num_iterations = options_.full_ba_iterations;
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

void PtamMapAdjuster::RecordAdjustment(double ms, int map_keyframes,
                                       const AdjustmentSummary& summary) {
  stats_.local_ms.push_back(ms);
  stats_.local_map_keyframes.push_back(map_keyframes);
  stats_.local_problem_keyframes.push_back(summary.num_keyframes);
  stats_.local_problem_residuals.push_back(summary.num_residuals);
  stats_.local_cpu_ms.push_back(1e3 * summary.solve_cpu_seconds);
  stats_.local_iterations.push_back(summary.iterations);
  stats_.stopped += summary.stopped;
  VLOG(1) << "adjustment: " << ms << " ms, set-up " << 1e3 * summary.setup_seconds << " ms, solve "
          << 1e3 * summary.solve_seconds << " ms, " << summary.iterations << " iterations, "
          << summary.num_residuals << " residuals, minimiser "
          << MinimizerTypeName(summary.minimizer);
}

void PtamMapAdjuster::OnKeyframeAdded(KeyframeId keyframe) {
  if (mutex_ != nullptr) {
    {
      std::lock_guard<std::mutex> lock(*mutex_);
      CHECK_LT(keyframe, map_->num_keyframes());
      const auto now = std::chrono::steady_clock::now();
      if (newest_ != kInvalidKeyframe) {
        // The shorter of the last two intervals: keyframes come in bursts.
        const double interval = std::chrono::duration<double>(now - last_announcement_).count();
        keyframe_interval_s_ =
            std::min(interval, last_interval_s_ < 0.0 ? interval : last_interval_s_);
        last_interval_s_ = interval;
      }
      last_announcement_ = now;
      newest_ = keyframe;
      ++waiting_;
      flushed_ = false;
      if (running_full_ && options_.stop_full_for_new_keyframe) stop_adjustment_ = true;
    }
    changed_.notify_all();
    return;
  }
  const auto start = std::chrono::steady_clock::now();
  BundleAdjusterOptions options;
  ProblemSelection selection;
  AdjustmentSummary summary;
  std::string error;
  ++keyframes_since_full_;
  const bool full = FullDue();
  if (full) keyframes_since_full_ = 0;
  Plan(keyframe, full, &options, &selection);
  if (!Adjust(options, selection, map_, &summary, &error)) {
    LOG(WARNING) << "PTAM adjustment after keyframe " << keyframe << " failed: " << error;
  }
  RecordAdjustment(
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count(),
      static_cast<int>(map_->num_keyframes()), summary);
  if (full) ++stats_.full_adjustments;
}

void PtamMapAdjuster::Flush() {
  if (mutex_ == nullptr) return;
  std::unique_lock<std::mutex> lock(*mutex_);
  flushed_ = true;
  if (running_full_ && options_.stop_full_for_new_keyframe) stop_adjustment_ = true;
  changed_.wait(lock, [this] { return waiting_ == 0 && !running_; });
}

double PtamMapAdjuster::SecondsBeforeFull(std::chrono::steady_clock::time_point now) const {
  if (full_seconds_per_measurement_ < 0.0 || keyframe_interval_s_ < 0.0) return 0.0;
  const double expected = full_seconds_per_measurement_ * map_->measurements().size();
  const double quiet = std::chrono::duration<double>(now - last_announcement_).count();
  // Done before the next keyframe if they keep coming as the last two did, or they have paused
  // for as long as it takes.
  if (expected <= keyframe_interval_s_ - quiet) return 0.0;
  return std::max(0.0, expected - quiet);
}

void PtamMapAdjuster::RunAdjustment(KeyframeId keyframe, bool full,
                                    std::unique_lock<std::mutex>* lock) {
  running_ = true;
  running_full_ = full;
  stop_adjustment_ = false;
  const int keyframes_since_full = keyframes_since_full_;
  if (full) keyframes_since_full_ = 0;
  const size_t measurements = map_->measurements().size();
  const auto start = std::chrono::steady_clock::now();
  BundleAdjusterOptions options;
  ProblemSelection selection;
  AdjustmentSummary summary;
  std::string error;
  Plan(keyframe, full, &options, &selection);
  options.stop = &stop_adjustment_;
  const int map_keyframes = static_cast<int>(map_->num_keyframes());
  PreparedAdjustment adjustment;
  bool ok = adjustment.Prepare(options, selection, *map_, &error);
  lock->unlock();
  ok = ok && adjustment.Solve(&summary, &error);
  lock->lock();
  if (ok) {
    adjustment.WriteBack(map_);
  } else {
    LOG(WARNING) << "PTAM adjustment after keyframe " << keyframe << " failed: " << error;
  }
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  if (full && ok && measurements > 0) {
    const double per_measurement = 1e-3 * ms / static_cast<double>(measurements);
    if (summary.iterations == 0) {
      // Gave way before its first iteration: still due, and its first iteration takes longer
      // than this attempt did.
      keyframes_since_full_ = keyframes_since_full;
      full_seconds_per_measurement_ = std::max(full_seconds_per_measurement_, per_measurement);
    } else {
      // The set-up and the first of its iterations (the evaluations and steps alike).
      full_seconds_per_measurement_ =
          (summary.setup_seconds + 2.0 * summary.solve_seconds / (summary.iterations + 1)) /
          static_cast<double>(measurements);
    }
  }
  RecordAdjustment(ms, map_keyframes, summary);
  if (full) ++stats_.full_adjustments;
  running_ = false;
  running_full_ = false;
  changed_.notify_all();
}

void PtamMapAdjuster::Worker() {
  std::unique_lock<std::mutex> lock(*mutex_);
  while (!stop_) {
    if (waiting_ > 0) {
      // The newest keyframe, with those that arrived since the last adjustment started.
      keyframes_since_full_ += waiting_;
      waiting_ = 0;
      RunAdjustment(newest_, /*full=*/false, &lock);
    } else if (FullDue() && !flushed_) {
      const double wait = SecondsBeforeFull(std::chrono::steady_clock::now());
      if (wait <= 0.0) {
        RunAdjustment(newest_, /*full=*/true, &lock);
      } else {
        changed_.wait_for(lock, std::chrono::duration<double>(wait));
      }
    } else {
      changed_.wait(lock);
    }
  }
}

}  // namespace rba
