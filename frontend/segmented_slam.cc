#include "frontend/segmented_slam.h"

#include <glog/logging.h>

#include <cmath>
#include <utility>

namespace rba {

bool SegmentedSlamOptions::Check(std::string* error) const {
  if (!(new_segment_after_seconds > 0.0) || !std::isfinite(new_segment_after_seconds)) {
    *error = "new_segment_after_seconds must be finite and > 0, got " +
             std::to_string(new_segment_after_seconds);
    return false;
  }
  return true;
}

SegmentedSlam::SegmentedSlam(const Camera& camera, const SlamOptions& slam_options,
                             MapAdjusterFactory adjuster_factory,
                             const SegmentedSlamOptions& options)
    : camera_(camera),
      slam_options_(slam_options),
      adjuster_factory_(std::move(adjuster_factory)),
      options_(options) {
  std::string error;
  CHECK(options_.Check(&error)) << error;
  CHECK(slam_options_.Check(&error)) << error;
}

std::unique_ptr<SegmentedSlam> SegmentedSlam::Create(const Camera& camera,
                                                     const SlamOptions& slam_options,
                                                     MapAdjusterFactory adjuster_factory,
                                                     const SegmentedSlamOptions& options,
                                                     std::string* error) {
  if (!options.Check(error)) return nullptr;
  // The first segment's system is built here, so that a camera or option it refuses is
  // reported now.
  std::unique_ptr<SlamSystem> first =
      SlamSystem::Create(camera, slam_options, adjuster_factory, error);
  if (first == nullptr) return nullptr;
  auto segmented =
      std::make_unique<SegmentedSlam>(camera, slam_options, std::move(adjuster_factory), options);
  segmented->segments_.emplace_back();
  segmented->segments_.back().slam = std::move(first);
  segmented->current_ = 0;
  return segmented;
}

void SegmentedSlam::StartSegment() {
  segments_.emplace_back();
  segments_.back().slam = std::make_unique<SlamSystem>(camera_, slam_options_, adjuster_factory_);
  current_ = static_cast<int>(segments_.size()) - 1;
}

void SegmentedSlam::Place(int s, const FrameResult& result, double timestamp, int frame_index) {
  Segment& segment = segments_[s];
  if (segment.first_frame < 0) segment.first_frame = frame_index;
  segment.last_frame = frame_index;
  segment.trajectory.push_back({timestamp, result.T_world_camera});
  segment.frame_indices.push_back(frame_index);
  last_placed_timestamp_ = timestamp;
  ++frames_placed_;
}

bool SegmentedSlam::LoadMap(Map map, const std::vector<cv::Mat>& keyframe_images,
                            std::string* error) {
  if (segments_.empty()) StartSegment();
  if (first_frame_seen_ || segments_.size() != 1 || segments_[0].slam->initialised()) {
    *error = "a saved map is loaded before the first frame";
    return false;
  }
  return segments_[0].slam->LoadMap(std::move(map), keyframe_images, error);
}

SegmentedFrameResult SegmentedSlam::ProcessFrame(const cv::Mat& gray, double timestamp,
                                                 int frame_index) {
  if (!first_frame_seen_) {
    // A loaded map waits new_segment_after_seconds from the first frame for a relocalisation.
    first_frame_seen_ = true;
    last_placed_timestamp_ = timestamp;
  }
  if (current_ < 0) StartSegment();
  SegmentedFrameResult out;
  out.frame = segments_[current_].slam->ProcessFrame(gray, timestamp);
  out.segment = current_;
  if (out.frame.tracked) {
    Place(current_, out.frame, timestamp, frame_index);
    return out;
  }
  // Lost or initialising: the older segments try to relocalise the frame, newest first.
  for (int s = static_cast<int>(segments_.size()) - 1; s >= 0; --s) {
    if (s == current_ || !segments_[s].slam->initialised()) continue;
    FrameResult r = segments_[s].slam->ProcessFrame(gray, timestamp);
    if (!r.tracked) continue;
    LOG(INFO) << "frame " << frame_index << ": relocalised in segment " << s << " (current "
              << current_ << ")";
    if (!segments_[current_].slam->initialised()) {
      // A segment that never initialised holds nothing: dropped (it is the last one).
      CHECK_EQ(current_, static_cast<int>(segments_.size()) - 1);
      segments_.pop_back();
    }
    current_ = s;
    out.frame = std::move(r);
    out.segment = s;
    out.relocalised_in_older_segment = true;
    Place(s, out.frame, timestamp, frame_index);
    return out;
  }
  if (segments_[current_].slam->initialised() &&
      // To a microsecond: timestamps read from files are rounded (30 frames at 30 Hz may add
      // up to 0.9999999 s).
      timestamp - last_placed_timestamp_ >= options_.new_segment_after_seconds - 1e-6) {
    LOG(INFO) << "frame " << frame_index << ": nothing placed for "
              << timestamp - last_placed_timestamp_ << " s; segment " << segments_.size()
              << " starts";
    StartSegment();
    out.new_segment = true;
    out.segment = current_;
    // The new segment's initialiser starts from this frame.
    out.frame = segments_[current_].slam->ProcessFrame(gray, timestamp);
    if (out.frame.tracked) Place(current_, out.frame, timestamp, frame_index);
  }
  return out;
}

void SegmentedSlam::ForgetPose() {
  if (current_ >= 0) segments_[current_].slam->ForgetPose();
}

bool SegmentedSlam::FinalAdjustment(std::vector<AdjustmentSummary>* summaries, std::string* error) {
  summaries->assign(segments_.size(), AdjustmentSummary());
  bool ok = true;
  for (size_t s = 0; s < segments_.size(); ++s) {
    SlamSystem& slam = *segments_[s].slam;
    slam.WaitForMapping();
    if (!slam.initialised()) continue;
    std::string segment_error;
    if (!slam.FinalAdjustment(&(*summaries)[s], &segment_error) && ok) {
      ok = false;
      *error = "segment " + std::to_string(s) + ": " + segment_error;
    }
  }
  return ok;
}

int SegmentedSlam::Largest() const {
  int largest = -1;
  size_t most = 0;
  for (size_t s = 0; s < segments_.size(); ++s) {
    if (segments_[s].trajectory.size() > most) {
      most = segments_[s].trajectory.size();
      largest = static_cast<int>(s);
    }
  }
  return largest;
}

}  // namespace rba
