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

// K_L by the growth rule of partition.h: appends its keyframes to *local (unsorted), flags them
// in *in_local (sized to the map's keyframes) and returns its head p.
KeyframeId GrowLocalMap(const Map& map, KeyframeId newest, const PartitionOptions& options,
                        std::vector<char>* in_local, std::vector<KeyframeId>* local) {
  std::string error;
  CHECK(options.Check(&error)) << error;
  CHECK_LT(newest, map.num_keyframes()) << "newest keyframe out of range";
  const size_t min_local = static_cast<size_t>(options.min_local_keyframes);
  const size_t max_local = options.max_local_keyframes > 0
                               ? static_cast<size_t>(options.max_local_keyframes)
                               : std::numeric_limits<size_t>::max();
  KeyframeId head = newest;
  AddSubtree(map, head, in_local, local);
  while (local->size() < min_local && head != map.root()) {
    const KeyframeId parent = map.keyframe(head).parent;
    if (local->size() >= 2 &&
        local->size() + SubtreeSize(map, parent) - SubtreeSize(map, head) > max_local) {
      break;  // The parent's subtree is too large: stay below it, under |K_L|min.
    }
    (*in_local)[parent] = 1;
    local->push_back(parent);
    for (KeyframeId sibling : map.keyframe(parent).children) {
      if (sibling != head) AddSubtree(map, sibling, in_local, local);
    }
    head = parent;
  }
  return head;
}

template <typename T>
void SortAscending(std::vector<T>* values) {
  std::sort(values->begin(), values->end());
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

KeyframeId PartitionKeyframe(const Map& map, KeyframeId newest, const PartitionOptions& options) {
  std::vector<char> in_local(map.num_keyframes(), 0);
  std::vector<KeyframeId> local;
  return GrowLocalMap(map, newest, options, &in_local, &local);
}

Partition ComputeLocalSide(const Map& map, KeyframeId newest, const PartitionOptions& options) {
  Partition partition;
  const size_t num_keyframes = map.num_keyframes();
  std::vector<char> in_local(num_keyframes, 0);
  const KeyframeId p = GrowLocalMap(map, newest, options, &in_local, &partition.local_keyframes);
  partition.partition_keyframe = p;
  SortAscending(&partition.local_keyframes);

  // K_B: the rest of the tree, p included.
  for (KeyframeId k = 0; k < num_keyframes; ++k) {
    if (!in_local[k] || k == p) partition.bulk_keyframes.push_back(k);
  }

  // X_L and X_N, from the landmarks referred to K_L: X_L needs an inlier measurement in K_L by a
  // keyframe other than the reference; the others are X_N, but for those of p (X_B).
  const std::vector<Measurement>& measurements = map.measurements();
  for (KeyframeId j : partition.local_keyframes) {
    for (LandmarkId i : map.keyframe_landmarks(j)) {
      if (map.landmark(i).removed) continue;
      bool seen_locally = false;
      for (size_t m : map.landmark_measurements(i)) {
        const Measurement& z = measurements[m];
        if (!z.outlier && in_local[z.keyframe] && z.keyframe != j) {
          seen_locally = true;
          break;
        }
      }
      if (seen_locally) {
        partition.local_landmarks.push_back(i);
      } else if (j != p) {
        partition.unassigned_landmarks.push_back(i);
      }
    }
  }
  SortAscending(&partition.local_landmarks);
  SortAscending(&partition.unassigned_landmarks);
  const auto in_x_l = [&](LandmarkId i) {
    return std::binary_search(partition.local_landmarks.begin(), partition.local_landmarks.end(),
                              i);
  };

  // Z_L, and the crossing measurements (a culled landmark's measurements are outliers): X_L seen
  // from K_B \ {p}; every other landmark seen from K_L \ {p}; X_N seen from K_B (p included).
  std::vector<size_t>& crossing = partition.crossing_measurements;
  for (LandmarkId i : partition.local_landmarks) {
    for (size_t m : map.landmark_measurements(i)) {
      const Measurement& z = measurements[m];
      if (z.outlier) continue;
      (in_local[z.keyframe] ? partition.local_measurements : crossing).push_back(m);
    }
  }
  for (KeyframeId k : partition.local_keyframes) {
    if (k == p) continue;
    for (size_t m : map.keyframe_measurements(k)) {
      const Measurement& z = measurements[m];
      if (!z.outlier && !in_x_l(z.landmark)) crossing.push_back(m);
    }
  }
  for (LandmarkId i : partition.unassigned_landmarks) {
    for (size_t m : map.landmark_measurements(i)) {
      const Measurement& z = measurements[m];
      if (!z.outlier && (!in_local[z.keyframe] || z.keyframe == p)) crossing.push_back(m);
    }
  }
  SortAscending(&partition.local_measurements);
  SortAscending(&crossing);
  return partition;
}

void AddBulkSide(const Map& map, Partition* partition, size_t num_landmarks,
                 size_t num_measurements) {
  CHECK_LT(partition->partition_keyframe, map.num_keyframes());
  num_landmarks = std::min(num_landmarks, map.num_landmarks());
  num_measurements = std::min(num_measurements, map.num_measurements());
  std::vector<char> in_bulk(map.num_keyframes(), 0);
  for (KeyframeId k : partition->bulk_keyframes) in_bulk[k] = 1;
  std::vector<char> in_x_b(num_landmarks, 1);
  for (LandmarkId i : partition->local_landmarks) {
    if (i < num_landmarks) in_x_b[i] = 0;
  }
  partition->bulk_landmarks.clear();
  partition->bulk_measurements.clear();
  for (LandmarkId i = 0; i < num_landmarks; ++i) {
    const Landmark& landmark = map.landmark(i);
    in_x_b[i] = in_x_b[i] && !landmark.removed && in_bulk[landmark.reference];
    if (in_x_b[i]) partition->bulk_landmarks.push_back(i);
  }
  const std::vector<Measurement>& measurements = map.measurements();
  for (size_t m = 0; m < num_measurements; ++m) {
    const Measurement& z = measurements[m];
    if (!z.outlier && z.landmark < num_landmarks && in_x_b[z.landmark] && in_bulk[z.keyframe]) {
      partition->bulk_measurements.push_back(m);
    }
  }
}

Partition ComputePartition(const Map& map, KeyframeId newest, const PartitionOptions& options) {
  Partition partition = ComputeLocalSide(map, newest, options);
  AddBulkSide(map, &partition);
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
