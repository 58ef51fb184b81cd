// The relative-frame map: keyframes in a tree, each posed relative to its parent; landmarks
// stored in the coordinates of their reference keyframe; image measurements. It is the one
// source of truth that every adjuster reads and writes; it knows nothing of threads or images.
//
// A global-frame map is the same structure with a star tree: every keyframe is a child of the
// root and every landmark refers to the root, so that the root's frame is the world frame.
#ifndef RBA_MAP_H_
#define RBA_MAP_H_

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "rba/camera.h"
#include "rba/id.h"
#include "rba/se3.h"

namespace rba {

struct Keyframe {
  KeyframeId parent = kInvalidKeyframe;  // kInvalidKeyframe for the root.
  // T_parent_keyframe as a twist [rho; phi]; zero (and unused) for the root.
  Vector6d twist_parent_keyframe = Vector6d::Zero();
  CameraId camera = 0;
  int depth = 0;  // Number of links to the root.
  std::vector<KeyframeId> children;
  double timestamp = 0.0;
};

struct Landmark {
  KeyframeId reference = kInvalidKeyframe;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // In the reference keyframe's frame.
  bool removed = false;  // Culled: its measurements are flagged as outliers.
};

struct Measurement {
  LandmarkId landmark = kInvalidLandmark;
  KeyframeId keyframe = kInvalidKeyframe;
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
  double sigma = 1.0;  // Measurement standard deviation in pixels (2^level for pyramid levels).
  bool outlier = false;
};

class Map {
 public:
  CameraId AddCamera(const Camera& camera);
  // The first keyframe added is the root and must have parent kInvalidKeyframe.
  KeyframeId AddKeyframe(KeyframeId parent, const Vector6d& twist_parent_keyframe,
                         CameraId camera = 0);
  LandmarkId AddLandmark(KeyframeId reference, const Eigen::Vector3d& position);
  // Returns the measurement's index. A measurement of a culled landmark is an outlier.
  size_t AddMeasurement(LandmarkId landmark, KeyframeId keyframe, const Eigen::Vector2d& pixel,
                        double sigma = 1.0);
  // Culls landmarks: flags them removed and all their measurements as outliers. Ids stay valid.
  void RemoveLandmarks(const std::vector<LandmarkId>& ids);

  KeyframeId root() const { return keyframes_.empty() ? kInvalidKeyframe : KeyframeId(0); }
  size_t num_cameras() const { return cameras_.size(); }
  size_t num_keyframes() const { return keyframes_.size(); }
  size_t num_landmarks() const { return landmarks_.size(); }
  size_t num_measurements() const { return measurements_.size(); }

  const std::vector<Camera>& cameras() const { return cameras_; }
  const std::vector<Keyframe>& keyframes() const { return keyframes_; }
  const std::vector<Landmark>& landmarks() const { return landmarks_; }
  const std::vector<Measurement>& measurements() const { return measurements_; }
  const Keyframe& keyframe(KeyframeId id) const { return keyframes_[id]; }
  const Landmark& landmark(LandmarkId id) const { return landmarks_[id]; }
  const Camera& camera(CameraId id) const { return cameras_[id]; }
  // Indices into measurements() of a keyframe's and of a landmark's measurements, in the order
  // they were added (outliers included), so that a selection, a culling or a search near one
  // keyframe costs what that keyframe holds, not what the map holds.
  const std::vector<size_t>& keyframe_measurements(KeyframeId id) const {
    return keyframe_measurements_[id];
  }
  const std::vector<size_t>& landmark_measurements(LandmarkId id) const {
    return landmark_measurements_[id];
  }
  // The landmarks stored in a keyframe's frame (reference == id), culled ones included, in the
  // order they were added.
  const std::vector<LandmarkId>& keyframe_landmarks(KeyframeId id) const {
    return keyframe_landmarks_[id];
  }

  // Values may be edited in place; the structure (parents, references, a measurement's
  // landmark and keyframe) may not.
  Camera& mutable_camera(CameraId id) { return cameras_[id]; }
  Vector6d& mutable_twist(KeyframeId id) { return keyframes_[id].twist_parent_keyframe; }
  Eigen::Vector3d& mutable_position(LandmarkId id) { return landmarks_[id].position; }
  Measurement& mutable_measurement(size_t index) { return measurements_[index]; }
  double& mutable_timestamp(KeyframeId id) { return keyframes_[id].timestamp; }

  Rigid3d T_parent_keyframe(KeyframeId id) const {
    return ExpSE3(keyframes_[id].twist_parent_keyframe);
  }
  // Pose of a keyframe in the root frame, composed along its chain to the root.
  Rigid3d T_root_keyframe(KeyframeId id) const;
  // T_a_b for any two keyframes, through their lowest common ancestor.
  Rigid3d T_a_b(KeyframeId a, KeyframeId b) const;
  // Landmark position in the root frame.
  Eigen::Vector3d PositionInRoot(LandmarkId id) const;

  // Lowest common ancestor of a and b in the keyframe tree.
  KeyframeId LowestCommonAncestor(KeyframeId a, KeyframeId b) const;

 private:
  friend Map Reexpress(const Map& map, const std::vector<KeyframeId>& new_parents,
                       const std::vector<KeyframeId>& new_references, std::string* error);

  std::vector<Camera> cameras_;
  std::vector<Keyframe> keyframes_;
  std::vector<Landmark> landmarks_;
  std::vector<Measurement> measurements_;
  std::vector<std::vector<size_t>> keyframe_measurements_;
  std::vector<std::vector<size_t>> landmark_measurements_;
  std::vector<std::vector<LandmarkId>> keyframe_landmarks_;
};

// The same scene in another tree: each keyframe re-posed relative to new_parents[k] and each
// landmark re-expressed in new_references[i]. Poses and positions are preserved exactly (up to
// rounding); new_parents must form a tree rooted at the map's root, with parents before
// children in id order. Returns an empty map and sets *error if they do not.
Map Reexpress(const Map& map, const std::vector<KeyframeId>& new_parents,
              const std::vector<KeyframeId>& new_references, std::string* error = nullptr);

// The global-frame twin: star tree, landmarks in the root (world) frame.
Map ToGlobalFrame(const Map& map);

// Per-keyframe parents and per-landmark references of a map (inputs to Reexpress).
std::vector<KeyframeId> Parents(const Map& map);
std::vector<KeyframeId> References(const Map& map);

}  // namespace rba

#endif  // RBA_MAP_H_
