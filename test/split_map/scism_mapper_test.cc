#include "split_map/scism_mapper.h"

#include <glog/logging.h>
#include <gtest/gtest.h>
#include <sys/resource.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "rba/bundle_adjuster.h"
#include "rba/synthetic_scene.h"
#include "split_map/scism_schedule.h"
#include "test/support/map_compare.h"
#include "test/support/revealed_scene.h"

namespace rba {
namespace {

constexpr int kNumKeyframes = 60;

using test::RevealedScene;

// Every adjustment runs to `iterations`: no tolerance ends one sooner.
void NoTolerances(int iterations, ScismMapperOptions* options) {
  options->ba.solver.max_num_iterations = iterations;
  options->ba.solver.function_tolerance = 0.0;
  options->ba.solver.gradient_tolerance = 0.0;
  options->ba.solver.parameter_tolerance = 0.0;
}

ScismMapperOptions TestOptions(bool threaded) {
  ScismMapperOptions options;
  options.threaded = threaded;
  options.schedule.partition.min_local_keyframes = 8;
  options.schedule.max_local_keyframes = 12;
  options.ba.solver.max_num_iterations = 10;
  options.ba.solver.num_threads = 1;
  // The bulk spans three local adjustments: the local map grows (case 1) and moves (case 2).
  options.sequential_bulk_locals = 3;
  return options;
}

// Every inlier measurement is in exactly one of the schedule's sets (nothing lost), except
// that with retention a crossing measurement may be in both running requests.
void ExpectNoMeasurementLost(const Map& map, const ScismSchedule& schedule) {
  std::vector<int> count(map.num_measurements(), 0);
  std::vector<int> in_requests(map.num_measurements(), 0);
  auto add = [&](const std::vector<size_t>& list, std::vector<int>* counts) {
    for (size_t m : list) {
      ASSERT_LT(m, counts->size());
      ++(*counts)[m];
    }
  };
  ASSERT_TRUE(schedule.local_running());
  add(schedule.local_request().selection.measurements, &in_requests);
  if (schedule.bulk_running()) add(schedule.bulk_request().selection.measurements, &in_requests);
  add(schedule.LimboMeasurements(map), &count);
  add(schedule.Excluded(map), &count);
  add(schedule.pending_measurements(), &count);
  const bool retains = schedule.options().retain_bulk_measurements ||
                       schedule.options().retain_local_measurements ||
                       schedule.options().complete_bulk;
  size_t lost = 0;
  size_t twice = 0;
  for (size_t m = 0; m < map.num_measurements(); ++m) {
    if (map.measurements()[m].outlier) continue;
    if (count[m] + std::min(in_requests[m], 1) != 1) ++lost;
    if (in_requests[m] > 1) ++twice;
  }
  EXPECT_EQ(lost, 0u);
  if (!retains) {
    EXPECT_EQ(twice, 0u);
  }
}

// Sum of squared reprojection errors (pixels^2) over the given measurements.
double Cost(const Map& map, const std::vector<size_t>& measurements) {
  return ComputeReprojectionStats(map, &measurements).sum_squared_px;
}

// Every inlier measurement; and those that SCISM holds in its problems (all but the excluded,
// crossing ones, which SCISM leaves out by design until the partition moves past them).
std::vector<size_t> Inliers(const Map& map, const std::vector<size_t>& excluded) {
  std::vector<char> skip(map.num_measurements(), 0);
  for (size_t m : excluded) skip[m] = 1;
  std::vector<size_t> inliers;
  for (size_t m = 0; m < map.num_measurements(); ++m) {
    if (!map.measurements()[m].outlier && !skip[m]) inliers.push_back(m);
  }
  return inliers;
}

// A complete adjustment of `measurements`, started from `map`.
Map CompleteAdjustment(const Map& map, const std::vector<size_t>& measurements) {
  Map copy = map;
  BundleAdjusterOptions options;
  options.solver.max_num_iterations = 100;
  ProblemSelection selection;
  selection.all_measurements = false;
  selection.measurements = measurements;
  AdjustmentSummary summary;
  std::string error;
  EXPECT_TRUE(Adjust(options, selection, &copy, &summary, &error)) << error;
  return copy;
}

// Largest keyframe-centre error against the ground truth, metres.
double MaxPositionError(const Map& map, const SyntheticScene& truth) {
  double worst = 0.0;
  for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
    worst = std::max(worst, (map.T_root_keyframe(k).t - truth.T_world_keyframe[k].t).norm());
  }
  return worst;
}

// Runs the sequential mapper over the whole scene; *excluded: the schedule's at the end.
void RunSequential(RevealedScene* scene, const ScismMapperOptions& options, ScismStats* stats,
                   std::vector<size_t>* excluded) {
  ScismMapper mapper(&scene->map(), nullptr, options);
  while (!scene->done()) {
    mapper.OnKeyframeAdded(scene->Reveal());
    if (scene->map().num_keyframes() > 1) ExpectNoMeasurementLost(scene->map(), mapper.schedule());
  }
  mapper.Flush();
  *stats = mapper.stats();
  *excluded = mapper.schedule().Excluded(scene->map());
}

TEST(ScismMapperTest, OptionsCheck) {
  ScismMapperOptions options;
  std::string error;
  EXPECT_TRUE(options.Check(&error));
  options.sequential_bulk_locals = 0;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_EQ(error, "sequential_bulk_locals must be >= 1, got 0");
  options.sequential_bulk_locals = 1;
  options.local_iterations_before_new_keyframe = -1;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_EQ(error, "local_iterations_before_new_keyframe must be >= 0, got -1");
  options.local_iterations_before_new_keyframe = 0;
  options.bulk_nice = 20;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_EQ(error, "bulk_nice must be in [0, 19], got 20");
  options.bulk_nice = -1;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_EQ(error, "bulk_nice must be in [0, 19], got -1");
  options.bulk_nice = 0;
  options.schedule.max_local_keyframes = 13;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_EQ(error, "max_local_keyframes must be >= partition.min_local_keyframes (14), got 13");
}

TEST(ScismMapperTest, SequentialReachesTheCompleteAdjustment) {
  RevealedScene scene(SyntheticTrajectory::kLoop, 7, kNumKeyframes);
  const double start_error = [&] {
    RevealedScene untouched(SyntheticTrajectory::kLoop, 7, kNumKeyframes);
    while (!untouched.done()) untouched.Reveal();
    return MaxPositionError(untouched.map(), untouched.truth());
  }();
  ScismStats stats;
  std::vector<size_t> excluded;
  RunSequential(&scene, TestOptions(false), &stats, &excluded);
  const Map& map = scene.map();
  const std::vector<size_t> held = Inliers(map, excluded);
  const std::vector<size_t> all = Inliers(map, {});
  const double cost = Cost(map, held);
  const double complete_cost = Cost(CompleteAdjustment(map, held), held);
  const Map full = CompleteAdjustment(map, all);
  const double error = MaxPositionError(map, scene.truth());
  const double full_error = MaxPositionError(full, scene.truth());
  LOG(INFO) << "sequential: cost " << cost << " complete " << complete_cost << " ratio "
            << cost / complete_cost << "; all inliers " << Cost(map, all) << " complete "
            << Cost(full, all) << "; max position error " << error << " m (complete " << full_error
            << ", start " << start_error << "); locals " << stats.local_adjustments << " bulks "
            << stats.bulk_adjustments << " cases " << stats.case_counts[1] << "/"
            << stats.case_counts[2] << "/" << stats.case_counts[3] << "/" << stats.case_counts[4]
            << " limbo " << stats.limbo_count << " excluded " << stats.excluded_measurements;
  EXPECT_EQ(stats.excluded_measurements, excluded.size());
  // Measured (seed 7): the held cost equals its complete adjustment's (ratio 1.000, which
  // stops at once on the function tolerance); max position error 0.052 m against 0.039 m for
  // a complete adjustment of every inlier and 0.061 m at the start. Over every inlier the
  // SCISM cost is ~9x the complete one: the 1290 excluded (crossing) measurements of the
  // second lap, which SCISM leaves out while they cross the partition, hold most of it.
  EXPECT_LE(cost, 1.02 * complete_cost);
  EXPECT_LT(error, 0.08);
  EXPECT_LT(error, 1.6 * full_error);
  EXPECT_LT(error, start_error);
  for (int c = 1; c <= 4; ++c) EXPECT_GT(stats.case_counts[c], 0) << "case " << c;
  EXPECT_GT(stats.limbo_count, 0);
  EXPECT_EQ(stats.local_adjustments, kNumKeyframes - 1);
  EXPECT_GT(stats.bulk_adjustments, 1);
  EXPECT_EQ(stats.local_ms.size(), static_cast<size_t>(stats.local_adjustments));
  EXPECT_EQ(stats.bulk_ms.size(), static_cast<size_t>(stats.bulk_adjustments));
  ASSERT_EQ(stats.local_iterations.size(), static_cast<size_t>(stats.local_adjustments));
  int iterations = 0;
  for (int n : stats.local_iterations) {
    EXPECT_GE(n, 0);
    iterations += n;
  }
  EXPECT_GT(iterations, stats.local_adjustments);  // Most take more than one.
}

// Exploration (a street, new structure at every keyframe) is SCISM's hard case: most
// landmarks seen from the local map were first seen, and are referred to, keyframes of the
// bulk, so most of the local map's measurements cross the partition. Its oldest keyframes keep
// only a handful of local measurements; adjusted freely they slid by a metre (1.25 m at the
// end of this scene before ScismOptions::min_keyframe_measurements held them), and far points
// seen along the street jumped through infinity in the bulk (before
// BundleAdjusterOptions::reject_behind_camera).
TEST(ScismMapperTest, SequentialExploreStaysNearTheTruth) {
  RevealedScene scene(SyntheticTrajectory::kExplore, 7, kNumKeyframes);
  ScismStats stats;
  std::vector<size_t> excluded;
  RunSequential(&scene, TestOptions(false), &stats, &excluded);
  const Map& map = scene.map();
  const std::vector<size_t> held = Inliers(map, excluded);
  const std::vector<size_t> all = Inliers(map, {});
  const double cost = Cost(map, held);
  const double complete_cost = Cost(CompleteAdjustment(map, held), held);
  const Map full = CompleteAdjustment(map, all);
  RevealedScene untouched(SyntheticTrajectory::kExplore, 7, kNumKeyframes);
  while (!untouched.done()) untouched.Reveal();
  const double optimum = Cost(CompleteAdjustment(untouched.map(), all), all);
  const double error = MaxPositionError(map, scene.truth());
  const double full_error = MaxPositionError(full, scene.truth());
  LOG(INFO) << "explore: held cost " << cost << " complete " << complete_cost << "; all inliers "
            << Cost(map, all) << " complete from SCISM " << Cost(full, all) << " from the start "
            << optimum << "; max position error " << error << " m (complete " << full_error
            << "); excluded " << excluded.size();
  // Measured (seed 7): held cost 6013 against 5982 for its complete adjustment; a complete
  // adjustment from the SCISM map reaches the optimum (6828.5 against 6828.2 from the start);
  // max position error 0.12 m against 0.038 m for the complete adjustment.
  EXPECT_LE(cost, 1.02 * complete_cost);
  EXPECT_LE(Cost(full, all), 1.001 * optimum);
  EXPECT_LT(error, 0.2);
}

// The paper's remedy (section 7.3): the local map keeps its measurements of bulk landmarks,
// the bulk held constant. The map as SCISM leaves it is then much closer to its complete
// adjustment over every inlier, crossing measurements included; closer still when the bulk
// problem keeps the crossing measurements of its parameters too (the local map held), so that
// each problem minimises every measurement of its parameters, or adjusts the whole map
// (complete_bulk).
TEST(ScismMapperTest, RetainingCrossingMeasurementsNarrowsTheGap) {
  const char* names[4] = {"excluded", "retained locally", "retained in both", "complete bulk"};
  double gap[4], error[4];
  for (int variant = 0; variant < 4; ++variant) {
    RevealedScene scene(SyntheticTrajectory::kExplore, 7, kNumKeyframes);
    ScismMapperOptions options = TestOptions(false);
    options.schedule.retain_bulk_measurements = variant >= 1;
    options.schedule.retain_local_measurements = variant == 2;
    options.schedule.complete_bulk = variant == 3;
    ScismStats stats;
    std::vector<size_t> excluded;
    RunSequential(&scene, options, &stats, &excluded);
    const std::vector<size_t> all = Inliers(scene.map(), {});
    const double complete = Cost(CompleteAdjustment(scene.map(), all), all);
    gap[variant] = Cost(scene.map(), all) / complete - 1.0;
    error[variant] = MaxPositionError(scene.map(), scene.truth());
    LOG(INFO) << names[variant] << ": cost over every inlier " << Cost(scene.map(), all)
              << ", complete " << complete << " (gap " << 100 * gap[variant]
              << " %), max position error " << error[variant] << " m, excluded at the end "
              << excluded.size();
  }
  // Measured (seed 7): gap 85 % excluded, 19 % retained locally, 0.53 % retained in both;
  // max position error 0.12 m, 0.038 m and 0.029 m (a complete adjustment: 0.039 m).
  EXPECT_LT(gap[1], 0.4 * gap[0]);
  EXPECT_LT(error[1], error[0]);
  EXPECT_LT(gap[2], gap[1]);
  // Sequentially a complete bulk runs after the local adjustment on the same map, so the map is
  // its complete adjustment but for what the local adjustments did since (0.53 %).
  EXPECT_LT(gap[3], 0.01);
}

using test::BitwiseEqual;

TEST(ScismMapperTest, SequentialIsDeterministic) {
  RevealedScene first(SyntheticTrajectory::kLoop, 11, 40);
  RevealedScene second(SyntheticTrajectory::kLoop, 11, 40);
  // rba::Adjust's Schur ordering is a ceres::ParameterBlockOrdering, whose groups are sets of
  // pointers: with SPARSE_SCHUR the elimination order within a group, and so the last bits,
  // follow the heap addresses of Adjust's copies. A non-Schur solver keeps the problem's order.
  ScismMapperOptions options = TestOptions(false);
  options.ba.automatic_linear_solver = false;
  options.ba.solver.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  ScismStats stats_first, stats_second;
  std::vector<size_t> excluded_first, excluded_second;
  RunSequential(&first, options, &stats_first, &excluded_first);
  RunSequential(&second, options, &stats_second, &excluded_second);
  EXPECT_EQ(excluded_first, excluded_second);
  EXPECT_TRUE(BitwiseEqual(first.map(), second.map()));
  for (int c = 0; c < 5; ++c) EXPECT_EQ(stats_first.case_counts[c], stats_second.case_counts[c]);
  // And the run changed the map (the comparison is not of two untouched starts).
  RevealedScene untouched(SyntheticTrajectory::kLoop, 11, 40);
  while (!untouched.done()) untouched.Reveal();
  EXPECT_FALSE(BitwiseEqual(first.map(), untouched.map()));
}

int LocalAdjustments(const ScismMapper& mapper, std::mutex* mutex) {
  std::lock_guard<std::mutex> lock(*mutex);
  return mapper.stats().local_adjustments;
}

// Runs the threaded mapper over the whole scene, the frontend (this thread) revealing the
// keyframes under the mutex; checks the accounting after Flush. *live (if not null): every
// 10 keyframes, the map as the mapper has it at that moment (copied under the mutex, between
// its writes), before the next keyframe arrives.
// How the frontend paces its keyframes: as fast as it can, once the local adjustment has
// restarted (a frontend slower than it), or while a local adjustment runs (each keyframe
// arrives during one, whatever the threads' timing).
enum class Pace { kBurst, kAfterLocalRestart, kWhileLocalRuns };

void RunThreaded(RevealedScene* scene, Pace pace, const ScismMapperOptions& options,
                 ScismStats* stats, std::vector<size_t>* excluded,
                 std::vector<Map>* live = nullptr) {
  RevealedScene& s = *scene;
  std::mutex mutex;
  {
    ScismMapper mapper(&s.map(), &mutex, options);
    while (true) {
      KeyframeId k = kInvalidKeyframe;
      {
        std::lock_guard<std::mutex> lock(mutex);
        if (s.done()) break;
        k = s.Reveal();
      }
      mapper.OnKeyframeAdded(k);
      // A frontend slower than the local adjustment: the next keyframe comes once the local
      // adjustment has restarted (or after 200 ms); the bulk runs beside it meanwhile.
      const int locals = LocalAdjustments(mapper, &mutex);
      for (int wait = 0; pace == Pace::kAfterLocalRestart && wait < 200 &&
                         LocalAdjustments(mapper, &mutex) == locals;
           ++wait) {
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
      }
      // Or once a local adjustment runs (or after 200 ms: the first keyframes have none), 5 ms
      // into it: inside its solve, not in the moments after it when it waits for the mutex.
      for (int wait = 0; pace == Pace::kWhileLocalRuns && wait < 200; ++wait) {
        bool running = false;
        {
          std::lock_guard<std::mutex> lock(mutex);
          running = mapper.schedule().local_running();
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(running ? 5 : 1));
        if (running) break;
      }
      if (live != nullptr && (k + 1) % 10 == 0) {
        std::lock_guard<std::mutex> lock(mutex);
        live->push_back(s.map());
      }
    }
    mapper.Flush();
    // A second Flush without a new keyframe has nothing to adjust: it runs nothing.
    const ScismStats flushed = mapper.stats();
    mapper.Flush();
    std::lock_guard<std::mutex> lock(mutex);
    EXPECT_EQ(mapper.stats().local_adjustments, flushed.local_adjustments);
    EXPECT_EQ(mapper.stats().bulk_adjustments, flushed.bulk_adjustments);
    ExpectNoMeasurementLost(s.map(), mapper.schedule());
    EXPECT_FALSE(mapper.schedule().bulk_running());
    EXPECT_TRUE(mapper.schedule().pending_measurements().empty());
    *stats = mapper.stats();
    *excluded = mapper.schedule().Excluded(s.map());
  }
}

// Each map's cost over every inlier divided by that of its complete adjustment.
std::vector<double> CostRatios(const std::vector<Map>& maps) {
  std::vector<double> ratios;
  for (const Map& map : maps) {
    const std::vector<size_t> inliers = Inliers(map, {});
    ratios.push_back(Cost(map, inliers) / Cost(CompleteAdjustment(map, inliers), inliers));
  }
  return ratios;
}

std::string Text(const std::vector<double>& values) {
  std::string text;
  for (double value : values) text += " " + std::to_string(value);
  return text;
}

TEST(ScismMapperTest, ThreadedCompletesAndLosesNothing) {
  RevealedScene scene(SyntheticTrajectory::kLoop, 7, kNumKeyframes);
  ScismStats stats;
  std::vector<size_t> excluded;
  std::vector<Map> live;
  RunThreaded(&scene, Pace::kAfterLocalRestart, TestOptions(true), &stats, &excluded, &live);
  const Map& map = scene.map();
  const std::vector<size_t> held = Inliers(map, excluded);
  const double cost = Cost(map, held);
  const double complete_cost = Cost(CompleteAdjustment(map, held), held);
  const double error = MaxPositionError(map, scene.truth());
  LOG(INFO) << "threaded: cost " << cost << " complete " << complete_cost << " ratio "
            << cost / complete_cost << "; while running, every 10 keyframes, cost over every "
            << "inlier / complete:" << Text(CostRatios(live)) << "; max position error " << error
            << " m; locals " << stats.local_adjustments << " bulks " << stats.bulk_adjustments
            << " cases " << stats.case_counts[1] << "/" << stats.case_counts[2] << "/"
            << stats.case_counts[3] << "/" << stats.case_counts[4];
  EXPECT_LE(cost, 1.10 * complete_cost);
  EXPECT_LT(error, 0.1);
  EXPECT_GT(stats.local_adjustments, 0);
  EXPECT_GT(stats.bulk_adjustments, 0);
}

// The frontend reveals every keyframe without waiting: the hand-overs still lose nothing
// (checked in RunThreaded), and Flush leaves the map adjusted.
TEST(ScismMapperTest, ThreadedBurstLosesNothing) {
  RevealedScene scene(SyntheticTrajectory::kLoop, 13, kNumKeyframes);
  ScismStats stats;
  std::vector<size_t> excluded;
  RunThreaded(&scene, Pace::kBurst, TestOptions(true), &stats, &excluded);
  const std::vector<size_t> held = Inliers(scene.map(), excluded);
  const double cost = Cost(scene.map(), held);
  const double complete_cost = Cost(CompleteAdjustment(scene.map(), held), held);
  LOG(INFO) << "burst: cost " << cost << " complete " << complete_cost << "; locals "
            << stats.local_adjustments << " bulks " << stats.bulk_adjustments;
  EXPECT_LE(cost, 1.5 * complete_cost);
  EXPECT_GT(stats.local_adjustments, 0);
}

// Both retentions in threads: the two problems still optimise disjoint parameters (the
// ThreadSanitizer run of .ci/run checks the hand-overs) and nothing is lost (RunThreaded).
// The cost is only logged: run concurrently, the local and the bulk problem both correct the
// crossing measurements they share, each against the other's values from before (a Jacobi
// step), so the result varies from run to run (on this loop, 1.05 to 30 times the complete
// adjustment's cost over every inlier, against 3 to 10 times with them excluded).
TEST(ScismMapperTest, ThreadedWithBothRetentionsLosesNothing) {
  RevealedScene scene(SyntheticTrajectory::kLoop, 7, kNumKeyframes);
  ScismMapperOptions options = TestOptions(true);
  options.schedule.retain_bulk_measurements = true;
  options.schedule.retain_local_measurements = true;
  ScismStats stats;
  std::vector<size_t> excluded;
  std::vector<Map> live;
  RunThreaded(&scene, Pace::kAfterLocalRestart, options, &stats, &excluded, &live);
  const std::vector<size_t> all = Inliers(scene.map(), {});
  LOG(INFO) << "threaded, both retained: cost over every inlier " << Cost(scene.map(), all)
            << " complete " << Cost(CompleteAdjustment(scene.map(), all), all)
            << "; while running, every 10 keyframes, cost / complete:" << Text(CostRatios(live))
            << "; locals " << stats.local_adjustments << " bulks " << stats.bulk_adjustments
            << "; excluded at the end " << excluded.size();
  EXPECT_GT(stats.local_adjustments, 0);
  EXPECT_GT(stats.bulk_adjustments, 0);
}

// ScismOptions::complete_bulk in threads: the bulk adjusts the whole map and its result
// replaces it, the local map keeps the newest keyframes adjusted in between (retaining its
// measurements of bulk landmarks). Flush ends with a complete bulk: the map is then its
// complete adjustment (only the bulk side written, it is 1.1-26 times that). While it runs the
// map stays nearer its complete adjustment than the paper's SCISM's does.
TEST(ScismMapperTest, ThreadedCompleteBulkReachesTheCompleteAdjustment) {
  RevealedScene scene(SyntheticTrajectory::kLoop, 7, kNumKeyframes);
  ScismMapperOptions options = TestOptions(true);
  options.schedule.retain_bulk_measurements = true;
  options.schedule.complete_bulk = true;
  ScismStats stats;
  std::vector<size_t> excluded;
  std::vector<Map> live;
  RunThreaded(&scene, Pace::kAfterLocalRestart, options, &stats, &excluded, &live);
  const std::vector<size_t> all = Inliers(scene.map(), {});
  const double cost = Cost(scene.map(), all);
  const double complete = Cost(CompleteAdjustment(scene.map(), all), all);
  const std::vector<double> ratios = CostRatios(live);
  LOG(INFO) << "threaded, complete bulk: cost over every inlier " << cost << " complete "
            << complete << "; while running, every 10 keyframes, cost / complete:" << Text(ratios)
            << "; locals " << stats.local_adjustments << " (" << stats.local_discarded
            << " dropped) bulks " << stats.bulk_adjustments << "; max position error "
            << MaxPositionError(scene.map(), scene.truth()) << " m";
  EXPECT_LE(cost, 1.01 * complete);
  // From 30 keyframes on (the bulk has run by then) the median; how far the live map is from
  // its complete adjustment depends on the threads' timing. Measured over 12 runs: median
  // 1.3-2.5, worst 7.6; under ThreadSanitizer median 3.2, worst 16 (the paper's SCISM: median
  // 20-30, in ThreadedCompletesAndLosesNothing).
  ASSERT_EQ(ratios.size(), static_cast<size_t>(kNumKeyframes / 10));
  std::vector<double> later(ratios.begin() + 2, ratios.end());
  std::sort(later.begin(), later.end());
  EXPECT_LT(later[later.size() / 2], 10.0) << Text(later);
  EXPECT_LT(MaxPositionError(scene.map(), scene.truth()), 0.1);
  EXPECT_GT(stats.bulk_adjustments, 0);
}

// local_iterations_before_new_keyframe: with each keyframe revealed while a local adjustment
// runs (20 iterations, no tolerance to end it sooner), local adjustments see keyframes arrive
// and end after the minimum; none ends before it; nothing is lost (RunThreaded), and after
// Flush, whose last local adjustment runs to its end, the map is as near its complete
// adjustment as without the stop. With 0 no local adjustment is stopped.
TEST(ScismMapperTest, ANewKeyframeEndsTheLocalAdjustmentAfterItsMinimum) {
  for (const int minimum : {0, 2}) {
    SCOPED_TRACE(minimum);
    RevealedScene scene(SyntheticTrajectory::kLoop, 13, kNumKeyframes);
    ScismMapperOptions options = TestOptions(true);
    NoTolerances(20, &options);
    options.local_iterations_before_new_keyframe = minimum;
    ScismStats stats;
    std::vector<size_t> excluded;
    RunThreaded(&scene, Pace::kWhileLocalRuns, options, &stats, &excluded);
    const std::vector<size_t> held = Inliers(scene.map(), excluded);
    const double cost = Cost(scene.map(), held);
    const double complete_cost = Cost(CompleteAdjustment(scene.map(), held), held);
    LOG(INFO) << "during locals, minimum " << minimum << ": cost " << cost << " complete "
              << complete_cost << "; locals " << stats.local_adjustments << " ("
              << stats.local_stopped << " stopped), iterations"
              << Text(std::vector<double>(stats.local_iterations.begin(),
                                          stats.local_iterations.end()));
    EXPECT_LE(cost, 1.5 * complete_cost);
    if (minimum == 0) {
      EXPECT_EQ(stats.local_stopped, 0);
    } else {
      EXPECT_GE(stats.local_stopped, 1);
      // Every local adjustment that had something to solve ran the minimum (some requests in
      // a run as fast as this one are empty: no residual, no iteration).
      for (size_t j = 0; j < stats.local_iterations.size(); ++j) {
        if (stats.local_problem_residuals[j] > 0) {
          EXPECT_GE(stats.local_iterations[j], minimum) << "local adjustment " << j;
        }
      }
    }
  }
}

// bulk_nice: the bulk thread runs at the process's nice value plus bulk_nice (at most 19), the
// local thread at the process's own.
TEST(ScismMapperTest, TheBulkThreadRunsAtALowerPriority) {
  errno = 0;
  const int process_nice = getpriority(PRIO_PROCESS, 0);
  ASSERT_EQ(errno, 0);
  for (const int bulk_nice : {0, 7}) {
    RevealedScene scene(SyntheticTrajectory::kLoop, 7, 20);
    ScismMapperOptions options = TestOptions(true);
    options.bulk_nice = bulk_nice;
    ScismStats stats;
    std::vector<size_t> excluded;
    RunThreaded(&scene, Pace::kBurst, options, &stats, &excluded);
    EXPECT_EQ(stats.bulk_thread_nice, std::min(19, process_nice + bulk_nice)) << bulk_nice;
  }
  EXPECT_EQ(getpriority(PRIO_PROCESS, 0), process_nice);  // This thread's own, unchanged.
}

// FlushForCompleteAdjustment ends a bulk that would run long (100 iterations, no tolerance to
// end it sooner) at the end of an iteration, and leaves nothing running and nothing lost; a
// Flush after it still runs the round it left, as after any bulk.
TEST(ScismMapperTest, FlushForCompleteAdjustmentEndsTheBulk) {
  RevealedScene scene(SyntheticTrajectory::kLoop, 7, kNumKeyframes);
  ScismMapperOptions options = TestOptions(true);
  NoTolerances(100, &options);
  std::mutex mutex;
  ScismMapper mapper(&scene.map(), &mutex, options);
  while (true) {
    KeyframeId k = kInvalidKeyframe;
    {
      std::lock_guard<std::mutex> lock(mutex);
      if (scene.done()) break;
      k = scene.Reveal();
    }
    mapper.OnKeyframeAdded(k);
  }
  bool bulk = false;
  for (int wait = 0; wait < 5000 && !bulk; ++wait) {
    {
      std::lock_guard<std::mutex> lock(mutex);
      bulk = mapper.schedule().bulk_running();
    }
    if (!bulk) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ASSERT_TRUE(bulk) << "no bulk was dispatched";
  mapper.FlushForCompleteAdjustment();
  {
    std::lock_guard<std::mutex> lock(mutex);
    EXPECT_GE(mapper.stats().bulk_stopped, 1);
    EXPECT_FALSE(mapper.schedule().bulk_running());
    ExpectNoMeasurementLost(scene.map(), mapper.schedule());
  }
  mapper.Flush();
  std::lock_guard<std::mutex> lock(mutex);
  EXPECT_FALSE(mapper.schedule().bulk_running());
  EXPECT_TRUE(mapper.schedule().pending_measurements().empty());
  ExpectNoMeasurementLost(scene.map(), mapper.schedule());
}

}  // namespace
}  // namespace rba
