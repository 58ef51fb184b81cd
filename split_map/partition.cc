#include "split_map/partition.h"

#include <glog/logging.h>

#include <algorithm>
#include <limits>

#include "rba/keyframe_tree.h"

namespace rba {
namespace {

// Appends `start` and all its descendants to *out, flagging them in *in_set.
void AddSubtree(const Map& map, KeyframeId start, std::vector<char>* in_set,
                std::vector<KeyframeId>* out) {
  std::vector<KeyframeId> stack = {start};
  while (!stack.empty()) {
    const KeyframeId k = stack.back();
    stack.pop_back();
    CHECK(!(*in_set)[k]) << "keyframe " << k << " reached twice: the map is not a tree";
    (*in_set)[k] = 1;
    out->push_back(k);
    for (KeyframeId child : map.keyframe(k).children) stack.push_back(child);
  }
}

// Keyframes in the subtree of `start`, `start` included.
size_t SubtreeSize(const Map& map, KeyframeId start) {
  size_t size = 0;
  std::vector<KeyframeId> stack = {start};
  while (!stack.empty()) {
    const KeyframeId k = stack.back();
    stack.pop_back();
    ++size;
    for (KeyframeId child : map.keyframe(k).children) stack.push_back(child);
  }
  return size;
}

}  // namespace

bool PartitionOptions::Check(std::string* error) const {
  if (min_local_keyframes < 1) {
    if (error != nullptr) {
      *error = "min_local_keyframes must be >= 1, got " + std::to_string(min_local_keyframes);
    }
    return false;
  }
  if (max_local_keyframes < 0) {
    if (error != nullptr) {
      *error = "max_local_keyframes must be >= 0, got " + std::to_string(max_local_keyframes);
    }
    return false;
  }
  return true;
}

Partition ComputePartition(const Map& map, KeyframeId newest, const PartitionOptions& options) {
  std::string error;
  CHECK(options.Check(&error)) << error;
  CHECK_LT(newest, map.num_keyframes()) << "newest keyframe out of range";
  Partition partition;

  // K_L: the subtree of the head, grown one ancestor at a time.
  const size_t num_keyframes = map.num_keyframes();
  const size_t min_local = static_cast<size_t>(options.min_local_keyframes);
  std::vector<char> in_local(num_keyframes, 0);
  KeyframeId head = newest;
  AddSubtree(map, head, &in_local, &partition.local_keyframes);
  const size_t max_local = options.max_local_keyframes > 0
                               ? static_cast<size_t>(options.max_local_keyframes)
                               : std::numeric_limits<size_t>::max();
  while (partition.local_keyframes.size() < min_local && head != map.root()) {
    const KeyframeId parent = map.keyframe(head).parent;
    if (partition.local_keyframes.size() >= 2 &&
        partition.local_keyframes.size() + SubtreeSize(map, parent) - SubtreeSize(map, head) >
            max_local) {
      break;  // The parent's subtree is too large: stay below it, under |K_L|min.
    }
    in_local[parent] = 1;
    partition.local_keyframes.push_back(parent);
    for (KeyframeId sibling : map.keyframe(parent).children) {
      if (sibling != head) AddSubtree(map, sibling, &in_local, &partition.local_keyframes);
    }
    head = parent;
  }
  const KeyframeId p = head;
  partition.partition_keyframe = p;
  std::sort(partition.local_keyframes.begin(), partition.local_keyframes.end());

  // K_B: the rest of the tree, p included.
  std::vector<char> in_bulk(num_keyframes, 0);
  for (KeyframeId k = 0; k < num_keyframes; ++k) {
    if (!in_local[k] || k == p) {
      in_bulk[k] = 1;
      partition.bulk_keyframes.push_back(k);
    }
  }

  // X_L needs an inlier measurement in K_L by a keyframe other than the reference.
  const std::vector<Measurement>& measurements = map.measurements();
  std::vector<char> seen_locally(map.num_landmarks(), 0);
  for (const Measurement& z : measurements) {
    if (z.outlier || !in_local[z.keyframe]) continue;
    if (z.keyframe != map.landmark(z.landmark).reference) seen_locally[z.landmark] = 1;
  }
  enum : char { kNone, kLocal, kBulk };
  std::vector<char> landmark_set(map.num_landmarks(), kNone);
  for (LandmarkId i = 0; i < map.num_landmarks(); ++i) {
    const Landmark& landmark = map.landmark(i);
    if (landmark.removed) continue;
    if (in_local[landmark.reference] && seen_locally[i]) {
      landmark_set[i] = kLocal;
      partition.local_landmarks.push_back(i);
    } else if (in_bulk[landmark.reference]) {
      landmark_set[i] = kBulk;
      partition.bulk_landmarks.push_back(i);
    } else {
      partition.unassigned_landmarks.push_back(i);
    }
  }

  // Z_L, Z_B and the crossing measurements.
  for (size_t m = 0; m < measurements.size(); ++m) {
    const Measurement& z = measurements[m];
    if (z.outlier) continue;
    if (landmark_set[z.landmark] == kLocal && in_local[z.keyframe]) {
      partition.local_measurements.push_back(m);
    } else if (landmark_set[z.landmark] == kBulk && in_bulk[z.keyframe]) {
      partition.bulk_measurements.push_back(m);
    } else {
      partition.crossing_measurements.push_back(m);
    }
  }
  return partition;
}

ProblemSelection LocalSelection(const Map& map, const Partition& partition) {
  const KeyframeId p = partition.partition_keyframe;
  CHECK_LT(p, map.num_keyframes());
#ifndef NDEBUG
  // Conditional independence: no Z_L residual involves p's twist.
  for (size_t m : partition.local_measurements) {
    const Measurement& z = map.measurements()[m];
    for (const ChainLink& link : Chain(map, z.keyframe, map.landmark(z.landmark).reference)) {
      DCHECK_NE(link.keyframe, p) << "measurement " << m << " crosses the partition keyframe";
    }
  }
#endif
  ProblemSelection selection;
  selection.all_measurements = false;
  selection.measurements = partition.local_measurements;
  selection.constant_keyframes = {p};
  return selection;
}

ProblemSelection BulkSelection(const Map& map, const Partition& partition) {
  CHECK_LT(partition.partition_keyframe, map.num_keyframes());
#ifndef NDEBUG
  // No Z_B residual involves a local keyframe other than p.
  std::vector<char> in_bulk(map.num_keyframes(), 0);
  for (KeyframeId k : partition.bulk_keyframes) in_bulk[k] = 1;
  for (size_t m : partition.bulk_measurements) {
    const Measurement& z = map.measurements()[m];
    for (const ChainLink& link : Chain(map, z.keyframe, map.landmark(z.landmark).reference)) {
      DCHECK(in_bulk[link.keyframe]) << "measurement " << m << " enters the local map";
    }
  }
#endif
  ProblemSelection selection;
  selection.all_measurements = false;
  selection.measurements = partition.bulk_measurements;
  return selection;
}

}  // namespace rba
