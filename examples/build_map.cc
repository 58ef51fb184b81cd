// Builds an rba::Map from camera poses and 3D points known beforehand (a rig, GPS, another
// reconstruction), adds the pixel measurements, adjusts it and reads the results back; links
// rba::rba only. The conventions are those of README's "Build a map from your own cameras and
// points":
//  - the root keyframe (the first one added) is the map's world: every pose and position is
//    expressed in its frame, so poses from another world are given relative to it;
//  - a keyframe's twist [rho; phi] is exp() of T_parent_keyframe, camera to parent;
//  - a landmark's position is in the coordinates of its reference keyframe;
//  - the gauge: the root is held; with BundleAdjusterOptions::known_first_keyframes = n the
//    poses of keyframes 0 .. n-1 are held too (known, metric); otherwise, with fix_scale, only
//    the distance from the root to its first child is.
// Here the measurements are made up from the true scene with pixel noise, and the adjustment
// starts from poses and points offset from the truth; it exits 1 unless it recovers them.
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "rba/bundle_adjuster.h"
#include "rba/keyframe_tree.h"
#include "rba/map.h"

int main() {
  // Your cameras (camera to world) and points, in a world of your own.
  std::vector<rba::Rigid3d> T_world_camera;
  for (int k = 0; k < 6; ++k) {
    T_world_camera.push_back({rba::ExpSO3(Eigen::Vector3d(0.0, 0.03 * (2 - k), 0.0)),
                              Eigen::Vector3d(10.0 + 0.5 * k, 2.0, 0.0)});
  }
  std::vector<Eigen::Vector3d> points_world;
  for (int i = 0; i < 96; ++i) {
    points_world.emplace_back(10.0 + 0.35 * (i % 8), 0.8 + 0.5 * (i / 8 % 6), 4.0 + 2.0 * (i / 48));
  }
  const rba::Camera camera = rba::Camera::PinholeRadTan(500, 500, 320, 240);
  std::mt19937 random(7);
  std::normal_distribution<double> noise(0.0, 1.0);

  // Camera 0 becomes the root, so the map's world is camera 0's frame.
  const rba::Rigid3d T_world_root = T_world_camera[0];
  rba::Map map;
  const rba::CameraId camera_id = map.AddCamera(camera);
  for (size_t k = 0; k < T_world_camera.size(); ++k) {
    // A star tree (every keyframe a child of the root); poses 0 and 1 are known exactly, the
    // others start some 10 cm and 1 degree off.
    rba::Vector6d offset = rba::Vector6d::Zero();
    for (int d = 0; d < 6 && k > 1; ++d) offset(d) = (d < 3 ? 0.1 : 0.02) * noise(random);
    const rba::Rigid3d T_root_camera = T_world_root.Inverse() * T_world_camera[k];
    if (k == 0) {
      map.AddKeyframe(rba::kInvalidKeyframe, rba::Vector6d::Zero(), camera_id);
    } else {
      map.AddKeyframe(map.root(), rba::LogSE3(T_root_camera) + offset, camera_id);
    }
  }
  for (size_t i = 0; i < points_world.size(); ++i) {
    const Eigen::Vector3d offset(noise(random), noise(random), noise(random));
    const rba::LandmarkId landmark =
        map.AddLandmark(map.root(), T_world_root.Inverse() * points_world[i] + 0.05 * offset);
    for (size_t k = 0; k < T_world_camera.size(); ++k) {
      Eigen::Vector2d pixel;
      if (!camera.Project(T_world_camera[k].Inverse() * points_world[i], &pixel) || pixel.x() < 0 ||
          pixel.x() > 640 || pixel.y() < 0 || pixel.y() > 480) {
        continue;  // Not seen by camera k.
      }
      const Eigen::Vector2d measured = pixel + 0.5 * Eigen::Vector2d(noise(random), noise(random));
      map.AddMeasurement(landmark, static_cast<rba::KeyframeId>(k), measured, /*sigma=*/0.5);
    }
  }

  // The position error of the cameras against the truth, in your world (metres).
  auto camera_rmse = [&](const rba::Map& m) {
    double sum = 0.0;
    for (rba::KeyframeId k = 0; k < m.num_keyframes(); ++k) {
      const rba::Rigid3d T_world_k = T_world_root * m.T_root_keyframe(k);
      sum += (T_world_k.t - T_world_camera[k].t).squaredNorm();
    }
    return std::sqrt(sum / m.num_keyframes());
  };

  // Relative-frame BA: the same scene in a covisibility tree, landmarks in their first
  // observers. The poses of keyframes 0 and 1 are known: held, they fix the metric scale.
  rba::Map relative = rba::ToRelativeFrame(map);
  rba::BundleAdjusterOptions options;
  options.known_first_keyframes = 2;
  rba::AdjustmentSummary summary;
  std::string error;
  if (!rba::Adjust(options, rba::ProblemSelection(), &relative, &summary, &error)) {
    std::fprintf(stderr, "%s\n", error.c_str());
    return 1;
  }
  std::printf("%s\n", summary.BriefReport().c_str());
  const double before = camera_rmse(map), after = camera_rmse(relative);
  std::printf("camera position rmse: %.4f m before, %.4f m after\n", before, after);
  const Eigen::Vector3d p = T_world_root * relative.PositionInRoot(0);
  std::printf("point 0: %.4f %.4f %.4f (true %.4f %.4f %.4f)\n", p.x(), p.y(), p.z(),
              points_world[0].x(), points_world[0].y(), points_world[0].z());
  return after < 0.25 * before ? 0 : 1;
}
