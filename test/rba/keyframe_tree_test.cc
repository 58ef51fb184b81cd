#include "rba/keyframe_tree.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "rba/map.h"

namespace rba {
namespace {

Vector6d RandomTwist(std::mt19937* rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Vector6d xi;
  xi << u(*rng), u(*rng), u(*rng), u(*rng), u(*rng), u(*rng);
  return xi;
}

// Keyframe tree used below (parent <- child): 0 <- 1 <- 3 <- 4 and 0 <- 2 <- 5.
Map SmallTree() {
  std::mt19937 rng(3);
  Map map;
  map.AddCamera(Camera::PinholeRadTan(500, 500, 320, 240));
  map.AddKeyframe(kInvalidKeyframe, Vector6d::Zero());
  map.AddKeyframe(0, RandomTwist(&rng));
  map.AddKeyframe(0, RandomTwist(&rng));
  map.AddKeyframe(1, RandomTwist(&rng));
  map.AddKeyframe(3, RandomTwist(&rng));
  map.AddKeyframe(2, RandomTwist(&rng));
  for (KeyframeId k = 0; k < 6; ++k) map.AddLandmark(k, Eigen::Vector3d(0.1 * k, -0.2, 3.0));
  return map;
}

TEST(KeyframeTreeTest, ChainClimbsToTheLocalRootThenDescends) {
  const Map map = SmallTree();
  EXPECT_EQ(map.LowestCommonAncestor(4, 5), 0u);
  EXPECT_EQ(map.LowestCommonAncestor(4, 1), 1u);
  EXPECT_EQ(map.LowestCommonAncestor(3, 3), 3u);
  const std::vector<ChainLink> chain = Chain(map, /*observer=*/4, /*reference=*/5);
  ASSERT_EQ(chain.size(), 5u);
  const KeyframeId expected_ids[] = {4, 3, 1, 2, 5};
  const bool expected_inverse[] = {true, true, true, false, false};
  for (int m = 0; m < 5; ++m) {
    EXPECT_EQ(chain[m].keyframe, expected_ids[m]) << m;
    EXPECT_EQ(chain[m].inverse, expected_inverse[m]) << m;
  }
  // Observer is an ancestor of the reference: only forward links; the root is the observer.
  const auto down = Chain(map, 1, 4);
  ASSERT_EQ(down.size(), 2u);
  EXPECT_FALSE(down[0].inverse);
  EXPECT_EQ(down[0].keyframe, 3u);
  EXPECT_EQ(down[1].keyframe, 4u);
  EXPECT_TRUE(Chain(map, 2, 2).empty());
}

TEST(KeyframeTreeTest, ChainComposesToTheRelativePose) {
  const Map map = SmallTree();
  const Eigen::Vector3d p(0.3, -0.1, 2.0);
  for (KeyframeId a = 0; a < 6; ++a) {
    for (KeyframeId b = 0; b < 6; ++b) {
      Rigid3d T = Rigid3d::Identity();
      for (const ChainLink& link : Chain(map, a, b)) {
        const Rigid3d L = map.T_parent_keyframe(link.keyframe);
        T = T * (link.inverse ? L.Inverse() : L);
      }
      const Eigen::Vector3d via_roots =
          map.T_root_keyframe(a).Inverse() * (map.T_root_keyframe(b) * p);
      EXPECT_LT((T * p - via_roots).norm(), 1e-12) << a << " " << b;
      EXPECT_LT((map.T_a_b(a, b) * p - via_roots).norm(), 1e-12) << a << " " << b;
    }
  }
}

TEST(KeyframeTreeTest, GlobalToRelativeAndBackReproducesPosesTo1e9) {
  std::mt19937 rng(11);
  Map map;
  map.AddCamera(Camera::PinholeRadTan(500, 500, 320, 240));
  map.AddKeyframe(kInvalidKeyframe, Vector6d::Zero());
  for (KeyframeId k = 1; k < 40; ++k) {
    map.AddKeyframe(static_cast<KeyframeId>(rng() % k), RandomTwist(&rng));
  }
  std::uniform_real_distribution<double> u(-5.0, 5.0);
  for (int i = 0; i < 200; ++i) {
    map.AddLandmark(static_cast<KeyframeId>(rng() % 40), Eigen::Vector3d(u(rng), u(rng), u(rng)));
  }
  const Map global = ToGlobalFrame(map);
  for (KeyframeId k = 1; k < 40; ++k) EXPECT_EQ(global.keyframe(k).parent, 0u);
  std::string error;
  const Map back = Reexpress(global, Parents(map), References(map), &error);
  ASSERT_TRUE(error.empty()) << error;
  for (KeyframeId k = 0; k < 40; ++k) {
    const Rigid3d a = map.T_root_keyframe(k);
    const Rigid3d g = global.T_root_keyframe(k);
    const Rigid3d b = back.T_root_keyframe(k);
    EXPECT_LT((a.R - g.R).norm() + (a.t - g.t).norm(), 1e-9) << k;
    EXPECT_LT((a.R - b.R).norm() + (a.t - b.t).norm(), 1e-9) << k;
    EXPECT_LT(
        (map.keyframe(k).twist_parent_keyframe - back.keyframe(k).twist_parent_keyframe).norm(),
        1e-9)
        << k;
  }
  for (LandmarkId i = 0; i < 200; ++i) {
    EXPECT_LT((map.landmark(i).position - back.landmark(i).position).norm(), 1e-9) << i;
    EXPECT_LT((map.PositionInRoot(i) - global.landmark(i).position).norm(), 1e-9) << i;
  }
}

TEST(KeyframeTreeTest, ReexpressRejectsABadTree) {
  const Map map = SmallTree();
  std::string error;
  std::vector<KeyframeId> parents = Parents(map);
  parents[3] = 4;  // A child before its parent.
  const Map out = Reexpress(map, parents, References(map), &error);
  EXPECT_EQ(out.num_keyframes(), 0u);
  EXPECT_EQ(error, "keyframe 3: parent 4 does not come before it");
}

TEST(KeyframeTreeTest, ParentRulePrefersAnExistingParentAboveTheThreshold) {
  ParentRuleOptions options;
  options.min_shared_landmarks = 20;
  // Keyframe 2 shares the most, but keyframe 1 already has a child and shares more than 20.
  EXPECT_EQ(ChooseParent({5, 30, 60}, {0, 1, 0}, options), 1u);
  // Below the threshold the keyframe sharing the most wins, parent or not.
  EXPECT_EQ(ChooseParent({5, 20, 60}, {0, 1, 0}, options), 2u);
  // Among parents, the one sharing the most.
  EXPECT_EQ(ChooseParent({40, 30, 60}, {2, 1, 0}, options), 0u);
  // A child limit excludes full keyframes.
  options.max_children = 2;
  EXPECT_EQ(ChooseParent({40, 30, 60}, {2, 1, 0}, options), 1u);
  EXPECT_EQ(ChooseParent({}, {}, options), kInvalidKeyframe);
}

TEST(KeyframeTreeTest, CovisibilityTreeMakesBroadShallowTrees) {
  // Ten keyframes that all see the same 50 landmarks: after 1 hangs off 0, keyframe 0 has a
  // child and shares 50 > threshold with everyone, so every keyframe becomes its child.
  Map map;
  map.AddCamera(Camera::PinholeRadTan(500, 500, 320, 240));
  map.AddKeyframe(kInvalidKeyframe, Vector6d::Zero());
  for (int k = 1; k < 10; ++k) map.AddKeyframe(0, Vector6d::Zero());
  for (int i = 0; i < 50; ++i) {
    const LandmarkId id = map.AddLandmark(0, Eigen::Vector3d(0, 0, 1));
    for (KeyframeId k = 0; k < 10; ++k) map.AddMeasurement(id, k, Eigen::Vector2d(1, 1));
  }
  const auto parents = CovisibilityTreeParents(map, ParentRuleOptions());
  for (KeyframeId k = 1; k < 10; ++k) EXPECT_EQ(parents[k], 0u) << k;
  // With at most two children per keyframe, the tree deepens.
  ParentRuleOptions narrow;
  narrow.max_children = 2;
  const auto deep = CovisibilityTreeParents(map, narrow);
  std::vector<int> children(10, 0);
  for (KeyframeId k = 1; k < 10; ++k) ++children[deep[k]];
  for (int c : children) EXPECT_LE(c, 2);
}

TEST(KeyframeTreeTest, FirstObserversReferLandmarksToTheirEarliestKeyframe) {
  Map map = SmallTree();
  map.AddMeasurement(2, 4, Eigen::Vector2d(1, 1));
  map.AddMeasurement(2, 3, Eigen::Vector2d(1, 1));
  const auto first = FirstObservers(map);
  EXPECT_EQ(first[2], 3u);
  EXPECT_EQ(first[0], 0u);  // Unmeasured: keeps its reference.
}

}  // namespace
}  // namespace rba

namespace rba {
namespace {

TEST(MapTest, RemovedLandmarksLoseTheirMeasurementsAndSurviveReexpression) {
  Map map = SmallTree();
  const size_t a = map.AddMeasurement(1, 4, Eigen::Vector2d(1, 1));
  const size_t b = map.AddMeasurement(2, 4, Eigen::Vector2d(2, 2));
  map.RemoveLandmarks({1});
  EXPECT_TRUE(map.landmark(1).removed);
  EXPECT_FALSE(map.landmark(2).removed);
  EXPECT_TRUE(map.measurements()[a].outlier);
  EXPECT_FALSE(map.measurements()[b].outlier);
  const Map global = ToGlobalFrame(map);
  EXPECT_TRUE(global.landmark(1).removed);
  EXPECT_TRUE(global.measurements()[a].outlier);
  // A measurement of a culled landmark is an outlier from the start.
  const size_t c = map.AddMeasurement(1, 3, Eigen::Vector2d(3, 3));
  EXPECT_TRUE(map.measurements()[c].outlier);
}

// The per-keyframe and per-landmark indices list every measurement of each, in the order added,
// and a re-expressed map has the same.
TEST(MapTest, IndexesMeasurementsAndLandmarks) {
  Map map = SmallTree();
  const size_t before = map.num_measurements();
  const size_t a = map.AddMeasurement(1, 4, Eigen::Vector2d(1, 1));
  const size_t b = map.AddMeasurement(2, 4, Eigen::Vector2d(2, 2));
  const size_t c = map.AddMeasurement(1, 3, Eigen::Vector2d(3, 3));
  const Map global = ToGlobalFrame(map);
  for (const Map* m : {static_cast<const Map*>(&map), &global}) {
    size_t listed = 0;
    for (KeyframeId k = 0; k < m->num_keyframes(); ++k) {
      for (size_t i : m->keyframe_measurements(k)) EXPECT_EQ(m->measurements()[i].keyframe, k);
      listed += m->keyframe_measurements(k).size();
    }
    EXPECT_EQ(listed, m->num_measurements());
    listed = 0;
    for (LandmarkId l = 0; l < m->num_landmarks(); ++l) {
      const std::vector<size_t>& list = m->landmark_measurements(l);
      for (size_t i : list) EXPECT_EQ(m->measurements()[i].landmark, l);
      EXPECT_TRUE(std::is_sorted(list.begin(), list.end()));
      listed += list.size();
    }
    EXPECT_EQ(listed, m->num_measurements());
    // Every landmark listed once, under its reference (the root, in the global frame).
    listed = 0;
    for (KeyframeId k = 0; k < m->num_keyframes(); ++k) {
      const std::vector<LandmarkId>& list = m->keyframe_landmarks(k);
      for (LandmarkId l : list) EXPECT_EQ(m->landmark(l).reference, k);
      EXPECT_TRUE(std::is_sorted(list.begin(), list.end()));
      listed += list.size();
    }
    EXPECT_EQ(listed, m->num_landmarks());
    const std::vector<size_t>& of_4 = m->keyframe_measurements(4);
    ASSERT_GE(of_4.size(), 2u);
    EXPECT_EQ(of_4[of_4.size() - 2], a);
    EXPECT_EQ(of_4.back(), b);
    EXPECT_EQ(m->landmark_measurements(1).back(), c);
  }
  EXPECT_GE(a, before);
}

}  // namespace
}  // namespace rba
