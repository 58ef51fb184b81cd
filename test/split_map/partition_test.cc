#include "split_map/partition.h"

#include <glog/logging.h>
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <iterator>
#include <numeric>

#include "rba/bundle_adjuster.h"
#include "rba/keyframe_tree.h"
#include "rba/synthetic_scene.h"

namespace rba {
namespace {

using Ids = std::vector<KeyframeId>;
using Indices = std::vector<size_t>;

// A map with the given tree (parents[0] must be kInvalidKeyframe) and no landmarks.
Map TreeMap(const Ids& parents) {
  Map map;
  map.AddCamera(Camera::PinholeRadTan(500, 500, 320, 240, 0.0, 0.0));
  for (size_t k = 0; k < parents.size(); ++k) {
    Vector6d twist = Vector6d::Zero();
    if (k > 0) twist << 0.2, 0.01 * k, 0.0, 0.0, 0.01, 0.0;
    map.AddKeyframe(parents[k], twist);
  }
  return map;
}

Ids Range(KeyframeId first, KeyframeId last) {  // [first, last]
  Ids ids(last - first + 1);
  std::iota(ids.begin(), ids.end(), first);
  return ids;
}

bool IsDescendantOrSelf(const Map& map, KeyframeId k, KeyframeId ancestor) {
  for (; k != kInvalidKeyframe; k = map.keyframe(k).parent) {
    if (k == ancestor) return true;
  }
  return false;
}

// The keyframe sets against their definitions, independently of how they were computed.
void ExpectKeyframeSetsAsDefined(const Map& map, KeyframeId newest, int min_local,
                                 const Partition& partition) {
  const KeyframeId p = partition.partition_keyframe;
  Ids local, bulk;
  for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
    if (IsDescendantOrSelf(map, k, p)) local.push_back(k);
    if (!IsDescendantOrSelf(map, k, p) || k == p) bulk.push_back(k);
  }
  EXPECT_EQ(partition.local_keyframes, local);
  EXPECT_EQ(partition.bulk_keyframes, bulk);
  EXPECT_TRUE(IsDescendantOrSelf(map, newest, p));
  if (p != map.root()) {
    EXPECT_GE(local.size(), static_cast<size_t>(min_local));
  }
  // Minimal: the subtree one step below p on the way to the newest keyframe was too small.
  if (p != newest) {
    KeyframeId below = newest;
    while (map.keyframe(below).parent != p) below = map.keyframe(below).parent;
    size_t size = 0;
    for (KeyframeId k = 0; k < map.num_keyframes(); ++k) size += IsDescendantOrSelf(map, k, below);
    EXPECT_LT(size, static_cast<size_t>(min_local));
  }
}

struct TreeCase {
  KeyframeId newest;
  int min_local;
  KeyframeId partition_keyframe;
  Ids local;
  Ids bulk;
};

void ExpectCase(const Map& map, const TreeCase& c) {
  SCOPED_TRACE("newest " + std::to_string(c.newest) + ", min " + std::to_string(c.min_local));
  PartitionOptions options;
  options.min_local_keyframes = c.min_local;
  const Partition partition = ComputePartition(map, c.newest, options);
  EXPECT_EQ(partition.partition_keyframe, c.partition_keyframe);
  EXPECT_EQ(partition.local_keyframes, c.local);
  EXPECT_EQ(partition.bulk_keyframes, c.bulk);
  ExpectKeyframeSetsAsDefined(map, c.newest, c.min_local, partition);
}

TEST(PartitionTest, OptionsCheck) {
  PartitionOptions options;
  std::string error;
  EXPECT_TRUE(options.Check(&error));
  options.min_local_keyframes = 0;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_EQ(error, "min_local_keyframes must be >= 1, got 0");
}

TEST(PartitionTest, ChainTree) {
  Ids parents = {kInvalidKeyframe};
  for (KeyframeId k = 1; k < 20; ++k) parents.push_back(k - 1);
  const Map map = TreeMap(parents);
  ExpectCase(map, {19, 14, 6, Range(6, 19), Range(0, 6)});
  // A newest keyframe with descendants brings them along: K_L is always a whole subtree.
  ExpectCase(map, {10, 14, 6, Range(6, 19), Range(0, 6)});
  ExpectCase(map, {19, 1, 19, {19}, Range(0, 19)});
  ExpectCase(map, {19, 20, 0, Range(0, 19), {0}});
  ExpectCase(map, {19, 100, 0, Range(0, 19), {0}});
  ExpectCase(map, {0, 14, 0, Range(0, 19), {0}});
}

TEST(PartitionTest, SmallerThanTheMinimumTakesTheWholeTree) {
  const Map map = TreeMap({kInvalidKeyframe, 0, 1, 2, 3});
  ExpectCase(map, {4, 14, 0, Range(0, 4), {0}});
}

TEST(PartitionTest, BroadTree) {
  Ids parents = {kInvalidKeyframe};
  for (KeyframeId k = 1; k <= 20; ++k) parents.push_back(0);
  const Map map = TreeMap(parents);
  ExpectCase(map, {20, 14, 0, Range(0, 20), {0}});
  ExpectCase(map, {20, 2, 0, Range(0, 20), {0}});
  ExpectCase(map, {20, 1, 20, {20}, Range(0, 20)});
}

// A hub with twenty children below a chain: 0 - 1 - 2 (hub), 3..22 children of 2, 23 a child
// of 22. Without a bound K_L from 23 takes the hub's subtree (22 keyframes, more than the 14
// asked for, in one generation); bounded to 10 it stays at {22, 23}.
TEST(PartitionTest, MaximumStopsBelowABroadGeneration) {
  Ids parents = {kInvalidKeyframe, 0, 1};
  for (KeyframeId k = 3; k <= 22; ++k) parents.push_back(2);
  parents.push_back(22);
  const Map map = TreeMap(parents);
  PartitionOptions options;
  options.min_local_keyframes = 14;
  Partition partition = ComputePartition(map, 23, options);
  EXPECT_EQ(partition.partition_keyframe, 2u);
  EXPECT_EQ(partition.local_keyframes.size(), 22u);
  options.max_local_keyframes = 10;
  partition = ComputePartition(map, 23, options);
  EXPECT_EQ(partition.partition_keyframe, 22u);
  EXPECT_EQ(partition.local_keyframes, (Ids{22, 23}));
  // A single keyframe always grows to its parent's subtree, whatever its size.
  partition = ComputePartition(map, 21, options);
  EXPECT_EQ(partition.partition_keyframe, 2u);
  options.max_local_keyframes = -1;
  std::string error;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_EQ(error, "max_local_keyframes must be >= 0, got -1");
}

//   0 - 1 - 2 - 3 - 4 - 5 - 6
//               |-- 7 - 8 - 9
//               `-- 10 - 11
Map BranchingTree() { return TreeMap({kInvalidKeyframe, 0, 1, 2, 3, 4, 5, 3, 7, 8, 3, 10}); }

TEST(PartitionTest, ParentWithSeveralChildrenBringsAllTheirDescendants) {
  const Map map = BranchingTree();
  ExpectCase(map, {11, 5, 3, Range(3, 11), Range(0, 3)});
  ExpectCase(map, {11, 9, 3, Range(3, 11), Range(0, 3)});
  ExpectCase(map, {11, 10, 2, Range(2, 11), Range(0, 2)});
  ExpectCase(map, {11, 2, 10, {10, 11}, Range(0, 10)});
  ExpectCase(map, {11, 3, 3, Range(3, 11), Range(0, 3)});
  ExpectCase(map, {11, 1, 11, {11}, Range(0, 11)});
  ExpectCase(map, {7, 2, 7, {7, 8, 9}, {0, 1, 2, 3, 4, 5, 6, 7, 10, 11}});
  ExpectCase(map, {6, 4, 3, Range(3, 11), Range(0, 3)});
}

// Landmarks and measurements at every edge of the definitions, on the branching tree with
// p = 3, K_L = {3..11}, K_B = {0, 1, 2, 3}.
TEST(PartitionTest, LandmarkAndMeasurementEdgeCases) {
  Map map = BranchingTree();
  const Eigen::Vector3d x(0.0, 0.0, 5.0);
  const Eigen::Vector2d uv(320.0, 240.0);
  auto add = [&](KeyframeId reference, const Ids& observers) {
    const LandmarkId i = map.AddLandmark(reference, x);
    Indices indices;
    for (KeyframeId k : observers) indices.push_back(map.AddMeasurement(i, k, uv));
    return std::make_pair(i, indices);
  };
  const auto a = add(5, {5, 6});     // Local.
  const auto b = add(3, {3, 11});    // Referred to p, seen below it: local.
  const auto c = add(3, {3, 2});     // Referred to p, seen only from the bulk: bulk.
  const auto d = add(1, {1, 2, 9});  // Bulk, seen from the local map once: crossing.
  const auto e = add(4, {4, 1});     // Seen in K_L by its reference alone: unassigned.
  const auto f = add(8, {8});        // A single measurement: unassigned.
  const auto g = add(5, {5, 6, 0});  // Local, seen from the bulk once: crossing.
  const auto h = add(6, {6, 7});     // Its second measurement is an outlier: unassigned.
  map.mutable_measurement(h.second[1]).outlier = true;
  const auto i = add(2, {2, 0});  // Culled.
  map.RemoveLandmarks({i.first});
  const auto j = add(7, {9});     // Seen in K_L by another keyframe only: local (the paper's X_L).
  const auto k = add(2, {});      // Never seen: bulk.
  const auto l = add(0, {0, 3});  // Bulk, seen by p: Z_B.

  PartitionOptions options;
  options.min_local_keyframes = 5;
  const Partition partition = ComputePartition(map, 11, options);
  ASSERT_EQ(partition.partition_keyframe, 3u);
  EXPECT_EQ(partition.local_landmarks,
            (std::vector<LandmarkId>{a.first, b.first, g.first, j.first}));
  EXPECT_EQ(partition.bulk_landmarks,
            (std::vector<LandmarkId>{c.first, d.first, k.first, l.first}));
  EXPECT_EQ(partition.unassigned_landmarks, (std::vector<LandmarkId>{e.first, f.first, h.first}));
  Indices local = {a.second[0], a.second[1], b.second[0], b.second[1],
                   g.second[0], g.second[1], j.second[0]};
  Indices bulk = {c.second[0], c.second[1], d.second[0], d.second[1], l.second[0], l.second[1]};
  Indices crossing = {d.second[2], e.second[0], e.second[1], f.second[0], g.second[2], h.second[0]};
  for (Indices* list : {&local, &bulk, &crossing}) std::sort(list->begin(), list->end());
  EXPECT_EQ(partition.local_measurements, local);
  EXPECT_EQ(partition.bulk_measurements, bulk);
  EXPECT_EQ(partition.crossing_measurements, crossing);

  const ProblemSelection ls = LocalSelection(map, partition);
  EXPECT_FALSE(ls.all_measurements);
  EXPECT_EQ(ls.measurements, local);
  EXPECT_EQ(ls.constant_keyframes, Ids{3});
  EXPECT_TRUE(ls.constant_landmarks.empty());
  const ProblemSelection bs = BulkSelection(map, partition);
  EXPECT_FALSE(bs.all_measurements);
  EXPECT_EQ(bs.measurements, bulk);
  EXPECT_TRUE(bs.constant_keyframes.empty());
  EXPECT_TRUE(bs.constant_landmarks.empty());
}

SyntheticScene Scene(SyntheticTrajectory trajectory, int num_keyframes, double outlier_fraction,
                     int min_observations = 2) {
  SyntheticSceneOptions options;
  options.min_observations = min_observations;
  options.trajectory = trajectory;
  options.num_keyframes = num_keyframes;
  options.outlier_fraction = outlier_fraction;
  options.seed = 7;
  // At most two children per keyframe (as in section 4 of the paper): the default parent rule
  // makes these short scenes stars, whose partition keyframe is the root.
  options.tree.max_children = 2;
  SyntheticScene scene;
  std::string error;
  CHECK(GenerateSyntheticScene(options, &scene, &error)) << error;
  return scene;
}

// Every landmark and measurement set of `partition` against partition.h's definitions,
// evaluated by brute force over the whole map.
void ExpectSetsAsDefined(const Map& map, const Partition& partition) {
  const KeyframeId p = partition.partition_keyframe;
  std::vector<char> in_local(map.num_keyframes(), 0), in_bulk(map.num_keyframes(), 0);
  for (KeyframeId k : partition.local_keyframes) in_local[k] = 1;
  for (KeyframeId k : partition.bulk_keyframes) in_bulk[k] = 1;
  std::vector<LandmarkId> x_l, x_b, x_n;
  std::vector<char> is_l(map.num_landmarks(), 0), is_b(map.num_landmarks(), 0);
  for (LandmarkId i = 0; i < map.num_landmarks(); ++i) {
    const Landmark& landmark = map.landmark(i);
    if (landmark.removed) continue;
    bool seen_locally = false;
    for (const Measurement& z : map.measurements()) {
      seen_locally |=
          z.landmark == i && !z.outlier && in_local[z.keyframe] && z.keyframe != landmark.reference;
    }
    if (in_local[landmark.reference] && seen_locally) {
      x_l.push_back(i);
      is_l[i] = 1;
    } else if (in_bulk[landmark.reference]) {
      x_b.push_back(i);
      is_b[i] = 1;
    } else {
      x_n.push_back(i);
    }
  }
  Indices z_l, z_b, crossing;
  for (size_t m = 0; m < map.num_measurements(); ++m) {
    const Measurement& z = map.measurements()[m];
    if (z.outlier) continue;
    if (is_l[z.landmark] && in_local[z.keyframe]) {
      z_l.push_back(m);
    } else if (is_b[z.landmark] && in_bulk[z.keyframe]) {
      z_b.push_back(m);
    } else {
      crossing.push_back(m);
    }
  }
  EXPECT_EQ(partition.local_landmarks, x_l);
  EXPECT_EQ(partition.bulk_landmarks, x_b);
  EXPECT_EQ(partition.unassigned_landmarks, x_n);
  EXPECT_EQ(partition.local_measurements, z_l);
  EXPECT_EQ(partition.bulk_measurements, z_b);
  EXPECT_EQ(partition.crossing_measurements, crossing);
  EXPECT_TRUE(in_local[p] && in_bulk[p]);
}

// The measurement partition is exact and each problem's chains stay on its side, on synthetic
// scenes with outliers flagged and a few landmarks culled.
TEST(PartitionTest, NoMeasurementIsLost) {
  for (SyntheticTrajectory trajectory :
       {SyntheticTrajectory::kExplore, SyntheticTrajectory::kLoop}) {
    SyntheticScene scene = Scene(trajectory, 60, 0.05);
    Map& map = scene.map;
    for (size_t m = 0; m < map.num_measurements(); ++m) {
      map.mutable_measurement(m).outlier = scene.outlier[m];
    }
    map.RemoveLandmarks({3, 100, static_cast<LandmarkId>(map.num_landmarks() - 1)});
    Indices inliers;
    for (size_t m = 0; m < map.num_measurements(); ++m) {
      if (!map.measurements()[m].outlier) inliers.push_back(m);
    }
    ASSERT_LT(inliers.size(), map.num_measurements());
    for (int min_local : {14, 30}) {
      for (KeyframeId newest : {59, 50, 37, 20, 8, 0}) {
        SCOPED_TRACE(std::string(SyntheticTrajectoryName(trajectory)) + ", min " +
                     std::to_string(min_local) + ", newest " + std::to_string(newest));
        PartitionOptions options;
        options.min_local_keyframes = min_local;
        const Partition partition = ComputePartition(map, newest, options);
        ExpectKeyframeSetsAsDefined(map, newest, min_local, partition);
        ExpectSetsAsDefined(map, partition);
        const KeyframeId p = partition.partition_keyframe;
        EXPECT_EQ(PartitionKeyframe(map, newest, options), p);
        // The local side alone (from the map's indices) is the same but for X_B and Z_B, which
        // AddBulkSide completes; with bounds it stops at the map as it was then.
        Partition local_side = ComputeLocalSide(map, newest, options);
        EXPECT_TRUE(local_side.bulk_landmarks.empty());
        EXPECT_TRUE(local_side.bulk_measurements.empty());
        EXPECT_EQ(local_side.local_measurements, partition.local_measurements);
        EXPECT_EQ(local_side.crossing_measurements, partition.crossing_measurements);
        EXPECT_EQ(local_side.local_keyframes, partition.local_keyframes);
        EXPECT_EQ(local_side.bulk_keyframes, partition.bulk_keyframes);
        EXPECT_EQ(local_side.local_landmarks, partition.local_landmarks);
        EXPECT_EQ(local_side.unassigned_landmarks, partition.unassigned_landmarks);
        const size_t some_landmarks = map.num_landmarks() / 2;
        const size_t some_measurements = map.num_measurements() / 3;
        AddBulkSide(map, &local_side, some_landmarks, some_measurements);
        for (LandmarkId i : local_side.bulk_landmarks) EXPECT_LT(i, some_landmarks);
        for (size_t m : local_side.bulk_measurements) EXPECT_LT(m, some_measurements);
        EXPECT_TRUE(std::includes(partition.bulk_landmarks.begin(), partition.bulk_landmarks.end(),
                                  local_side.bulk_landmarks.begin(),
                                  local_side.bulk_landmarks.end()));
        AddBulkSide(map, &local_side);
        EXPECT_EQ(local_side.bulk_landmarks, partition.bulk_landmarks);
        EXPECT_EQ(local_side.bulk_measurements, partition.bulk_measurements);

        Indices all;
        for (const Indices* list : {&partition.local_measurements, &partition.bulk_measurements,
                                    &partition.crossing_measurements}) {
          EXPECT_TRUE(std::is_sorted(list->begin(), list->end()));
          all.insert(all.end(), list->begin(), list->end());
        }
        std::sort(all.begin(), all.end());
        EXPECT_EQ(all, inliers);  // Disjoint (no duplicate) and complete.

        std::vector<LandmarkId> landmarks;
        for (const auto* list : {&partition.local_landmarks, &partition.bulk_landmarks,
                                 &partition.unassigned_landmarks}) {
          landmarks.insert(landmarks.end(), list->begin(), list->end());
        }
        std::sort(landmarks.begin(), landmarks.end());
        EXPECT_EQ(landmarks.size(), map.num_landmarks() - 3);
        EXPECT_EQ(std::adjacent_find(landmarks.begin(), landmarks.end()), landmarks.end());

        std::vector<char> in_local(map.num_keyframes(), 0);
        for (KeyframeId k : partition.local_keyframes) in_local[k] = 1;
        for (size_t m : partition.local_measurements) {
          const Measurement& z = map.measurements()[m];
          ASSERT_TRUE(in_local[z.keyframe]);
          for (const ChainLink& link : Chain(map, z.keyframe, map.landmark(z.landmark).reference)) {
            ASSERT_TRUE(in_local[link.keyframe]) << m;
            ASSERT_NE(link.keyframe, p) << m;
          }
        }
        for (size_t m : partition.bulk_measurements) {
          const Measurement& z = map.measurements()[m];
          for (const ChainLink& link : Chain(map, z.keyframe, map.landmark(z.landmark).reference)) {
            ASSERT_TRUE(!in_local[link.keyframe] || link.keyframe == p) << m;
          }
        }
        EXPECT_EQ(LocalSelection(map, partition).measurements, partition.local_measurements);
        EXPECT_EQ(BulkSelection(map, partition).measurements, partition.bulk_measurements);
        if (newest >= 37) {  // A real split: both sides and a crossing between them.
          EXPECT_NE(p, map.root());
          EXPECT_FALSE(partition.local_measurements.empty());
          EXPECT_FALSE(partition.bulk_measurements.empty());
          EXPECT_FALSE(partition.crossing_measurements.empty());
        }
      }
    }
  }
}

BundleAdjusterOptions TightOptions() {
  BundleAdjusterOptions options;
  options.solver.max_num_iterations = 500;
  // The relative cost change is no measure of convergence here: at 1e-12 a solve stopped with
  // landmarks still moving by ~1e-6 m. Below machine precision it never triggers, so the solves
  // end on the step (parameter) or gradient tolerance.
  options.solver.function_tolerance = 1e-16;
  options.solver.gradient_tolerance = 1e-12;
  options.solver.parameter_tolerance = 1e-14;
  // Plain least squares: Gauss-Newton converges quadratically near the optimum, which a Huber
  // kink would slow down; conditional independence does not depend on the loss.
  options.loss = LossType::kNone;
  return options;
}

// Accurate for small angles too (through a quaternion; acos of the trace is not).
double RotationAngle(const Eigen::Matrix3d& R) { return Eigen::AngleAxisd(R).angle(); }

// Conditional independence given the partition keyframe: with the crossing measurements left
// out, one joint solve of Z_L u Z_B equals the local and bulk solves apart.
//
// Gauge. The root is fixed and, since the scale anchor (the root's lowest-id child) lies in the
// bulk, Adjust fixes the bulk scale in the joint and the bulk solves alike. The local problem
// has p as its implicit origin (p observes local landmarks, asserted below, so rotation and
// translation are fixed), but its scale is free: multiplying rho of every twist in K_L \ {p}
// and every X_L position by s leaves every Z_L residual unchanged. The joint problem has the
// same freedom, because no Z_B residual involves a local twist or an X_L landmark. So the two
// solves agree only up to that local scale, along which each Levenberg-Marquardt run drifts its
// own way (the damping differs). We compare the invariant quantities: the separate solution's
// local part is rescaled so that its sum of |rho|^2 over K_L \ {p} matches the joint one; the
// rotations, the bulk part and the costs are compared as they are.
//
// Precision: keyframes agree to ~1e-8 m and ~1e-9 rad; the worst landmarks to ~2e-7 m, where
// the cost is flat to double precision along their depth (both solves end at the limit of the
// arithmetic, and the last digits depend on the linear algebra's rounding). Landmarks seen only
// twice are the flattest, hence min_observations = 3 for this scene.
TEST(PartitionTest, SplitSolvesEqualTheJointSolve) {
  const SyntheticScene scene = Scene(SyntheticTrajectory::kLoop, 40, 0.0, 3);
  Map perturbed = scene.map;
  PerturbMap(0.003, 0.01, 0.03, 11, &perturbed);
  PartitionOptions options;
  const KeyframeId newest = static_cast<KeyframeId>(perturbed.num_keyframes() - 1);
  const Partition partition = ComputePartition(perturbed, newest, options);
  const KeyframeId p = partition.partition_keyframe;
  ASSERT_NE(p, perturbed.root());
  ASSERT_NE(p, ScaleAnchor(perturbed));
  ASSERT_FALSE(partition.crossing_measurements.empty());
  bool p_in_local_problem = false;
  for (size_t m : partition.local_measurements) {
    const Measurement& z = perturbed.measurements()[m];
    p_in_local_problem |= z.keyframe == p || perturbed.landmark(z.landmark).reference == p;
  }
  ASSERT_TRUE(p_in_local_problem);
  LOG(INFO) << "p " << p << ", |K_L| " << partition.local_keyframes.size() << ", |K_B| "
            << partition.bulk_keyframes.size() << ", |Z_L| " << partition.local_measurements.size()
            << ", |Z_B| " << partition.bulk_measurements.size() << ", crossing "
            << partition.crossing_measurements.size();

  ProblemSelection joint_selection;
  joint_selection.all_measurements = false;
  std::merge(partition.local_measurements.begin(), partition.local_measurements.end(),
             partition.bulk_measurements.begin(), partition.bulk_measurements.end(),
             std::back_inserter(joint_selection.measurements));
  const BundleAdjusterOptions tight = TightOptions();
  std::string error;
  Map joint = perturbed, local = perturbed, bulk = perturbed;
  AdjustmentSummary js, ls, bs;
  ASSERT_TRUE(Adjust(tight, joint_selection, &joint, &js, &error)) << error;
  ASSERT_TRUE(Adjust(tight, LocalSelection(local, partition), &local, &ls, &error)) << error;
  ASSERT_TRUE(Adjust(tight, BulkSelection(bulk, partition), &bulk, &bs, &error)) << error;
  LOG(INFO) << "joint: " << js.BriefReport();
  LOG(INFO) << "local: " << ls.BriefReport();
  LOG(INFO) << "bulk: " << bs.BriefReport();
  for (const AdjustmentSummary* s : {&js, &ls, &bs}) {
    EXPECT_TRUE(s->converged) << s->termination;
    EXPECT_LT(s->final_cost, 0.1 * s->initial_cost);
  }
  EXPECT_NEAR(js.initial_cost, ls.initial_cost + bs.initial_cost, 1e-9 * js.initial_cost);
  EXPECT_NEAR(js.final_cost, ls.final_cost + bs.final_cost, 1e-6 * js.final_cost);

  // Combined: local twists (K_L \ {p}) and X_L from the local solve, the rest from the bulk's.
  Map combined = bulk;
  std::vector<KeyframeId> local_only;
  for (KeyframeId k : partition.local_keyframes) {
    if (k != p) local_only.push_back(k);
  }
  double joint_scale = 0.0, combined_scale = 0.0;
  for (KeyframeId k : local_only) {
    joint_scale += joint.keyframe(k).twist_parent_keyframe.head<3>().squaredNorm();
    combined_scale += local.keyframe(k).twist_parent_keyframe.head<3>().squaredNorm();
  }
  const double s = std::sqrt(joint_scale / combined_scale);
  LOG(INFO) << "local scale of the joint solve / separate solve: 1 + " << s - 1.0;
  for (KeyframeId k : local_only) {
    combined.mutable_twist(k) = local.keyframe(k).twist_parent_keyframe;
    combined.mutable_twist(k).head<3>() *= s;
  }
  for (LandmarkId i : partition.local_landmarks)
    combined.mutable_position(i) = s * local.landmark(i).position;

  // Largest differences, [0] over the local part (K_L \ {p}, X_L), [1] over the rest.
  std::vector<char> local_part(joint.num_keyframes(), 0), local_point(joint.num_landmarks(), 0);
  for (KeyframeId k : local_only) local_part[k] = 1;
  for (LandmarkId i : partition.local_landmarks) local_point[i] = 1;
  double max_translation[2] = {0.0, 0.0}, max_rotation[2] = {0.0, 0.0};
  double max_position[2] = {0.0, 0.0};
  for (KeyframeId k = 1; k < joint.num_keyframes(); ++k) {
    const Rigid3d a = joint.T_parent_keyframe(k), b = combined.T_parent_keyframe(k);
    const double dt = (a.t - b.t).norm(), dr = RotationAngle(a.R.transpose() * b.R);
    EXPECT_LT(dt, 1e-6) << "keyframe " << k;
    EXPECT_LT(dr, 1e-6) << "keyframe " << k;
    const int side = local_part[k] ? 0 : 1;
    max_translation[side] = std::max(max_translation[side], dt);
    max_rotation[side] = std::max(max_rotation[side], dr);
  }
  for (LandmarkId i = 0; i < joint.num_landmarks(); ++i) {
    const double dx = (joint.landmark(i).position - combined.landmark(i).position).norm();
    EXPECT_LT(dx, 1e-6) << "landmark " << i << " at " << joint.landmark(i).position.norm() << " m";
    const int side = local_point[i] ? 0 : 1;
    max_position[side] = std::max(max_position[side], dx);
  }
  for (int side : {0, 1}) {
    LOG(INFO) << (side == 0 ? "local" : "bulk") << " part, joint vs split: max translation "
              << max_translation[side] << " m, rotation " << max_rotation[side] << " rad, landmark "
              << max_position[side] << " m";
  }

  // The equality is no accident of the tolerances: the crossing measurements, left in, move the
  // solution far more than the split does.
  Map full = perturbed;
  AdjustmentSummary fs;
  ASSERT_TRUE(Adjust(tight, ProblemSelection(), &full, &fs, &error)) << error;
  double max_full_position = 0.0;
  for (LandmarkId i : partition.bulk_landmarks) {
    max_full_position = std::max(max_full_position,
                                 (full.landmark(i).position - joint.landmark(i).position).norm());
  }
  LOG(INFO) << "with the crossing measurements: bulk landmarks move up to " << max_full_position
            << " m";
  EXPECT_GT(max_full_position, 1e-4);
}

}  // namespace
}  // namespace rba
