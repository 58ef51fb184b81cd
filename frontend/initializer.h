// Monocular two-view initialisation from a frame sequence: the corners of a reference frame
// followed by pyramidal Lucas-Kanade (forward-backward checked), renewed when too few tracks are
// left or too many frames have passed, and InitializeTwoView (frontend/two_view_initializer.h)
// tried once enough frames have passed. Its result is the initial map's content; SlamSystem
// builds the frontend map from it.
#ifndef FRONTEND_INITIALIZER_H_
#define FRONTEND_INITIALIZER_H_

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "frontend/slam_options.h"
#include "rba/camera.h"
#include "rba/se3.h"

namespace rba {

// Two keyframes: the reference frame (keyframe 0) and the frame that initialised (keyframe 1).
struct InitialMap {
  cv::Mat reference_image;
  double reference_timestamp = 0.0;
  int reference_frame = 0;                              // Its frame index.
  Vector6d twist_reference_current = Vector6d::Zero();  // Keyframe 1's twist from keyframe 0.
  // The landmarks: their pixels in both frames and positions in the reference frame.
  std::vector<Eigen::Vector2d> reference_pixels, current_pixels;
  std::vector<Eigen::Vector3d> points_reference;
  std::string model;  // "homography" or "essential".
  double median_parallax_deg = 0.0;
};

class Initializer {
 public:
  Initializer(const Camera& camera, const SlamOptions& options);

  // Takes in frame `frame_index`; true when it initialised (fills *initial). message() says
  // where it stands either way.
  bool ProcessFrame(const cv::Mat& gray, double timestamp, int frame_index, InitialMap* initial);
  const std::string& message() const { return message_; }

 private:
  void Reset(const cv::Mat& gray, double timestamp, int frame_index);
  // Follows the tracks into `gray`, dropping those that fail; true if enough are left.
  bool FollowTracks(const cv::Mat& gray);

  Camera camera_;
  SlamOptions options_;
  std::string message_ = "no frame yet";
  std::string last_failure_;
  cv::Mat reference_, previous_;
  double reference_timestamp_ = 0.0;
  int reference_frame_ = 0;
  std::vector<cv::Point2f> reference_points_, previous_points_;
};

}  // namespace rba

#endif  // FRONTEND_INITIALIZER_H_
