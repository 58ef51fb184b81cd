// The join of two segments' maps (issue 11): when one frame is placed in both maps by their
// relocalisers, the corners that both placements hold as inliers give 3D-3D correspondences
// between the maps' landmarks; their Sim(3) (RANSAC, rba/sim3_ransac.h) moves the newer map into
// the older one.
//
//  - EstimateJoin: the correspondences, the similarity, and the checks that make a wrong join
//    unlikely (a join cannot be undone): many correspondences, most of them inliers, a tight fit,
//    and the two placements of the camera agreeing once the similarity is applied.
//  - AppendJoinedMap: the newer map appended to the older, scaled into its units. Every
//    keyframe pose is a twist relative to its parent and every landmark is stored in its
//    keyframe, so the similarity acts only on the newer root's link (hung under the older map's
//    keyframe that placed the frame) and, through its scale, on every translation and landmark
//    position. The landmarks the similarity found twice are fused: the newer one's
//    measurements go to the older one.
#ifndef FRONTEND_MAP_JOIN_H_
#define FRONTEND_MAP_JOIN_H_

#include <string>
#include <utility>
#include <vector>

#include "frontend/frontend_map.h"
#include "frontend/relocaliser.h"
#include "rba/se3.h"
#include "rba/sim3_ransac.h"
#include "rba/trajectory_io.h"

namespace rba {

struct MapJoinOptions {
  // Landmark pairs (corners placed in both maps), and of them Sim(3) inliers, at least.
  int min_pairs = 30;
  // Sim(3) inliers over the pairs, at least.
  double min_inlier_share = 0.7;
  // The inliers' rms residual over the target points' median distance from their centroid, at
  // most.
  double max_rms_share = 0.03;
  // The camera placed in the older map and in the newer one moved by the similarity: at most
  // this far apart in rotation, and in position as a share of the median distance from the
  // camera to the inlier landmarks.
  double max_rotation_deg = 3.0;
  double max_position_share = 0.05;
  // Two joins of the same maps agree (JoinsAgree) when their scales differ by at most this
  // share, besides the rotation and position bounds above.
  double max_scale_change = 0.05;
  Sim3RansacOptions ransac;
  bool Check(std::string* error) const;
};

struct MapJoin {
  Similarity3 older_from_newer;  // p_older_root = S * p_newer_root.
  // The older map's keyframe that placed the frame: the newer root's parent after the join.
  KeyframeId attach = kInvalidKeyframe;
  // The landmarks of both maps that are one point (newer, older): the Sim(3) inliers.
  std::vector<std::pair<LandmarkId, LandmarkId>> fused;
  int pairs = 0;              // Landmark pairs tried.
  double rms = 0.0;           // Of the inliers, older map units.
  double rotation_deg = 0.0;  // The cameras' disagreement (see MapJoinOptions).
  double position_share = 0.0;
  Rigid3d T_newer_root_camera;  // The frame's camera in the newer map,
  double depth = 0.0;           // and its median distance to the inliers, older map units.
};

// The join from one frame placed in both maps (`in_older`, `in_newer`: their relocalisations
// of the same corners). False with the reason when the placements share too little or any
// check fails.
bool EstimateJoin(const Relocalisation& in_older, const Relocalisation& in_newer,
                  const MapJoinOptions& options, MapJoin* join, std::string* why_not);

// Whether `second`, a join of the same two maps at another frame, confirms `first`: its camera
// moved by either similarity lands in the same place (within max_rotation_deg and
// max_position_share of its depth), and their scales differ by at most max_scale_change. False
// with the disagreement in *why_not.
bool JoinsAgree(const MapJoin& first, const MapJoin& second, const MapJoinOptions& options,
                std::string* why_not);

// The newer map's ids in the older map after AppendJoinedMap.
struct JoinedIds {
  std::vector<KeyframeId> keyframes;  // Per newer keyframe.
  std::vector<LandmarkId> landmarks;  // Per newer landmark (kInvalidLandmark: it was culled).
};

// Appends `newer` (keyframes with their images, landmarks, measurements with their outlier
// flags) to `older` as `join` says. Both maps must be relative-frame maps (not global_frame)
// with the same camera.
JoinedIds AppendJoinedMap(const FrontendMap& newer, const MapJoin& join, FrontendMap* older);

// A pose of the newer map moved into the older map by the similarity (rotation composed,
// position transformed): T_older_root_x.
Rigid3d MovePose(const Similarity3& older_from_newer, const Rigid3d& T_newer_root_x);

}  // namespace rba

#endif  // FRONTEND_MAP_JOIN_H_
