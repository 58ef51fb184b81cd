#include "split_map/scism_schedule.h"

#include <glog/logging.h>

#include <algorithm>
#include <iterator>
#include <string>
#include <utility>

namespace rba {
namespace {

// 0/1 flags of size n, set at the listed indices.
template <typename Index>
std::vector<char> Flags(size_t n, const std::vector<Index>& indices) {
  std::vector<char> flags(n, 0);
  for (Index i : indices) {
    if (static_cast<size_t>(i) < n) flags[i] = 1;
  }
  return flags;
}

// The elements of sorted `a` not in sorted `b`.
template <typename T>
std::vector<T> Minus(const std::vector<T>& a, const std::vector<T>& b) {
  std::vector<T> out;
  std::set_difference(a.begin(), a.end(), b.begin(), b.end(), std::back_inserter(out));
  return out;
}

// The local side of the partition headed by p: K_L = p's subtree (the growth stops at once with
// |K_L|min 1).
Partition PartitionAt(const Map& map, KeyframeId p) {
  PartitionOptions options;
  options.min_local_keyframes = 1;
  return ComputeLocalSide(map, p, options);
}

// 0, 1, ..., the map's last keyframe.
std::vector<KeyframeId> AllKeyframes(const Map& map) {
  std::vector<KeyframeId> all(map.num_keyframes());
  for (KeyframeId k = 0; k < all.size(); ++k) all[k] = k;
  return all;
}

// ScismOptions::retain_local_measurements: the crossing measurements that involve a bulk
// parameter (seen from a keyframe of K_B other than p, or of an X_B landmark) join the bulk
// problem, with the other parameters they involve held: the keyframes of K_L below p and the
// landmarks outside X_B. (p itself is free: its twist enters a chain that climbs above it.)
// `partition` has its bulk side.
void RetainCrossingInBulk(const Map& map, const Partition& partition, ProblemSelection* selection) {
  const KeyframeId p = partition.partition_keyframe;
  const std::vector<char> in_bulk = Flags(map.num_keyframes(), partition.bulk_keyframes);
  const std::vector<char> bulk_landmark = Flags(map.num_landmarks(), partition.bulk_landmarks);
  std::vector<LandmarkId> constant;
  for (size_t m : partition.crossing_measurements) {
    const Measurement& z = map.measurements()[m];
    const bool seen_from_bulk = in_bulk[z.keyframe] && z.keyframe != p;
    if (!seen_from_bulk && !bulk_landmark[z.landmark]) continue;
    selection->measurements.push_back(m);
    if (!bulk_landmark[z.landmark]) constant.push_back(z.landmark);
  }
  std::sort(selection->measurements.begin(), selection->measurements.end());
  std::sort(constant.begin(), constant.end());
  constant.erase(std::unique(constant.begin(), constant.end()), constant.end());
  selection->constant_landmarks = std::move(constant);
  for (KeyframeId k : partition.local_keyframes) {
    if (k != p) selection->constant_keyframes.push_back(k);
  }
}

}  // namespace

bool ScismOptions::Check(std::string* error) const {
  if (!partition.Check(error)) return false;
  if (max_local_keyframes < partition.min_local_keyframes) {
    if (error != nullptr) {
      *error = "max_local_keyframes must be >= partition.min_local_keyframes (" +
               std::to_string(partition.min_local_keyframes) + "), got " +
               std::to_string(max_local_keyframes);
    }
    return false;
  }
  if (max_rebuilt_local_keyframes < 0) {
    if (error != nullptr) {
      *error = "max_rebuilt_local_keyframes must be >= 0, got " +
               std::to_string(max_rebuilt_local_keyframes);
    }
    return false;
  }
  if (min_retained_bulk_observations < 1) {
    if (error != nullptr) {
      *error = "min_retained_bulk_observations must be >= 1, got " +
               std::to_string(min_retained_bulk_observations);
    }
    return false;
  }
  if (min_keyframe_measurements < 0) {
    if (error != nullptr) {
      *error = "min_keyframe_measurements must be >= 0, got " +
               std::to_string(min_keyframe_measurements);
    }
    return false;
  }
  return true;
}

ScismSchedule::ScismSchedule(const ScismOptions& options) : options_(options) {
  std::string error;
  CHECK(options_.Check(&error)) << error;
  rebuild_options_ = options_.partition;
  if (rebuild_options_.max_local_keyframes == 0) {
    rebuild_options_.max_local_keyframes =
        options_.max_rebuilt_local_keyframes == 0
            ? 0
            : std::max(options_.max_rebuilt_local_keyframes, options_.max_local_keyframes);
  }
}

std::vector<AdjustmentRequest> ScismSchedule::OnKeyframeAdded(const Map& map, KeyframeId keyframe) {
  CHECK_LT(keyframe, map.num_keyframes());
  newest_ = keyframe;
  AbsorbNewMeasurements(map);
  // 6.4, first paragraph: with both maps defined the local RBA starts, and the bulk too if
  // |K_B| > 1. A single keyframe makes no problem at all.
  if (!local_running_ && map.num_keyframes() >= 2) return RebuildAndStart(map);
  return {};
}

std::vector<AdjustmentRequest> ScismSchedule::OnLocalFinished(const Map& map) {
  CHECK(local_running_) << "OnLocalFinished without a running local adjustment";
  AbsorbNewMeasurements(map);
  if (bulk_running_) {
    // Case 1: the bulk is still running and the local map, grown by the keyframes that arrived
    // below p, is within its maximum size: keep p, update K_L, adjust the local map again.
    Partition kept = PartitionAt(map, partition_.partition_keyframe);
    const bool holds_newest =
        std::binary_search(kept.local_keyframes.begin(), kept.local_keyframes.end(), newest_);
    if (holds_newest &&
        kept.local_keyframes.size() <= static_cast<size_t>(options_.max_local_keyframes)) {
      case_taken_ = 1;
      BuildLocal(map, std::move(kept));
      return {local_};
    }
    // Case 2: the bulk is still running but the local map reached its maximum size (or the
    // newest keyframe is not below p): move the partition. What lies between the old and the
    // new partition waits in limbo for the next bulk adjustment.
    case_taken_ = 2;
    BuildLocal(map, PartitionAt(map, MovedPartitionKeyframe(map)));
    return {local_};
  }
  // Case 3: the bulk has completed (its results are in the map already): rebuild K_L from the
  // newest keyframe, then K_B, and restart both. Case 4: the bulk never ran: the same rebuild,
  // and the bulk starts for the first time if |K_B| > 1.
  case_taken_ = bulk_ever_ran_ ? 3 : 4;
  return RebuildAndStart(map);
}

void ScismSchedule::OnBulkFinished(const Map& map) {
  CHECK(bulk_running_) << "OnBulkFinished without a running bulk adjustment";
  AbsorbNewMeasurements(map);
  // The bulk results update the limbo map and, through p, the local map (both are expressed
  // relative to keyframes the bulk adjusted, so nothing needs copying here). Its snapshot is
  // released: its part of the bulk side joins limbo, which the next bulk request absorbs.
  bulk_running_ = false;
  bulk_ = AdjustmentRequest();
  std::vector<char>().swap(bulk_owns_landmark_);
  UpdateLimboKeyframes();
}

void ScismSchedule::AbsorbNewMeasurements(const Map& map) {
  for (size_t m = measurements_seen_; m < map.num_measurements(); ++m) pending_.push_back(m);
  measurements_seen_ = map.num_measurements();
}

bool ScismSchedule::BulkOwns(LandmarkId i) const {
  return i < bulk_owns_landmark_.size() && bulk_owns_landmark_[i];
}

std::vector<AdjustmentRequest> ScismSchedule::RebuildAndStart(const Map& map) {
  CHECK(!bulk_running_);
  CHECK_LT(newest_, map.num_keyframes());
  const KeyframeId p = PartitionKeyframe(map, newest_, rebuild_options_);
  BuildLocal(map, PartitionAt(map, p));
  std::vector<AdjustmentRequest> requests;
  if (partition_.bulk_keyframes.size() > 1) {
    // With no bulk running, limbo is exactly Z_B, X_B and K_B of the fresh partition: the bulk
    // side, found here (O(map), once per bulk adjustment, which costs as much itself).
    Partition whole = partition_;
    AddBulkSide(map, &whole);
    bulk_ = AdjustmentRequest();
    bulk_.kind = AdjustmentRequest::kBulk;
    bulk_.selection = BulkSelection(map, whole);
    if (options_.complete_bulk) {
      // Every inlier measurement (all are assigned now: Z_L, Z_B or crossing), nothing held.
      bulk_.selection = ProblemSelection();
      bulk_.selection.all_measurements = false;
      for (size_t m = 0; m < map.num_measurements(); ++m) {
        if (!map.measurements()[m].outlier) bulk_.selection.measurements.push_back(m);
      }
    } else if (options_.retain_local_measurements) {
      RetainCrossingInBulk(map, whole, &bulk_.selection);
    }
    // As in the local problem: a keyframe that the bulk's measurements barely see (p and its
    // neighbours, whose measurements are mostly local or crossing) is held, not slid.
    std::vector<int> per_keyframe(map.num_keyframes(), 0);
    for (size_t m : bulk_.selection.measurements) ++per_keyframe[map.measurements()[m].keyframe];
    const std::vector<KeyframeId> adjusted =
        options_.complete_bulk ? AllKeyframes(map) : partition_.bulk_keyframes;
    for (KeyframeId k : adjusted) {
      if (k != map.root() && per_keyframe[k] < options_.min_keyframe_measurements) {
        bulk_.selection.constant_keyframes.push_back(k);
      }
    }
    std::sort(bulk_.selection.constant_keyframes.begin(), bulk_.selection.constant_keyframes.end());
    bulk_.keyframes = partition_.bulk_keyframes;
    bulk_.landmarks = std::move(whole.bulk_landmarks);
    bulk_owns_landmark_.assign(map.num_landmarks(), 0);
    for (LandmarkId i : bulk_.landmarks) bulk_owns_landmark_[i] = 1;
    bulk_.partition_keyframe = p;
    bulk_.id = next_id_++;
    bulk_running_ = true;
    bulk_ever_ran_ = true;
    // Limbo empties into the bulk request (and the crossing measurements it retains leave
    // the excluded ones).
    UpdateLimboKeyframes();
    requests.push_back(bulk_);
  }
  requests.push_back(local_);
  return requests;
}

KeyframeId ScismSchedule::MovedPartitionKeyframe(const Map& map) const {
  const KeyframeId wanted = PartitionKeyframe(map, newest_, rebuild_options_);
  // The new K_L must meet the running bulk's keyframes in p' at most, so p' may not have a child
  // in K_B^run. Climb from the newest keyframe (which has none: it is newer than the bulk)
  // towards `wanted`, and stop below the first keyframe that has one.
  std::vector<char> in_bulk = Flags(map.num_keyframes(), bulk_.keyframes);
  auto has_bulk_child = [&](KeyframeId k) {
    for (KeyframeId child : map.keyframe(k).children) {
      if (in_bulk[child]) return true;
    }
    return false;
  };
  KeyframeId head = newest_;
  while (head != wanted) {
    const KeyframeId parent = map.keyframe(head).parent;
    if (parent == kInvalidKeyframe || has_bulk_child(parent)) break;
    head = parent;
  }
  return head;
}

void ScismSchedule::BuildLocal(const Map& map, Partition partition) {
  partition_ = std::move(partition);
  partition_landmarks_ = map.num_landmarks();
  partition_measurements_ = map.num_measurements();
  const KeyframeId p = partition_.partition_keyframe;
  // The running bulk owns its landmarks: one that the definitions now put in X_L (a landmark
  // referred to p, newly observed below p) stays out of the local problem until it is done.
  // (BulkOwns is false everywhere when no bulk runs.)
  local_ = AdjustmentRequest();
  local_.kind = AdjustmentRequest::kLocal;
  local_.keyframes = partition_.local_keyframes;
  local_.partition_keyframe = p;
  for (LandmarkId i : partition_.local_landmarks) {
    if (!BulkOwns(i)) local_.landmarks.push_back(i);
  }
  local_.selection.all_measurements = false;
  std::vector<int> per_keyframe(map.num_keyframes(), 0);
  std::vector<size_t> bulk_owned;  // Z_L measurements of landmarks the running bulk owns.
  for (size_t m : partition_.local_measurements) {
    const Measurement& z = map.measurements()[m];
    if (BulkOwns(z.landmark)) {
      bulk_owned.push_back(m);
      continue;
    }
    local_.selection.measurements.push_back(m);
    ++per_keyframe[z.keyframe];
  }
  bool retained = false;
  if (options_.retain_bulk_measurements) {
    // The paper's remedy for scale drift (section 7.3), at the price of conditional
    // independence: the local map's measurements of bulk-side landmarks join the local problem,
    // with those landmarks and every bulk keyframe held at their current values.
    const std::vector<char> in_local = Flags(map.num_keyframes(), partition_.local_keyframes);
    std::vector<LandmarkId> constant;
    // Inlier measurements of landmark i from K_B \ {p}.
    auto bulk_seen = [&](LandmarkId i) {
      int count = 0;
      for (size_t m : map.landmark_measurements(i)) {
        const Measurement& z = map.measurements()[m];
        count += !z.outlier && !in_local[z.keyframe];
      }
      return count;
    };
    auto retain = [&](size_t m) {
      const Measurement& z = map.measurements()[m];
      if (z.keyframe == p || !in_local[z.keyframe]) return;  // Seen from K_B: stays out.
      const Landmark& landmark = map.landmark(z.landmark);
      // X_N (referred below p, seen once there) stays out: its depth is free.
      if (in_local[landmark.reference] && landmark.reference != p && !BulkOwns(z.landmark)) {
        return;
      }
      // A landmark that the bulk has barely seen is no anchor: held constant at a poor depth
      // it drags the local map's scale (by 30 % through a sharp turn, rba_scism_turn).
      if (bulk_seen(z.landmark) < options_.min_retained_bulk_observations) return;
      local_.selection.measurements.push_back(m);
      ++per_keyframe[z.keyframe];
      constant.push_back(z.landmark);
      retained = true;
    };
    for (size_t m : partition_.crossing_measurements) retain(m);
    for (size_t m : bulk_owned) retain(m);
    std::sort(local_.selection.measurements.begin(), local_.selection.measurements.end());
    std::sort(constant.begin(), constant.end());
    constant.erase(std::unique(constant.begin(), constant.end()), constant.end());
    local_.selection.constant_landmarks = std::move(constant);
  }
  // p, and every local keyframe whose pose the local measurements alone cannot determine well
  // (their landmarks are mostly referred to the bulk side, so most of its measurements cross),
  // are held: adjusted freely, such a pose can slide far along a direction that the few local
  // measurements hardly see. The bulk adjusts it once the partition has moved past it.
  local_.selection.constant_keyframes = {p};
  for (KeyframeId k : local_.keyframes) {
    if (k != p && per_keyframe[k] < options_.min_keyframe_measurements) {
      local_.selection.constant_keyframes.push_back(k);
    } else if (k != p && !retained && local_.selection.scale_anchor == kInvalidKeyframe &&
               map.keyframe(k).parent == p &&
               map.keyframe(k).twist_parent_keyframe.head<3>().norm() > 0.0) {
      // The local problem holds p but not the root: its scale would be free (and drift from
      // one adjustment to the next), so the distance from p to its oldest adjusted child in
      // K_L is held instead.
      local_.selection.scale_anchor = k;
    }
  }
  if (retained) {
    // The chains of the retained measurements climb through p into the bulk: hold all of it.
    for (KeyframeId k : partition_.bulk_keyframes) {
      if (k != p) local_.selection.constant_keyframes.push_back(k);
    }
    std::sort(local_.selection.constant_keyframes.begin(),
              local_.selection.constant_keyframes.end());
  }
  local_.id = next_id_++;
  local_running_ = true;
  // Everything in the map is assigned now.
  pending_.clear();
  measurements_seen_ = map.num_measurements();
  UpdateLimboKeyframes();
}

void ScismSchedule::UpdateLimboKeyframes() {
  limbo_keyframes_ = Minus(partition_.bulk_keyframes, bulk_.keyframes);
}

Partition ScismSchedule::WholePartition(const Map& map) const {
  Partition whole = partition_;
  if (whole.partition_keyframe == kInvalidKeyframe) return whole;  // None built yet.
  AddBulkSide(map, &whole, partition_landmarks_, partition_measurements_);
  return whole;
}

std::vector<LandmarkId> ScismSchedule::LimboLandmarks(const Map& map) const {
  return Minus(WholePartition(map).bulk_landmarks, bulk_.landmarks);
}

void ScismSchedule::Outside(const Map& map, std::vector<size_t>* limbo,
                            std::vector<size_t>* excluded) const {
  const size_t n = std::min(measurements_seen_, map.num_measurements());
  const std::vector<char> in_local = Flags(n, local_.selection.measurements);
  const std::vector<char> in_bulk = Flags(n, bulk_.selection.measurements);  // Empty if none.
  const std::vector<char> in_pending = Flags(n, pending_);
  const std::vector<char> bulk_side = Flags(n, WholePartition(map).bulk_measurements);
  for (size_t m = 0; m < n; ++m) {
    if (map.measurements()[m].outlier || in_local[m] || in_bulk[m] || in_pending[m]) continue;
    (bulk_side[m] ? limbo : excluded)->push_back(m);
  }
}

std::vector<size_t> ScismSchedule::LimboMeasurements(const Map& map) const {
  std::vector<size_t> limbo, excluded;
  Outside(map, &limbo, &excluded);
  return limbo;
}

std::vector<size_t> ScismSchedule::Excluded(const Map& map) const {
  std::vector<size_t> limbo, excluded;
  Outside(map, &limbo, &excluded);
  return excluded;
}

}  // namespace rba
