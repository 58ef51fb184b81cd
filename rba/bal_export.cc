#include "rba/bal_export.h"

namespace rba {

bool PinholeMapToBal(const Map& map, BalScene* scene, std::string* error) {
  if (map.num_keyframes() == 0) {
    *error = "BAL export: the map has no keyframe";
    return false;
  }
  for (CameraId c = 0; c < map.num_cameras(); ++c) {
    if (map.camera(c).model != CameraModel::kPinholeRadTan) {
      *error =
          "BAL export: camera " + std::to_string(c) + " is not a pinhole radial-tangential one";
      return false;
    }
  }
  // BAL's camera frame: ours turned by 180 degrees about x (down -z, y up); F is its own inverse.
  Rigid3d F;
  F.R = Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();
  BalScene out;
  out.T_world_root = map.T_root_keyframe(0) * F;  // BAL camera 0 into the map root.
  // A star: every BAL camera a child of camera 0, every point in camera 0's BAL frame.
  const Rigid3d T_bal0_root = (map.T_root_keyframe(0) * F).Inverse();
  for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
    const Camera& camera = map.camera(map.keyframe(k).camera);
    const double f = 0.5 * (camera.params[0] + camera.params[1]);
    const CameraId bal_camera = out.map.AddCamera(Camera::Bal(f, 0.0, 0.0));
    if (k == 0) {
      out.map.AddKeyframe(kInvalidKeyframe, Vector6d::Zero(), bal_camera);
    } else {
      out.map.AddKeyframe(0, LogSE3(T_bal0_root * map.T_root_keyframe(k) * F), bal_camera);
    }
    out.map.mutable_timestamp(k) = map.keyframe(k).timestamp;
  }
  for (LandmarkId i = 0; i < map.num_landmarks(); ++i) {
    out.map.AddLandmark(0, T_bal0_root * map.PositionInRoot(i));
  }
  for (const Measurement& z : map.measurements()) {
    if (z.outlier) continue;
    const Camera& camera = map.camera(map.keyframe(z.keyframe).camera);
    Eigen::Vector2d x;
    if (!camera.Unproject(z.pixel, &x)) continue;
    const double f = out.map.camera(out.map.keyframe(z.keyframe).camera).params[0];
    out.map.AddMeasurement(z.landmark, z.keyframe, Eigen::Vector2d(f * x.x(), -f * x.y()), z.sigma);
  }
  *scene = std::move(out);
  return true;
}

}  // namespace rba
