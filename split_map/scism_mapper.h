// A driver of the SCISM schedule (split_map/scism_schedule.h): it runs the local and bulk
// requests that the schedule returns with rba::Adjust and reports their completion back.
//
// Sequential mode (threaded = false): everything happens inside OnKeyframeAdded, in a fixed
// order, so that two runs on the same input give bitwise the same map. A request is adjusted
// as soon as the schedule returns it (local first, then bulk), directly on the map; its
// completion is reported at the next OnKeyframeAdded, first the local one (which builds the
// next local request, including the new keyframe) and then, when the bulk has spanned
// sequential_bulk_locals local adjustments, the bulk one. The newest keyframe has therefore
// always been adjusted when OnKeyframeAdded returns.
//
// Threaded mode: a local thread and a bulk thread. Each copies the map under the mutex, adjusts
// the copy without it, and writes back under the mutex only what its request optimised (local:
// its keyframes but the partition keyframe, and its landmarks; bulk: its keyframes and
// landmarks), then reports to the schedule under the mutex and starts what it returns. The two
// never optimise the same parameter (the schedule guarantees it) and poses are relative, so the
// bulk results never disturb the local map below the partition keyframe. A finished local
// adjustment is reported (and restarted) only when a keyframe arrived since its request was
// built, so that the mapper is idle when the frontend is (with local_iterations_before_new_keyframe
// a keyframe's arrival also ends the running one early); Flush runs one more round when a bulk
// finished after the local request was built, so that its limbo is adjusted too (once: a
// second Flush with no keyframe in between runs nothing).
//
// ScismOptions::complete_bulk: the bulk request adjusts the whole map; threaded, its result
// is written for every keyframe (but the root) and landmark that existed when it started, and
// a local adjustment that started before that write is not written back (its values are
// stale; ScismStats::local_discarded counts them); sequentially it adjusts the map in place
// after the local one, like any request.
#ifndef SPLIT_MAP_SCISM_MAPPER_H_
#define SPLIT_MAP_SCISM_MAPPER_H_

#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "rba/bundle_adjuster.h"
#include "rba/map.h"
#include "split_map/scism_schedule.h"

namespace rba {

struct ScismMapperOptions {
  ScismOptions schedule;
  BundleAdjusterOptions ba;  // For both the local and the bulk adjustments.
  bool threaded = false;
  // Sequential mode only: a bulk adjustment is reported finished once this many local
  // adjustments were reported since it started (as if it took that long). 1 alternates the
  // cases 1/2 and 3; larger values let the local map grow and the partition move. >= 1.
  int sequential_bulk_locals = 1;
  // Threaded mode: a keyframe announced while a local adjustment runs ends it at the end of an
  // iteration once it has run this many (its values kept and written back, its outliers
  // flagged; BundleAdjusterOptions::stop), so that the next one, which adjusts the new keyframe,
  // starts sooner, as PTAM's mapper gives up its global adjustment for a new keyframe. 0: a
  // local adjustment always runs to its end. (The long rendered path, a keyframe every 5
  // frames: the tracker's waits for the local map 21 -> 8 s, the same accuracy; BENCHMARKS.md.)
  int local_iterations_before_new_keyframe = 2;
  // Threaded mode: added to the bulk thread's nice value (Linux, setpriority on the thread; at
  // most 19). The bulk is the background optimisation, whose results may come late: at a lower
  // priority it takes what the tracker and the local adjustment leave of the cores instead of
  // taking turns with them (on two cores the tracker otherwise waits for a core a third of its
  // time: the long rendered path's wall time 42 -> 36 s; BENCHMARKS.md). 0: the same priority.
  // 0 to 19.
  int bulk_nice = 10;

  // False, with the field and value at fault in *error (if not null), if an option is invalid.
  bool Check(std::string* error) const;
};

struct ScismStats {
  int local_adjustments = 0;  // Completed (written back, or discarded).
  int local_stopped = 0;      // Of them, ended early for a new keyframe.
  // Threaded, ScismOptions::complete_bulk: completed local adjustments whose results were
  // dropped because a complete bulk wrote the map after they started.
  int local_discarded = 0;
  int bulk_adjustments = 0;
  int bulk_stopped = 0;  // Of them, ended early by FlushForCompleteAdjustment.
  // Threaded: the bulk thread's nice value as read back once set (bulk_nice); -100 before.
  int bulk_thread_nice = -100;
  // Keyframes in limbo after each partition move (case 2), summed over the moves.
  int limbo_count = 0;
  int case_counts[5] = {0, 0, 0, 0, 0};      // Index: the case of OnLocalFinished (1..4).
  std::vector<double> local_ms;              // Wall time of each Adjust, milliseconds.
  std::vector<int> local_map_keyframes;      // Keyframes in the map when each local one started.
  std::vector<int> local_problem_keyframes;  // Keyframes each local one optimised.
  std::vector<int> local_problem_residuals;  // Its residuals.
  std::vector<double> local_cpu_ms;          // Its solving thread's CPU time.
  std::vector<int> local_iterations;         // Its Levenberg-Marquardt iterations.
  std::vector<double> bulk_ms;
  size_t excluded_measurements = 0;  // The schedule's excluded count (see stats()).
};

class ScismMapper {
 public:
  // The mapper adjusts `map` in place. In threaded mode callers must hold *map_mutex while they
  // touch the map (the mapper takes it for its hand-overs), and must not hold it when they call
  // the mapper. map_mutex may be null in sequential mode. CHECK-fails on invalid options; Create
  // returns null with the reason instead.
  ScismMapper(Map* map, std::mutex* map_mutex, const ScismMapperOptions& options);
  static std::unique_ptr<ScismMapper> Create(Map* map, std::mutex* map_mutex,
                                             const ScismMapperOptions& options, std::string* error);
  ~ScismMapper();  // Stops the threads (a running Adjust completes first).

  ScismMapper(const ScismMapper&) = delete;
  ScismMapper& operator=(const ScismMapper&) = delete;

  // The caller added `keyframe` (with its landmarks and measurements) to the map. Sequential:
  // also runs the adjustments to completion (see above). Threaded: hands the news to the
  // threads and returns.
  void OnKeyframeAdded(KeyframeId keyframe);

  // Threaded: waits until no adjustment is running or queued (see above). Sequential: no-op.
  void Flush();
  // Threaded: for a caller about to adjust the whole map. A running or queued bulk ends at the
  // end of its iteration (its values written back; one that has not started yet runs no
  // iteration) and Flush's last round is left for the next Flush or keyframe; returns once
  // nothing runs. A bulk stopped so counts in ScismStats::bulk_stopped. Bulks are stopped by
  // BundleAdjusterOptions::stop, so not when options.ba.stop is the caller's own. Sequential:
  // no-op.
  void FlushForCompleteAdjustment();

  // Threaded, with *map_mutex held: keyframes announced since the running local request was
  // built (they wait for the next local adjustment). Sequential: 0.
  int keyframes_waiting() const { return options_.threaded ? keyframes_since_local_built_ : 0; }

  // Threaded: read them after Flush (or with *map_mutex held). Their excluded_measurements is
  // counted then (ScismSchedule::Excluded, O(map)).
  ScismStats stats() const;
  const ScismSchedule& schedule() const { return schedule_; }

 private:
  enum class JobState { kNone, kQueued, kRunning, kFinished };

  // Sequential mode.
  void SequentialKeyframeAdded(KeyframeId keyframe);
  void RunOnMap(const AdjustmentRequest& request);

  // Threaded mode; all with *mutex_ held (via `lock` where they wait).
  void Dispatch(const std::vector<AdjustmentRequest>& requests);
  void ReportLocalFinished();
  void Worker(AdjustmentRequest::Kind kind);
  void WaitIdle(std::unique_lock<std::mutex>* lock);

  // Both modes: the schedule's OnLocalFinished with the bookkeeping of the stats.
  std::vector<AdjustmentRequest> LocalFinished();
  // Adjust with error logging; returns the wall time in milliseconds.
  double TimedAdjust(const ProblemSelection& selection, Map* map, AdjustmentSummary* summary);
  void RecordLocalProblem(const AdjustmentSummary& summary);

  Map* map_;
  std::mutex* mutex_;
  ScismMapperOptions options_;
  ScismSchedule schedule_;
  ScismStats stats_;

  // Sequential mode: local adjustments reported since the running bulk started.
  int locals_since_bulk_start_ = 0;

  // Threaded mode, guarded by *mutex_.
  std::condition_variable cv_;
  bool stop_ = false;
  AdjustmentRequest local_job_;
  AdjustmentRequest bulk_job_;
  JobState local_state_ = JobState::kNone;
  JobState bulk_state_ = JobState::kNone;
  int keyframes_since_local_built_ = 0;
  bool bulk_finished_since_local_built_ = false;
  bool flushed_ = false;                 // Flush has run its round; no keyframe since.
  std::atomic<bool> stop_bulk_{false};   // The bulk's BundleAdjusterOptions::stop.
  std::atomic<bool> stop_local_{false};  // The local's (local_iterations_before_new_keyframe).
  int complete_bulks_written_ = 0;  // ScismOptions::complete_bulk: bulk results written so far.
  std::thread local_thread_;
  std::thread bulk_thread_;
};

}  // namespace rba

#endif  // SPLIT_MAP_SCISM_MAPPER_H_
