#include "frontend/ptam_adjuster.h"

#include <glog/logging.h>
#include <gtest/gtest.h>

#include <algorithm>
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
  EXPECT_LT(MaxPositionError(scene.map, scene), 0.2 * before);
}

// Threaded: the keyframes announced while an adjustment runs are adjusted together by the next
// one, and Flush returns once every announced keyframe has been.
TEST(PtamAdjusterTest, ThreadedAdjustsTheKeyframesThatArrivedTogether) {
  SyntheticScene scene = PerturbedScene(12);
  const double before = MaxPositionError(scene.map, scene);
  std::mutex mutex;
  PtamMapAdjuster adjuster(&scene.map, &mutex, Options());
  // A burst: the ten announcements take microseconds, an adjustment milliseconds.
  for (KeyframeId k = 2; k < scene.map.num_keyframes(); ++k) adjuster.OnKeyframeAdded(k);
  adjuster.Flush();
  std::lock_guard<std::mutex> lock(mutex);
  EXPECT_EQ(adjuster.KeyframesBehind(), 0);
  const MapAdjusterStats stats = adjuster.stats();
  ASSERT_GE(stats.local_ms.size(), 1u);
  EXPECT_LT(stats.local_ms.size(), 10u);
  // Ten keyframes arrived, so at least one adjustment found five since the last full one.
  EXPECT_GE(std::count(stats.local_problem_keyframes.begin(), stats.local_problem_keyframes.end(),
                       static_cast<int>(scene.map.num_keyframes()) - 1),
            1);
  EXPECT_LT(MaxPositionError(scene.map, scene), 0.2 * before);
}

// Threaded: a keyframe that arrives while a full adjustment runs ends it early (its progress
// kept), and its own adjustment follows; without stop_full_for_new_keyframe it waits.
TEST(PtamAdjusterTest, ThreadedFullAdjustmentGivesWayToANewKeyframe) {
  for (const bool stop_full : {true, false}) {
    SyntheticScene scene = PerturbedScene(40);
    const double before = MaxPositionError(scene.map, scene);
    PtamAdjusterOptions options;
    options.full_ba_interval = 1;  // Every adjustment is full.
    options.full_ba_iterations = 200;
    options.ba.solver.function_tolerance = 1e-16;
    options.ba.solver.gradient_tolerance = 1e-16;
    options.ba.solver.parameter_tolerance = 1e-16;
    options.stop_full_for_new_keyframe = stop_full;
    std::mutex mutex;
    PtamMapAdjuster adjuster(&scene.map, &mutex, options);
    adjuster.OnKeyframeAdded(38);
    // Once the full adjustment runs (the worker has taken the announcement), the next one.
    while (true) {
      {
        std::lock_guard<std::mutex> lock(mutex);
        if (adjuster.KeyframesBehind() == 0) break;
      }
      std::this_thread::yield();
    }
    adjuster.OnKeyframeAdded(39);
    adjuster.Flush();
    std::lock_guard<std::mutex> lock(mutex);
    const MapAdjusterStats stats = adjuster.stats();
    ASSERT_EQ(stats.local_ms.size(), 2u);
    EXPECT_EQ(stats.stopped, stop_full ? 1 : 0);
    EXPECT_LT(MaxPositionError(scene.map, scene), 0.5 * before) << stop_full;
  }
}

}  // namespace
}  // namespace rba
