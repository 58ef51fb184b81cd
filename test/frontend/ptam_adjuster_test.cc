#include "frontend/ptam_adjuster.h"

#include <ceres/iteration_callback.h>
#include <glog/logging.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <mutex>
#include <string>
#include <thread>

#include "rba/synthetic_scene.h"

namespace rba {
namespace {

SyntheticScene PerturbedScene(int num_keyframes) {
  SyntheticSceneOptions options;
  options.num_keyframes = num_keyframes;
  options.seed = 3;
  SyntheticScene scene;
  std::string error;
  CHECK(GenerateSyntheticScene(options, &scene, &error)) << error;
  PerturbMap(0.01, 0.02, 0.05, /*seed=*/5, &scene.map);
  return scene;
}

// Largest keyframe-centre error against the ground truth, metres.
double MaxPositionError(const Map& map, const SyntheticScene& truth) {
  double worst = 0.0;
  for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
    worst = std::max(worst, (map.T_root_keyframe(k).t - truth.T_world_keyframe[k].t).norm());
  }
  return worst;
}

PtamAdjusterOptions Options() {
  PtamAdjusterOptions options;
  options.full_ba_interval = 5;
  return options;
}

// Sequential: one adjustment per keyframe announced, a full one every fifth.
TEST(PtamAdjusterTest, SequentialAdjustsEachKeyframe) {
  SyntheticScene scene = PerturbedScene(12);
  const double before = MaxPositionError(scene.map, scene);
  PtamMapAdjuster adjuster(&scene.map, nullptr, Options());
  for (KeyframeId k = 2; k < scene.map.num_keyframes(); ++k) adjuster.OnKeyframeAdded(k);
  adjuster.Flush();
  const MapAdjusterStats stats = adjuster.stats();
  EXPECT_EQ(stats.local_ms.size(), 10u);
  EXPECT_EQ(std::count(stats.local_problem_keyframes.begin(), stats.local_problem_keyframes.end(),
                       static_cast<int>(scene.map.num_keyframes()) - 1),
            2);  // The full adjustments (the root fixed).
  EXPECT_EQ(stats.full_adjustments, 2);
  EXPECT_LT(MaxPositionError(scene.map, scene), 0.2 * before);
}

// Polls, with the mutex, until `done(stats)` holds; false after a minute.
template <typename Done>
bool WaitFor(std::mutex* mutex, const PtamMapAdjuster& adjuster, Done done) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::minutes(1);
  while (std::chrono::steady_clock::now() < deadline) {
    {
      std::lock_guard<std::mutex> lock(*mutex);
      if (done(adjuster.stats())) return true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return false;
}

// Counts the solver's iterations after the starting point (every adjustment's).
struct IterationsDone : ceres::IterationCallback {
  std::atomic<int> done{0};
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& summary) override {
    if (summary.iteration >= 1) ++done;
    return ceres::SOLVER_CONTINUE;
  }
};

// Threaded: the keyframes announced while an adjustment runs are adjusted together by the next
// one; the full adjustment they make due follows once none waits; Flush returns once every
// announced keyframe has been adjusted.
TEST(PtamAdjusterTest, ThreadedAdjustsTheKeyframesThatArrivedTogether) {
  SyntheticScene scene = PerturbedScene(12);
  const double before = MaxPositionError(scene.map, scene);
  std::mutex mutex;
  PtamMapAdjuster adjuster(&scene.map, &mutex, Options());
  // A burst: the ten announcements take microseconds, an adjustment milliseconds.
  for (KeyframeId k = 2; k < scene.map.num_keyframes(); ++k) adjuster.OnKeyframeAdded(k);
  // Full as the adjuster counts them: a local adjustment of the burst's keyframes together
  // with their neighbours may optimise every keyframe too.
  ASSERT_TRUE(WaitFor(&mutex, adjuster,
                      [&](const MapAdjusterStats& stats) { return stats.full_adjustments >= 1; }));
  adjuster.Flush();
  std::lock_guard<std::mutex> lock(mutex);
  EXPECT_EQ(adjuster.KeyframesBehind(), 0);
  const MapAdjusterStats stats = adjuster.stats();
  const int full = stats.full_adjustments;
  EXPECT_GE(static_cast<int>(stats.local_ms.size()) - full, 1);   // Local ones,
  EXPECT_LT(static_cast<int>(stats.local_ms.size()) - full, 10);  // fewer than keyframes.
  EXPECT_LT(MaxPositionError(scene.map, scene), 0.2 * before);
}

// Threaded: a keyframe that arrives while a full adjustment runs ends it early (its progress
// kept), and its own adjustment follows; without stop_full_for_new_keyframe it waits.
TEST(PtamAdjusterTest, ThreadedFullAdjustmentGivesWayToANewKeyframe) {
  for (const bool stop_full : {true, false}) {
    SyntheticScene scene = PerturbedScene(40);
    const double before = MaxPositionError(scene.map, scene);
    PtamAdjusterOptions options;
    options.full_ba_interval = 1;  // A full adjustment after every local one.
    options.full_ba_iterations = 200;
    options.ba.solver.function_tolerance = 1e-16;
    options.ba.solver.gradient_tolerance = 1e-16;
    options.ba.solver.parameter_tolerance = 1e-16;
    options.stop_full_for_new_keyframe = stop_full;
    IterationsDone iterations;
    options.ba.solver.callbacks.push_back(&iterations);
    std::mutex mutex;
    PtamMapAdjuster adjuster(&scene.map, &mutex, options);
    adjuster.OnKeyframeAdded(38);
    // The worker holds the mutex from the local adjustment's record to the full one's set-up:
    // once the local one is recorded, the full one is solving. 39 arrives after its first step.
    ASSERT_TRUE(WaitFor(&mutex, adjuster, [&](const MapAdjusterStats& stats) {
      if (stats.local_ms.size() != 1) return false;
      iterations.done = 0;
      return true;
    }));
    while (iterations.done == 0) std::this_thread::yield();
    adjuster.OnKeyframeAdded(39);
    adjuster.Flush();  // No full adjustment after 39's local one.
    std::lock_guard<std::mutex> lock(mutex);
    const MapAdjusterStats stats = adjuster.stats();
    ASSERT_EQ(stats.local_ms.size(), 3u);
    EXPECT_EQ(stats.full_adjustments, 1);
    EXPECT_EQ(stats.local_problem_keyframes[1], 39);
    EXPECT_EQ(stats.stopped, stop_full ? 1 : 0);
    if (!stop_full) {
      EXPECT_GT(stats.local_iterations[1], 1);
    }
    EXPECT_LT(MaxPositionError(scene.map, scene), 0.5 * before) << stop_full;
  }
}

// Threaded: after Flush no full adjustment starts until the next keyframe, so that the caller
// has the map to itself (rba_reconstruct's final adjustment follows).
TEST(PtamAdjusterTest, ThreadedStartsNoFullAdjustmentAfterFlush) {
  SyntheticScene scene = PerturbedScene(12);
  std::mutex mutex;
  PtamAdjusterOptions options;
  options.full_ba_interval = 1;  // A full adjustment due after every local one.
  PtamMapAdjuster adjuster(&scene.map, &mutex, options);
  for (KeyframeId k = 2; k < 11; ++k) adjuster.OnKeyframeAdded(k);
  adjuster.Flush();
  size_t adjustments = 0;
  int full = 0;
  {
    std::lock_guard<std::mutex> lock(mutex);
    adjustments = adjuster.stats().local_ms.size();
    full = adjuster.stats().full_adjustments;
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  {
    std::lock_guard<std::mutex> lock(mutex);
    EXPECT_EQ(adjuster.stats().local_ms.size(), adjustments);
  }
  adjuster.OnKeyframeAdded(11);  // Its local adjustment, then the full one.
  EXPECT_TRUE(WaitFor(&mutex, adjuster, [&](const MapAdjusterStats& stats) {
    return stats.full_adjustments > full && stats.local_ms.size() >= adjustments + 2;
  }));
  adjuster.Flush();
}

}  // namespace
}  // namespace rba
