#include "frontend/segmented_slam.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <utility>

#include "frontend/feature_detector.h"
#include "frontend/orb_descriptors.h"

namespace rba {
namespace {

// A frame of a joined segment in the joined map: its pose relative to the keyframe nearest in
// time, as tracked (translation scaled into the joined map's units), composed with that
// keyframe's pose in the joined map after its adjustment. Keyframes before and after are
// KeyframeTrajectory()s of the segment's map and of the joined one; joined[k] is keyframe k's id
// in the joined map.
StampedPose MoveFrame(const StampedPose& frame, double scale, const Trajectory& before,
                      const Trajectory& after, const std::vector<KeyframeId>& joined) {
  size_t nearest = 0;
  for (size_t k = 1; k < before.size(); ++k) {
    if (std::abs(before[k].timestamp - frame.timestamp) <
        std::abs(before[nearest].timestamp - frame.timestamp)) {
      nearest = k;
    }
  }
  Rigid3d T_keyframe_frame = before[nearest].T_world_camera.Inverse() * frame.T_world_camera;
  T_keyframe_frame.t *= scale;
  return {frame.timestamp, after[joined[nearest]].T_world_camera * T_keyframe_frame};
}

}  // namespace

bool SegmentedSlamOptions::Check(std::string* error) const {
  if (!(new_segment_after_seconds > 0.0) || !std::isfinite(new_segment_after_seconds)) {
    *error = "new_segment_after_seconds must be finite and > 0, got " +
             std::to_string(new_segment_after_seconds);
    return false;
  }
  if (join_every_frames < 1) {
    *error = "join_every_frames must be >= 1, got " + std::to_string(join_every_frames);
    return false;
  }
  if (join_confirmations < 0) {
    *error = "join_confirmations must be >= 0, got " + std::to_string(join_confirmations);
    return false;
  }
  return join.Check(error);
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
    JoinIfDue(gray, frame_index, out.frame.new_keyframe, &out);
    return out;
  }
  // Lost or initialising: the older segments try to relocalise the frame, newest first.
  for (int s = static_cast<int>(segments_.size()) - 1; s >= 0; --s) {
    if (s == current_ || !Joinable(s)) continue;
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
    JoinIfDue(gray, frame_index, /*due=*/true, &out);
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

bool SegmentedSlam::Joinable(int s) const {
  return segments_[s].joined_to < 0 && segments_[s].slam->initialised();
}

void SegmentedSlam::JoinIfDue(const cv::Mat& gray, int frame_index, bool due,
                              SegmentedFrameResult* out) {
  ++frames_since_join_try_;
  if (!due && frames_since_join_try_ < options_.join_every_frames) return;
  frames_since_join_try_ = 0;
  const int placed_in = current_;
  out->joined = TryJoin(gray, frame_index);
  if (current_ != placed_in) {  // Joined into an older segment: the frame in its world now.
    out->frame.T_world_camera =
        MovePose(segments_[placed_in].join.older_from_newer, out->frame.T_world_camera);
    out->segment = current_;
  }
}

int SegmentedSlam::TryJoin(const cv::Mat& gray, int frame_index) {
  if (!options_.join_segments || slam_options_.global_frame) return -1;
  SlamSystem& current = *segments_[current_].slam;
  Relocalisation in_current;
  std::vector<Corner> corners;
  CornerDescriptors descriptors;
  bool found = false;  // A join that waits for its confirmation.
  // The oldest first: the run's largest maps are usually the oldest.
  for (int s = 0; s < static_cast<int>(segments_.size()); ++s) {
    if (s == current_ || !Joinable(s)) continue;
    if (corners.empty()) {
      const ImagePyramid pyramid = ImagePyramid::Build(gray, slam_options_.detector.num_levels);
      corners = DetectCorners(pyramid, slam_options_.detector);
      descriptors = ComputeDescriptors(pyramid, corners, slam_options_.orb);
      in_current = current.PlaceFrame(corners, descriptors);
      VLOG(1) << "frame " << frame_index << ": placed in current segment " << current_ << ": "
              << in_current.success << " (" << in_current.matches << " matches, "
              << in_current.inliers << " inliers)";
      if (!in_current.success) {
        pending_ = PendingJoin();
        return -1;
      }
    }
    const Relocalisation in_other = segments_[s].slam->PlaceFrame(corners, descriptors);
    VLOG(1) << "frame " << frame_index << ": placed in segment " << s << ": " << in_other.success
            << " (" << in_other.matches << " matches, " << in_other.inliers << " inliers)";
    if (!in_other.success) continue;
    const int older = std::min(s, current_), newer = std::max(s, current_);
    MapJoin join;
    std::string why;
    if (!EstimateJoin(older == s ? in_other : in_current, older == s ? in_current : in_other,
                      options_.join, &join, &why)) {
      LOG(INFO) << "frame " << frame_index << ": segments " << older << " and " << newer
                << " not joined: " << why;
      continue;
    }
    found = true;
    if (!Confirmed(older, newer, join, frame_index)) continue;
    LOG(INFO) << "frame " << frame_index << ": segment " << newer << " joined into " << older
              << ": " << why;
    Join(older, newer, join, frame_index);
    return s;
  }
  // A try that finds no join breaks the run of agreeing ones.
  if (!found) pending_ = PendingJoin();
  return -1;
}

bool SegmentedSlam::Confirmed(int older, int newer, const MapJoin& join, int frame_index) {
  std::string why;
  if (pending_.older == older && pending_.newer == newer &&
      JoinsAgree(pending_.join, join, options_.join, &why)) {
    ++pending_.agreeing;
    LOG(INFO) << "frame " << frame_index << ": segments " << older << " and " << newer
              << " join confirmed (" << pending_.agreeing << "): " << why;
  } else {
    if (pending_.older >= 0) {
      LOG(INFO) << "frame " << frame_index << ": segments " << older << " and " << newer
                << " join not confirmed: " << why;
    }
    pending_ = {older, newer, 0, join};
  }
  pending_.join = join;
  if (pending_.agreeing < options_.join_confirmations) return false;
  pending_ = PendingJoin();
  return true;
}

void SegmentedSlam::Join(int older, int newer, const MapJoin& join, int frame_index) {
  Segment& into = segments_[older];
  Segment& from = segments_[newer];
  from.slam->WaitForMapping();
  into.slam->WaitForMapping();
  const Trajectory keyframes_before = from.slam->KeyframeTrajectory();
  JoinedIds ids;
  AdjustmentSummary summary;
  std::string error;
  if (!into.slam->Absorb(from.slam.get(), join, /*continue_from_newer=*/current_ == newer, &ids,
                         &summary, &error)) {
    LOG(WARNING) << "the adjustment of joined segment " << older << " failed: " << error;
  }
  const Trajectory keyframes_after = into.slam->KeyframeTrajectory();
  // The newer segment's frames in the older's world, among the older's in frame order.
  std::vector<std::pair<int, StampedPose>> frames;
  for (size_t i = 0; i < into.trajectory.size(); ++i) {
    frames.emplace_back(into.frame_indices[i], into.trajectory[i]);
  }
  for (size_t i = 0; i < from.trajectory.size(); ++i) {
    frames.emplace_back(from.frame_indices[i],
                        MoveFrame(from.trajectory[i], join.older_from_newer.scale, keyframes_before,
                                  keyframes_after, ids.keyframes));
  }
  std::stable_sort(frames.begin(), frames.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  into.trajectory.clear();
  into.frame_indices.clear();
  for (const auto& [index, pose] : frames) {
    into.frame_indices.push_back(index);
    into.trajectory.push_back(pose);
  }
  into.first_frame = into.frame_indices.front();
  into.last_frame = into.frame_indices.back();
  from.joined_to = older;
  from.joined_at_frame = frame_index;
  from.join = join;
  current_ = older;
}

void SegmentedSlam::ForgetPose() {
  if (current_ >= 0) segments_[current_].slam->ForgetPose();
}

bool SegmentedSlam::FinalAdjustment(std::vector<AdjustmentSummary>* summaries, std::string* error) {
  summaries->assign(segments_.size(), AdjustmentSummary());
  bool ok = true;
  for (size_t s = 0; s < segments_.size(); ++s) {
    SlamSystem& slam = *segments_[s].slam;
    slam.WaitForMapping(/*complete_adjustment_next=*/true);
    // A joined segment's map lives on in the one it was joined into.
    if (!slam.initialised() || segments_[s].joined_to >= 0) continue;
    std::string segment_error;
    if (!slam.FinalAdjustment(&(*summaries)[s], &segment_error) && ok) {
      ok = false;
      *error = "segment " + std::to_string(s) + ": " + segment_error;
    }
  }
  return ok;
}

TrajectoryRefinement SegmentedSlam::RefineTrajectories() {
  TrajectoryRefinement total;
  for (Segment& segment : segments_) {
    // A joined segment's frames are in the one it was joined into, with their records.
    if (!segment.slam->initialised() || segment.joined_to >= 0) continue;
    const TrajectoryRefinement refined = segment.slam->RefinedTrajectory();
    std::map<double, Rigid3d> refined_at;
    for (const StampedPose& pose : refined.poses) refined_at[pose.timestamp] = pose.T_world_camera;
    for (StampedPose& pose : segment.trajectory) {
      const auto it = refined_at.find(pose.timestamp);
      if (it != refined_at.end()) pose.T_world_camera = it->second;
    }
    total.keyframes += refined.keyframes;
    total.optimised += refined.optimised;
    total.anchored += refined.anchored;
    total.milliseconds += refined.milliseconds;
  }
  return total;
}

int SegmentedSlam::Largest() const {
  int largest = -1;
  size_t most = 0;
  for (size_t s = 0; s < segments_.size(); ++s) {
    if (segments_[s].joined_to < 0 && segments_[s].trajectory.size() > most) {
      most = segments_[s].trajectory.size();
      largest = static_cast<int>(s);
    }
  }
  return largest;
}

}  // namespace rba
