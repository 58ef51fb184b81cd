#include "split_map/submap_adjuster.h"

#include <glog/logging.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <mutex>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "rba/bundle_adjuster.h"
#include "rba/synthetic_scene.h"
#include "split_map/scism_mapper.h"
#include "test/support/map_compare.h"
#include "test/support/revealed_scene.h"

namespace rba {
namespace {

using test::RevealedScene;

SubmapOptions TestOptions() {
  SubmapOptions options;
  options.ba.solver.max_num_iterations = 10;
  options.ba.solver.num_threads = 1;
  options.seed_keyframes = 8;
  options.min_submap_keyframes = 12;
  options.max_submap_keyframes = 16;
  options.spawn_time_fraction = 0.0;  // Spawns by size only: the same in every run.
  return options;
}

// Submaps that a size-bounded run spawns: the first takes max keyframes; each later one starts
// with the seeds and the spawning keyframe and spawns at max again.
int ExpectedSubmaps(int num_keyframes, const SubmapOptions& options) {
  int submaps = 1;
  int size = 0;
  for (int k = 0; k < num_keyframes; ++k) {
    if (size >= options.max_submap_keyframes) {
      ++submaps;
      size = options.seed_keyframes;
    }
    ++size;
  }
  return submaps;
}

// Keyframe centres in the world (root) frame.
std::vector<Eigen::Vector3d> Centres(const Map& map) {
  std::vector<Eigen::Vector3d> centres;
  for (KeyframeId k = 0; k < map.num_keyframes(); ++k) centres.push_back(map.T_root_keyframe(k).t);
  return centres;
}

// Largest keyframe-centre error against the ground truth, metres.
double MaxPositionError(const Map& map, const SyntheticScene& truth) {
  double worst = 0.0;
  for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
    worst = std::max(worst, (map.T_root_keyframe(k).t - truth.T_world_keyframe[k].t).norm());
  }
  return worst;
}

std::vector<size_t> Inliers(const Map& map) {
  std::vector<size_t> inliers;
  for (size_t m = 0; m < map.num_measurements(); ++m) {
    if (!map.measurements()[m].outlier) inliers.push_back(m);
  }
  return inliers;
}

// Total squared reprojection error over every inlier, pixels^2.
double TotalError(const Map& map) {
  const std::vector<size_t> inliers = Inliers(map);
  return ComputeReprojectionStats(map, &inliers).sum_squared_px;
}

// A complete adjustment of every inlier measurement, started from `map`.
Map CompleteAdjustment(const Map& map) {
  Map copy = map;
  BundleAdjusterOptions options;
  options.solver.max_num_iterations = 100;
  ProblemSelection selection;
  AdjustmentSummary summary;
  std::string error;
  EXPECT_TRUE(Adjust(options, selection, &copy, &summary, &error)) << error;
  return copy;
}

using test::BitwiseEqual;

// What a run leaves for the checks.
struct RunResult {
  MapAdjusterStats stats;
  std::vector<SubmapTransition> transitions;
  std::vector<Submap> submaps;
};

RunResult CollectResult(const SubmapAdjuster& adjuster) {
  RunResult result;
  result.stats = adjuster.stats();
  result.transitions = adjuster.transitions();
  for (int s = 0; s < adjuster.num_submaps(); ++s) result.submaps.push_back(adjuster.submap(s));
  return result;
}

// Largest difference between the frontend map's world values and a submap's private ones.
double MaxDifference(const Map& map, const Submap& submap, bool with_landmarks = true) {
  double worst = 0.0;
  for (const auto& [k, T] : submap.T_world_keyframe) {
    const Rigid3d shown = map.T_root_keyframe(k);
    worst = std::max({worst, (shown.t - T.t).norm(), (shown.R - T.R).norm()});
  }
  if (!with_landmarks) return worst;
  for (const auto& [i, p] : submap.landmarks_world) {
    worst = std::max(worst, (map.PositionInRoot(i) - p).norm());
  }
  return worst;
}

// The sequential adjuster over the whole scene, then Flush. *centres_before (if not null):
// per keyframe, the keyframe centres that the map showed when it was announced. Checks that the
// map shows the active submap's values after every keyframe.
RunResult RunSequential(RevealedScene* scene, const SubmapOptions& options,
                        std::vector<std::vector<Eigen::Vector3d>>* centres_before = nullptr) {
  SubmapAdjuster adjuster(&scene->map(), nullptr, options);
  while (!scene->done()) {
    const KeyframeId k = scene->Reveal();
    if (centres_before != nullptr) centres_before->push_back(Centres(scene->map()));
    adjuster.OnKeyframeAdded(k);
    EXPECT_LT(MaxDifference(scene->map(), adjuster.submap(adjuster.active_submap())), 1e-9);
  }
  adjuster.Flush();
  // Submap 0 is the unified frame, and its keyframes' values are the oldest (its landmarks may
  // take better-observed values of later submaps).
  EXPECT_LT(MaxDifference(scene->map(), adjuster.submap(0), /*with_landmarks=*/false), 1e-9);
  return CollectResult(adjuster);
}

TEST(SubmapAdjusterTest, OptionsCheck) {
  SubmapOptions options;
  std::string error;
  EXPECT_TRUE(options.Check(&error));
  options.min_submap_keyframes = 8;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_EQ(error, "min_submap_keyframes must be > seed_keyframes (8), got 8");
  options = SubmapOptions();
  options.max_submap_keyframes = 10;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_EQ(error, "max_submap_keyframes must be 0 or >= min_submap_keyframes (16), got 10");
  options = SubmapOptions();
  options.rate_smoothing = 0.0;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_EQ(error, "rate_smoothing must be in (0, 1], got 0.000000");
  options = SubmapOptions();
  options.ba.loss_scale = -1.0;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_EQ(error, "loss_scale must be finite and > 0, got -1.000000");
  Map map;
  EXPECT_DEATH(SubmapAdjuster(&map, nullptr, options), "loss_scale");
}

// (1) Two copies of a landmark set related by a known similarity, with noise and with ids
// that only one of them holds: the join recovers the similarity.
TEST(SubmapAdjusterTest, JoinRecoversAKnownSimilarity) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> gauss(0.0, 1.0);
  Similarity3 truth;
  truth.scale = 1.7;
  truth.R = ExpSO3(Eigen::Vector3d(0.3, -0.5, 2.9));  // Near pi.
  truth.t = Eigen::Vector3d(4.0, -2.0, 0.5);
  std::map<LandmarkId, Eigen::Vector3d> source;
  std::map<LandmarkId, Eigen::Vector3d> target;
  for (LandmarkId i = 0; i < 300; ++i) {
    const Eigen::Vector3d p(5.0 * gauss(rng), 5.0 * gauss(rng), 10.0 + 3.0 * gauss(rng));
    const Eigen::Vector3d noise(gauss(rng), gauss(rng), gauss(rng));
    if (i % 3 != 1) source[i] = p;                          // Ids 0, 2, 3, 5, ...
    if (i % 3 != 2) target[i] = truth * p + 0.001 * noise;  // Ids 0, 1, 3, 4, ...
  }
  // A tenth of the common landmarks are metres off in one copy (short-baseline triangulations),
  // and two kilometres off (nearly parallel rays), one in each copy.
  for (LandmarkId i = 0; i < 300; i += 30) target[i] += Eigen::Vector3d(2.0, -3.0, 5.0);
  source[3] = Eigen::Vector3d(0.0, 0.0, 3000.0);
  target[6] = Eigen::Vector3d(-2000.0, 0.0, 0.0);
  // A target-only landmark far away, and a source-only one: neither may enter the estimate.
  target[1000] = Eigen::Vector3d(1e6, 0, 0);
  source[1001] = Eigen::Vector3d(0, -1e6, 0);
  Similarity3 estimate;
  size_t common = 0;
  std::string error;
  ASSERT_TRUE(EstimateSubmapJoin(target, source, &estimate, &common, &error)) << error;
  EXPECT_EQ(common, 100u);
  EXPECT_NEAR(estimate.scale, truth.scale, 1e-4);
  EXPECT_LT(LogSO3(Eigen::Matrix3d(estimate.R.transpose() * truth.R)).norm(), 1e-4);
  EXPECT_LT((estimate.t - truth.t).norm(), 1e-3);

  // A pose moves with the similarity like its centre.
  const Rigid3d T{ExpSO3(Eigen::Vector3d(0.1, 0.2, 0.3)), Eigen::Vector3d(1, 2, 3)};
  const Rigid3d moved = TransformPose(truth, T);
  EXPECT_LT((moved.t - truth * T.t).norm(), 1e-12);
  EXPECT_LT((moved.R - truth.R * T.R).norm(), 1e-12);

  // Too few common landmarks.
  std::map<LandmarkId, Eigen::Vector3d> two = {{0, source[0]}, {2, source[2]}};
  EXPECT_FALSE(EstimateSubmapJoin(target, two, &estimate, &common, &error));
  EXPECT_EQ(common, 1u);
  EXPECT_EQ(error, "submap join: 1 common landmarks, at least 3 needed");
}

// SetWorldValues sets the given world values in a relative map and leaves every other world
// value where it was.
TEST(SubmapAdjusterTest, SetWorldValuesKeepsTheOthers) {
  RevealedScene scene(SyntheticTrajectory::kLoop, 5, 20);
  while (!scene.done()) scene.Reveal();
  Map& map = scene.map();
  const std::vector<Eigen::Vector3d> before = Centres(map);
  std::vector<Eigen::Vector3d> points_before;
  for (LandmarkId i = 0; i < map.num_landmarks(); ++i) {
    points_before.push_back(map.PositionInRoot(i));
  }
  std::map<KeyframeId, Rigid3d> poses;
  std::map<LandmarkId, Eigen::Vector3d> points;
  for (KeyframeId k : {1u, 3u, 4u, 9u}) {  // Parents of others among them.
    poses[k] = {ExpSO3(Eigen::Vector3d(0.01 * k, 0.0, 0.02)), Eigen::Vector3d(k, 0.5, -0.2)};
  }
  for (LandmarkId i = 0; i < map.num_landmarks(); i += 7) {
    points[i] = Eigen::Vector3d(0.1 * i, 1.0, 2.0);
  }
  SetWorldValues(poses, points, &map);
  for (KeyframeId k = 1; k < map.num_keyframes(); ++k) {
    const Rigid3d T = map.T_root_keyframe(k);
    if (poses.count(k) != 0) {
      EXPECT_LT((T.t - poses[k].t).norm(), 1e-9) << k;
      EXPECT_LT((T.R - poses[k].R).norm(), 1e-9) << k;
    } else {
      EXPECT_LT((T.t - before[k]).norm(), 1e-9) << k;
    }
  }
  for (LandmarkId i = 0; i < map.num_landmarks(); ++i) {
    const Eigen::Vector3d expected = points.count(i) != 0 ? points[i] : points_before[i];
    EXPECT_LT((map.PositionInRoot(i) - expected).norm(), 1e-9) << i;
  }
}

// With follow ids, the keyframes and landmarks from them that are not given keep their
// relative values: they move with their parents and reference keyframes.
TEST(SubmapAdjusterTest, SetWorldValuesMovesTheNewestWithTheirParents) {
  RevealedScene scene(SyntheticTrajectory::kLoop, 5, 20);
  while (!scene.done()) scene.Reveal();
  Map& map = scene.map();
  const KeyframeId follow = 15;
  LandmarkId first_new = 0;  // The first landmark referred to a keyframe from `follow`.
  while (first_new < map.num_landmarks() && map.landmark(first_new).reference < follow) {
    ++first_new;
  }
  ASSERT_LT(first_new, map.num_landmarks());
  const Map before = map;
  std::map<KeyframeId, Rigid3d> poses;
  for (KeyframeId k = 1; k < follow; ++k) {
    poses[k] = {ExpSO3(Eigen::Vector3d(0.0, 0.01 * k, 0.0)),
                before.T_root_keyframe(k).t + Eigen::Vector3d(0.1, 0.0, 0.0)};
  }
  SetWorldValues(poses, {}, &map, follow, first_new);
  int followers_moved = 0;
  for (KeyframeId k = follow; k < map.num_keyframes(); ++k) {
    EXPECT_EQ(map.keyframe(k).twist_parent_keyframe, before.keyframe(k).twist_parent_keyframe);
    if ((map.T_root_keyframe(k).t - before.T_root_keyframe(k).t).norm() > 0.05) {
      ++followers_moved;
    }
  }
  EXPECT_EQ(followers_moved, static_cast<int>(map.num_keyframes() - follow));
  for (LandmarkId i = 0; i < map.num_landmarks(); ++i) {
    if (i >= first_new) {
      EXPECT_EQ(map.landmark(i).position, before.landmark(i).position) << i;
    } else {
      EXPECT_LT((map.PositionInRoot(i) - before.PositionInRoot(i)).norm(), 1e-9) << i;
    }
  }
}

// A frontend that adds keyframes before it announces them (a threaded one): the first call
// takes in every keyframe of the map, so the newest are adjusted at once, and announcing them
// later is fine.
TEST(SubmapAdjusterTest, TakesInKeyframesBeforeTheyAreAnnounced) {
  RevealedScene scene(SyntheticTrajectory::kLoop, 7, 12);
  for (int i = 0; i < 6; ++i) scene.Reveal();
  SubmapOptions options = TestOptions();
  SubmapAdjuster adjuster(&scene.map(), nullptr, options);
  adjuster.OnKeyframeAdded(3);
  EXPECT_EQ(adjuster.submap(0).own_keyframes.size(), 6u);
  EXPECT_EQ(adjuster.stats().local_problem_keyframes.back(), 5);  // All but the held root.
  adjuster.OnKeyframeAdded(4);
  adjuster.OnKeyframeAdded(5);
  EXPECT_EQ(adjuster.submap(0).own_keyframes.size(), 6u);
}

// (2) Size-bounded spawns: the expected number of submaps, each seeded with the 8 keyframes
// nearest the spawning keyframe (by the centres the map showed then) and their landmarks; the
// submaps partition the keyframes.
TEST(SubmapAdjusterTest, SpawnsSeededWithTheNearestKeyframes) {
  constexpr int kKeyframes = 40;
  RevealedScene scene(SyntheticTrajectory::kLoop, 7, kKeyframes);
  const SubmapOptions options = TestOptions();
  std::vector<std::vector<Eigen::Vector3d>> centres;
  const RunResult run = RunSequential(&scene, options, &centres);
  const Map& map = scene.map();
  const int expected = ExpectedSubmaps(kKeyframes, options);
  EXPECT_EQ(expected, 4);
  ASSERT_EQ(static_cast<int>(run.submaps.size()), expected);
  EXPECT_EQ(run.stats.submaps, expected);
  ASSERT_EQ(static_cast<int>(run.transitions.size()), expected - 1);
  std::vector<int> owner(kKeyframes, -1);
  for (int s = 0; s < expected; ++s) {
    for (KeyframeId k : run.submaps[s].own_keyframes) {
      EXPECT_EQ(owner[k], -1) << k;
      owner[k] = s;
    }
    EXPECT_TRUE(run.submaps[s].joined);
  }
  for (int k = 0; k < kKeyframes; ++k) EXPECT_NE(owner[k], -1) << k;
  KeyframeId spawn = static_cast<KeyframeId>(options.max_submap_keyframes);
  for (const SubmapTransition& t : run.transitions) {
    EXPECT_EQ(t.to, t.from + 1);
    EXPECT_EQ(t.spawned_by, spawn);
    EXPECT_EQ(run.submaps[t.to].predecessor, t.from);
    EXPECT_EQ(run.submaps[t.to].own_keyframes.front(), spawn);
    // The 8 nearest, by the centres the map showed when the spawning keyframe was announced.
    const std::vector<Eigen::Vector3d>& c = centres[t.spawned_by];
    std::vector<std::pair<double, KeyframeId>> by_distance;
    for (KeyframeId k = 0; k < t.spawned_by; ++k) {
      by_distance.emplace_back((c[k] - c[t.spawned_by]).norm(), k);
    }
    std::sort(by_distance.begin(), by_distance.end());
    std::vector<KeyframeId> nearest;
    for (int s = 0; s < options.seed_keyframes; ++s) nearest.push_back(by_distance[s].second);
    std::sort(nearest.begin(), nearest.end());
    EXPECT_EQ(t.keyframes, nearest) << "spawn at " << t.spawned_by;
    // Their landmarks: those they measure (inliers).
    std::set<LandmarkId> seen;
    for (const Measurement& z : map.measurements()) {
      if (!z.outlier && std::binary_search(nearest.begin(), nearest.end(), z.keyframe)) {
        seen.insert(z.landmark);
      }
    }
    EXPECT_EQ(t.landmarks, std::vector<LandmarkId>(seen.begin(), seen.end()));
    // The new submap holds the seeds and its own keyframes, and joined through many landmarks.
    const Submap& submap = run.submaps[t.to];
    std::set<KeyframeId> held(nearest.begin(), nearest.end());
    held.insert(submap.own_keyframes.begin(), submap.own_keyframes.end());
    std::set<KeyframeId> keys;
    for (const auto& entry : submap.T_world_keyframe) keys.insert(entry.first);
    EXPECT_EQ(keys, held);
    EXPECT_GE(submap.join_landmarks, static_cast<size_t>(options.min_join_landmarks));
    LOG(INFO) << "submap " << t.to << ": seeds " << t.keyframes.front() << ".."
              << t.keyframes.back() << ", " << t.landmarks.size() << " seed landmarks, joined on "
              << submap.join_landmarks << ", scale " << submap.unified_from_submap.scale;
    spawn += static_cast<KeyframeId>(options.max_submap_keyframes - options.seed_keyframes);
  }
  EXPECT_EQ(run.stats.mapping, "submap");
  EXPECT_EQ(run.stats.local_ms.size(), static_cast<size_t>(kKeyframes));
  ASSERT_EQ(run.stats.local_map_keyframes.size(), static_cast<size_t>(kKeyframes));
  EXPECT_EQ(run.stats.local_map_keyframes.back(), kKeyframes);
  EXPECT_EQ(run.stats.bulk_ms.size(), static_cast<size_t>(expected));
}

// The time-based spawn: keyframes 1 microsecond apart arrive faster than any adjustment, so a
// submap spawns as soon as the active one has min_submap_keyframes.
TEST(SubmapAdjusterTest, SpawnsWhenKeyframesOutpaceTheAdjustment) {
  constexpr int kKeyframes = 30;
  RevealedScene scene(SyntheticTrajectory::kLoop, 7, kKeyframes, /*interval_s=*/1e-6);
  SubmapOptions options = TestOptions();
  options.max_submap_keyframes = 0;
  options.spawn_time_fraction = 1.0;
  const RunResult run = RunSequential(&scene, options);
  // 0..11, then 4 own keyframes each (8 seeds + 4 = 12).
  ASSERT_EQ(run.submaps.size(), 1u + (kKeyframes - 12) / 4 + ((kKeyframes - 12) % 4 != 0));
  EXPECT_EQ(run.submaps[0].own_keyframes.size(), 12u);
  EXPECT_EQ(run.submaps[1].own_keyframes.size(), 4u);
  // And with 1 s between keyframes no adjustment is that slow: one submap.
  RevealedScene slow(SyntheticTrajectory::kLoop, 7, kKeyframes);
  EXPECT_EQ(RunSequential(&slow, options).submaps.size(), 1u);
}

// The merged map of a sequential run, the same scene's SCISM result, and complete
// adjustments started from each.
struct Comparison {
  double start_error = 0.0;     // Max keyframe-centre error of the untouched start, metres.
  double merged_error = 0.0;    // Of the merged map.
  double complete_error = 0.0;  // Of a complete adjustment started from the merged map.
  double merged_total = 0.0;    // Total reprojection error, pixels^2.
  double merged_complete_total = 0.0;
  double scism_total = 0.0;
  double scism_complete_total = 0.0;
  int submaps = 0;
};

Comparison Compare(SyntheticTrajectory trajectory, uint64_t seed, int num_keyframes,
                   const SubmapOptions& options, bool with_scism) {
  Comparison c;
  RevealedScene untouched(trajectory, seed, num_keyframes);
  while (!untouched.done()) untouched.Reveal();
  c.start_error = MaxPositionError(untouched.map(), untouched.truth());

  RevealedScene scene(trajectory, seed, num_keyframes);
  c.submaps = static_cast<int>(RunSequential(&scene, options).submaps.size());
  const Map merged_complete = CompleteAdjustment(scene.map());
  c.merged_error = MaxPositionError(scene.map(), scene.truth());
  c.complete_error = MaxPositionError(merged_complete, scene.truth());
  c.merged_total = TotalError(scene.map());
  c.merged_complete_total = TotalError(merged_complete);

  RevealedScene scism_scene(trajectory, seed, with_scism ? num_keyframes : 2);
  ScismMapperOptions scism;  // As in scism_mapper_test.
  scism.schedule.partition.min_local_keyframes = 8;
  scism.schedule.max_local_keyframes = 12;
  scism.ba.solver.max_num_iterations = 10;
  scism.ba.solver.num_threads = 1;
  scism.sequential_bulk_locals = 3;
  if (with_scism) {
    ScismMapper mapper(&scism_scene.map(), nullptr, scism);
    while (!scism_scene.done()) mapper.OnKeyframeAdded(scism_scene.Reveal());
    mapper.Flush();
  }
  if (with_scism) {
    c.scism_total = TotalError(scism_scene.map());
    c.scism_complete_total = TotalError(CompleteAdjustment(scism_scene.map()));
  }

  const std::string line =
      std::string(SyntheticTrajectoryName(trajectory)) + ": " + std::to_string(c.submaps) +
      " submaps; max position error " + std::to_string(c.merged_error) + " m (start " +
      std::to_string(c.start_error) + ", complete from it " + std::to_string(c.complete_error) +
      "); total reprojection error: merged " + std::to_string(c.merged_total) + " -> " +
      std::to_string(c.merged_complete_total) + " px^2 after a complete adjustment (lowered by " +
      std::to_string(c.merged_total - c.merged_complete_total) + "), SCISM " +
      std::to_string(c.scism_total) + " -> " + std::to_string(c.scism_complete_total) +
      " (lowered by " + std::to_string(c.scism_total - c.scism_complete_total) + ")";
  LOG(INFO) << line;
  std::printf("%s\n", line.c_str());
  return c;
}

// (3) After Flush the merged map is close to the ground truth: on the explore scene (an open
// street, where even a complete adjustment drifts) about as close as a complete adjustment.
// Measured (seed 7, 40 keyframes, 4 submaps): max keyframe-centre error 0.026 m, against
// 0.025 m for a complete adjustment started from it and 0.062 m at the start; total
// reprojection error 9.35e3 px^2, 4.51e3 after the complete adjustment. (Seeds 1-6 and 8:
// 0.024-0.147 m against 0.017-0.138 m, at most 2.2x.) Keeping the older copies of shared landmarks
// instead of the best-observed ones: 1.5e5 px^2, the same keyframes (on the scene of the threaded
// test, 3.6e12 px^2: one landmark that two neighbouring keyframes triangulated 10 m short, which
// lands next to a later camera).
TEST(SubmapAdjusterTest, MergedMapIsCloseToTheGroundTruth) {
  constexpr int kKeyframes = 40;
  const Comparison c =
      Compare(SyntheticTrajectory::kExplore, 7, kKeyframes, TestOptions(), /*with_scism=*/false);
  EXPECT_EQ(c.submaps, ExpectedSubmaps(kKeyframes, TestOptions()));
  EXPECT_LT(c.merged_error, 0.04);
  EXPECT_LT(c.merged_error, 1.25 * c.complete_error);
  EXPECT_LT(c.merged_error, c.start_error);
  EXPECT_LT(c.merged_total, 3.0 * c.merged_complete_total);

  SubmapOptions older = TestOptions();
  older.keep_best_observed_landmarks = false;
  RevealedScene scene(SyntheticTrajectory::kExplore, 7, kKeyframes);
  RunSequential(&scene, older);
  const double older_total = TotalError(scene.map());
  std::printf(
      "explore, older copies of shared landmarks kept: total reprojection error %g px^2, "
      "max position error %g m\n",
      older_total, MaxPositionError(scene.map(), scene.truth()));
  EXPECT_GT(older_total, c.merged_total);
}

// (4) On the loop scene (laps of a 1.2 m circle facing walls 10 m away, so that the second lap
// measures the first lap's landmarks again): a complete adjustment started from the merged map
// lowers the total reprojection error by far more than one started from the SCISM result of
// the same scene, and both reach the same optimum. The merged map is also much farther from the
// ground truth than the start here: the joins' landmarks are distant and their depths poorly
// determined, so each similarity has a scale error of a few percent, and they compound (with
// every join the identity instead, the seeds' copies keep the submaps in one frame: 0.07 m).
// Measured (seed 7, 60 keyframes, 7 submaps): total reprojection error 6.83e5 px^2 merged and
// 4.00e3 after the complete adjustment (lowered by 6.8e5), SCISM 1.42e4 -> 4.00e3 (lowered by
// 1.0e4, 67x less); max keyframe-centre error 0.17 m merged, 0.061 m at the start, 0.038 m
// after the complete adjustment. (Seeds 1-6 and 8: 9x to 190x less; 0.23-0.79 m.)
TEST(SubmapAdjusterTest, CompleteAdjustmentGainsMoreThanFromScism) {
  const Comparison c =
      Compare(SyntheticTrajectory::kLoop, 7, 60, TestOptions(), /*with_scism=*/true);
  EXPECT_GT(c.merged_total - c.merged_complete_total,
            10.0 * (c.scism_total - c.scism_complete_total));
  EXPECT_NEAR(c.merged_complete_total, c.scism_complete_total, 0.01 * c.scism_complete_total);
  EXPECT_LT(c.merged_error, 0.25);
  EXPECT_LT(c.complete_error, 0.05);
}

// Keyframes after a Flush: the merged map goes on growing through new submaps.
TEST(SubmapAdjusterTest, KeyframesAfterFlushStartANewSubmap) {
  RevealedScene scene(SyntheticTrajectory::kLoop, 3, 30);
  SubmapOptions options = TestOptions();
  options.max_submap_keyframes = 0;  // Only the Flush makes submaps.
  SubmapAdjuster adjuster(&scene.map(), nullptr, options);
  for (int k = 0; k < 20; ++k) adjuster.OnKeyframeAdded(scene.Reveal());
  adjuster.Flush();
  EXPECT_EQ(adjuster.num_submaps(), 1);
  EXPECT_TRUE(adjuster.submap(0).joined);
  while (!scene.done()) adjuster.OnKeyframeAdded(scene.Reveal());
  ASSERT_EQ(adjuster.num_submaps(), 2);
  EXPECT_FALSE(adjuster.submap(1).joined);
  EXPECT_EQ(adjuster.transitions()[0].spawned_by, 20u);
  EXPECT_EQ(adjuster.submap(1).own_keyframes.size(), 10u);
  adjuster.Flush();
  EXPECT_TRUE(adjuster.submap(1).joined);
  EXPECT_EQ(adjuster.stats().submaps, 2);
  EXPECT_EQ(adjuster.stats().bulk_ms.size(), 2u);
  EXPECT_LT(MaxPositionError(scene.map(), scene.truth()), 0.2);
}

// (5) Two sequential runs on the same input give bitwise the same map and submaps.
TEST(SubmapAdjusterTest, SequentialIsDeterministic) {
  SubmapOptions options = TestOptions();
  // A non-Schur solver keeps the problem's order (see scism_mapper_test).
  options.ba.automatic_linear_solver = false;
  options.ba.solver.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  RevealedScene first(SyntheticTrajectory::kLoop, 11, 36);
  RevealedScene second(SyntheticTrajectory::kLoop, 11, 36);
  const RunResult a = RunSequential(&first, options);
  const RunResult b = RunSequential(&second, options);
  EXPECT_TRUE(BitwiseEqual(first.map(), second.map()));
  ASSERT_EQ(a.submaps.size(), b.submaps.size());
  EXPECT_GT(a.submaps.size(), 2u);
  for (size_t s = 0; s < a.submaps.size(); ++s) {
    EXPECT_EQ(a.submaps[s].own_keyframes, b.submaps[s].own_keyframes);
    EXPECT_EQ(std::memcmp(&a.submaps[s].unified_from_submap.scale,
                          &b.submaps[s].unified_from_submap.scale, sizeof(double)),
              0);
  }
  for (size_t t = 0; t < a.transitions.size(); ++t) {
    EXPECT_EQ(a.transitions[t].keyframes, b.transitions[t].keyframes);
    EXPECT_EQ(a.transitions[t].landmarks, b.transitions[t].landmarks);
  }
  RevealedScene untouched(SyntheticTrajectory::kLoop, 11, 36);
  while (!untouched.done()) untouched.Reveal();
  EXPECT_FALSE(BitwiseEqual(first.map(), untouched.map()));
}

// (6) With a mutex: the frontend (this thread) reveals keyframes under it; the joins run in the
// background. The result is as sane as the sequential one.
TEST(SubmapAdjusterTest, ThreadedGivesASaneMergedMap) {
  constexpr int kKeyframes = 48;
  RevealedScene scene(SyntheticTrajectory::kExplore, 13, kKeyframes);
  const SubmapOptions options = TestOptions();
  std::mutex mutex;
  RunResult run;
  {
    SubmapAdjuster adjuster(&scene.map(), &mutex, options);
    while (true) {
      KeyframeId k = kInvalidKeyframe;
      {
        std::lock_guard<std::mutex> lock(mutex);
        if (scene.done()) break;
        k = scene.Reveal();
      }
      adjuster.OnKeyframeAdded(k);
    }
    adjuster.Flush();
    std::lock_guard<std::mutex> lock(mutex);
    run = CollectResult(adjuster);
  }
  RevealedScene sequential(SyntheticTrajectory::kExplore, 13, kKeyframes);
  RunSequential(&sequential, options);
  const double error = MaxPositionError(scene.map(), scene.truth());
  const double sequential_error = MaxPositionError(sequential.map(), sequential.truth());
  LOG(INFO) << "threaded: " << run.submaps.size() << " submaps, max position error " << error
            << " m (sequential " << sequential_error << "), total reprojection error "
            << TotalError(scene.map()) << " px^2 (sequential " << TotalError(sequential.map())
            << ")";
  ASSERT_EQ(run.submaps.size(), static_cast<size_t>(ExpectedSubmaps(kKeyframes, options)));
  for (const Submap& submap : run.submaps) EXPECT_TRUE(submap.joined);
  EXPECT_EQ(run.stats.local_ms.size(), static_cast<size_t>(kKeyframes));
  EXPECT_EQ(run.stats.bulk_ms.size(), run.submaps.size());
  EXPECT_LT(error, 0.1);
  EXPECT_LT(error, 1.5 * sequential_error + 0.01);
  EXPECT_LT(TotalError(scene.map()), 1.5 * TotalError(sequential.map()));
}

}  // namespace
}  // namespace rba
