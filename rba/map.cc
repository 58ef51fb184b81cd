#include "rba/map.h"

#include <glog/logging.h>

namespace rba {

CameraId Map::AddCamera(const Camera& camera) {
  cameras_.push_back(camera);
  return static_cast<CameraId>(cameras_.size() - 1);
}

KeyframeId Map::AddKeyframe(KeyframeId parent, const Vector6d& twist_parent_keyframe,
                            CameraId camera) {
  const auto id = static_cast<KeyframeId>(keyframes_.size());
  Keyframe kf;
  kf.parent = parent;
  kf.camera = camera;
  if (id == 0) {
    CHECK_EQ(parent, kInvalidKeyframe) << "the first keyframe is the root and has no parent";
  } else {
    CHECK_LT(parent, id) << "a keyframe's parent must already be in the map";
    kf.twist_parent_keyframe = twist_parent_keyframe;
    kf.depth = keyframes_[parent].depth + 1;
    keyframes_[parent].children.push_back(id);
  }
  keyframes_.push_back(std::move(kf));
  keyframe_measurements_.emplace_back();
  keyframe_landmarks_.emplace_back();
  return id;
}

LandmarkId Map::AddLandmark(KeyframeId reference, const Eigen::Vector3d& position) {
  CHECK_LT(reference, keyframes_.size());
  const auto id = static_cast<LandmarkId>(landmarks_.size());
  landmarks_.push_back({reference, position});
  landmark_measurements_.emplace_back();
  keyframe_landmarks_[reference].push_back(id);
  return id;
}

size_t Map::AddMeasurement(LandmarkId landmark, KeyframeId keyframe, const Eigen::Vector2d& pixel,
                           double sigma) {
  CHECK_LT(landmark, landmarks_.size());
  CHECK_LT(keyframe, keyframes_.size());
  CHECK_GT(sigma, 0.0);
  const size_t index = measurements_.size();
  // A culled landmark's measurements are outliers, those added after the culling too.
  measurements_.push_back({landmark, keyframe, pixel, sigma, landmarks_[landmark].removed});
  keyframe_measurements_[keyframe].push_back(index);
  landmark_measurements_[landmark].push_back(index);
  return index;
}

void Map::RemoveLandmarks(const std::vector<LandmarkId>& ids) {
  if (ids.empty()) return;
  for (LandmarkId id : ids) {
    CHECK_LT(id, landmarks_.size());
    landmarks_[id].removed = true;
    for (size_t m : landmark_measurements_[id]) measurements_[m].outlier = true;
  }
}

Rigid3d Map::T_root_keyframe(KeyframeId id) const {
  Rigid3d T = Rigid3d::Identity();
  for (KeyframeId k = id; keyframes_[k].parent != kInvalidKeyframe; k = keyframes_[k].parent) {
    T = T_parent_keyframe(k) * T;
  }
  return T;
}

KeyframeId Map::LowestCommonAncestor(KeyframeId a, KeyframeId b) const {
  while (keyframes_[a].depth > keyframes_[b].depth) a = keyframes_[a].parent;
  while (keyframes_[b].depth > keyframes_[a].depth) b = keyframes_[b].parent;
  while (a != b) {
    a = keyframes_[a].parent;
    b = keyframes_[b].parent;
  }
  return a;
}

Rigid3d Map::T_a_b(KeyframeId a, KeyframeId b) const {
  const KeyframeId lca = LowestCommonAncestor(a, b);
  Rigid3d T_lca_a = Rigid3d::Identity();
  for (KeyframeId k = a; k != lca; k = keyframes_[k].parent)
    T_lca_a = T_parent_keyframe(k) * T_lca_a;
  Rigid3d T_lca_b = Rigid3d::Identity();
  for (KeyframeId k = b; k != lca; k = keyframes_[k].parent)
    T_lca_b = T_parent_keyframe(k) * T_lca_b;
  return T_lca_a.Inverse() * T_lca_b;
}

Eigen::Vector3d Map::PositionInRoot(LandmarkId id) const {
  return T_root_keyframe(landmarks_[id].reference) * landmarks_[id].position;
}

std::vector<KeyframeId> Parents(const Map& map) {
  std::vector<KeyframeId> parents;
  parents.reserve(map.num_keyframes());
  for (const Keyframe& kf : map.keyframes()) parents.push_back(kf.parent);
  return parents;
}

std::vector<KeyframeId> References(const Map& map) {
  std::vector<KeyframeId> references;
  references.reserve(map.num_landmarks());
  for (const Landmark& lm : map.landmarks()) references.push_back(lm.reference);
  return references;
}

Map Reexpress(const Map& map, const std::vector<KeyframeId>& new_parents,
              const std::vector<KeyframeId>& new_references, std::string* error) {
  auto fail = [error](const std::string& message) {
    if (error != nullptr) *error = message;
    return Map();
  };
  const size_t n = map.num_keyframes();
  if (new_parents.size() != n) return fail("parents: expected one per keyframe");
  if (new_references.size() != map.num_landmarks()) return fail("references: one per landmark");
  if (n > 0 && new_parents[0] != kInvalidKeyframe) return fail("keyframe 0 must stay the root");
  for (size_t k = 1; k < n; ++k) {
    if (new_parents[k] >= k) {
      return fail("keyframe " + std::to_string(k) + ": parent " + std::to_string(new_parents[k]) +
                  " does not come before it");
    }
  }
  std::vector<Rigid3d> T_root(n);
  for (size_t k = 0; k < n; ++k) T_root[k] = map.T_root_keyframe(static_cast<KeyframeId>(k));

  Map out;
  for (const Camera& camera : map.cameras()) out.AddCamera(camera);
  for (size_t k = 0; k < n; ++k) {
    const Keyframe& kf = map.keyframe(static_cast<KeyframeId>(k));
    Vector6d twist = Vector6d::Zero();
    if (k > 0) twist = LogSE3(T_root[new_parents[k]].Inverse() * T_root[k]);
    const KeyframeId id = out.AddKeyframe(new_parents[k], twist, kf.camera);
    out.mutable_timestamp(id) = kf.timestamp;
  }
  for (size_t i = 0; i < map.num_landmarks(); ++i) {
    const Landmark& lm = map.landmark(static_cast<LandmarkId>(i));
    const KeyframeId ref = new_references[i];
    if (ref >= n)
      return fail("landmark " + std::to_string(i) + ": no keyframe " + std::to_string(ref));
    const Eigen::Vector3d p_root = T_root[lm.reference] * lm.position;
    const LandmarkId id = out.AddLandmark(ref, T_root[ref].Inverse() * p_root);
    out.landmarks_[id].removed = lm.removed;
  }
  for (const Measurement& m : map.measurements()) {
    out.AddMeasurement(m.landmark, m.keyframe, m.pixel, m.sigma);
    out.mutable_measurement(out.num_measurements() - 1).outlier = m.outlier;
  }
  return out;
}

Map ToGlobalFrame(const Map& map) {
  std::vector<KeyframeId> star(map.num_keyframes(), 0);
  if (!star.empty()) star[0] = kInvalidKeyframe;
  const std::vector<KeyframeId> at_root(map.num_landmarks(), 0);
  return Reexpress(map, star, at_root);
}

}  // namespace rba
