// Automatic two-view initialisation of a monocular map (PTAM's map initialisation, section 3.1
// of the paper, with ORB-SLAM's choice between a homography and an essential matrix).
//
// InitializeTwoView takes pixel matches between two images of one camera and returns the pose of
// the second camera, translation of unit length, and the matches triangulated in the first
// camera's frame, or fails with the reason (too few matches or inliers, too little parallax, an
// ambiguous pose, too few triangulated points). BuildInitialMap turns a successful result into
// a two-keyframe rba::Map and bundle adjusts it.
//
// Method:
//  1. Every pixel is undistorted to normalised coordinates (Camera::Unproject); a match whose
//     pixel does not undistort takes no further part.
//  2. H (cv::findHomography) and E (cv::findEssentialMat, focal 1, principal point 0) are
//     estimated by RANSAC on the normalised points with the threshold ransac_threshold_px / f,
//     f = (fx + fy) / 2 (OpenCV's meanings: transfer distance for H, distance to the epipolar
//     line for E).
//  3. Each model is scored symmetrically as in ORB-SLAM (not by inlier counts), with
//     sigma = ransac_threshold_px: score = sum over matches and both images of
//     (5.991 - e^2 / sigma^2) over the image errors e that pass their chi-square test (95%:
//     5.991 for H's 2-DoF transfer error, 3.841 for E's 1-DoF distance to the epipolar line; the
//     cap is 5.991 for both, which makes the scores comparable). Errors are in pixels of the
//     distorted image: H's transfer through the camera model, E's distance to the epipolar line
//     through the local Jacobian of the projection (so the distortion does not inflate the
//     noise at the image edges). A match is an inlier of a model when it passes in both images.
//     H is refitted by least squares on its inliers (kept if it scores better). H is chosen
//     when score_H / (score_H + score_E) > homography_ratio, else E.
//  4. The pose candidates (cv::decomposeHomographyMat: up to 4; cv::decomposeEssentialMat: 4)
//     each triangulate the inliers of the chosen model (midpoint of the two rays, first camera's
//     frame). A point is in front when it is ahead of both cameras along both rays and its
//     reprojection error (through the distorted camera) is below ransac_threshold_px in both
//     images. The candidate with the most points in front wins. An E pose is then refined over
//     the inliers by the Sampson error in pixels (Ceres, Huber at sigma) and re-triangulated.
//  5. The parallax of a match is the angle between its two rays with the second rotated into
//     the first camera's frame (the triangulation angle of an exactly triangulated point). The
//     median parallax is taken over the points in front (over all inliers if there are none)
//     and must exceed min_parallax_deg: a camera that stood still or only rotated fails here.
//     The result is refused as ambiguous when the second-best candidate has more than 0.75 of
//     the best's points in front. A match is valid when it is an inlier, in front, and its own
//     parallax is at least min_parallax_deg / 4; at least min_triangulated must be valid.
//
// OpenCV's RANSAC is seeded internally, so results are deterministic for given inputs.
#ifndef FRONTEND_TWO_VIEW_INITIALIZER_H_
#define FRONTEND_TWO_VIEW_INITIALIZER_H_

#include <Eigen/Core>
#include <string>
#include <vector>

#include "rba/camera.h"
#include "rba/map.h"
#include "rba/se3.h"

namespace rba {

struct TwoViewOptions {
  // RANSAC inlier threshold and the sigma of the model scores, in pixels (converted to
  // normalised units with the mean focal length); also the largest reprojection error, in each
  // image, of an accepted triangulated point.
  double ransac_threshold_px = 1.0;
  // The median triangulation angle of the points in front must exceed this (degrees); each
  // valid point needs a quarter of it.
  double min_parallax_deg = 1.0;
  int min_inliers = 50;       // Inliers of the chosen model (at least 8).
  int min_triangulated = 40;  // Valid points (in front, small reprojection error, parallax).
  // H is chosen when score_H / (score_H + score_E) > this (ORB-SLAM's rule), else E.
  double homography_ratio = 0.45;

  // False, with the field and value at fault in *error, if an option is invalid.
  bool Check(std::string* error) const;
};

struct TwoViewResult {
  bool success = false;
  std::string model;   // "homography" or "essential" once the models were scored.
  std::string reason;  // Why it failed, e.g. "median parallax 0.2 deg < 1 deg (...)".
  // Pose of the second camera in the first camera's frame, |t| = 1 (the first baseline sets
  // the map's scale).
  Rigid3d T_first_second;
  // Per match: the triangulated point in the first camera's frame (zero where not valid), and
  // whether the match is an inlier of the chosen model that triangulated well.
  std::vector<Eigen::Vector3d> points_first;
  std::vector<bool> valid;
  int num_inliers = 0;  // Of the chosen model.
  int num_valid = 0;
  double median_parallax_deg = 0.0;
  double score_homography = 0.0;
  double score_essential = 0.0;
  // On failure, the fields hold what was computed before the check that failed.
};

// Matches are pixel positions in the two images (distorted, as detected); the camera must be a
// pinhole model (Camera::Unproject undistorts them). pixels_first and pixels_second must have
// the same size (CHECK).
TwoViewResult InitializeTwoView(const Camera& camera,
                                const std::vector<Eigen::Vector2d>& pixels_first,
                                const std::vector<Eigen::Vector2d>& pixels_second,
                                const TwoViewOptions& options);

// The bundle-adjusted initial map of a successful result: *map is replaced by one camera,
// keyframe 0 (the root) and keyframe 1 (its child, twist LogSE3(result.T_first_second)), one
// landmark per valid match, referred to keyframe 0, measured in both keyframes with sigma 1 px.
// Adjust runs with a Huber loss (scale 1 sigma), dense Schur and the scale anchor (|rho| of
// keyframe 1 is held, so |t| stays close to 1; see rba/bundle_adjuster.h).
// *landmark_of_match gets the landmark of each match, -1 where the match is not valid.
// Returns false with *error if the result did not succeed, does not fit the matches, or the
// adjustment failed.
bool BuildInitialMap(const Camera& camera, const std::vector<Eigen::Vector2d>& pixels_first,
                     const std::vector<Eigen::Vector2d>& pixels_second, const TwoViewResult& result,
                     Map* map, std::vector<int>* landmark_of_match, std::string* error);

}  // namespace rba

#endif  // FRONTEND_TWO_VIEW_INITIALIZER_H_
