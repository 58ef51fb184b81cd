#include "frontend/initializer.h"

#include <algorithm>
#include <opencv2/video/tracking.hpp>

#include "frontend/feature_detector.h"
#include "frontend/two_view_initializer.h"
#include "rba/map.h"

namespace rba {

Initializer::Initializer(const Camera& camera, const SlamOptions& options)
    : camera_(camera), options_(options) {}

void Initializer::Reset(const cv::Mat& gray, double timestamp, int frame_index) {
  reference_ = gray.clone();
  previous_ = reference_;
  reference_timestamp_ = timestamp;
  reference_frame_ = frame_index;
  const ImagePyramid pyramid = ImagePyramid::Build(gray, 1);
  FeatureDetectorOptions detector = options_.detector;
  detector.num_levels = 1;
  std::vector<Corner> corners = DetectCorners(pyramid, detector);
  std::sort(corners.begin(), corners.end(),
            [](const Corner& a, const Corner& b) { return a.score > b.score; });
  if (static_cast<int>(corners.size()) > options_.init_corners) {
    corners.resize(options_.init_corners);
  }
  reference_points_.clear();
  for (const Corner& c : corners) reference_points_.emplace_back(c.position.x(), c.position.y());
  previous_points_ = reference_points_;
}

bool Initializer::FollowTracks(const cv::Mat& gray) {
  // Track the reference corners from the previous frame, with a forward-backward check.
  std::vector<cv::Point2f> next, back;
  std::vector<uchar> status, status_back;
  std::vector<float> err;
  cv::calcOpticalFlowPyrLK(previous_, gray, previous_points_, next, status, err, cv::Size(21, 21),
                           3);
  cv::calcOpticalFlowPyrLK(gray, previous_, next, back, status_back, err, cv::Size(21, 21), 3);
  std::vector<cv::Point2f> kept_reference, kept_next;
  for (size_t i = 0; i < next.size(); ++i) {
    const bool inside =
        next[i].x >= 0 && next[i].y >= 0 && next[i].x < gray.cols - 1 && next[i].y < gray.rows - 1;
    if (status[i] && status_back[i] && inside && cv::norm(back[i] - previous_points_[i]) < 0.5) {
      kept_reference.push_back(reference_points_[i]);
      kept_next.push_back(next[i]);
    }
  }
  reference_points_ = kept_reference;
  previous_points_ = kept_next;
  previous_ = gray.clone();
  if (static_cast<int>(kept_next.size()) < options_.init_min_tracks) {
    message_ = "initialisation tracks lost (" + std::to_string(kept_next.size()) + " left)";
    return false;
  }
  return true;
}

bool Initializer::ProcessFrame(const cv::Mat& gray, double timestamp, int frame_index,
                               InitialMap* initial) {
  if (reference_.empty() || frame_index - reference_frame_ > options_.init_max_frames ||
      static_cast<int>(previous_points_.size()) < options_.init_min_tracks) {
    Reset(gray, timestamp, frame_index);
    message_ = "collecting parallax from reference frame " + std::to_string(reference_frame_);
    if (!last_failure_.empty()) message_ += "; last attempt: " + last_failure_;
    return false;
  }
  if (!FollowTracks(gray)) return false;
  if (frame_index - reference_frame_ < options_.init_min_frames) return false;
  std::vector<Eigen::Vector2d> first, second;
  for (size_t i = 0; i < previous_points_.size(); ++i) {
    first.emplace_back(reference_points_[i].x, reference_points_[i].y);
    second.emplace_back(previous_points_[i].x, previous_points_[i].y);
  }
  const TwoViewResult two_view = InitializeTwoView(camera_, first, second, options_.two_view);
  if (!two_view.success) {
    last_failure_ = two_view.reason;
    message_ = "not initialised: " + two_view.reason;
    return false;
  }
  Map map;
  std::vector<int> landmark_of_match;
  std::string error;
  if (!BuildInitialMap(camera_, first, second, two_view, &map, &landmark_of_match, &error)) {
    message_ = "not initialised: " + error;
    return false;
  }
  *initial = InitialMap();
  initial->reference_image = reference_;
  initial->reference_timestamp = reference_timestamp_;
  initial->reference_frame = reference_frame_;
  initial->twist_reference_current = map.keyframe(1).twist_parent_keyframe;
  for (size_t i = 0; i < first.size(); ++i) {
    if (landmark_of_match[i] < 0) continue;
    const Landmark& lm = map.landmark(landmark_of_match[i]);
    initial->reference_pixels.push_back(first[i]);
    initial->current_pixels.push_back(second[i]);
    initial->points_reference.push_back(map.T_root_keyframe(lm.reference) * lm.position);
  }
  initial->model = two_view.model;
  initial->median_parallax_deg = two_view.median_parallax_deg;
  reference_.release();
  previous_.release();
  return true;
}

}  // namespace rba
