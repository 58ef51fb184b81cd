#include "split_map/submap_adjuster.h"

#include <glog/logging.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <string>
#include <utility>
#include <vector>

namespace rba {

bool SubmapOptions::Check(std::string* error) const {
  std::string message;
  if (!ba.Check(&message)) {
    // The message names ba's field.
  } else if (seed_keyframes < 2) {
    message = "seed_keyframes must be >= 2, got " + std::to_string(seed_keyframes);
  } else if (min_submap_keyframes <= seed_keyframes) {
    message = "min_submap_keyframes must be > seed_keyframes (" + std::to_string(seed_keyframes) +
              "), got " + std::to_string(min_submap_keyframes);
  } else if (max_submap_keyframes != 0 && max_submap_keyframes < min_submap_keyframes) {
    message = "max_submap_keyframes must be 0 or >= min_submap_keyframes (" +
              std::to_string(min_submap_keyframes) + "), got " +
              std::to_string(max_submap_keyframes);
  } else if (!(spawn_time_fraction >= 0.0) || !std::isfinite(spawn_time_fraction)) {
    message =
        "spawn_time_fraction must be finite and >= 0, got " + std::to_string(spawn_time_fraction);
  } else if (!(rate_smoothing > 0.0 && rate_smoothing <= 1.0)) {
    message = "rate_smoothing must be in (0, 1], got " + std::to_string(rate_smoothing);
  } else if (min_join_landmarks < 3) {
    message = "min_join_landmarks must be >= 3, got " + std::to_string(min_join_landmarks);
  } else {
    return true;
  }
  if (error != nullptr) *error = message;
  return false;
}

namespace {

// The join's trimming: residuals beyond this multiple of the median are dropped, this many
// times at most.
constexpr double kJoinTrim = 3.0;
constexpr int kJoinTrimPasses = 3;

// Before the fit, pairs with a point farther than this multiple of its copy's median distance
// from its copy's median are dropped.
constexpr double kJoinSpread = 5.0;

// A landmark enters a join when both copies were adjusted (measured at least twice in each).
constexpr int kMinJoinObservations = 2;

// (a * b)(p) = a(b(p)).
Similarity3 Compose(const Similarity3& a, const Similarity3& b) {
  Similarity3 out;
  out.scale = a.scale * b.scale;
  out.R = a.R * b.R;
  out.t = a.scale * (a.R * b.t) + a.t;
  return out;
}

// World poses of every keyframe of a relative map, composed parents before children.
std::vector<Rigid3d> WorldPoses(const Map& map) {
  std::vector<Rigid3d> T_world(map.num_keyframes());
  for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
    if (k == map.root()) continue;  // The identity.
    const KeyframeId parent = map.keyframe(k).parent;
    CHECK_LT(parent, k) << "parents must precede their children";
    T_world[k] = T_world[parent] * map.T_parent_keyframe(k);
  }
  return T_world;
}

double Median(std::vector<double> values) {
  CHECK(!values.empty());
  const auto middle = values.begin() + values.size() / 2;
  std::nth_element(values.begin(), middle, values.end());
  return *middle;
}

Eigen::Vector3d ComponentwiseMedian(const std::vector<Eigen::Vector3d>& points) {
  Eigen::Vector3d median;
  for (int axis = 0; axis < 3; ++axis) {
    std::vector<double> values;
    values.reserve(points.size());
    for (const Eigen::Vector3d& p : points) values.push_back(p(axis));
    median(axis) = Median(std::move(values));
  }
  return median;
}

double MedianDistanceFromMedian(const std::vector<Eigen::Vector3d>& points) {
  const Eigen::Vector3d centre = ComponentwiseMedian(points);
  std::vector<double> distances;
  distances.reserve(points.size());
  for (const Eigen::Vector3d& p : points) distances.push_back((p - centre).norm());
  return Median(std::move(distances));
}

double Update(double estimate, double sample, double weight) {
  return estimate < 0.0 ? sample : weight * sample + (1.0 - weight) * estimate;
}

double MillisecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
      .count();
}

// The landmarks of a submap that its adjustments estimated (see kMinJoinObservations).
std::map<LandmarkId, Eigen::Vector3d> AdjustedLandmarks(const Submap& submap) {
  std::map<LandmarkId, Eigen::Vector3d> out;
  for (const auto& [i, count] : submap.observations) {
    if (count >= kMinJoinObservations) out.emplace_hint(out.end(), i, submap.landmarks_world.at(i));
  }
  return out;
}

std::unique_lock<std::mutex> LockIfAny(std::mutex* mutex) {
  return mutex == nullptr ? std::unique_lock<std::mutex>() : std::unique_lock<std::mutex>(*mutex);
}

}  // namespace

bool EstimateSubmapJoin(const std::map<LandmarkId, Eigen::Vector3d>& target,
                        const std::map<LandmarkId, Eigen::Vector3d>& source,
                        Similarity3* target_from_source, size_t* num_common, std::string* error) {
  CHECK(target_from_source != nullptr);
  std::vector<Eigen::Vector3d> from;
  std::vector<Eigen::Vector3d> to;
  auto t = target.begin();
  for (auto s = source.begin(); s != source.end() && t != target.end();) {
    if (s->first < t->first) {
      ++s;
    } else if (t->first < s->first) {
      ++t;
    } else {
      from.push_back(s->second);
      to.push_back(t->second);
      ++s;
      ++t;
    }
  }
  if (num_common != nullptr) *num_common = from.size();
  const size_t common = from.size();
  if (common < 3) {
    if (error != nullptr) {
      *error = "submap join: " + std::to_string(common) + " common landmarks, at least 3 needed";
    }
    return false;
  }
  // A landmark whose rays were nearly parallel in one copy can be kilometres off there; a
  // least-squares fit would shrink the other points onto it, and the trimming below could not
  // see it. Drop the pairs far outside either copy's spread first.
  const Eigen::Vector3d from_centre = ComponentwiseMedian(from);
  const Eigen::Vector3d to_centre = ComponentwiseMedian(to);
  const double from_spread = MedianDistanceFromMedian(from);
  const double to_spread = MedianDistanceFromMedian(to);
  size_t kept = 0;
  for (size_t i = 0; i < common; ++i) {
    if ((from[i] - from_centre).norm() <= kJoinSpread * from_spread &&
        (to[i] - to_centre).norm() <= kJoinSpread * to_spread) {
      from[kept] = from[i];
      to[kept] = to[i];
      ++kept;
    }
  }
  from.resize(kept);
  to.resize(kept);
  if (kept < 3) {
    if (error != nullptr) {
      *error = "submap join: " + std::to_string(kept) + " of " + std::to_string(common) +
               " common landmarks within their copies' spread, at least 3 needed";
    }
    return false;
  }
  if (!UmeyamaAlignment(from, to, /*with_scale=*/true, target_from_source, error)) return false;
  // A landmark that one copy triangulated from a short baseline can be metres off, and a
  // least-squares fit follows it: drop the pairs beyond kJoinTrim x the median residual and
  // fit again, a few times.
  for (int pass = 0; pass < kJoinTrimPasses; ++pass) {
    std::vector<double> residual(from.size());
    for (size_t i = 0; i < from.size(); ++i) {
      residual[i] = (to[i] - (*target_from_source) * from[i]).norm();
    }
    const double threshold = kJoinTrim * Median(residual);
    std::vector<Eigen::Vector3d> kept_from;
    std::vector<Eigen::Vector3d> kept_to;
    for (size_t i = 0; i < from.size(); ++i) {
      if (residual[i] <= threshold) {
        kept_from.push_back(from[i]);
        kept_to.push_back(to[i]);
      }
    }
    if (kept_from.size() == from.size() || kept_from.size() < 3) break;
    Similarity3 refit;
    if (!UmeyamaAlignment(kept_from, kept_to, /*with_scale=*/true, &refit, nullptr)) break;
    *target_from_source = refit;
    from.swap(kept_from);
    to.swap(kept_to);
  }
  return true;
}

Rigid3d TransformPose(const Similarity3& similarity, const Rigid3d& T_world_keyframe) {
  return {similarity.R * T_world_keyframe.R, similarity * T_world_keyframe.t};
}

void SetWorldValues(const std::map<KeyframeId, Rigid3d>& T_world_keyframe,
                    const std::map<LandmarkId, Eigen::Vector3d>& landmarks_world, Map* map,
                    KeyframeId follow_keyframes_from, LandmarkId follow_landmarks_from) {
  CHECK(map != nullptr);
  const size_t n = map->num_keyframes();
  const std::vector<Rigid3d> old_world = WorldPoses(*map);
  std::vector<Rigid3d> new_world = old_world;
  std::vector<char> moved(n, 0);
  for (const auto& [k, T] : T_world_keyframe) {
    CHECK_LT(k, n);
    if (k == map->root()) continue;
    new_world[k] = T;
    moved[k] = 1;
  }
  for (KeyframeId k = 0; k < n; ++k) {
    if (k == map->root()) continue;
    const KeyframeId parent = map->keyframe(k).parent;
    if (k >= follow_keyframes_from && !moved[k]) {
      // Follows its parent: the twist stays (parents have lower ids, so new_world[parent] is
      // final here).
      new_world[k] = new_world[parent] * map->T_parent_keyframe(k);
      continue;
    }
    if (moved[k] || moved[parent]) {
      map->mutable_twist(k) = LogSE3(new_world[parent].Inverse() * new_world[k]);
    }
  }
  std::vector<const Eigen::Vector3d*> given(map->num_landmarks(), nullptr);
  for (const auto& [i, p] : landmarks_world) {
    CHECK_LT(i, given.size());
    given[i] = &p;
  }
  for (LandmarkId i = 0; i < map->num_landmarks(); ++i) {
    const KeyframeId ref = map->landmark(i).reference;
    if (given[i] == nullptr && (!moved[ref] || i >= follow_landmarks_from)) continue;
    const Eigen::Vector3d p_world =
        given[i] != nullptr ? *given[i] : old_world[ref] * map->landmark(i).position;
    map->mutable_position(i) = new_world[ref].Inverse() * p_world;
  }
}

SubmapAdjuster::SubmapAdjuster(Map* map, std::mutex* map_mutex, const SubmapOptions& options)
    : map_(map), mutex_(map_mutex), options_(options) {
  CHECK(map_ != nullptr);
  std::string error;
  CHECK(options_.Check(&error)) << error;
  stats_.mapping = "submap";
  if (mutex_ != nullptr) join_thread_ = std::thread(&SubmapAdjuster::JoinWorker, this);
}

SubmapAdjuster::~SubmapAdjuster() {
  if (mutex_ == nullptr) return;
  {
    std::lock_guard<std::mutex> lock(*mutex_);
    stop_ = true;
  }
  cv_.notify_all();
  join_thread_.join();
}

// ---- Taking in keyframes and spawning (with the mutex held).

void SubmapAdjuster::IngestMeasurements() {
  measurements_of_.resize(map_->num_keyframes());
  for (; measurements_seen_ < map_->num_measurements(); ++measurements_seen_) {
    const Measurement& z = map_->measurements()[measurements_seen_];
    measurements_of_[z.keyframe].push_back(measurements_seen_);
  }
}

bool SubmapAdjuster::ShouldSpawn() const {
  const Submap& active = *submaps_.back();
  if (active.joined) return true;  // Flush joined it: a keyframe after Flush starts anew.
  const int n = static_cast<int>(active.T_world_keyframe.size());
  if (n < options_.min_submap_keyframes) return false;
  if (options_.max_submap_keyframes > 0 && n >= options_.max_submap_keyframes) return true;
  if (options_.spawn_time_fraction > 0.0 && ms_per_keyframe_ >= 0.0 &&
      keyframe_interval_ms_ > 0.0) {
    return ms_per_keyframe_ * (n + 1) > options_.spawn_time_fraction * keyframe_interval_ms_;
  }
  return false;
}

void SubmapAdjuster::Register(KeyframeId keyframe) {
  CHECK_EQ(keyframe, next_keyframe_);
  const double timestamp = map_->keyframe(keyframe).timestamp;
  if (keyframe > 0 && timestamp > last_timestamp_) {
    keyframe_interval_ms_ = Update(keyframe_interval_ms_, 1000.0 * (timestamp - last_timestamp_),
                                   options_.rate_smoothing);
  }
  last_timestamp_ = timestamp;
  if (submaps_.empty()) {
    submaps_.push_back(std::make_unique<Submap>());
    stats_.submaps = 1;
  } else if (ShouldSpawn()) {
    Spawn(keyframe);
  }
  Submap& active = *submaps_.back();
  active.own_keyframes.push_back(keyframe);
  active.T_world_keyframe[keyframe] = map_->T_root_keyframe(keyframe);
  ++next_keyframe_;
}

void SubmapAdjuster::Spawn(KeyframeId keyframe) {
  const int old = active_submap();
  const std::vector<Rigid3d> T_world = WorldPoses(*map_);
  // The registered keyframes nearest the camera (the new keyframe's centre), ties by id.
  const Eigen::Vector3d centre = T_world[keyframe].t;
  std::vector<std::pair<double, KeyframeId>> by_distance;
  for (KeyframeId k = 0; k < keyframe; ++k) {
    by_distance.emplace_back((T_world[k].t - centre).squaredNorm(), k);
  }
  const size_t count = std::min(by_distance.size(), static_cast<size_t>(options_.seed_keyframes));
  std::partial_sort(by_distance.begin(), by_distance.begin() + count, by_distance.end());

  auto submap = std::make_unique<Submap>();
  submap->predecessor = old;
  SubmapTransition transition;
  transition.from = old;
  transition.to = old + 1;
  transition.spawned_by = keyframe;
  for (size_t s = 0; s < count; ++s) transition.keyframes.push_back(by_distance[s].second);
  std::sort(transition.keyframes.begin(), transition.keyframes.end());
  // Copies of the values that the frontend map shows (the old active submap's for its items).
  for (KeyframeId k : transition.keyframes) {
    submap->T_world_keyframe[k] = T_world[k];
    for (size_t m : measurements_of_[k]) {
      const Measurement& z = map_->measurements()[m];
      const Landmark& landmark = map_->landmark(z.landmark);
      if (z.outlier || landmark.removed) continue;
      submap->landmarks_world.emplace(z.landmark, T_world[landmark.reference] * landmark.position);
    }
  }
  for (const auto& entry : submap->landmarks_world) transition.landmarks.push_back(entry.first);
  submaps_.push_back(std::move(submap));
  transitions_.push_back(std::move(transition));
  stats_.submaps = num_submaps();
  ms_per_keyframe_ = -1.0;  // The new submap's adjustments are timed afresh.

  // The old submap is no longer active: join it.
  if (submaps_[old]->joined) return;
  if (mutex_ == nullptr) {
    JoinNow(old);
  } else {
    join_queue_.push_back(old);
    cv_.notify_all();
  }
}

// ---- The active submap's adjustment.

SubmapAdjuster::Problem SubmapAdjuster::BuildProblem() {
  Submap& submap = *submaps_.back();
  Problem problem;
  problem.submap = active_submap();
  problem.map_keyframes = static_cast<int>(map_->num_keyframes());
  problem.registered_keyframes = next_keyframe_;
  problem.map_landmarks = static_cast<LandmarkId>(map_->num_landmarks());
  for (const auto& entry : submap.T_world_keyframe) problem.keyframes.push_back(entry.first);
  problem.T_world_root = submap.T_world_keyframe.at(problem.keyframes[0]);
  const Rigid3d T_root_world = problem.T_world_root.Inverse();
  Map& local = problem.map;
  for (const Camera& camera : map_->cameras()) local.AddCamera(camera);
  for (size_t a = 0; a < problem.keyframes.size(); ++a) {
    const KeyframeId k = problem.keyframes[a];
    const CameraId camera = map_->keyframe(k).camera;
    if (a == 0) {
      local.AddKeyframe(kInvalidKeyframe, Vector6d::Zero(), camera);
    } else {
      local.AddKeyframe(0, LogSE3(T_root_world * submap.T_world_keyframe.at(k)), camera);
    }
  }
  // Inlier measurements in the submap's keyframes, per landmark. A landmark measured once
  // only would be free along its ray: it keeps its value and stays out of the problem.
  std::vector<int> count(map_->num_landmarks(), 0);
  for (KeyframeId k : problem.keyframes) {
    for (size_t m : measurements_of_[k]) {
      const Measurement& z = map_->measurements()[m];
      if (!z.outlier && !map_->landmark(z.landmark).removed) ++count[z.landmark];
    }
  }
  submap.observations.clear();
  std::vector<LandmarkId> local_of(map_->num_landmarks(), kInvalidLandmark);
  for (size_t a = 0; a < problem.keyframes.size(); ++a) {
    for (size_t m : measurements_of_[problem.keyframes[a]]) {
      const Measurement& z = map_->measurements()[m];
      if (z.outlier || map_->landmark(z.landmark).removed) continue;
      LandmarkId& l = local_of[z.landmark];
      if (l == kInvalidLandmark) {
        // First seen from this submap: copy the value the frontend map shows.
        auto it = submap.landmarks_world.find(z.landmark);
        if (it == submap.landmarks_world.end()) {
          it = submap.landmarks_world.emplace(z.landmark, map_->PositionInRoot(z.landmark)).first;
        }
        submap.observations[z.landmark] = count[z.landmark];
        if (count[z.landmark] < 2) continue;
        l = local.AddLandmark(0, T_root_world * it->second);
        problem.landmarks.push_back(z.landmark);
      }
      local.AddMeasurement(l, static_cast<KeyframeId>(a), z.pixel, z.sigma);
    }
  }
  return problem;
}

void SubmapAdjuster::WriteBack(const Problem& problem, bool solved, double ms) {
  stats_.local_ms.push_back(ms);
  stats_.local_map_keyframes.push_back(problem.map_keyframes);
  stats_.local_problem_keyframes.push_back(static_cast<int>(problem.keyframes.size()) - 1);
  ms_per_keyframe_ = Update(ms_per_keyframe_, ms / static_cast<double>(problem.keyframes.size()),
                            options_.rate_smoothing);
  if (!solved) return;
  Submap& submap = *submaps_[problem.submap];
  for (KeyframeId a = 1; a < problem.keyframes.size(); ++a) {
    submap.T_world_keyframe[problem.keyframes[a]] =
        problem.T_world_root * problem.map.T_parent_keyframe(a);
  }
  for (LandmarkId b = 0; b < problem.landmarks.size(); ++b) {
    submap.landmarks_world[problem.landmarks[b]] =
        problem.T_world_root * problem.map.landmark(b).position;
  }
  // The tracker sees the active submap's estimate; what the frontend added during the solve
  // (threaded) moves with the keyframes it was placed against.
  SetWorldValues(submap.T_world_keyframe, submap.landmarks_world, map_,
                 problem.registered_keyframes, problem.map_landmarks);
}

void SubmapAdjuster::OnKeyframeAdded(KeyframeId keyframe) {
  auto start = std::chrono::steady_clock::now();
  Problem problem;
  {
    // Hand-over 1: read the new keyframes and measurements, spawn (and, sequentially, join),
    // and copy the active submap's problem out of its private values.
    std::unique_lock<std::mutex> lock = LockIfAny(mutex_);
    CHECK_LT(keyframe, map_->num_keyframes());
    IngestMeasurements();
    while (next_keyframe_ < map_->num_keyframes()) Register(next_keyframe_);
    start = std::chrono::steady_clock::now();  // The joins are timed apart.
    problem = BuildProblem();
  }
  // The solve, on the problem's own copies (without the mutex).
  bool ok = true;
  if (problem.keyframes.size() >= 2 && problem.map.num_measurements() > 0) {
    AdjustmentSummary summary;
    std::string error;
    ok = Adjust(options_.ba, ProblemSelection(), &problem.map, &summary, &error);
    if (!ok) LOG(WARNING) << "submap " << problem.submap << " adjustment failed: " << error;
  }
  // Hand-over 2: the results into the private values and the frontend map.
  std::unique_lock<std::mutex> lock = LockIfAny(mutex_);
  WriteBack(problem, ok, MillisecondsSince(start));
}

// ---- Joins.

Similarity3 SubmapAdjuster::EstimateJoin(const Submap& submap, const Submap* predecessor,
                                         size_t* num_common) const {
  *num_common = 0;
  if (predecessor == nullptr) return Similarity3();  // Submap 0 is the unified frame.
  CHECK(predecessor->joined) << "joins follow the spawn order";
  Similarity3 predecessor_from_submap;
  std::string error;
  if (!EstimateSubmapJoin(AdjustedLandmarks(*predecessor), AdjustedLandmarks(submap),
                          &predecessor_from_submap, num_common, &error) ||
      *num_common < static_cast<size_t>(options_.min_join_landmarks)) {
    LOG(WARNING) << "submap join with " << *num_common
                 << " common landmarks; the predecessor's transform is used as is. " << error;
    return predecessor->unified_from_submap;
  }
  return Compose(predecessor->unified_from_submap, predecessor_from_submap);
}

void SubmapAdjuster::ApplyJoin(int index, const Similarity3& unified_from_submap, size_t num_common,
                               std::chrono::steady_clock::time_point start) {
  Submap& submap = *submaps_[index];
  CHECK(!submap.joined);
  // What the active submap holds keeps showing the active estimate.
  const Submap* active = index == active_submap() ? nullptr : submaps_.back().get();
  std::map<KeyframeId, Rigid3d> show_keyframes;
  std::map<LandmarkId, Eigen::Vector3d> show_landmarks;
  for (const auto& [k, T] : submap.T_world_keyframe) {
    const auto it = unified_keyframes_.emplace(k, TransformPose(unified_from_submap, T)).first;
    if (active == nullptr || active->T_world_keyframe.count(k) == 0) {
      show_keyframes.emplace(k, it->second);
    }
  }
  for (const auto& [i, p] : submap.landmarks_world) {
    const auto found = submap.observations.find(i);
    const int observations = found == submap.observations.end() ? 0 : found->second;
    auto [it, inserted] = unified_landmarks_.emplace(i, unified_from_submap * p);
    int& unified_observations = unified_observations_[i];  // Behind the unified value.
    if (inserted ||
        (options_.keep_best_observed_landmarks && observations > unified_observations)) {
      it->second = unified_from_submap * p;
      unified_observations = observations;
    }
    if (active == nullptr || active->landmarks_world.count(i) == 0) {
      show_landmarks.emplace(i, it->second);
    }
  }
  submap.joined = true;
  submap.unified_from_submap = unified_from_submap;
  submap.join_landmarks = num_common;
  SetWorldValues(show_keyframes, show_landmarks, map_);
  stats_.bulk_ms.push_back(MillisecondsSince(start));
}

void SubmapAdjuster::JoinNow(int index) {
  const auto start = std::chrono::steady_clock::now();
  const Submap& submap = *submaps_[index];
  const Submap* predecessor = submap.predecessor < 0 ? nullptr : submaps_[submap.predecessor].get();
  size_t num_common = 0;
  const Similarity3 unified_from_submap = EstimateJoin(submap, predecessor, &num_common);
  ApplyJoin(index, unified_from_submap, num_common, start);
}

void SubmapAdjuster::JoinWorker() {
  std::unique_lock<std::mutex> lock(*mutex_);
  while (true) {
    cv_.wait(lock, [this] { return stop_ || !join_queue_.empty(); });
    if (stop_) return;
    const int index = join_queue_.front();
    join_queue_.pop_front();
    joining_ = true;
    const auto start = std::chrono::steady_clock::now();
    // The submap is inactive and its predecessor joined: both are frozen, and the pointers
    // stay valid while submaps_ grows.
    const Submap* submap = submaps_[index].get();
    const Submap* predecessor =
        submap->predecessor < 0 ? nullptr : submaps_[submap->predecessor].get();
    lock.unlock();
    size_t num_common = 0;
    const Similarity3 unified_from_submap = EstimateJoin(*submap, predecessor, &num_common);
    lock.lock();
    ApplyJoin(index, unified_from_submap, num_common, start);
    joining_ = false;
    cv_.notify_all();
  }
}

void SubmapAdjuster::Flush() {
  std::unique_lock<std::mutex> lock = LockIfAny(mutex_);
  if (mutex_ != nullptr) {
    cv_.wait(lock, [this] { return join_queue_.empty() && !joining_; });
  }
  if (!submaps_.empty() && !submaps_.back()->joined) JoinNow(active_submap());
}

}  // namespace rba
