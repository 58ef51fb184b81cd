// Small geometry of the frontend as free functions: midpoint triangulation of two rays, the
// affine warp of a landmark's patch between two views, and the image summaries the tracker
// compares (the median, PTAM's small blurry image).
#ifndef FRONTEND_GEOMETRY_H_
#define FRONTEND_GEOMETRY_H_

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <vector>

#include "rba/camera.h"
#include "rba/se3.h"

namespace rba {

struct MidpointTriangulation {
  bool success = false;       // False for (nearly) parallel rays.
  Eigen::Vector3d point_a;    // The midpoint of the closest points, in frame a.
  double parallax_deg = 0.0;  // Angle between the two rays.
};

// The point nearest to two rays: ray_a from the origin of frame a, ray_b from the origin of frame
// b (both directions in their own frame, any length), T_b_a mapping a into b.
MidpointTriangulation TriangulateMidpoint(const Eigen::Vector3d& ray_a,
                                          const Eigen::Vector3d& ray_b, const Rigid3d& T_b_a);

// Affine map d(camera pixel) / d(source pixel) for a fronto-parallel patch around a point at
// p_source in a source view, seen by a camera at T_camera_source (pinhole-radtan `camera`).
Eigen::Matrix2d PatchWarp(const Camera& camera, const Eigen::Vector3d& p_source,
                          const Rigid3d& T_camera_source);

// The middle element (the upper one of an even count); 0 for none.
double Median(std::vector<double> values);

// PTAM's small blurry image of a grey frame: 40x30, blurred (sigma 2.5), zero mean, CV_32F.
cv::Mat SmallBlurryImage(const cv::Mat& gray);

}  // namespace rba

#endif  // FRONTEND_GEOMETRY_H_
