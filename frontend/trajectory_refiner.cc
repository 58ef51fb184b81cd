#include "frontend/trajectory_refiner.h"

#include <glog/logging.h>

#include <algorithm>
#include <chrono>
#include <thread>

namespace rba {

static_assert(sizeof(FrameMatch) == 16, "a frame's match is documented as 16 bytes");

TrajectoryRefinement RefineTrajectory(const Map& map, const Camera& camera,
                                      const std::vector<TrackedFrameRecord>& records,
                                      const TrajectoryRefinerOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  TrajectoryRefinement out;
  // Every keyframe's pose and every landmark's position in the root, once (parents come
  // before their children).
  std::vector<Rigid3d> T_root_keyframe(map.num_keyframes());
  for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
    const KeyframeId parent = map.keyframe(k).parent;
    T_root_keyframe[k] = parent == kInvalidKeyframe
                             ? Rigid3d::Identity()
                             : T_root_keyframe[parent] * map.T_parent_keyframe(k);
  }
  std::vector<Eigen::Vector3d> p_root(map.num_landmarks());
  for (LandmarkId l = 0; l < map.num_landmarks(); ++l) {
    const Landmark& lm = map.landmark(l);
    if (!lm.removed) p_root[l] = T_root_keyframe[lm.reference] * lm.position;
  }
  // Each record on its own; parts of the records in threads, the counts summed after.
  out.poses.resize(records.size());
  enum Kind : char { kKeyframe, kOptimised, kAnchored };
  std::vector<char> kind(records.size(), kAnchored);
  auto refine_part = [&](size_t begin, size_t end) {
    std::vector<PoseObservation> observations;
    for (size_t i = begin; i < end; ++i) {
      const TrackedFrameRecord& record = records[i];
      if (record.keyframe != kInvalidKeyframe) {
        CHECK_LT(record.keyframe, map.num_keyframes());
        out.poses[i] = {record.timestamp, T_root_keyframe[record.keyframe]};
        kind[i] = kKeyframe;
        continue;
      }
      CHECK_LT(record.latest, map.num_keyframes());
      // The tracked pose relative to its keyframe, that keyframe as the adjustment left it.
      const Rigid3d T_camera_root =
          record.T_camera_latest * T_root_keyframe[record.latest].Inverse();
      observations.clear();
      for (const FrameMatch& match : record.matches) {
        if (match.landmark == kInvalidLandmark) continue;  // Culled in a join.
        CHECK_LT(match.landmark, map.num_landmarks());
        if (map.landmark(match.landmark).removed) continue;
        observations.push_back({p_root[match.landmark], Eigen::Vector2d(match.x, match.y),
                                static_cast<double>(1 << match.level)});
      }
      Rigid3d T = T_camera_root;
      if (static_cast<int>(observations.size()) >= options.min_matches) {
        const PoseResult pose = OptimizePose(camera, observations, T_camera_root, options.pose);
        if (pose.success && pose.num_inliers >= options.min_matches) {
          T = pose.T_camera_reference;
          kind[i] = kOptimised;
        }
      }
      out.poses[i] = {record.timestamp, T.Inverse()};
    }
  };
  const size_t parts =
      std::min<size_t>(std::max(1, options.num_threads), std::max<size_t>(1, records.size()));
  std::vector<std::thread> threads;
  for (size_t part = 1; part < parts; ++part) {
    threads.emplace_back(refine_part, records.size() * part / parts,
                         records.size() * (part + 1) / parts);
  }
  refine_part(0, records.size() / parts);
  for (std::thread& thread : threads) thread.join();
  for (char k : kind) {
    ++(k == kKeyframe ? out.keyframes : k == kOptimised ? out.optimised : out.anchored);
  }
  out.milliseconds =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  return out;
}

}  // namespace rba
