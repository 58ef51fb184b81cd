#include "split_map/scism_adjuster.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <memory>
#include <mutex>

#include "rba/bundle_adjuster.h"
#include "rba/map_adjuster.h"
#include "rba/synthetic_scene.h"
#include "split_map/scism_mapper.h"
#include "split_map/submap_adjuster.h"
#include "test/support/growing_scene.h"

namespace rba {
namespace {

SyntheticSceneOptions SceneOptions() {
  SyntheticSceneOptions options;
  options.trajectory = SyntheticTrajectory::kLoop;
  options.num_keyframes = 30;
  options.outlier_fraction = 0.02;
  options.seed = 5;
  options.tree.max_children = 2;  // A deep tree: the partition keyframe is not the root.
  return options;
}

ScismMapperOptions MapperOptions() {
  ScismMapperOptions options;
  options.schedule.partition.min_local_keyframes = 6;
  options.schedule.max_local_keyframes = 10;
  options.ba.solver.max_num_iterations = 10;
  options.ba.solver.num_threads = 1;
  options.sequential_bulk_locals = 3;  // The local map grows (case 1) and moves (case 2).
  return options;
}

// Grows the scene keyframe by keyframe through `adjuster` (the map touched with the mutex held,
// if any; the adjuster called without it), then flushes it.
void Grow(test::GrowingScene* scene, std::mutex* mutex, MapAdjuster* adjuster) {
  while (!scene->done()) {
    KeyframeId k;
    if (mutex != nullptr) {
      std::lock_guard<std::mutex> lock(*mutex);
      k = scene->Reveal();
    } else {
      k = scene->Reveal();
    }
    adjuster->OnKeyframeAdded(k);
  }
  adjuster->Flush();
}

// Sequential: the adjuster is a ScismMapper behind the seam. Every keyframe reaches it (the
// same map, bit for bit, as a mapper driven directly), and its stats are the mapper's.
TEST(ScismMapAdjusterTest, SequentialForwardsEveryKeyframeAndReportsTheMappersStats) {
  test::GrowingScene through_seam(SceneOptions(), /*perturb_seed=*/21);
  test::GrowingScene direct(SceneOptions(), /*perturb_seed=*/21);
  ScismMapperOptions options = MapperOptions();
  options.threaded = true;  // Ignored: without a mutex the adjuster is sequential.
  ScismMapAdjuster adjuster(&through_seam.map(), nullptr, options);
  Grow(&through_seam, nullptr, &adjuster);

  ScismMapper mapper(&direct.map(), nullptr, MapperOptions());
  while (!direct.done()) mapper.OnKeyframeAdded(direct.Reveal());
  mapper.Flush();

  for (KeyframeId k = 0; k < direct.map().num_keyframes(); ++k) {
    ASSERT_EQ(through_seam.map().keyframe(k).twist_parent_keyframe,
              direct.map().keyframe(k).twist_parent_keyframe)
        << "keyframe " << k;
  }
  const MapAdjusterStats stats = adjuster.stats();
  const ScismStats& scism = mapper.stats();
  EXPECT_EQ(stats.mapping, "scism");
  EXPECT_EQ(stats.local_ms.size(), scism.local_ms.size());
  EXPECT_EQ(stats.bulk_ms.size(), scism.bulk_ms.size());
  EXPECT_EQ(stats.limbo_count, scism.limbo_count);
  EXPECT_EQ(stats.excluded_measurements, scism.excluded_measurements);
  EXPECT_EQ(stats.submaps, 0);
  // The schedule ran its hand-overs: one local adjustment per keyframe after the first (run
  // when the keyframe arrives), bulk adjustments, and keyframes in limbo.
  EXPECT_EQ(stats.local_ms.size(), through_seam.map().num_keyframes() - 1);
  EXPECT_GT(stats.bulk_ms.size(), 1u);
  EXPECT_GT(stats.limbo_count, 0);
  EXPECT_EQ(adjuster.mapper().schedule().newest_keyframe(), through_seam.map().num_keyframes() - 1);
}

// With a mutex the mapper runs its local and bulk threads: after Flush both have adjusted,
// the newest keyframe has reached the schedule, and the map fits its inlier measurements far
// better than the perturbed start did.
TEST(ScismMapAdjusterTest, WithAMutexItAdjustsInItsOwnThreads) {
  test::GrowingScene scene(SceneOptions(), /*perturb_seed=*/21);
  std::mutex mutex;
  auto adjuster = std::make_unique<ScismMapAdjuster>(&scene.map(), &mutex, MapperOptions());
  Grow(&scene, &mutex, adjuster.get());
  std::lock_guard<std::mutex> lock(mutex);
  const MapAdjusterStats stats = adjuster->stats();
  EXPECT_EQ(stats.mapping, "scism");
  EXPECT_GE(stats.local_ms.size(), 1u);
  EXPECT_GE(stats.bulk_ms.size(), 1u);
  EXPECT_EQ(adjuster->mapper().schedule().newest_keyframe(), scene.map().num_keyframes() - 1);

  // The start over the true inliers, the map over its own (flagged as the truth says).
  std::vector<size_t> inliers;
  for (size_t m = 0; m < scene.truth().outlier.size(); ++m) {
    if (!scene.truth().outlier[m]) inliers.push_back(m);
  }
  const double start_rms = ComputeReprojectionStats(scene.start(), &inliers).rms_px;
  const double final_rms = ComputeReprojectionStats(scene.map()).rms_px;
  EXPECT_LT(final_rms, 0.5 * start_rms) << "start " << start_rms << " px";
}

// A burst of keyframes announced while the local thread works: they are counted as waiting
// (what an offline frontend holds its frames back on), and none is left after Flush.
TEST(ScismMapAdjusterTest, KeyframesBehindCountsTheBurstUntilFlush) {
  test::GrowingScene scene(SceneOptions(), /*perturb_seed=*/21);
  std::mutex mutex;
  auto adjuster = std::make_unique<ScismMapAdjuster>(&scene.map(), &mutex, MapperOptions());
  int most_behind = 0;
  while (!scene.done()) {
    KeyframeId k;
    {
      std::lock_guard<std::mutex> lock(mutex);
      k = scene.Reveal();
    }
    adjuster->OnKeyframeAdded(k);
    std::lock_guard<std::mutex> lock(mutex);
    most_behind = std::max(most_behind, adjuster->KeyframesBehind());
  }
  EXPECT_GT(most_behind, 0);
  adjuster->Flush();
  std::lock_guard<std::mutex> lock(mutex);
  EXPECT_EQ(adjuster->KeyframesBehind(), 0);
  // Sequential adjusters are never behind.
  test::GrowingScene other(SceneOptions(), /*perturb_seed=*/21);
  ScismMapAdjuster sequential(&other.map(), nullptr, MapperOptions());
  EXPECT_EQ(sequential.KeyframesBehind(), 0);
}

// Options from outside (a host program, a user's flags) give an error, not an abort.
TEST(CreateAdjusterTest, InvalidOptionsAreAnErrorNotAnAbort) {
  Map map;
  std::mutex mutex;
  std::string error;
  BundleAdjusterOptions ba;
  ba.loss_scale = -1.0;
  EXPECT_EQ(CreateAdjuster<FullMapAdjuster>(&map, nullptr, ba, &error), nullptr);
  EXPECT_EQ(error, "loss_scale must be finite and > 0, got -1.000000");
  EXPECT_EQ(CreateAdjuster<FullMapAdjuster>(nullptr, nullptr, BundleAdjusterOptions(), &error),
            nullptr);
  EXPECT_EQ(error, "no map given to the adjuster");

  ScismMapperOptions scism = MapperOptions();
  scism.schedule.max_local_keyframes = 2;  // Below min_local_keyframes.
  EXPECT_EQ(CreateAdjuster<ScismMapAdjuster>(&map, &mutex, scism, &error), nullptr);
  EXPECT_EQ(error, "max_local_keyframes must be >= partition.min_local_keyframes (6), got 2");
  EXPECT_EQ(ScismMapper::Create(&map, &mutex, scism, &error), nullptr);
  scism = MapperOptions();
  scism.threaded = true;
  EXPECT_EQ(ScismMapper::Create(&map, nullptr, scism, &error), nullptr);
  EXPECT_EQ(error, "threaded SCISM mapping needs a map mutex");

  SubmapOptions submap;
  submap.seed_keyframes = 1;
  EXPECT_EQ(CreateAdjuster<SubmapAdjuster>(&map, nullptr, submap, &error), nullptr);
  EXPECT_EQ(error, "seed_keyframes must be >= 2, got 1");

  // Valid options build the adjuster.
  EXPECT_NE(CreateAdjuster<FullMapAdjuster>(&map, nullptr, BundleAdjusterOptions(), &error),
            nullptr);
  EXPECT_NE(CreateAdjuster<ScismMapAdjuster>(&map, &mutex, MapperOptions(), &error), nullptr);
  EXPECT_NE(CreateAdjuster<SubmapAdjuster>(&map, nullptr, SubmapOptions(), &error), nullptr);
}

}  // namespace
}  // namespace rba
