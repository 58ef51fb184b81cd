// The SCISM partition of a relative-frame map (Holmes and Murray, sections 6.2 and 6.3): a
// local map K_L of the newest keyframes, headed by the partition keyframe, and the bulk map K_B,
// the rest of the tree with the partition keyframe kept in. With the measurements that cross the
// partition left out, the local and bulk adjustments are conditionally independent given the
// partition keyframe: solved apart, they give the same result as solved together.
//
// Definitions (k ranges over keyframes, X_i is landmark i referred to keyframe j, z_ik its
// measurement in k; only inlier measurements, Measurement::outlier == false, count anywhere):
//
//  - K_L starts as the newest keyframe n and its descendants (normally none); then, while
//    |K_L| < min_local_keyframes and the head is not the root, the head's parent and that
//    parent's other children and all their descendants are prepended (unless, with
//    max_local_keyframes, that would take |K_L| past it once it holds two keyframes). The head is
//    the partition keyframe p. K_L is therefore exactly the subtree rooted at p.
//  - K_B = every keyframe not in K_L, plus p: the tree with p's descendants cut off. It contains
//    the root and is closed under parents, K_L and K_B share only p, and together they hold every
//    keyframe. If p is the root, K_B = {root}.
//  - X_L = {X_i referred to j in K_L : some z_ik with k in K_L, k != j}. (As in the paper, one
//    such measurement suffices; the reference need not observe the landmark itself.)
//  - X_B = {X_i referred to j in K_B} \ X_L. A landmark referred to p belongs to X_L if a
//    keyframe of K_L other than p observes it, and to X_B otherwise.
//  - X_N ("unassigned") = the landmarks referred to K_L \ {p} that are not in X_L: observed, in
//    K_L, by their reference alone or not at all. They are in neither problem (a landmark seen
//    once in the local map would be unconstrained in depth there).
//  - Landmarks flagged removed are in none of X_L, X_B, X_N; every other landmark is in exactly
//    one of them.
//  - Z_L = {z_ik : X_i in X_L, k in K_L}; Z_B = {z_ik : X_i in X_B, k in K_B}.
//  - Crossing = every other inlier measurement: X_L seen from K_B \ {p}, X_B seen from
//    K_L \ {p}, and every measurement of an X_N landmark. They are left out of both problems,
//    temporarily in SCISM (they rejoin the bulk once the partition moves on).
//
// So every inlier measurement index is in exactly one of Z_L, Z_B and crossing, and an outlier
// in none. The chain (rba::Chain) of a Z_L measurement stays below p: both ends are in p's
// subtree, so their lowest common ancestor is p or below it and p's own link (T_parent_p) never
// enters; the chain of a Z_B measurement stays inside K_B, which is a tree, and so touches no
// keyframe of K_L other than p.
#ifndef SPLIT_MAP_PARTITION_H_
#define SPLIT_MAP_PARTITION_H_

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "rba/bundle_adjuster.h"
#include "rba/map.h"

namespace rba {

struct PartitionOptions {
  // |K_L|min: the local map grows until it holds at least this many keyframes (or the whole
  // tree). The paper uses 14. Must be >= 1.
  int min_local_keyframes = 14;
  // 0: no bound. Otherwise, once K_L holds two keyframes, it does not grow by a parent whose
  // subtree would take it past this many, even below min_local_keyframes: in a broad tree one
  // more generation can add hundreds of keyframes. (SCISM sets it to its |K_L|max.)
  int max_local_keyframes = 0;

  // False, with the field and value at fault in *error (if not null), if an option is invalid.
  bool Check(std::string* error) const;
};

// All lists sorted ascending.
struct Partition {
  KeyframeId partition_keyframe = kInvalidKeyframe;  // p = head(K_L): the local root; also in K_B.
  std::vector<KeyframeId> local_keyframes;           // K_L, p included.
  std::vector<KeyframeId> bulk_keyframes;            // K_B, p included.
  std::vector<LandmarkId> local_landmarks;           // X_L.
  std::vector<LandmarkId> bulk_landmarks;            // X_B.
  std::vector<LandmarkId> unassigned_landmarks;      // X_N: in neither problem.
  std::vector<size_t> local_measurements;            // Z_L (indices into map.measurements()).
  std::vector<size_t> bulk_measurements;             // Z_B.
  std::vector<size_t> crossing_measurements;         // Inliers in neither Z_L nor Z_B.
};

// The partition of `map` for the newest keyframe `newest` (any keyframe of the map; the
// definitions above do not need it to be a leaf). CHECK-fails on invalid options or an id out
// of range: both are programmer errors. ComputeLocalSide, then AddBulkSide:
// O(keyframes + landmarks + measurements).
Partition ComputePartition(const Map& map, KeyframeId newest, const PartitionOptions& options);

// p alone: the head of K_L as grown by the rule above. O(the subtrees it visits).
KeyframeId PartitionKeyframe(const Map& map, KeyframeId newest, const PartitionOptions& options);

// The partition without its bulk side: every field but bulk_landmarks (X_B) and
// bulk_measurements (Z_B), which stay empty. Found from the map's indices (the landmarks referred
// to each keyframe of K_L and their measurements, the measurements of K_L's keyframes), so its
// cost is what the local map holds and what its landmarks are seen by, plus O(keyframes) for
// K_B's list, never O(measurements): the per-keyframe path of SCISM needs no more.
Partition ComputeLocalSide(const Map& map, KeyframeId newest, const PartitionOptions& options);

// Fills X_B and Z_B of a partition from ComputeLocalSide for the same map: the landmarks of the
// map's first `num_landmarks` (all: SIZE_MAX) referred to K_B and not in X_L, and their inlier
// measurements from K_B among the first `num_measurements`. O(landmarks + measurements).
void AddBulkSide(const Map& map, Partition* partition, size_t num_landmarks = SIZE_MAX,
                 size_t num_measurements = SIZE_MAX);

// The local problem for rba::Adjust: Z_L only. p is listed constant: its twist enters no Z_L
// residual anyway, and with optimize_intrinsics this keeps p's camera (which joins the problem
// when p observes a landmark) owned by the bulk problem. The local problem's gauge: p is its
// implicit origin, which fixes rotation and translation whenever p observes or refers a local
// landmark; but its scale is free unless p is the root (then the local problem holds the scale
// anchor, the lowest-id child of the root, and Adjust fixes the scale through it). A free scale
// is harmless to Ceres' Levenberg-Marquardt, and a whole-map solve restricted to Z_L u Z_B has
// exactly the same freedom, since no Z_B residual involves a local twist or an X_L landmark.
ProblemSelection LocalSelection(const Map& map, const Partition& partition);

// The bulk problem for rba::Adjust: Z_B only, nothing held constant; the root is fixed and,
// with fix_scale, the scale anchor keeps |rho| as in any Adjust. Its measurement list may be
// empty (K_B = {p}, early in a run): the paper does not run the bulk adjustment when |K_B| <= 1.
ProblemSelection BulkSelection(const Map& map, const Partition& partition);

}  // namespace rba

#endif  // SPLIT_MAP_PARTITION_H_
