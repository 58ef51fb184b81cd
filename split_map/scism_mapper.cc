#include "split_map/scism_mapper.h"

#include <glog/logging.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include "rba/map_adjuster.h"

namespace rba {

bool ScismMapperOptions::Check(std::string* error) const {
  std::string message;
  if (!schedule.Check(&message) || !ba.Check(&message)) {
    if (error != nullptr) *error = message;
    return false;
  }
  if (local_iterations_before_new_keyframe < 0) {
    if (error != nullptr) {
      *error = "local_iterations_before_new_keyframe must be >= 0, got " +
               std::to_string(local_iterations_before_new_keyframe);
    }
    return false;
  }
  if (bulk_nice < 0 || bulk_nice > 19) {
    if (error != nullptr) *error = "bulk_nice must be in [0, 19], got " + std::to_string(bulk_nice);
    return false;
  }
  if (sequential_bulk_locals < 1) {
    if (error != nullptr) {
      *error = "sequential_bulk_locals must be >= 1, got " + std::to_string(sequential_bulk_locals);
    }
    return false;
  }
  return true;
}

namespace {

ScismOptions CheckedScheduleOptions(const ScismMapperOptions& options) {
  std::string error;
  CHECK(options.Check(&error)) << error;
  return options.schedule;
}

}  // namespace

ScismMapper::ScismMapper(Map* map, std::mutex* map_mutex, const ScismMapperOptions& options)
    : map_(map), mutex_(map_mutex), options_(options), schedule_(CheckedScheduleOptions(options)) {
  CHECK(map_ != nullptr);
  if (options_.threaded) {
    CHECK(mutex_ != nullptr) << "threaded mode needs a map mutex";
    local_thread_ = std::thread(&ScismMapper::Worker, this, AdjustmentRequest::kLocal);
    bulk_thread_ = std::thread(&ScismMapper::Worker, this, AdjustmentRequest::kBulk);
  }
}

std::unique_ptr<ScismMapper> ScismMapper::Create(Map* map, std::mutex* map_mutex,
                                                 const ScismMapperOptions& options,
                                                 std::string* error) {
  if (options.threaded && map_mutex == nullptr) {
    *error = "threaded SCISM mapping needs a map mutex";
    return nullptr;
  }
  return CreateAdjuster<ScismMapper>(map, map_mutex, options, error);
}

ScismMapper::~ScismMapper() {
  if (!options_.threaded) return;
  {
    std::lock_guard<std::mutex> lock(*mutex_);
    stop_ = true;
  }
  cv_.notify_all();
  local_thread_.join();
  bulk_thread_.join();
}

double ScismMapper::TimedAdjust(const ProblemSelection& selection, Map* map,
                                AdjustmentSummary* summary) {
  const auto start = std::chrono::steady_clock::now();
  std::string error;
  if (!Adjust(options_.ba, selection, map, summary, &error)) {
    LOG(WARNING) << "SCISM adjustment failed: " << error;
  }
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
      .count();
}

ScismStats ScismMapper::stats() const {
  ScismStats stats = stats_;
  stats.excluded_measurements = schedule_.Excluded(*map_).size();
  return stats;
}

void ScismMapper::RecordLocalProblem(const AdjustmentSummary& summary) {
  stats_.local_problem_keyframes.push_back(summary.num_keyframes);
  stats_.local_problem_residuals.push_back(summary.num_residuals);
  stats_.local_cpu_ms.push_back(1e3 * summary.solve_cpu_seconds);
  stats_.local_iterations.push_back(summary.iterations);
}

std::vector<AdjustmentRequest> ScismMapper::LocalFinished() {
  const KeyframeId old_p = schedule_.partition().partition_keyframe;
  std::vector<AdjustmentRequest> requests = schedule_.OnLocalFinished(*map_);
  const int c = schedule_.case_taken();
  ++stats_.case_counts[c];
  if (c == 2 && schedule_.partition().partition_keyframe != old_p) {
    stats_.limbo_count += static_cast<int>(schedule_.limbo_keyframes().size());
  }
  return requests;
}

void ScismMapper::OnKeyframeAdded(KeyframeId keyframe) {
  if (!options_.threaded) {
    SequentialKeyframeAdded(keyframe);
    return;
  }
  {
    std::lock_guard<std::mutex> lock(*mutex_);
    flushed_ = false;
    std::vector<AdjustmentRequest> requests = schedule_.OnKeyframeAdded(*map_, keyframe);
    if (!requests.empty()) {
      keyframes_since_local_built_ = 0;
      bulk_finished_since_local_built_ = false;
      Dispatch(requests);
    } else if (schedule_.local_running()) {
      ++keyframes_since_local_built_;
      stop_local_ = true;
      if (local_state_ == JobState::kFinished) ReportLocalFinished();
    }
  }
  cv_.notify_all();
}

void ScismMapper::Flush() {
  if (!options_.threaded) return;
  std::unique_lock<std::mutex> lock(*mutex_);
  WaitIdle(&lock);
  if (!flushed_ && local_state_ == JobState::kFinished && bulk_finished_since_local_built_) {
    // The last bulk's results and its limbo join the next bulk request (case 3). That round's
    // bulk also finishes after its local request was built, but with no keyframe since there is
    // no limbo left: until the next keyframe, Flush runs nothing more.
    ReportLocalFinished();
    cv_.notify_all();
    WaitIdle(&lock);
  }
  flushed_ = true;
}

void ScismMapper::FlushForCompleteAdjustment() {
  if (!options_.threaded) return;
  std::unique_lock<std::mutex> lock(*mutex_);
  stop_bulk_ = true;
  WaitIdle(&lock);
  stop_bulk_ = false;
}

// ---- Sequential mode.

void ScismMapper::RunOnMap(const AdjustmentRequest& request) {
  AdjustmentSummary summary;
  const double ms = TimedAdjust(request.selection, map_, &summary);
  if (request.kind == AdjustmentRequest::kLocal) {
    ++stats_.local_adjustments;
    stats_.local_ms.push_back(ms);
    stats_.local_map_keyframes.push_back(static_cast<int>(map_->num_keyframes()));
    RecordLocalProblem(summary);
  } else {
    ++stats_.bulk_adjustments;
    stats_.bulk_ms.push_back(ms);
  }
}

void ScismMapper::SequentialKeyframeAdded(KeyframeId keyframe) {
  std::vector<AdjustmentRequest> requests = schedule_.OnKeyframeAdded(*map_, keyframe);
  if (requests.empty() && schedule_.local_running()) {
    // The running local adjustment was run when it started: report it, then the bulk.
    const bool bulk_was_running = schedule_.bulk_running();
    requests = LocalFinished();
    if (bulk_was_running && ++locals_since_bulk_start_ >= options_.sequential_bulk_locals) {
      schedule_.OnBulkFinished(*map_);
    }
  }
  // The schedule returns the bulk first; run the local first.
  for (const AdjustmentRequest& request : requests) {
    if (request.kind == AdjustmentRequest::kLocal) RunOnMap(request);
  }
  for (const AdjustmentRequest& request : requests) {
    if (request.kind == AdjustmentRequest::kBulk) {
      locals_since_bulk_start_ = 0;
      RunOnMap(request);
    }
  }
}

// ---- Threaded mode.

void ScismMapper::Dispatch(const std::vector<AdjustmentRequest>& requests) {
  for (const AdjustmentRequest& request : requests) {
    if (request.kind == AdjustmentRequest::kLocal) {
      CHECK(local_state_ == JobState::kNone || local_state_ == JobState::kFinished);
      local_job_ = request;
      local_state_ = JobState::kQueued;
    } else {
      CHECK(bulk_state_ == JobState::kNone);
      bulk_job_ = request;
      bulk_state_ = JobState::kQueued;
    }
  }
}

void ScismMapper::ReportLocalFinished() {
  keyframes_since_local_built_ = 0;
  bulk_finished_since_local_built_ = false;
  Dispatch(LocalFinished());
}

void ScismMapper::WaitIdle(std::unique_lock<std::mutex>* lock) {
  cv_.wait(*lock, [this] {
    return local_state_ != JobState::kQueued && local_state_ != JobState::kRunning &&
           bulk_state_ == JobState::kNone;
  });
}

namespace {

// Adds `increment` to the calling thread's nice value (Linux: a thread's own, by its id), at
// most 19; returns the value read back, or -100 if it could not be read.
int LowerThreadPriority(int increment) {
  const id_t thread = static_cast<id_t>(syscall(SYS_gettid));
  errno = 0;
  const int current = getpriority(PRIO_PROCESS, thread);
  if (current == -1 && errno != 0) return -100;
  if (increment > 0 && setpriority(PRIO_PROCESS, thread, std::min(19, current + increment)) != 0) {
    LOG(WARNING) << "the bulk thread's priority was not lowered: " << std::strerror(errno);
  }
  errno = 0;
  const int now = getpriority(PRIO_PROCESS, thread);
  return now == -1 && errno != 0 ? -100 : now;
}

}  // namespace

void ScismMapper::Worker(AdjustmentRequest::Kind kind) {
  const bool local = kind == AdjustmentRequest::kLocal;
  JobState& state = local ? local_state_ : bulk_state_;
  const AdjustmentRequest& job = local ? local_job_ : bulk_job_;
  const int nice = local ? 0 : LowerThreadPriority(options_.bulk_nice);
  std::unique_lock<std::mutex> lock(*mutex_);
  if (!local) stats_.bulk_thread_nice = nice;
  while (true) {
    cv_.wait(lock, [&] { return stop_ || state == JobState::kQueued; });
    if (stop_) return;
    state = JobState::kRunning;
    const AdjustmentRequest request = job;
    const int complete_bulks_at_start = complete_bulks_written_;
    // Only the request's part of the map is copied (under the lock), solved without the lock
    // and written back under it; the frontend only appends to the map meanwhile.
    const auto start = std::chrono::steady_clock::now();
    const int keyframes = static_cast<int>(map_->num_keyframes());
    BundleAdjusterOptions ba = options_.ba;
    if (!local && ba.stop == nullptr) ba.stop = &stop_bulk_;
    if (local && ba.stop == nullptr && options_.local_iterations_before_new_keyframe > 0) {
      stop_local_ = keyframes_since_local_built_ > 0;
      ba.stop = &stop_local_;
      ba.min_iterations_before_stop = options_.local_iterations_before_new_keyframe;
    }
    PreparedAdjustment adjustment;
    AdjustmentSummary summary;
    std::string error;
    bool ok = adjustment.Prepare(ba, request.selection, *map_, &error);
    lock.unlock();
    ok = ok && adjustment.Solve(&summary, &error);
    if (!ok) LOG(WARNING) << "SCISM adjustment failed: " << error;
    const double ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    lock.lock();
    if (!local) {
      if (ok) adjustment.WriteBack(map_);
      if (schedule_.options().complete_bulk) ++complete_bulks_written_;
    } else if (complete_bulks_written_ == complete_bulks_at_start) {
      if (ok) adjustment.WriteBack(map_);
    } else {
      // A complete bulk replaced the local map's values since this adjustment started from
      // them: its result is stale and dropped (the next local adjustment starts from the
      // bulk's).
      ++stats_.local_discarded;
    }
    if (local) {
      ++stats_.local_adjustments;
      if (summary.stopped) ++stats_.local_stopped;
      stats_.local_ms.push_back(ms);
      stats_.local_map_keyframes.push_back(keyframes);
      RecordLocalProblem(summary);
      state = JobState::kFinished;
      if (keyframes_since_local_built_ > 0) ReportLocalFinished();
    } else {
      ++stats_.bulk_adjustments;
      if (summary.stopped) ++stats_.bulk_stopped;
      stats_.bulk_ms.push_back(ms);
      state = JobState::kNone;
      schedule_.OnBulkFinished(*map_);
      bulk_finished_since_local_built_ = true;
    }
    cv_.notify_all();
  }
}

}  // namespace rba
