// The keyframe tree: the parent rule of the paper (section 2.1), the chain of parent-child
// transforms between two keyframes, and trees built from covisibility for maps without one.
#ifndef RBA_KEYFRAME_TREE_H_
#define RBA_KEYFRAME_TREE_H_

#include <vector>

#include "rba/map.h"

namespace rba {

// One parent-child transform in a chain. inverse == false: T_parent_child = exp(twist of
// `keyframe`), which maps child into parent coordinates; inverse == true: its inverse.
struct ChainLink {
  KeyframeId keyframe = kInvalidKeyframe;
  bool inverse = false;
};

// The chain that carries a point from `reference` coordinates into `observer` coordinates:
// p_observer = L[0] * L[1] * ... * L[n-1] * p_reference. It climbs from the observer to the
// lowest common ancestor (inverse links), then descends to the reference (forward links). The
// ancestor itself, the local root, has no link: it carries no parameters in the residual.
std::vector<ChainLink> Chain(const Map& map, KeyframeId observer, KeyframeId reference);

struct ParentRuleOptions {
  // A keyframe that already has a child is preferred as parent when it shares more than this
  // many landmarks with the new keyframe.
  int min_shared_landmarks = 20;
  // At most this many children per keyframe (0: no limit). Section 4 of the paper limits the
  // children to make trees deeper than usual, to exercise the optimisation.
  int max_children = 0;
  bool Check(std::string* error) const;
};

// The parent rule: among keyframes that already have a child, the one sharing the most
// landmarks, if that count exceeds the threshold; otherwise the keyframe sharing the most.
// shared[k] is the number of landmarks keyframe k shares with the new keyframe, for every
// keyframe already in the tree; children[k] is its current number of children. Ties go to
// the lowest id. Returns kInvalidKeyframe when `shared` is empty.
KeyframeId ChooseParent(const std::vector<int>& shared, const std::vector<int>& children,
                        const ParentRuleOptions& options);

// Parents for every keyframe of a map by the parent rule, taking keyframes in id order and
// counting shared landmarks through the measurements (for BAL problems and other input with
// no tree of its own).
std::vector<KeyframeId> CovisibilityTreeParents(const Map& map, const ParentRuleOptions& options);

// For each landmark, the lowest-id keyframe that measures it (the keyframe that would have
// triangulated it first); landmarks with no measurement keep their reference.
std::vector<KeyframeId> FirstObservers(const Map& map);

// Depth of the tree and the length of the chain between observer and reference over all
// measurements (what makes a relative-frame problem costlier than a global-frame one).
struct TreeStatistics {
  int max_depth = 0;
  double mean_chain_length = 0.0;
  int max_chain_length = 0;
};
TreeStatistics ComputeTreeStatistics(const Map& map);

// The map re-expressed in the covisibility tree, landmarks in their first observers.
Map ToRelativeFrame(const Map& map, const ParentRuleOptions& options = {});

}  // namespace rba

#endif  // RBA_KEYFRAME_TREE_H_
