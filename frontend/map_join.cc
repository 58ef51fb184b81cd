#include "frontend/map_join.h"

#include <glog/logging.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <unordered_map>
#include <unordered_set>

#include "frontend/geometry.h"

namespace rba {

bool MapJoinOptions::Check(std::string* error) const {
  if (min_pairs < 3) {
    *error = "map join min_pairs must be >= 3, got " + std::to_string(min_pairs);
  } else if (!(min_inlier_share > 0.0 && min_inlier_share <= 1.0)) {
    *error = "map join min_inlier_share must be in (0, 1]";
  } else if (!(max_rms_share > 0.0) || !(max_rotation_deg > 0.0) || !(max_position_share > 0.0) ||
             !(max_scale_change > 0.0)) {
    *error =
        "map join max_rms_share, max_rotation_deg, max_position_share and max_scale_change must "
        "be > 0";
  } else {
    return ransac.Check(error);
  }
  return false;
}

Rigid3d MovePose(const Similarity3& older_from_newer, const Rigid3d& T_newer_root_x) {
  return {older_from_newer.R * T_newer_root_x.R, older_from_newer * T_newer_root_x.t};
}

namespace {

// The landmark pairs of the corners both placements hold, one to one (a landmark matched by two
// corners is kept with the first).
void PairByCorner(const Relocalisation& in_older, const Relocalisation& in_newer,
                  std::vector<Eigen::Vector3d>* newer_points,
                  std::vector<Eigen::Vector3d>* older_points,
                  std::vector<std::pair<LandmarkId, LandmarkId>>* landmarks) {
  std::unordered_map<int, const RelocalisationInlier*> newer_at_corner;
  for (const RelocalisationInlier& m : in_newer.inlier_matches) newer_at_corner[m.corner] = &m;
  std::unordered_set<LandmarkId> newer_used, older_used;
  for (const RelocalisationInlier& older : in_older.inlier_matches) {
    const auto it = newer_at_corner.find(older.corner);
    if (it == newer_at_corner.end()) continue;
    const RelocalisationInlier& newer = *it->second;
    if (!newer_used.insert(newer.landmark).second || !older_used.insert(older.landmark).second) {
      continue;
    }
    newer_points->push_back(newer.p_root);
    older_points->push_back(older.p_root);
    landmarks->emplace_back(newer.landmark, older.landmark);
  }
}

double MedianDistance(const std::vector<Eigen::Vector3d>& points, const Eigen::Vector3d& from) {
  std::vector<double> d;
  for (const Eigen::Vector3d& p : points) d.push_back((p - from).norm());
  return Median(d);
}

}  // namespace

bool EstimateJoin(const Relocalisation& in_older, const Relocalisation& in_newer,
                  const MapJoinOptions& options, MapJoin* join, std::string* why_not) {
  std::string error;
  CHECK(options.Check(&error)) << error;
  if (!in_older.success || !in_newer.success) {
    *why_not = "the frame is not placed in both maps";
    return false;
  }
  std::vector<Eigen::Vector3d> newer_points, older_points;
  std::vector<std::pair<LandmarkId, LandmarkId>> landmarks;
  PairByCorner(in_older, in_newer, &newer_points, &older_points, &landmarks);
  *join = MapJoin();
  join->pairs = static_cast<int>(landmarks.size());
  if (join->pairs < options.min_pairs) {
    *why_not = std::to_string(join->pairs) + " landmark pairs, fewer than " +
               std::to_string(options.min_pairs);
    return false;
  }
  Sim3RansacOptions ransac = options.ransac;
  ransac.min_inliers = std::max(ransac.min_inliers, options.min_pairs);
  Sim3RansacResult fit;
  if (!EstimateSim3Ransac(newer_points, older_points, ransac, &fit, &error)) {
    *why_not = "no similarity: " + error;
    return false;
  }
  const double inlier_share = static_cast<double>(fit.inliers.size()) / join->pairs;
  std::vector<Eigen::Vector3d> inlier_points;
  for (int i : fit.inliers) inlier_points.push_back(older_points[i]);
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : inlier_points) centroid += p / inlier_points.size();
  const double size = MedianDistance(inlier_points, centroid);
  const Similarity3& S = fit.target_from_source;
  // The camera in the older map, and as the newer map places it, moved.
  const Rigid3d moved = MovePose(S, in_newer.T_root_camera);
  const Rigid3d& placed = in_older.T_root_camera;
  join->older_from_newer = S;
  join->rms = fit.rms;
  join->rotation_deg = Eigen::AngleAxisd(placed.R.transpose() * moved.R).angle() * 180.0 / M_PI;
  join->depth = std::max(MedianDistance(inlier_points, placed.t), 1e-12);
  join->position_share = (placed.t - moved.t).norm() / join->depth;
  join->T_newer_root_camera = in_newer.T_root_camera;
  char detail[200];
  std::snprintf(detail, sizeof(detail),
                "%zu of %d pairs, rms %.3g of size %.3g, cameras %.2f deg and %.3f of the depth "
                "apart, scale %.3g",
                fit.inliers.size(), join->pairs, fit.rms, size, join->rotation_deg,
                join->position_share, S.scale);
  if (!(S.scale > 0.0) || !std::isfinite(S.scale) || inlier_share < options.min_inlier_share ||
      !(fit.rms <= options.max_rms_share * size) ||
      !(join->rotation_deg <= options.max_rotation_deg) ||
      !(join->position_share <= options.max_position_share)) {
    *why_not = std::string("refused: ") + detail;
    return false;
  }
  join->attach = in_older.keyframe;
  for (int i : fit.inliers) join->fused.push_back(landmarks[i]);
  *why_not = detail;
  return true;
}

bool JoinsAgree(const MapJoin& first, const MapJoin& second, const MapJoinOptions& options,
                std::string* why_not) {
  const Similarity3& a = first.older_from_newer;
  const Similarity3& b = second.older_from_newer;
  const Rigid3d by_first = MovePose(a, second.T_newer_root_camera);
  const Rigid3d by_second = MovePose(b, second.T_newer_root_camera);
  const double rotation_deg =
      Eigen::AngleAxisd(by_first.R.transpose() * by_second.R).angle() * 180.0 / M_PI;
  const double position_share = (by_first.t - by_second.t).norm() / second.depth;
  const double scale_change = std::abs(b.scale / a.scale - 1.0);
  char detail[160];
  std::snprintf(detail, sizeof(detail),
                "the camera %.2f deg and %.3f of the depth apart, scales %.3g and %.3g",
                rotation_deg, position_share, a.scale, b.scale);
  *why_not = detail;
  return rotation_deg <= options.max_rotation_deg && position_share <= options.max_position_share &&
         scale_change <= options.max_scale_change;
}

JoinedIds AppendJoinedMap(const FrontendMap& newer, const MapJoin& join, FrontendMap* older) {
  const Map& source = newer.map();
  Map& target = older->map();
  CHECK_LT(join.attach, target.num_keyframes());
  CHECK_GT(source.num_keyframes(), 0u);
  const Similarity3& S = join.older_from_newer;
  JoinedIds ids;
  // Keyframes in id order: a parent always has a smaller id than its children.
  ids.keyframes.resize(source.num_keyframes(), kInvalidKeyframe);
  for (KeyframeId k = 0; k < source.num_keyframes(); ++k) {
    const Keyframe& keyframe = source.keyframe(k);
    KeyframeId parent;
    Rigid3d T_parent_k;
    if (keyframe.parent == kInvalidKeyframe) {
      // The newer root in the older root is the similarity's rigid part (the scale is in the
      // translations below it).
      parent = join.attach;
      T_parent_k = target.T_root_keyframe(join.attach).Inverse() * Rigid3d{S.R, S.t};
    } else {
      parent = ids.keyframes[keyframe.parent];
      T_parent_k = source.T_parent_keyframe(k);
      T_parent_k.t *= S.scale;
    }
    CHECK_NE(parent, kInvalidKeyframe);
    ids.keyframes[k] = target.AddKeyframe(parent, LogSE3(T_parent_k), keyframe.camera);
    target.mutable_timestamp(ids.keyframes[k]) = keyframe.timestamp;
    const KeyframeImage& image = newer.image(k);
    older->AddKeyframeImage(image.pyramid, image.corners, image.grids,
                            image.has_descriptors ? &image.descriptors : nullptr);
  }
  std::vector<LandmarkId> fused_into(source.num_landmarks(), kInvalidLandmark);
  for (const auto& [from, to] : join.fused) fused_into[from] = to;
  ids.landmarks.resize(source.num_landmarks(), kInvalidLandmark);
  for (LandmarkId l = 0; l < source.num_landmarks(); ++l) {
    const Landmark& landmark = source.landmark(l);
    if (landmark.removed) continue;  // Its measurements are outliers: none is carried over.
    if (fused_into[l] != kInvalidLandmark && !target.landmark(fused_into[l]).removed) {
      ids.landmarks[l] = fused_into[l];
      continue;
    }
    const LandmarkSource& where = newer.source(l);
    ids.landmarks[l] = older->AddLandmark(ids.keyframes[landmark.reference],
                                          S.scale * landmark.position, where.pixel, where.level);
  }
  for (const Measurement& m : source.measurements()) {
    const LandmarkId l = ids.landmarks[m.landmark];
    if (l == kInvalidLandmark) continue;
    const int level = static_cast<int>(std::lround(std::log2(m.sigma)));
    older->AddMeasurement(l, ids.keyframes[m.keyframe], m.pixel, level);
    if (m.outlier) target.mutable_measurement(target.num_measurements() - 1).outlier = true;
  }
  return ids;
}

}  // namespace rba
