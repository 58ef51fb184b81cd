#include "frontend/keyframe_inserter.h"

#include <Eigen/LU>
#include <algorithm>
#include <cstdint>
#include <limits>
#include <thread>
#include <unordered_map>
#include <utility>

#include "frontend/geometry.h"
#include "frontend/patch_search.h"

namespace rba {

namespace {

// Every keyframe's pose in the root, each from its parent's (parents come first): one
// composition per keyframe instead of a walk to the root for each.
std::vector<Rigid3d> RootPoses(const Map& map) {
  std::vector<Rigid3d> T_root(map.num_keyframes());
  for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
    const KeyframeId parent = map.keyframe(k).parent;
    T_root[k] = parent == kInvalidKeyframe ? Rigid3d::Identity()
                                           : T_root[parent] * map.T_parent_keyframe(k);
  }
  return T_root;
}

}  // namespace

PatchMatch ScanEpipolarSegment(const WarpedPatch& patch, const KeyframeImage& other,
                               const Eigen::Vector2d& near_px, const Eigen::Vector2d& far_px,
                               double radius, int width, int height,
                               const PatchSearchOptions& options, EpipolarScanScratch* scratch) {
  const double length = (far_px - near_px).norm();
  const int steps = std::min(200, static_cast<int>(length / radius) + 1);
  std::vector<Eigen::Vector2d>& centers = scratch->centers;
  centers.clear();
  for (int s = 0; s <= steps; ++s) {
    const Eigen::Vector2d at = near_px + (far_px - near_px) * (double(s) / std::max(1, steps));
    if (at.x() < 0 || at.y() < 0 || at.x() >= width || at.y() >= height) continue;
    centers.push_back(at);
  }
  return SearchPatchOverCircles(patch, other.pyramid, other.corners,
                                other.grids[patch.search_level()], centers, radius, options,
                                &scratch->search);
}

KeyframeId NearestKeyframe(const Map& map, KeyframeId keyframe) {
  const std::vector<Rigid3d> T_root = RootPoses(map);
  const Eigen::Vector3d center = T_root[keyframe].t;
  KeyframeId best = kInvalidKeyframe;
  double best_distance = std::numeric_limits<double>::max();
  for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
    if (k == keyframe) continue;
    const double d = (T_root[k].t - center).norm();
    if (d < best_distance) {
      best_distance = d;
      best = k;
    }
  }
  return best;
}

KeyframeId NearestViewingKeyframe(const FrontendMap& map, KeyframeId keyframe) {
  const Map& m = map.map();
  std::vector<int> shared(m.num_keyframes(), 0);
  for (size_t i : m.keyframe_measurements(keyframe)) {
    const Measurement& measurement = m.measurements()[i];
    if (measurement.outlier || m.landmark(measurement.landmark).removed) continue;
    for (KeyframeId k : map.observers(measurement.landmark)) ++shared[k];
  }
  shared[keyframe] = 0;
  const int most = *std::max_element(shared.begin(), shared.end());
  if (most == 0) return NearestKeyframe(m, keyframe);
  const std::vector<Rigid3d> T_root = RootPoses(m);
  const Eigen::Vector3d center = T_root[keyframe].t;
  KeyframeId best = kInvalidKeyframe;
  double best_distance = std::numeric_limits<double>::max();
  for (KeyframeId k = 0; k < m.num_keyframes(); ++k) {
    if (shared[k] == 0 || shared[k] < kViewingShare * most) continue;
    const double d = (T_root[k].t - center).norm();
    if (d < best_distance) {
      best_distance = d;
      best = k;
    }
  }
  return best;
}

void FlagOutliersAndCull(const Camera& camera, const std::vector<LandmarkId>* landmarks, Map* map) {
  // Measurements beyond 3 sigma are outliers; landmarks left with fewer than two inlier
  // measurements, or with more outliers than inliers, are culled.
  std::vector<LandmarkId> cull;
  // T_a_b of each (observer, reference) pair once: the landmarks checked share a few dozen
  // references and observers, and each T_a_b walks the tree through their common ancestor.
  std::unordered_map<uint64_t, Rigid3d> T_cache;
  auto T_a_b = [&](KeyframeId a, KeyframeId b) -> const Rigid3d& {
    const uint64_t key = (static_cast<uint64_t>(a.value()) << 32) | b.value();
    auto it = T_cache.find(key);
    if (it == T_cache.end()) it = T_cache.emplace(key, map->T_a_b(a, b)).first;
    return it->second;
  };
  auto check = [&](LandmarkId id) {
    const Landmark& lm = map->landmark(id);
    if (lm.removed) return;
    int inliers = 0, outliers = 0;
    for (size_t i : map->landmark_measurements(id)) {
      const Measurement& m = map->measurements()[i];
      if (!m.outlier) {
        const Eigen::Vector3d p = T_a_b(m.keyframe, lm.reference) * lm.position;
        Eigen::Vector2d uv;
        if (!camera.Project(p, &uv) || (uv - m.pixel).norm() > 3.0 * m.sigma) {
          map->mutable_measurement(i).outlier = true;
        }
      }
      ++(map->measurements()[i].outlier ? outliers : inliers);
    }
    if (inliers < 2 || outliers > inliers) cull.push_back(id);
  };
  if (landmarks == nullptr) {
    for (LandmarkId i = 0; i < map->num_landmarks(); ++i) check(i);
  } else {
    for (LandmarkId i : *landmarks) check(i);
  }
  map->RemoveLandmarks(cull);
}

double MedianDepth(const Map& map, const std::vector<FoundLandmark>& found,
                   const std::vector<Rigid3d>& T_frame_keyframe) {
  std::vector<double> depths;
  for (const FoundLandmark& f : found) {
    const Landmark& lm = map.landmark(f.landmark);
    depths.push_back((T_frame_keyframe[lm.reference] * lm.position).z());
  }
  return Median(depths);
}

KeyframeInserter::KeyframeInserter(const SlamOptions& options)
    : options_(options), searcher_(options) {}

KeyframeId KeyframeInserter::AddKeyframe(FrontendMap* map, KeyframeId latest,
                                         const std::vector<Rigid3d>& T_latest_keyframe,
                                         const Rigid3d& T_camera_latest, double timestamp,
                                         const ImagePyramid& pyramid, std::vector<Corner> corners,
                                         std::vector<CornerGrid> grids,
                                         const CornerDescriptors* descriptors,
                                         const std::vector<FoundLandmark>& found) {
  // Parent by the paper's rule, from the landmarks this frame shares with each keyframe.
  const size_t n = map->map().num_keyframes();
  std::vector<int> shared(n, 0);
  std::vector<int> children(n, 0);
  for (KeyframeId k = 0; k < n; ++k)
    children[k] = static_cast<int>(map->map().keyframe(k).children.size());
  for (const FoundLandmark& f : found) {
    for (KeyframeId k : map->observers(f.landmark)) ++shared[k];
  }
  KeyframeId parent =
      options_.global_frame ? map->map().root() : ChooseParent(shared, children, options_.tree);
  if (parent == kInvalidKeyframe) parent = latest;
  const Rigid3d T_latest_camera = T_camera_latest.Inverse();
  const Rigid3d T_parent_new = T_latest_keyframe[parent].Inverse() * T_latest_camera;
  const KeyframeId id = map->map().AddKeyframe(parent, LogSE3(T_parent_new));
  map->map().mutable_timestamp(id) = timestamp;
  if (descriptors != nullptr) {
    map->AddKeyframeImage(pyramid, std::move(corners), std::move(grids), descriptors);
  } else {
    map->AddKeyframeImageWithoutDescriptors(pyramid, std::move(corners), std::move(grids));
  }
  for (const FoundLandmark& f : found) map->AddMeasurement(f.landmark, id, f.pixel, f.level);
  return id;
}

int KeyframeInserter::SearchKeyframe(FrontendMap* map, KeyframeId id) {
  // The tracker searched at most fine_features of them.
  if (options_.keyframe_search_budget <= 0) return 0;
  CHECK(map->has_descriptors(id)) << "keyframe " << id << " is searched before its descriptors";
  std::vector<Rigid3d> T_id_keyframe = RootPoses(map->map());
  const Rigid3d T_id_root = T_id_keyframe[id].Inverse();
  for (Rigid3d& T : T_id_keyframe) T = T_id_root * T;
  std::vector<FoundLandmark> all;
  for (size_t i : map->map().keyframe_measurements(id)) {
    const Measurement& m = map->map().measurements()[i];
    all.push_back({m.landmark, m.pixel, 0});
  }
  const size_t known = all.size();
  const KeyframeImage& data = map->image(id);
  std::vector<LandmarkId> keyframe_local;
  map->LocalLandmarks(id, options_.local_covisible_keyframes, &local_scratch_, &keyframe_local);
  const ImageFeatures image{&data.pyramid, &data.corners, &data.grids, &data.descriptors};
  searcher_.Search(
      *map, image, T_id_keyframe, Rigid3d::Identity(),
      {/*coarse=*/false, options_.keyframe_search_budget, options_.keyframe_search_radius_px},
      &keyframe_local, &all);
  for (size_t i = known; i < all.size(); ++i) {
    map->AddMeasurement(all[i].landmark, id, all[i].pixel, all[i].level);
  }
  return static_cast<int>(all.size() - known);
}

void KeyframeInserter::FlagOutliersAndCullNear(const Camera& camera, FrontendMap* map,
                                               KeyframeId keyframe) {
  std::vector<LandmarkId> landmarks;
  map->LocalLandmarks(keyframe, options_.local_covisible_keyframes, &local_scratch_, &landmarks);
  const size_t n = map->map().num_landmarks();
  const size_t slice = std::min<size_t>(kCullSliceLandmarks, n);
  for (size_t j = 0; j < slice; ++j) landmarks.push_back((cull_cursor_ + j) % n);
  cull_cursor_ = n > 0 ? (cull_cursor_ + slice) % n : 0;
  std::sort(landmarks.begin(), landmarks.end());
  landmarks.erase(std::unique(landmarks.begin(), landmarks.end()), landmarks.end());
  FlagOutliersAndCull(camera, &landmarks, &map->map());
}

int KeyframeInserter::TriangulateNewLandmarks(FrontendMap* map, KeyframeId new_keyframe,
                                              double median_depth) {
  const TriangulationPlan plan = PrepareTriangulation(*map, new_keyframe, median_depth);
  return AddNewLandmarks(plan, MatchNewLandmarks(plan), map);
}

namespace {
constexpr int kTriangulationCell = 16;  // Level-0 pixels.

int CellOf(const TriangulationPlan& plan, const Eigen::Vector2d& p) {
  const int cells_y = static_cast<int>(plan.occupied.size()) / plan.cells_x;
  const int x = std::clamp(static_cast<int>(p.x()) / kTriangulationCell, 0, plan.cells_x - 1);
  const int y = std::clamp(static_cast<int>(p.y()) / kTriangulationCell, 0, cells_y - 1);
  return x + plan.cells_x * y;
}
}  // namespace

TriangulationPlan KeyframeInserter::PrepareTriangulation(const FrontendMap& map,
                                                         KeyframeId new_keyframe,
                                                         double median_depth) const {
  TriangulationPlan plan;
  plan.keyframe = new_keyframe;
  plan.median_depth = median_depth;
  const KeyframeId other = NearestViewingKeyframe(map, new_keyframe);
  if (other == kInvalidKeyframe || !(median_depth > 0.0)) return plan;
  plan.other = other;
  plan.camera = map.camera();
  plan.T_other_new = map.map().T_a_b(other, new_keyframe);
  plan.data = map.image(new_keyframe);
  plan.other_data = map.image(other);
  // Cells already holding a measurement of this keyframe are skipped.
  const int width = plan.data.pyramid.levels[0].cols;
  const int height = plan.data.pyramid.levels[0].rows;
  plan.cells_x = (width + kTriangulationCell - 1) / kTriangulationCell;
  const int cells_y = (height + kTriangulationCell - 1) / kTriangulationCell;
  plan.occupied.assign(plan.cells_x * cells_y, 0);
  for (size_t i : map.map().keyframe_measurements(new_keyframe)) {
    plan.occupied[CellOf(plan, map.map().measurements()[i].pixel)] = 1;
  }
  return plan;
}

std::vector<NewLandmark> KeyframeInserter::MatchNewLandmarks(const TriangulationPlan& plan) const {
  if (plan.other == kInvalidKeyframe) return {};
  const KeyframeImage& data = plan.data;
  std::vector<const Corner*> candidates;
  for (const Corner& c : data.corners) candidates.push_back(&c);
  std::sort(candidates.begin(), candidates.end(),
            [](const Corner* a, const Corner* b) { return a->score > b->score; });

  // A cell takes at most one new landmark, from its first candidate (by score) that matches,
  // and the first new_landmarks_per_keyframe of those (by score) are kept. So the cells are
  // independent but for that count: each part scans the candidates of its cells (cell index
  // modulo the parts) in score order until it has the count itself, and the parts' matches,
  // merged in score order and cut to the count, are what one part alone finds.
  const size_t most = static_cast<size_t>(options_.new_landmarks_per_keyframe);
  const int parts = std::max(1, options_.triangulation_threads);
  std::vector<std::vector<std::pair<size_t, NewLandmark>>> matches(parts);  // (rank, landmark).
  auto scan = [&](int part) {
    const Camera& camera = plan.camera;
    const Rigid3d& T_other_new = plan.T_other_new;
    const int width = data.pyramid.levels[0].cols;
    const int height = data.pyramid.levels[0].rows;
    const double median_depth = plan.median_depth;
    const double min_depth = 0.25 * median_depth;
    const double max_depth = 4.0 * median_depth;
    std::vector<char> occupied = plan.occupied;
    std::vector<std::pair<size_t, NewLandmark>>& found = matches[part];
    WarpedPatch patch;
    EpipolarScanScratch scratch;
    for (size_t rank = 0; rank < candidates.size() && found.size() < most; ++rank) {
      const Corner* corner = candidates[rank];
      const Eigen::Vector2d pixel = corner->Level0();
      const int c = CellOf(plan, pixel);
      if (c % parts != part || occupied[c]) continue;
      Eigen::Vector2d normalized;
      if (!camera.Unproject(pixel, &normalized)) continue;
      const Eigen::Vector3d ray(normalized.x(), normalized.y(), 1.0);
      // The epipolar segment in the other keyframe, sampled at steps of the search radius.
      const double radius = 3.0 * ImagePyramid::Scale(corner->level);
      Eigen::Vector2d near_px, far_px;
      if (!camera.Project(T_other_new * (min_depth * ray), &near_px) ||
          !camera.Project(T_other_new * (max_depth * ray), &far_px)) {
        continue;
      }
      const Eigen::Matrix2d warp = PatchWarp(camera, median_depth * ray, T_other_new);
      if (!(warp.determinant() > 0.1)) continue;
      if (!patch.Build(data.pyramid, pixel, warp, corner->level, options_.patch)) continue;
      const PatchMatch best = ScanEpipolarSegment(patch, plan.other_data, near_px, far_px, radius,
                                                  width, height, options_.patch, &scratch);
      if (!best.found) continue;
      // Midpoint triangulation in the new keyframe's frame.
      Eigen::Vector2d other_normalized;
      if (!camera.Unproject(best.pixel_level0, &other_normalized)) continue;
      const MidpointTriangulation triangulated = TriangulateMidpoint(
          ray, Eigen::Vector3d(other_normalized.x(), other_normalized.y(), 1.0), T_other_new);
      if (!triangulated.success) continue;
      const Eigen::Vector3d& X = triangulated.point_a;
      const double parallax = triangulated.parallax_deg;
      if (X.z() < min_depth || X.z() > max_depth || parallax < 0.5) continue;
      const Eigen::Vector3d X_other = T_other_new * X;
      Eigen::Vector2d uv1, uv2;
      if (X_other.z() <= 0 || !camera.Project(X, &uv1) || !camera.Project(X_other, &uv2)) continue;
      const double sigma = ImagePyramid::Scale(corner->level);
      if ((uv1 - pixel).norm() > 2.0 * sigma || (uv2 - best.pixel_level0).norm() > 2.0 * sigma) {
        continue;
      }
      found.push_back({rank, {X, pixel, corner->level, best.pixel_level0, best.level}});
      occupied[c] = 1;
    }
  };
  std::vector<std::thread> helpers;
  for (int part = 1; part < parts; ++part) helpers.emplace_back(scan, part);
  scan(0);
  for (std::thread& helper : helpers) helper.join();

  std::vector<std::pair<size_t, NewLandmark>> merged;
  for (auto& part : matches) merged.insert(merged.end(), part.begin(), part.end());
  std::sort(merged.begin(), merged.end(),
            [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<NewLandmark> found;
  for (size_t i = 0; i < merged.size() && i < most; ++i) found.push_back(merged[i].second);
  return found;
}

int KeyframeInserter::AddNewLandmarks(const TriangulationPlan& plan,
                                      const std::vector<NewLandmark>& found,
                                      FrontendMap* map) const {
  for (const NewLandmark& n : found) {
    const LandmarkId id = map->AddLandmark(plan.keyframe, n.X, n.pixel, n.level);
    map->AddMeasurement(id, plan.keyframe, n.pixel, n.level);
    map->AddMeasurement(id, plan.other, n.other_pixel, n.other_level);
  }
  return static_cast<int>(found.size());
}

}  // namespace rba
