#include "rba/keyframe_tree.h"

#include <glog/logging.h>

#include <algorithm>

namespace rba {

std::vector<ChainLink> Chain(const Map& map, KeyframeId observer, KeyframeId reference) {
  const KeyframeId root = map.LowestCommonAncestor(observer, reference);
  std::vector<ChainLink> links;
  for (KeyframeId k = observer; k != root; k = map.keyframe(k).parent) links.push_back({k, true});
  const size_t climb = links.size();
  for (KeyframeId k = reference; k != root; k = map.keyframe(k).parent) links.push_back({k, false});
  std::reverse(links.begin() + climb, links.end());
  return links;
}

bool ParentRuleOptions::Check(std::string* error) const {
  if (min_shared_landmarks < 0) {
    *error = "min_shared_landmarks must be >= 0, got " + std::to_string(min_shared_landmarks);
    return false;
  }
  if (max_children < 0) {
    *error = "max_children must be >= 0, got " + std::to_string(max_children);
    return false;
  }
  return true;
}

KeyframeId ChooseParent(const std::vector<int>& shared, const std::vector<int>& children,
                        const ParentRuleOptions& options) {
  CHECK_EQ(shared.size(), children.size());
  KeyframeId best_parent = kInvalidKeyframe;  // Among keyframes with a child.
  KeyframeId best_any = kInvalidKeyframe;
  for (size_t k = 0; k < shared.size(); ++k) {
    if (options.max_children > 0 && children[k] >= options.max_children) continue;
    const auto id = static_cast<KeyframeId>(k);
    if (best_any == kInvalidKeyframe || shared[k] > shared[best_any]) best_any = id;
    if (children[k] > 0 && (best_parent == kInvalidKeyframe || shared[k] > shared[best_parent])) {
      best_parent = id;
    }
  }
  if (best_parent != kInvalidKeyframe && shared[best_parent] > options.min_shared_landmarks) {
    return best_parent;
  }
  if (best_any == kInvalidKeyframe && !shared.empty()) {
    // Every keyframe is full: fall back to the most-shared one regardless of the limit.
    return static_cast<KeyframeId>(std::max_element(shared.begin(), shared.end()) - shared.begin());
  }
  return best_any;
}

std::vector<KeyframeId> CovisibilityTreeParents(const Map& map, const ParentRuleOptions& options) {
  const size_t n = map.num_keyframes();
  // Keyframes observing each landmark, in increasing id order.
  std::vector<std::vector<KeyframeId>> observers(map.num_landmarks());
  for (const Measurement& m : map.measurements()) observers[m.landmark].push_back(m.keyframe);
  std::vector<std::vector<LandmarkId>> seen(n);
  for (LandmarkId i = 0; i < observers.size(); ++i) {
    auto& o = observers[i];
    std::sort(o.begin(), o.end());
    o.erase(std::unique(o.begin(), o.end()), o.end());
    for (KeyframeId k : o) seen[k].push_back(i);
  }
  std::vector<KeyframeId> parents(n, kInvalidKeyframe);
  std::vector<int> children;
  std::vector<int> shared;
  for (size_t k = 0; k < n; ++k) {
    if (k > 0) {
      shared.assign(k, 0);
      for (LandmarkId i : seen[k]) {
        for (KeyframeId other : observers[i]) {
          if (other >= k) break;
          ++shared[other];
        }
      }
      parents[k] = ChooseParent(shared, children, options);
      ++children[parents[k]];
    }
    children.push_back(0);
  }
  return parents;
}

std::vector<KeyframeId> FirstObservers(const Map& map) {
  std::vector<KeyframeId> first = References(map);
  std::vector<bool> measured(map.num_landmarks(), false);
  for (const Measurement& m : map.measurements()) {
    if (!measured[m.landmark] || m.keyframe < first[m.landmark]) first[m.landmark] = m.keyframe;
    measured[m.landmark] = true;
  }
  return first;
}

TreeStatistics ComputeTreeStatistics(const Map& map) {
  TreeStatistics stats;
  for (const Keyframe& kf : map.keyframes()) stats.max_depth = std::max(stats.max_depth, kf.depth);
  size_t total = 0;
  for (const Measurement& z : map.measurements()) {
    const size_t n = Chain(map, z.keyframe, map.landmark(z.landmark).reference).size();
    total += n;
    stats.max_chain_length = std::max(stats.max_chain_length, static_cast<int>(n));
  }
  if (map.num_measurements() > 0) {
    stats.mean_chain_length = static_cast<double>(total) / map.num_measurements();
  }
  return stats;
}

Map ToRelativeFrame(const Map& map, const ParentRuleOptions& options) {
  std::string error;
  Map out = Reexpress(map, CovisibilityTreeParents(map, options), FirstObservers(map), &error);
  CHECK(error.empty()) << error;
  return out;
}

}  // namespace rba
