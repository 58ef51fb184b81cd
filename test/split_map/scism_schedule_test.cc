#include "split_map/scism_schedule.h"

#include <glog/logging.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <functional>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "rba/bundle_adjuster.h"
#include "rba/synthetic_scene.h"
#include "split_map/partition.h"

namespace rba {
namespace {

using Ids = std::vector<KeyframeId>;
using Indices = std::vector<size_t>;

bool Contains(const Ids& sorted, KeyframeId k) {
  return std::binary_search(sorted.begin(), sorted.end(), k);
}

bool IsDescendantOrSelf(const Map& map, KeyframeId k, KeyframeId ancestor) {
  for (; k != kInvalidKeyframe; k = map.keyframe(k).parent) {
    if (k == ancestor) return true;
  }
  return false;
}

// A synthetic scene revealed keyframe by keyframe, as a frontend would build it: each keyframe
// arrives with the landmarks it is the first to observe and all its measurements.
class GrowingScene {
 public:
  GrowingScene(int num_keyframes, uint64_t seed) {
    SyntheticSceneOptions options;
    options.num_keyframes = num_keyframes;
    options.outlier_fraction = 0.05;
    options.seed = seed;
    // At most two children per keyframe: a deep tree, whose partition keyframe is not the root.
    options.tree.max_children = 2;
    std::string error;
    CHECK(GenerateSyntheticScene(options, &scene_, &error)) << error;
    map_.AddCamera(scene_.map.camera(0));
    by_reference_.resize(scene_.map.num_keyframes());
    for (LandmarkId i = 0; i < scene_.map.num_landmarks(); ++i) {
      by_reference_[scene_.map.landmark(i).reference].push_back(i);
    }
    by_keyframe_.resize(scene_.map.num_keyframes());
    for (size_t m = 0; m < scene_.map.num_measurements(); ++m) {
      by_keyframe_[scene_.map.measurements()[m].keyframe].push_back(m);
    }
    new_id_.assign(scene_.map.num_landmarks(), kInvalidLandmark);
  }

  bool done() const { return map_.num_keyframes() == scene_.map.num_keyframes(); }

  // Adds the next keyframe; returns its id.
  KeyframeId Reveal() {
    CHECK(!done());
    const KeyframeId k = static_cast<KeyframeId>(map_.num_keyframes());
    const Keyframe& truth = scene_.map.keyframe(k);
    CHECK_EQ(map_.AddKeyframe(truth.parent, truth.twist_parent_keyframe), k);
    for (LandmarkId i : by_reference_[k]) {
      new_id_[i] = map_.AddLandmark(k, scene_.map.landmark(i).position);
    }
    for (size_t m : by_keyframe_[k]) {
      const Measurement& z = scene_.map.measurements()[m];
      CHECK_NE(new_id_[z.landmark], kInvalidLandmark);
      const size_t index = map_.AddMeasurement(new_id_[z.landmark], k, z.pixel, z.sigma);
      map_.mutable_measurement(index).outlier = scene_.outlier[m];
    }
    return k;
  }

  Map& map() { return map_; }

 private:
  SyntheticScene scene_;
  Map map_;
  std::vector<std::vector<LandmarkId>> by_reference_;
  std::vector<Indices> by_keyframe_;
  std::vector<LandmarkId> new_id_;
};

// The invariants that hold after every event.
void ExpectInvariants(const Map& map, const ScismSchedule& schedule) {
  const size_t n = map.num_measurements();
  std::vector<int> count(n, 0);
  auto add = [&](const Indices& list) {
    for (size_t m : list) {
      ASSERT_LT(m, n);
      ++count[m];
    }
  };
  ASSERT_TRUE(schedule.local_running());
  const AdjustmentRequest& local = schedule.local_request();
  add(local.selection.measurements);
  if (schedule.bulk_running()) add(schedule.bulk_request().selection.measurements);
  add(schedule.LimboMeasurements(map));
  add(schedule.Excluded(map));
  add(schedule.pending_measurements());
  for (size_t m = 0; m < n; ++m) {
    if (!map.measurements()[m].outlier) {
      ASSERT_EQ(count[m], 1) << "measurement " << m;
    }
  }

  // The local problem stays below p: no chain passes through p's link.
  const KeyframeId p = local.partition_keyframe;
  EXPECT_EQ(p, schedule.partition().partition_keyframe);
  // Held: p, and exactly the local keyframes with too few local measurements to be adjusted.
  std::map<KeyframeId, int> per_keyframe;
  for (size_t m : local.selection.measurements) ++per_keyframe[map.measurements()[m].keyframe];
  Ids held = {p};
  for (KeyframeId k : local.keyframes) {
    if (k != p && per_keyframe[k] < schedule.options().min_keyframe_measurements) {
      held.push_back(k);
    }
  }
  EXPECT_EQ(local.selection.constant_keyframes, held);
  // The local scale is held through p's oldest adjusted child, when it has one.
  KeyframeId anchor = kInvalidKeyframe;
  for (KeyframeId k : local.keyframes) {
    if (k != p && map.keyframe(k).parent == p && !Contains(held, k) &&
        map.keyframe(k).twist_parent_keyframe.head<3>().norm() > 0.0) {
      anchor = k;
      break;
    }
  }
  EXPECT_EQ(local.selection.scale_anchor, anchor);
  EXPECT_FALSE(local.selection.all_measurements);
  const std::set<LandmarkId> local_landmarks(local.landmarks.begin(), local.landmarks.end());
  for (size_t m : local.selection.measurements) {
    const Measurement& z = map.measurements()[m];
    EXPECT_TRUE(IsDescendantOrSelf(map, z.keyframe, p)) << m;
    EXPECT_TRUE(IsDescendantOrSelf(map, map.landmark(z.landmark).reference, p)) << m;
    EXPECT_TRUE(local_landmarks.count(z.landmark)) << m;
  }
  for (KeyframeId k : local.keyframes) EXPECT_TRUE(IsDescendantOrSelf(map, k, p));

  // The running bulk and the local problem share nothing they optimise.
  if (schedule.bulk_running()) {
    const AdjustmentRequest& bulk = schedule.bulk_request();
    EXPECT_FALSE(bulk.selection.all_measurements);
    for (KeyframeId k : local.keyframes) {
      if (k != p) {
        EXPECT_FALSE(Contains(bulk.keyframes, k)) << k;
      }
    }
    for (LandmarkId i : bulk.landmarks) EXPECT_FALSE(local_landmarks.count(i)) << i;
    for (size_t m : bulk.selection.measurements) {
      EXPECT_TRUE(Contains(bulk.keyframes, map.measurements()[m].keyframe)) << m;
      EXPECT_TRUE(std::binary_search(bulk.landmarks.begin(), bulk.landmarks.end(),
                                     map.measurements()[m].landmark))
          << m;
    }
    for (KeyframeId k : schedule.limbo_keyframes()) EXPECT_FALSE(Contains(bulk.keyframes, k));
    // Held: exactly the bulk keyframes (the root aside) with too few bulk measurements.
    std::map<KeyframeId, int> bulk_per_keyframe;
    for (size_t m : bulk.selection.measurements) {
      ++bulk_per_keyframe[map.measurements()[m].keyframe];
    }
    Ids bulk_held;
    for (KeyframeId k : bulk.keyframes) {
      if (k != map.root() && bulk_per_keyframe[k] < schedule.options().min_keyframe_measurements) {
        bulk_held.push_back(k);
      }
    }
    EXPECT_EQ(bulk.selection.constant_keyframes, bulk_held);
  }
}

// Whether a measurement touches the local side of `partition`: its keyframe is below p, or its
// landmark is not a bulk landmark (X_L or X_N).
// The schedule's partition (its local side) with its bulk side.
Partition WithBulkSide(const Map& map, Partition partition) {
  AddBulkSide(map, &partition);
  return partition;
}

// `partition` with its bulk side.
bool TouchesLocalSide(const Map& map, const Partition& partition, size_t m) {
  const Measurement& z = map.measurements()[m];
  if (z.keyframe != partition.partition_keyframe &&
      Contains(partition.local_keyframes, z.keyframe)) {
    return true;
  }
  return !std::binary_search(partition.bulk_landmarks.begin(), partition.bulk_landmarks.end(),
                             z.landmark);
}

struct CaseCounts {
  int counts[5] = {0, 0, 0, 0, 0};
  int bulk_starts = 0;
  int partition_moves = 0;          // Case 2 with a new p.
  size_t excluded_returned = 0;     // Excluded measurements that joined a bulk request.
  size_t limbo_keyframes_seen = 0;  // Largest limbo seen in case 2.
};

// Runs a scripted schedule over a growing scene: one keyframe revealed per local adjustment;
// `bulk_finishes(step)` says whether the bulk (if running) finishes before that local does.
// Checks the invariants after every event and what each case does. `adjust` runs the
// requests with rba::Adjust.
// Fills *counts (ASSERT needs a void function).
void RunSchedule(GrowingScene* scene, const ScismOptions& options,
                 const std::function<bool(int)>& bulk_finishes, bool adjust, CaseCounts* counts) {
  CaseCounts& out = *counts;
  Map& map = scene->map();
  ScismSchedule schedule(options);
  BundleAdjusterOptions adjuster;
  adjuster.solver.max_num_iterations = 3;
  auto run = [&](const std::vector<AdjustmentRequest>& requests) {
    if (!adjust) return;
    for (const AdjustmentRequest& request : requests) {
      AdjustmentSummary summary;
      std::string error;
      EXPECT_TRUE(Adjust(adjuster, request.selection, &map, &summary, &error)) << error;
      EXPECT_LE(summary.final_cost, summary.initial_cost + 1e-9);
      EXPECT_EQ(summary.num_residuals, static_cast<int>(request.selection.measurements.size()));
    }
  };

  EXPECT_TRUE(schedule.OnKeyframeAdded(map, scene->Reveal()).empty());  // One keyframe: nothing.
  std::vector<AdjustmentRequest> first = schedule.OnKeyframeAdded(map, scene->Reveal());
  EXPECT_FALSE(first.empty());
  EXPECT_EQ(first.back().kind, AdjustmentRequest::kLocal);
  EXPECT_TRUE(schedule.local_running());
  out.bulk_starts += schedule.bulk_running();
  run(first);
  ExpectInvariants(map, schedule);

  for (int step = 0; !scene->done(); ++step) {
    SCOPED_TRACE("step " + std::to_string(step));
    const KeyframeId newest = scene->Reveal();
    EXPECT_TRUE(schedule.OnKeyframeAdded(map, newest).empty());  // The local is running.
    ExpectInvariants(map, schedule);

    Indices released;  // Limbo (the next bulk's) and excluded when the bulk finished.
    if (schedule.bulk_running() && bulk_finishes(step)) {
      const Indices former_bulk = schedule.bulk_request().selection.measurements;
      schedule.OnBulkFinished(map);
      EXPECT_FALSE(schedule.bulk_running());
      ExpectInvariants(map, schedule);
      // The former bulk problem's measurements join limbo, the next bulk's.
      const Indices limbo = schedule.LimboMeasurements(map);
      for (size_t m : former_bulk) {
        if (map.measurements()[m].outlier) continue;
        EXPECT_TRUE(std::binary_search(limbo.begin(), limbo.end(), m)) << m;
      }
    }
    const std::vector<size_t> old_excluded = schedule.Excluded(map);
    const std::vector<size_t> old_limbo = schedule.LimboMeasurements(map);
    const Partition old = schedule.partition();
    const bool bulk_was_running = schedule.bulk_running();
    const bool bulk_ran_before = schedule.bulk_ever_ran();

    const std::vector<AdjustmentRequest> requests = schedule.OnLocalFinished(map);
    run(requests);
    ExpectInvariants(map, schedule);
    ASSERT_FALSE(requests.empty());
    EXPECT_EQ(requests.back().kind, AdjustmentRequest::kLocal);
    EXPECT_EQ(requests.back().id, schedule.local_request().id);
    const int c = schedule.case_taken();
    ASSERT_GE(c, 1);
    ASSERT_LE(c, 4);
    ++out.counts[c];
    const Partition& now = schedule.partition();
    const KeyframeId p = now.partition_keyframe;
    EXPECT_TRUE(Contains(now.local_keyframes, newest));
    SCOPED_TRACE("case " + std::to_string(c));
    switch (c) {
      case 1: {
        // Keep p; K_L grows by the new keyframe (updated, not rebuilt).
        ASSERT_TRUE(bulk_was_running);
        EXPECT_EQ(requests.size(), 1u);
        EXPECT_EQ(p, old.partition_keyframe);
        Ids expected = old.local_keyframes;
        expected.push_back(newest);
        std::sort(expected.begin(), expected.end());
        EXPECT_EQ(now.local_keyframes, expected);
        EXPECT_LE(now.local_keyframes.size(), static_cast<size_t>(options.max_local_keyframes));
        break;
      }
      case 2: {
        // Move the partition; what lies between the old and new partition waits in limbo.
        ASSERT_TRUE(bulk_was_running);
        EXPECT_EQ(requests.size(), 1u);
        EXPECT_TRUE(schedule.bulk_running());
        if (p != old.partition_keyframe) {
          ++out.partition_moves;
          EXPECT_TRUE(IsDescendantOrSelf(map, p, old.partition_keyframe));
          const Ids& bulk = schedule.bulk_request().keyframes;
          for (KeyframeId k : old.local_keyframes) {
            if (Contains(now.local_keyframes, k) || Contains(bulk, k)) continue;
            EXPECT_TRUE(Contains(schedule.limbo_keyframes(), k)) << k;
          }
          EXPECT_FALSE(schedule.LimboMeasurements(map).empty());
          out.limbo_keyframes_seen =
              std::max(out.limbo_keyframes_seen, schedule.limbo_keyframes().size());
        }
        break;
      }
      case 3:
      case 4: {
        // Rebuild K_L from the newest keyframe, then K_B; (re)start the bulk iff |K_B| > 1.
        EXPECT_FALSE(bulk_was_running);
        EXPECT_EQ(c == 3, bulk_ran_before);
        const Partition fresh = ComputePartition(map, newest, options.partition);
        EXPECT_EQ(p, fresh.partition_keyframe);
        EXPECT_EQ(now.local_keyframes, fresh.local_keyframes);
        EXPECT_EQ(now.bulk_keyframes, fresh.bulk_keyframes);
        EXPECT_EQ(schedule.local_request().selection.measurements, fresh.local_measurements);
        EXPECT_EQ(schedule.Excluded(map), fresh.crossing_measurements);
        const bool starts = fresh.bulk_keyframes.size() > 1;
        EXPECT_EQ(schedule.bulk_running(), starts);
        EXPECT_EQ(requests.size(), starts ? 2u : 1u);
        if (starts) {
          ++out.bulk_starts;
          const AdjustmentRequest& bulk = requests.front();
          EXPECT_EQ(bulk.kind, AdjustmentRequest::kBulk);
          EXPECT_EQ(bulk.selection.measurements, fresh.bulk_measurements);
          EXPECT_EQ(bulk.keyframes, fresh.bulk_keyframes);
          EXPECT_TRUE(schedule.LimboMeasurements(map).empty());
          // Limbo and the excluded measurements rejoin the bulk unless they touch the local
          // side of the new partition.
          const Partition now_whole = WithBulkSide(map, now);
          const Indices& in_bulk = bulk.selection.measurements;
          const Indices& in_local = schedule.local_request().selection.measurements;
          for (const Indices* list : {&old_excluded, &old_limbo}) {
            for (size_t m : *list) {
              if (map.measurements()[m].outlier) continue;
              if (std::binary_search(in_bulk.begin(), in_bulk.end(), m)) {
                out.excluded_returned += (list == &old_excluded);
                continue;
              }
              EXPECT_TRUE(TouchesLocalSide(map, now_whole, m) ||
                          std::binary_search(in_local.begin(), in_local.end(), m))
                  << m;
            }
          }
        } else {
          EXPECT_EQ(schedule.LimboMeasurements(map), fresh.bulk_measurements);
        }
        break;
      }
    }
  }
}

TEST(ScismScheduleTest, OptionsCheck) {
  ScismOptions options;
  std::string error;
  EXPECT_TRUE(options.Check(&error));
  options.max_local_keyframes = 13;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_EQ(error, "max_local_keyframes must be >= partition.min_local_keyframes (14), got 13");
  options.partition.min_local_keyframes = 0;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_EQ(error, "min_local_keyframes must be >= 1, got 0");
  options = ScismOptions();
  options.max_rebuilt_local_keyframes = -1;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_EQ(error, "max_rebuilt_local_keyframes must be >= 0, got -1");
  options = ScismOptions();
  options.min_retained_bulk_observations = 0;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_EQ(error, "min_retained_bulk_observations must be >= 1, got 0");
  options = ScismOptions();
  options.min_keyframe_measurements = -1;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_EQ(error, "min_keyframe_measurements must be >= 0, got -1");
}

// The bulk never finishes and the local map may grow large: after the bulk starts (case 4
// until |K_B| > 1), the local map grows in place (case 1).
TEST(ScismScheduleTest, Case4ThenCase1WhileTheBulkRuns) {
  GrowingScene scene(40, 3);
  ScismOptions options;
  options.max_local_keyframes = 100;
  CaseCounts counts;
  RunSchedule(
      &scene, options, [](int) { return false; }, /*adjust=*/false, &counts);
  EXPECT_EQ(counts.bulk_starts, 1);
  EXPECT_GT(counts.counts[4], 0);
  EXPECT_GT(counts.counts[1], 0);
  EXPECT_EQ(counts.counts[3], 0);
}

// The bulk never finishes and the local map is capped: the partition moves (case 2) and limbo
// fills with what lies between the old and the new partition.
TEST(ScismScheduleTest, Case2MovesThePartitionIntoLimbo) {
  GrowingScene scene(60, 3);
  ScismOptions options;
  options.partition.min_local_keyframes = 8;
  options.max_local_keyframes = 12;
  CaseCounts counts;
  RunSchedule(
      &scene, options, [](int) { return false; }, /*adjust=*/false, &counts);
  EXPECT_EQ(counts.bulk_starts, 1);
  EXPECT_GT(counts.counts[2], 0);
  EXPECT_GT(counts.partition_moves, 0);
  EXPECT_GT(counts.limbo_keyframes_seen, 0u);
  EXPECT_EQ(counts.counts[3], 0);
}

// The bulk finishes before every local adjustment: every local completion rebuilds both and
// restarts both (case 3), and the excluded measurements return to the bulk.
TEST(ScismScheduleTest, Case3RebuildsAndRestartsBoth) {
  GrowingScene scene(40, 3);
  ScismOptions options;
  CaseCounts counts;
  RunSchedule(
      &scene, options, [](int) { return true; }, /*adjust=*/false, &counts);
  EXPECT_GT(counts.counts[3], 0);
  EXPECT_EQ(counts.counts[1] + counts.counts[2], 0);
  EXPECT_GT(counts.excluded_returned, 0u);
}

// A mixed schedule (the bulk takes six local adjustments, and the local map is capped)
// reaches every case, with the invariants checked after every event.
TEST(ScismScheduleTest, MixedScheduleReachesEveryCase) {
  GrowingScene scene(70, 5);
  ScismOptions options;
  options.partition.min_local_keyframes = 8;
  options.max_local_keyframes = 12;
  CaseCounts counts;
  RunSchedule(
      &scene, options, [](int step) { return step % 6 == 5; }, /*adjust=*/false, &counts);
  for (int c = 1; c <= 4; ++c) EXPECT_GT(counts.counts[c], 0) << "case " << c;
  EXPECT_GT(counts.bulk_starts, 1);
}

// A keyframe that branches off the running bulk's map (its parent is a bulk keyframe with a
// bulk child) cannot join K_L in place (case 2), and the moved partition keyframe is kept below
// the running bulk: the new K_L is just that keyframe's subtree.
TEST(ScismScheduleTest, Case2KeepsTheNewPartitionBelowTheRunningBulk) {
  Map map;
  map.AddCamera(Camera::PinholeRadTan(500, 500, 320, 240, 0.0, 0.0));
  ScismOptions options;
  options.partition.min_local_keyframes = 5;
  options.max_local_keyframes = 100;
  ScismSchedule schedule(options);
  // Keyframe k (parent `parent`) with a landmark referred to its parent and seen by both.
  auto add_keyframe = [&](KeyframeId parent) {
    Vector6d twist = Vector6d::Zero();
    twist << 0.2, 0.0, 0.0, 0.0, 0.01, 0.0;
    const KeyframeId k =
        map.AddKeyframe(parent, parent == kInvalidKeyframe ? Vector6d::Zero() : twist);
    if (parent != kInvalidKeyframe) {
      const LandmarkId i = map.AddLandmark(parent, Eigen::Vector3d(0.1 * k, 0.0, 5.0));
      map.AddMeasurement(i, parent, Eigen::Vector2d(320, 240));
      map.AddMeasurement(i, k, Eigen::Vector2d(300, 240));
    }
    return k;
  };
  schedule.OnKeyframeAdded(map, add_keyframe(kInvalidKeyframe));
  schedule.OnKeyframeAdded(map, add_keyframe(0));
  for (KeyframeId k = 2; k < 12; ++k) {
    EXPECT_TRUE(schedule.OnKeyframeAdded(map, add_keyframe(k - 1)).empty());
    schedule.OnLocalFinished(map);
    ExpectInvariants(map, schedule);
  }
  ASSERT_TRUE(schedule.bulk_running());
  EXPECT_EQ(schedule.case_taken(), 1);
  const KeyframeId old_p = schedule.partition().partition_keyframe;
  EXPECT_NE(old_p, map.root());
  ASSERT_TRUE(Contains(schedule.bulk_request().keyframes, 1));

  const KeyframeId branch = add_keyframe(0);  // Keyframe 0 has the bulk child 1.
  schedule.OnKeyframeAdded(map, branch);
  schedule.OnLocalFinished(map);
  ExpectInvariants(map, schedule);
  EXPECT_EQ(schedule.case_taken(), 2);
  EXPECT_EQ(schedule.partition().partition_keyframe, branch);
  EXPECT_EQ(schedule.local_request().keyframes, Ids{branch});
  // The old local map (below old_p) waits in limbo.
  for (KeyframeId k = old_p + 1; k < 12; ++k) {
    EXPECT_TRUE(Contains(schedule.limbo_keyframes(), k)) << k;
  }
  EXPECT_FALSE(schedule.LimboMeasurements(map).empty());

  // When the bulk finishes, case 3 rebuilds from the branch: its subtree is too small and its
  // parent is the root, so K_L is the whole tree and K_B = {root}: the bulk does not restart.
  schedule.OnBulkFinished(map);
  ExpectInvariants(map, schedule);
  EXPECT_EQ(schedule.OnLocalFinished(map).size(), 1u);
  ExpectInvariants(map, schedule);
  EXPECT_EQ(schedule.case_taken(), 3);
  EXPECT_FALSE(schedule.bulk_running());
  EXPECT_EQ(schedule.partition().partition_keyframe, map.root());
  EXPECT_EQ(schedule.limbo_keyframes(), Ids{map.root()});
  EXPECT_TRUE(schedule.Excluded(map).empty());
  // The branch grows until its subtree holds |K_L|min keyframes: the bulk restarts (case 3).
  KeyframeId k = branch;
  for (int i = 0; i < 4 && !schedule.bulk_running(); ++i) {
    k = add_keyframe(k);
    schedule.OnKeyframeAdded(map, k);
    const std::vector<AdjustmentRequest> requests = schedule.OnLocalFinished(map);
    ExpectInvariants(map, schedule);
    EXPECT_EQ(schedule.case_taken(), 3);
    EXPECT_EQ(requests.size(), schedule.bulk_running() ? 2u : 1u);
  }
  EXPECT_TRUE(schedule.bulk_running());
  EXPECT_EQ(schedule.partition().partition_keyframe, branch);
  EXPECT_TRUE(schedule.limbo_keyframes().empty());
}

// |K_L| between 6 and 8: on the small growing scenes the partition moves often.
ScismOptions SmallLocalMap() {
  ScismOptions options;
  options.partition.min_local_keyframes = 6;
  options.max_local_keyframes = 8;
  return options;
}

// The requests are valid problems for rba::Adjust (run in event order, one at a time).
TEST(ScismScheduleTest, RequestsAreValidAdjustments) {
  GrowingScene scene(24, 9);
  ScismOptions options = SmallLocalMap();
  CaseCounts counts;
  RunSchedule(
      &scene, options, [](int step) { return step % 2 == 1; }, /*adjust=*/true, &counts);
  EXPECT_GT(counts.bulk_starts, 0);
}

// The parameters a request optimises: its keyframes and landmarks that are not held (for a
// local request, p aside).
void Optimised(const AdjustmentRequest& request, std::set<KeyframeId>* keyframes,
               std::set<LandmarkId>* landmarks) {
  const Ids& held = request.selection.constant_keyframes;
  for (KeyframeId k : request.keyframes) {
    if (!Contains(held, k) &&
        !(request.kind == AdjustmentRequest::kLocal && k == request.partition_keyframe)) {
      keyframes->insert(k);
    }
  }
  const std::vector<LandmarkId>& fixed = request.selection.constant_landmarks;
  for (LandmarkId i : request.landmarks) {
    if (!std::binary_search(fixed.begin(), fixed.end(), i)) landmarks->insert(i);
  }
}

// The running requests optimise (write) disjoint parameters, and every inlier measurement is
// in a running request (one or both) or else in exactly one of limbo, excluded and pending.
void ExpectApartAndNothingLost(const ScismSchedule& schedule, const Map& map) {
  std::set<KeyframeId> local_keyframes, bulk_keyframes;
  std::set<LandmarkId> local_landmarks, bulk_landmarks;
  Optimised(schedule.local_request(), &local_keyframes, &local_landmarks);
  if (schedule.bulk_running()) {
    Optimised(schedule.bulk_request(), &bulk_keyframes, &bulk_landmarks);
  }
  for (KeyframeId k : local_keyframes) EXPECT_FALSE(bulk_keyframes.count(k)) << k;
  for (LandmarkId i : local_landmarks) EXPECT_FALSE(bulk_landmarks.count(i)) << i;
  std::vector<int> count(map.num_measurements(), 0);
  std::vector<char> requested(map.num_measurements(), 0);
  for (size_t m : schedule.local_request().selection.measurements) requested[m] = 1;
  if (schedule.bulk_running()) {
    for (size_t m : schedule.bulk_request().selection.measurements) requested[m] = 1;
  }
  const Indices limbo = schedule.LimboMeasurements(map);
  const Indices excluded = schedule.Excluded(map);
  for (const Indices* list : {&limbo, &excluded, &schedule.pending_measurements()}) {
    for (size_t m : *list) ++count[m];
  }
  for (size_t m = 0; m < map.num_measurements(); ++m) {
    if (!map.measurements()[m].outlier) {
      EXPECT_EQ(count[m] + requested[m], 1) << m;
    }
  }
}

// Reveals the rest of `scene` keyframe by keyframe, finishing the local adjustment after each
// and the bulk at every third step, and passes `check` every request the schedule returns.
void RevealAll(GrowingScene* scene, ScismSchedule* schedule,
               const std::function<void(const std::vector<AdjustmentRequest>&)>& check) {
  Map& map = scene->map();
  schedule->OnKeyframeAdded(map, scene->Reveal());
  check(schedule->OnKeyframeAdded(map, scene->Reveal()));
  for (int step = 0; !scene->done(); ++step) {
    SCOPED_TRACE("step " + std::to_string(step));
    schedule->OnKeyframeAdded(map, scene->Reveal());
    if (schedule->bulk_running() && step % 3 == 2) schedule->OnBulkFinished(map);
    check(schedule->OnLocalFinished(map));
  }
}

// With both retentions, each crossing measurement that involves a parameter of a problem joins
// that problem, the other side's parameters held; the two problems still optimise disjoint
// parameters, nothing is lost, and every request is a valid adjustment.
TEST(ScismScheduleTest, RetentionKeepsTheProblemsApart) {
  GrowingScene scene(30, 5);
  Map& map = scene.map();
  ScismOptions options = SmallLocalMap();
  options.retain_bulk_measurements = true;
  options.retain_local_measurements = true;
  options.min_retained_bulk_observations = 1;
  ScismSchedule schedule(options);
  BundleAdjusterOptions adjuster;
  adjuster.solver.max_num_iterations = 2;
  int bulk_starts = 0;
  size_t retained_in_bulk = 0;
  auto check = [&](const std::vector<AdjustmentRequest>& requests) {
    for (const AdjustmentRequest& request : requests) {
      AdjustmentSummary summary;
      std::string error;
      ASSERT_TRUE(Adjust(adjuster, request.selection, &map, &summary, &error)) << error;
      EXPECT_EQ(summary.num_residuals, static_cast<int>(request.selection.measurements.size()));
      if (request.kind != AdjustmentRequest::kBulk) continue;
      // A fresh bulk: Z_B plus the crossing measurements that see a bulk keyframe (p aside) or
      // a bulk landmark; the local keyframes below p and the other landmarks held.
      ++bulk_starts;
      const Partition partition = WithBulkSide(map, schedule.partition());
      const KeyframeId p = partition.partition_keyframe;
      Indices expected = partition.bulk_measurements;
      for (size_t m : partition.crossing_measurements) {
        const Measurement& z = map.measurements()[m];
        const bool bulk_landmark = std::binary_search(partition.bulk_landmarks.begin(),
                                                      partition.bulk_landmarks.end(), z.landmark);
        if ((Contains(partition.bulk_keyframes, z.keyframe) && z.keyframe != p) || bulk_landmark) {
          expected.push_back(m);
          ++retained_in_bulk;
          if (!bulk_landmark) {
            EXPECT_TRUE(std::binary_search(request.selection.constant_landmarks.begin(),
                                           request.selection.constant_landmarks.end(), z.landmark));
          }
        }
      }
      std::sort(expected.begin(), expected.end());
      EXPECT_EQ(request.selection.measurements, expected);
      for (KeyframeId k : partition.local_keyframes) {
        if (k != p) {
          EXPECT_TRUE(Contains(request.selection.constant_keyframes, k)) << k;
        }
      }
    }
    ExpectApartAndNothingLost(schedule, map);
  };
  RevealAll(&scene, &schedule, check);
  EXPECT_GT(bulk_starts, 2);
  EXPECT_GT(retained_in_bulk, 0u);
}

// ScismOptions::complete_bulk: a fresh bulk request is a complete adjustment (every inlier
// measurement, no landmark held, the local keyframes free unless barely seen) whose keyframes
// and landmarks, the running bulk's ownership for the local requests built meanwhile, are the
// bulk side: disjoint from the local request's (ScismMapper, not the schedule, writes the whole
// result back); nothing is lost.
TEST(ScismScheduleTest, CompleteBulkAdjustsEverythingAndWritesTheBulkSide) {
  GrowingScene scene(30, 5);
  Map& map = scene.map();
  ScismOptions options = SmallLocalMap();
  options.retain_bulk_measurements = true;
  options.complete_bulk = true;
  ScismSchedule schedule(options);
  BundleAdjusterOptions adjuster;
  adjuster.solver.max_num_iterations = 2;
  int bulk_starts = 0;
  auto check = [&](const std::vector<AdjustmentRequest>& requests) {
    for (const AdjustmentRequest& request : requests) {
      AdjustmentSummary summary;
      std::string error;
      ASSERT_TRUE(Adjust(adjuster, request.selection, &map, &summary, &error)) << error;
      if (request.kind != AdjustmentRequest::kBulk) continue;
      ++bulk_starts;
      const Partition partition = WithBulkSide(map, schedule.partition());
      Indices inliers;
      for (size_t m = 0; m < map.num_measurements(); ++m) {
        if (!map.measurements()[m].outlier) inliers.push_back(m);
      }
      EXPECT_EQ(request.selection.measurements, inliers);
      EXPECT_TRUE(request.selection.constant_landmarks.empty());
      EXPECT_EQ(request.keyframes, partition.bulk_keyframes);
      EXPECT_EQ(request.landmarks, partition.bulk_landmarks);
      // The local keyframes below p are optimised (these all have enough measurements).
      EXPECT_GT(summary.num_keyframes, static_cast<int>(partition.bulk_keyframes.size()));
    }
    ExpectApartAndNothingLost(schedule, map);
  };
  RevealAll(&scene, &schedule, check);
  EXPECT_GT(bulk_starts, 2);
}

}  // namespace
}  // namespace rba
