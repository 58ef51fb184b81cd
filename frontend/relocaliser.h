// Relocalisation after any motion (issue 11): a lost camera is placed again from its image
// alone, by matching the ORB descriptors of its corners to the map's landmarks, not by
// comparing small images (PTAM's relocaliser, which finds the camera only where it has been).
//
//  1. Each corner's descriptor is looked up among every landmark's descriptor (its newest
//     keyframe view, FrontendMap::appearance) in an OpenCV FLANN LSH index; a match needs
//     at most max_distance bits and a second-best landmark at least 1/ratio as far.
//  2. The matched landmarks vote for the keyframes that measure them; the most voted
//     keyframes are tried in turn, each with the matches to the landmarks of itself and of its
//     most covisible keyframes (the place it saw).
//  3. A pose by PnP in RANSAC (cv::solvePnPRansac on undistorted normalised points), then the
//     tracker's robust pose optimiser on the RANSAC inliers; accepted with min_inliers or more.
//     With fewer (at least min_pnp_inliers), the place's landmarks are projected at the pose
//     and paired with the corners near their projections by descriptor, and the pose
//     optimised again on all of them must hold min_inliers (ORB-SLAM's guided second round):
//     a view that shares few distinctive descriptors with the map is placed all the same.
//
// The index is rebuilt when the map has grown by a tenth since it was built, and the landmarks
// added since are compared one by one, so a relocaliser can be asked every frame while lost.
#ifndef FRONTEND_RELOCALISER_H_
#define FRONTEND_RELOCALISER_H_

#include <Eigen/Core>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "frontend/feature_detector.h"
#include "frontend/frontend_map.h"
#include "frontend/orb_descriptors.h"
#include "rba/se3.h"

namespace cv {
namespace flann {
class Index;
}  // namespace flann
}  // namespace cv

namespace rba {

struct RelocaliserOptions {
  int max_distance = 64;         // Bits, of 256, for a descriptor match.
  double ratio = 0.8;            // Best distance under ratio x second best.
  int candidate_keyframes = 5;   // Keyframes tried, most voted first.
  int covisible_keyframes = 10;  // Of each candidate, whose landmarks join its matches.
  double ransac_threshold_px = 4.0;
  int ransac_iterations = 300;
  int min_inliers = 30;  // Of the refined pose, for a relocalisation to count.
  // A candidate whose matches give a pose with fewer inliers, but at least these, has the
  // landmarks of its place projected at that pose and paired with the corners there by
  // descriptor, and its pose optimised again on all of them: with min_inliers then, it counts.
  int min_pnp_inliers = 12;
  // After a pose is found, the landmarks of the place are projected at it and each is paired
  // with the corner nearest its projection (within ransac_threshold_px at the corner's level)
  // that matches its descriptor (max_distance): Relocalisation::inlier_matches then holds
  // those too (for joining maps, which pair landmarks by corner).
  bool project_landmarks = false;
  bool Check(std::string* error) const;
};

// A landmark of the map matched to a corner of the frame, an inlier of the placed pose.
struct RelocalisationInlier {
  LandmarkId landmark = kInvalidLandmark;
  int corner = -1;                                   // Index into the frame's corners.
  Eigen::Vector3d p_root = Eigen::Vector3d::Zero();  // The landmark in the map's root frame.
};

struct Relocalisation {
  bool success = false;
  Rigid3d T_root_camera;                   // The camera in the map's root frame.
  KeyframeId keyframe = kInvalidKeyframe;  // The candidate that placed it (nearest in view).
  int matches = 0;                         // Descriptor matches over the whole map.
  int inliers = 0;                         // Of the refined pose.
  // The landmark-corner pairs of those inliers (when success; a landmark matched at two corners
  // once), then, with project_landmarks, those found at the pose: what two maps that place the
  // same frame have in common (frontend/map_join.h). One pair per corner and per landmark.
  std::vector<RelocalisationInlier> inlier_matches;
  // The descriptor matches' pose had too few inliers and the place's projected landmarks made
  // up the rest (min_pnp_inliers): inlier_matches holds those found at the pose already.
  bool guided = false;
  int candidates_tried = 0;
  double milliseconds = 0.0;
};

class Relocaliser {
 public:
  explicit Relocaliser(const RelocaliserOptions& options);
  ~Relocaliser();
  Relocaliser(const Relocaliser&) = delete;
  Relocaliser& operator=(const Relocaliser&) = delete;

  // Places a frame with `corners` (as DetectCorners gives them) and their `descriptors` in
  // `map`.
  Relocalisation Relocalise(const FrontendMap& map, const std::vector<Corner>& corners,
                            const CornerDescriptors& descriptors);

 private:
  struct Match {
    LandmarkId landmark;
    int corner;
  };
  void UpdateIndex(const FrontendMap& map);
  std::vector<Match> MatchCorners(const FrontendMap& map, const CornerDescriptors& descriptors);
  // The pose from the matches to landmarks seen from `candidate` or its covisible keyframes,
  // confirmed by the place's landmarks projected at it when those matches alone are too few.
  bool TryCandidate(const FrontendMap& map, KeyframeId candidate,
                    const std::vector<Corner>& corners, const CornerDescriptors& descriptors,
                    const std::vector<Match>& matches, Relocalisation* result) const;
  // project_landmarks: the landmarks of the candidate's place found at the pose, appended.
  void AddProjectedMatches(const FrontendMap& map, const std::vector<Corner>& corners,
                           const CornerDescriptors& descriptors, Relocalisation* result) const;

  RelocaliserOptions options_;
  cv::Mat indexed_descriptors_;  // One 32-byte row per indexed landmark.
  std::vector<LandmarkId> indexed_landmarks_;
  std::unique_ptr<cv::flann::Index> index_;
  size_t landmarks_at_build_ = 0;  // map.num_landmarks() when the index was built.
};

}  // namespace rba

#endif  // FRONTEND_RELOCALISER_H_
