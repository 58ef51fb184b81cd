#include "frontend/slam_system.h"

#include <glog/logging.h>

#include <Eigen/LU>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>
#include <thread>
#include <unordered_map>

#include "frontend/geometry.h"
#include "frontend/ptam_adjuster.h"

namespace rba {
namespace {

double MillisecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
      .count();
}

}  // namespace

SlamSystem::SlamSystem(const Camera& camera, const SlamOptions& options,
                       MapAdjusterFactory adjuster_factory)
    : camera_(camera), options_(options) {
  CHECK(camera.model == CameraModel::kPinholeRadTan);
  std::string error;
  CHECK(options_.Check(&error)) << error;
  map_.AddCamera(camera);
  // The map object lives as long as the system (initialisation assigns to it, never replaces
  // it), so the adjuster may keep its address.
  std::mutex* map_mutex = options_.threaded_mapping ? &mutex_ : nullptr;
  if (adjuster_factory) {
    adjuster_ = adjuster_factory(&map_, map_mutex);
    CHECK(adjuster_ != nullptr) << "the adjuster factory returned null";
  } else {
    adjuster_ = std::make_unique<PtamMapAdjuster>(&map_, map_mutex, PtamOptionsFrom(options_));
  }
  if (options_.threaded_mapping) mapper_ = std::thread([this] { MappingLoop(); });
}

std::vector<CornerGrid> SlamSystem::MakeGrids(const ImagePyramid& pyramid,
                                              const std::vector<Corner>& corners) const {
  std::vector<CornerGrid> grids;
  for (int level = 0; level < static_cast<int>(pyramid.levels.size()); ++level) {
    grids.emplace_back(corners, level, pyramid.levels[level].cols, pyramid.levels[level].rows);
  }
  return grids;
}

SlamSystem::KeyframeData SlamSystem::MakeKeyframeData(const ImagePyramid& pyramid,
                                                      std::vector<Corner> corners,
                                                      std::vector<CornerGrid> grids,
                                                      const CornerDescriptors* descriptors) const {
  KeyframeData data;
  data.pyramid = pyramid;
  data.corners = std::move(corners);
  data.grids = std::move(grids);
  data.small_blurry = SmallBlurryImage(pyramid.levels[0]);
  data.descriptors = descriptors != nullptr
                         ? *descriptors
                         : ComputeDescriptors(pyramid, data.corners, options_.orb);
  return data;
}

FrameResult SlamSystem::ProcessFrame(const cv::Mat& gray, double timestamp) {
  std::unique_lock<std::mutex> lock(mutex_);
  ++frame_index_;
  current_timestamp_ = timestamp;
  if (camera_width_ == 0.0) {
    camera_width_ = gray.cols;
    // Start wide; good frames narrow the windows down to what the motion needs.
    coarse_radius_ = MaxCoarseRadius();
    fine_radius_ = MaxFineRadius();
  }
  if (!initialised_) return TryInitialise(gray, timestamp);
  lock.unlock();

  FrameResult result;
  const auto start = std::chrono::steady_clock::now();
  // Detection reads only the image: outside the lock, beside the mapping thread.
  const ImagePyramid pyramid = ImagePyramid::Build(gray, options_.detector.num_levels);
  std::vector<Corner> corners = DetectCorners(pyramid, options_.detector);
  std::vector<CornerGrid> grids = MakeGrids(pyramid, corners);
  CornerDescriptors descriptors;
  if (options_.matcher != LandmarkMatcher::kPatch) {
    descriptors = ComputeDescriptors(pyramid, corners, options_.orb);
  }
  lock.lock();
  if (options_.threaded_mapping && options_.wait_for_mapper) {
    // Offline: hold the frame while three keyframes wait for the mapping thread, or two for
    // an adjuster's own threads (which do not signal queue_changed_: poll those).
    while (queue_.size() >= 3 || adjuster_->KeyframesBehind() >= 2) {
      queue_changed_.wait_for(lock, std::chrono::milliseconds(2));
    }
  }

  // Transforms from every keyframe into the latest one, once per frame (not per point).
  T_latest_keyframe_.resize(map_.num_keyframes());
  const Rigid3d T_latest_root = map_.T_root_keyframe(latest_).Inverse();
  for (KeyframeId k = 0; k < map_.num_keyframes(); ++k) {
    T_latest_keyframe_[k] = T_latest_root * map_.T_root_keyframe(k);
  }

  if (state_ == TrackingState::kLost && !Relocalise(pyramid)) {
    result.state = TrackingState::kLost;
    result.message = "lost: relocalisation found no matching keyframe view";
    result.tracking_ms = MillisecondsSince(start);
    return result;
  }
  // Only the landmarks near the tracking seed are searched (see LocalLandmarks).
  RefreshLocalMap(tracking_seed_ < map_.num_keyframes() ? tracking_seed_ : latest_);
  // The motion model whose recent predictions were better, then, if the frame cannot be
  // tracked from it, the other one and no motion at all, with the widest windows: a sudden
  // change of motion costs a few searches instead of a relocalisation.
  const bool constant_first = constant_velocity_error_ <= damped_velocity_error_;
  const Rigid3d predictions[3] = {
      (constant_first ? constant_velocity_ : damped_velocity_) * T_camera_latest_,
      (constant_first ? damped_velocity_ : constant_velocity_) * T_camera_latest_,
      T_camera_latest_};
  const CornerDescriptors* frame_descriptors =
      options_.matcher != LandmarkMatcher::kPatch ? &descriptors : nullptr;
  bool ok = false;
  for (int attempt = 0; attempt < 3 && !ok; ++attempt) {
    if (attempt > 0 && (predictions[attempt].t - predictions[0].t).norm() < 1e-12 &&
        (predictions[attempt].R - predictions[0].R).norm() < 1e-12) {
      continue;  // The same prediction (after a relocalisation, both models are at rest).
    }
    const bool widest = attempt > 0;
    const double coarse_radius = options_.coarse_radius_px > 0 ? options_.coarse_radius_px
                                 : widest                      ? MaxCoarseRadius()
                                                               : coarse_radius_;
    const double fine_radius = options_.fine_radius_px > 0 ? options_.fine_radius_px
                               : widest                    ? MaxFineRadius()
                                                           : fine_radius_;
    FrameResult attempt_result;
    ok = Track(pyramid, corners, grids, frame_descriptors, predictions[attempt], coarse_radius,
               fine_radius, &attempt_result);
    if (ok || attempt == 0) result = attempt_result;
    result.tracking_attempts = attempt + 1;
  }
  result.tracking_ms = MillisecondsSince(start) - result.mapping_ms;
  if (!ok) {
    UpdateSearchRadii(/*tracked=*/false, 0.0, 0.0, 0.0);
    state_ = TrackingState::kLost;
    result.state = state_;
    ResetMotionModels(Rigid3d::Identity());
    return result;
  }
  state_ = TrackingState::kTracking;
  result.state = state_;
  result.tracked = true;
  ++frames_since_keyframe_;
  result.T_world_camera = map_.T_root_keyframe(latest_) * T_camera_latest_.Inverse();
  return result;
}

void SlamSystem::ResetInitialisation(const cv::Mat& gray, double timestamp) {
  init_reference_ = gray.clone();
  init_previous_ = init_reference_;
  init_reference_timestamp_ = timestamp;
  init_reference_frame_ = frame_index_;
  const ImagePyramid pyramid = ImagePyramid::Build(gray, 1);
  FeatureDetectorOptions detector = options_.detector;
  detector.num_levels = 1;
  std::vector<Corner> corners = DetectCorners(pyramid, detector);
  std::sort(corners.begin(), corners.end(),
            [](const Corner& a, const Corner& b) { return a.score > b.score; });
  if (static_cast<int>(corners.size()) > options_.init_corners) {
    corners.resize(options_.init_corners);
  }
  init_reference_points_.clear();
  for (const Corner& c : corners) {
    init_reference_points_.emplace_back(c.position.x(), c.position.y());
  }
  init_previous_points_ = init_reference_points_;
}

FrameResult SlamSystem::TryInitialise(const cv::Mat& gray, double timestamp) {
  FrameResult result;
  result.state = TrackingState::kNotInitialised;
  const auto start = std::chrono::steady_clock::now();
  if (init_reference_.empty() || frame_index_ - init_reference_frame_ > options_.init_max_frames ||
      static_cast<int>(init_previous_points_.size()) < options_.init_min_tracks) {
    ResetInitialisation(gray, timestamp);
    init_message_ =
        "collecting parallax from reference frame " + std::to_string(init_reference_frame_);
    if (!last_init_failure_.empty()) init_message_ += "; last attempt: " + last_init_failure_;
    result.message = init_message_;
    result.tracking_ms = MillisecondsSince(start);
    return result;
  }
  // Track the reference corners from the previous frame, with a forward-backward check.
  std::vector<cv::Point2f> next, back;
  std::vector<uchar> status, status_back;
  std::vector<float> err;
  cv::calcOpticalFlowPyrLK(init_previous_, gray, init_previous_points_, next, status, err,
                           cv::Size(21, 21), 3);
  cv::calcOpticalFlowPyrLK(gray, init_previous_, next, back, status_back, err, cv::Size(21, 21), 3);
  std::vector<cv::Point2f> kept_reference, kept_next;
  for (size_t i = 0; i < next.size(); ++i) {
    const bool inside =
        next[i].x >= 0 && next[i].y >= 0 && next[i].x < gray.cols - 1 && next[i].y < gray.rows - 1;
    if (status[i] && status_back[i] && inside &&
        cv::norm(back[i] - init_previous_points_[i]) < 0.5) {
      kept_reference.push_back(init_reference_points_[i]);
      kept_next.push_back(next[i]);
    }
  }
  init_reference_points_ = kept_reference;
  init_previous_points_ = kept_next;
  init_previous_ = gray.clone();
  result.tracking_ms = MillisecondsSince(start);
  if (static_cast<int>(kept_next.size()) < options_.init_min_tracks) {
    init_message_ = "initialisation tracks lost (" + std::to_string(kept_next.size()) + " left)";
    result.message = init_message_;
    return result;
  }
  if (frame_index_ - init_reference_frame_ < options_.init_min_frames) {
    result.message = init_message_;
    return result;
  }
  std::vector<Eigen::Vector2d> first, second;
  for (size_t i = 0; i < kept_next.size(); ++i) {
    first.emplace_back(kept_reference[i].x, kept_reference[i].y);
    second.emplace_back(kept_next[i].x, kept_next[i].y);
  }
  const TwoViewResult two_view = InitializeTwoView(camera_, first, second, options_.two_view);
  if (!two_view.success) {
    last_init_failure_ = two_view.reason;
    init_message_ = "not initialised: " + two_view.reason;
    result.message = init_message_;
    return result;
  }
  Map initial;
  std::vector<int> landmark_of_match;
  std::string error;
  if (!BuildInitialMap(camera_, first, second, two_view, &initial, &landmark_of_match, &error)) {
    init_message_ = "not initialised: " + error;
    result.message = init_message_;
    return result;
  }

  // Adopt the two-keyframe map: keyframe 0 is the reference frame, keyframe 1 this one.
  map_ = Map();
  map_.AddCamera(camera_);
  map_.AddKeyframe(kInvalidKeyframe, Vector6d::Zero());
  map_.AddKeyframe(0, initial.keyframe(1).twist_parent_keyframe);
  map_.mutable_timestamp(0) = init_reference_timestamp_;
  map_.mutable_timestamp(1) = timestamp;
  for (KeyframeId k = 0; k < 2; ++k) {
    const cv::Mat& image = k == 0 ? init_reference_ : gray;
    const ImagePyramid pyramid = ImagePyramid::Build(image, options_.detector.num_levels);
    std::vector<Corner> corners = DetectCorners(pyramid, options_.detector);
    std::vector<CornerGrid> grids = MakeGrids(pyramid, corners);
    keyframe_data_.push_back(MakeKeyframeData(pyramid, std::move(corners), std::move(grids)));
  }
  for (size_t i = 0; i < first.size(); ++i) {
    if (landmark_of_match[i] < 0) continue;
    const Landmark& lm = initial.landmark(landmark_of_match[i]);
    const Eigen::Vector3d p0 = initial.T_root_keyframe(lm.reference) * lm.position;
    const LandmarkId id = AddLandmark(0, p0, first[i], 0);
    AddMeasurement(id, 0, first[i], 0);
    AddMeasurement(id, 1, second[i], 0);
  }
  initialised_ = true;
  init_frame_ = frame_index_;
  init_message_ = "initialised at frame " + std::to_string(frame_index_) + " from frame " +
                  std::to_string(init_reference_frame_) + " (" + two_view.model + ", " +
                  std::to_string(map_.num_landmarks()) + " landmarks, median parallax " +
                  std::to_string(two_view.median_parallax_deg) + " deg)";
  latest_ = 1;
  T_camera_latest_ = Rigid3d::Identity();
  // The motion model starts from the initialisation's own motion, spread over its frames.
  const Vector6d per_frame = LogSE3(map_.T_parent_keyframe(1).Inverse()) /
                             std::max(1, frame_index_ - init_reference_frame_);
  ResetMotionModels(ExpSE3(per_frame));
  state_ = TrackingState::kTracking;
  frames_since_keyframe_ = 0;
  result.state = state_;
  result.tracked = true;
  result.initialised_here = true;
  result.new_keyframe = true;
  result.T_world_camera = map_.T_root_keyframe(1);
  result.message = init_message_;
  init_reference_.release();
  init_previous_.release();
  return result;
}

bool SlamSystem::SeedMap(const cv::Mat& gray, double timestamp,
                         const std::vector<Eigen::Vector2d>& pixels,
                         const std::vector<Eigen::Vector3d>& points_camera) {
  CHECK_EQ(pixels.size(), points_camera.size());
  std::lock_guard<std::mutex> lock(mutex_);
  if (initialised_ || pixels.size() < 6) return false;
  ++frame_index_;
  map_ = Map();
  map_.AddCamera(camera_);
  map_.AddKeyframe(kInvalidKeyframe, Vector6d::Zero());
  map_.mutable_timestamp(0) = timestamp;
  const ImagePyramid pyramid = ImagePyramid::Build(gray, options_.detector.num_levels);
  std::vector<Corner> corners = DetectCorners(pyramid, options_.detector);
  std::vector<CornerGrid> grids = MakeGrids(pyramid, corners);
  keyframe_data_.push_back(MakeKeyframeData(pyramid, std::move(corners), std::move(grids)));
  for (size_t i = 0; i < pixels.size(); ++i) {
    const LandmarkId id = AddLandmark(0, points_camera[i], pixels[i], 0);
    AddMeasurement(id, 0, pixels[i], 0);
  }
  initialised_ = true;
  init_frame_ = frame_index_;
  init_message_ = "seeded with " + std::to_string(pixels.size()) + " landmarks";
  latest_ = 0;
  T_camera_latest_ = Rigid3d::Identity();
  ResetMotionModels(Rigid3d::Identity());
  state_ = TrackingState::kTracking;
  frames_since_keyframe_ = 0;
  return true;
}

int SlamSystem::SearchLandmarks(const ImagePyramid& pyramid, const std::vector<Corner>& corners,
                                const std::vector<CornerGrid>& grids,
                                const std::vector<Rigid3d>& T_reference_keyframe,
                                const Rigid3d& T_camera_reference, bool coarse, int budget,
                                double radius, const CornerDescriptors* descriptors,
                                const std::vector<LandmarkId>* candidates,
                                std::vector<Found>* found) {
  struct Candidate {
    LandmarkId id;
    Eigen::Vector2d pixel;
    Eigen::Matrix2d warp;
    int level;
  };
  const int width = pyramid.levels[0].cols;
  const int height = pyramid.levels[0].rows;
  const int num_levels = static_cast<int>(pyramid.levels.size());
  const size_t num_keyframes = T_reference_keyframe.size();
  std::vector<Rigid3d> T_camera_keyframe(num_keyframes);
  for (KeyframeId k = 0; k < num_keyframes; ++k) {
    T_camera_keyframe[k] = T_camera_reference * T_reference_keyframe[k];
  }
  // Landmarks already found are marked with a fresh stamp (no per-call array of the map's size).
  search_stamps_.resize(map_.num_landmarks(), 0);
  const uint32_t stamp = ++search_stamp_;
  for (const Found& f : *found) search_stamps_[f.landmark] = stamp;

  // Project every candidate (every landmark when none are given) through its keyframe's cached
  // transform; bucket them in a coarse grid so that the budget spreads over the image.
  const int cell = 48;
  const int cells_x = (width + cell - 1) / cell;
  const int cells_y = (height + cell - 1) / cell;
  std::vector<std::vector<Candidate>> buckets(cells_x * cells_y);
  const size_t num_candidates = candidates != nullptr ? candidates->size() : map_.num_landmarks();
  for (size_t n = 0; n < num_candidates; ++n) {
    const LandmarkId i = candidates != nullptr ? (*candidates)[n] : static_cast<LandmarkId>(n);
    const Landmark& lm = map_.landmark(i);
    if (lm.removed || search_stamps_[i] == stamp) continue;
    const LandmarkSource& source = sources_[i];
    if (lm.reference >= num_keyframes || source.keyframe >= num_keyframes) continue;
    const Eigen::Vector3d p = T_camera_keyframe[lm.reference] * lm.position;
    if (p.z() < 1e-3) continue;
    Eigen::Vector2d uv;
    if (!camera_.Project(p, &uv)) continue;
    if (uv.x() < 8 || uv.y() < 8 || uv.x() > width - 9 || uv.y() > height - 9) continue;
    // Patch warp from the source keyframe and the search level from its scale.
    const Rigid3d T_source_reference =
        T_reference_keyframe[source.keyframe].Inverse() * T_reference_keyframe[lm.reference];
    const Eigen::Vector3d p_source = T_source_reference * lm.position;
    if (p_source.z() < 1e-3) continue;
    const Eigen::Matrix2d warp = PatchWarp(camera_, p_source, T_camera_keyframe[source.keyframe]);
    const double det = warp.determinant();
    if (!(det > 0.1) || det > 10.0) continue;  // Seen from too different a scale or side.
    const double scale = std::sqrt(det) * ImagePyramid::Scale(source.level);
    int level = std::clamp(static_cast<int>(std::lround(std::log2(std::max(scale, 1.0)))), 0,
                           num_levels - 1);
    if (coarse && level < 2) {
      if (num_levels < 3) continue;
      level = std::min(num_levels - 1, 2);
    }
    const int b = std::min(cells_x - 1, static_cast<int>(uv.x()) / cell) +
                  cells_x * std::min(cells_y - 1, static_cast<int>(uv.y()) / cell);
    buckets[b].push_back({i, uv, warp, level});
  }
  // Round-robin over the buckets until the budget is spent.
  std::vector<Candidate> chosen;
  for (size_t round = 0; static_cast<int>(chosen.size()) < budget; ++round) {
    bool any = false;
    for (auto& bucket : buckets) {
      if (round < bucket.size()) {
        chosen.push_back(bucket[round]);
        any = true;
        if (static_cast<int>(chosen.size()) >= budget) break;
      }
    }
    if (!any) break;
  }
  // Patches, descriptors or both (SlamOptions::matcher); without the image's descriptors, or
  // for a landmark without one, patches only.
  const LandmarkMatcher matcher =
      descriptors != nullptr ? options_.matcher : LandmarkMatcher::kPatch;
  int attempted = 0;
  WarpedPatch patch;
  for (const Candidate& c : chosen) {
    const LandmarkAppearance& appearance = appearances_[c.id];
    const bool describe = matcher != LandmarkMatcher::kPatch && appearance.valid;
    if (matcher == LandmarkMatcher::kDescriptor) {
      if (!describe) continue;
      ++attempted;
      DescriptorWindow window;
      window.center_level0 = c.pixel;
      window.radius_level0 = radius;
      window.min_level = std::max(0, c.level - 1);
      window.max_level = std::min(num_levels - 1, c.level + 1);
      const DescriptorMatch match =
          MatchInWindow(appearance.descriptor, window, corners, grids, *descriptors, options_.orb);
      if (match.found) {
        const Corner& corner = corners[match.corner_index];
        found->push_back({c.id, corner.Level0(), corner.level});
      }
      continue;
    }
    const LandmarkSource& source = sources_[c.id];
    if (!patch.Build(keyframe_data_[source.keyframe].pyramid, source.pixel, c.warp, c.level,
                     options_.patch)) {
      continue;
    }
    ++attempted;
    const PatchMatch match = SearchPatch(patch, pyramid, corners, grids[patch.search_level()],
                                         c.pixel, radius, options_.patch);
    const bool verified =
        !describe || !match.found || match.corner_index < 0 ||
        !descriptors->valid[match.corner_index] ||
        HammingDistance(appearance.descriptor, descriptors->descriptors[match.corner_index]) <=
            options_.max_verify_distance;
    if (match.found && verified) {
      found->push_back({c.id, match.pixel_level0, match.level});
    } else if (describe && !match.found) {
      // The patch found nothing here: the descriptor may (a changed view, a blurred frame).
      DescriptorWindow window;
      window.center_level0 = c.pixel;
      window.radius_level0 = radius;
      window.min_level = std::max(0, patch.search_level() - 1);
      window.max_level = std::min(num_levels - 1, patch.search_level() + 1);
      const DescriptorMatch second =
          MatchInWindow(appearance.descriptor, window, corners, grids, *descriptors, options_.orb);
      if (second.found) {
        const Corner& corner = corners[second.corner_index];
        found->push_back({c.id, corner.Level0(), corner.level});
      }
    }
  }
  return attempted;
}

bool SlamSystem::OptimizeCameraPose(const std::vector<Found>& found, Rigid3d* T_camera_latest,
                                    std::vector<bool>* inlier) {
  std::vector<PoseObservation> observations;
  observations.reserve(found.size());
  for (const Found& f : found) {
    const Landmark& lm = map_.landmark(f.landmark);
    observations.push_back(
        {T_latest_keyframe_[lm.reference] * lm.position, f.pixel, ImagePyramid::Scale(f.level)});
  }
  const PoseResult pose = OptimizePose(camera_, observations, *T_camera_latest, options_.pose);
  if (!pose.success) return false;
  *T_camera_latest = pose.T_camera_reference;
  *inlier = pose.inlier;
  return true;
}

double SlamSystem::MedianPredictionError(const std::vector<Found>& found,
                                         const std::vector<bool>& inlier,
                                         const Rigid3d& T_camera_latest) const {
  std::vector<double> errors;
  for (size_t i = 0; i < found.size(); ++i) {
    if (!inlier[i]) continue;
    const Landmark& lm = map_.landmark(found[i].landmark);
    Eigen::Vector2d uv;
    if (camera_.Project(T_camera_latest * (T_latest_keyframe_[lm.reference] * lm.position), &uv)) {
      errors.push_back((uv - found[i].pixel).norm());
    }
  }
  return Median(errors);
}

std::vector<KeyframeId> SlamSystem::CovisibleKeyframes(KeyframeId keyframe,
                                                       size_t max_count) const {
  std::unordered_map<KeyframeId, int> shared;
  if (keyframe < keyframe_landmarks_.size()) {
    for (LandmarkId landmark : keyframe_landmarks_[keyframe]) {
      if (map_.landmark(landmark).removed) continue;
      for (KeyframeId k : observers_[landmark]) {
        if (k != keyframe) ++shared[k];
      }
    }
  }
  std::vector<std::pair<int, KeyframeId>> ranked;
  for (const auto& [k, count] : shared) ranked.emplace_back(-count, k);
  std::sort(ranked.begin(), ranked.end());
  std::vector<KeyframeId> out;
  for (size_t i = 0; i < ranked.size() && i < max_count; ++i) out.push_back(ranked[i].second);
  return out;
}

void SlamSystem::LocalLandmarks(KeyframeId seed, std::vector<LandmarkId>* landmarks) {
  // The seed, the keyframes that share the most landmarks with it, and theirs: what a camera
  // near the seed can see, whatever the size of the map.
  std::vector<KeyframeId> keyframes = {seed};
  for (KeyframeId k : CovisibleKeyframes(seed, options_.local_covisible_keyframes)) {
    keyframes.push_back(k);
  }
  const size_t first_ring = keyframes.size();
  for (size_t i = 1; i < first_ring; ++i) {
    for (KeyframeId k : CovisibleKeyframes(keyframes[i], options_.local_covisible_keyframes / 2)) {
      if (std::find(keyframes.begin(), keyframes.end(), k) == keyframes.end()) {
        keyframes.push_back(k);
      }
    }
  }
  search_stamps_.resize(map_.num_landmarks(), 0);
  const uint32_t stamp = ++search_stamp_;
  landmarks->clear();
  for (KeyframeId k : keyframes) {
    if (k >= keyframe_landmarks_.size()) continue;
    for (LandmarkId landmark : keyframe_landmarks_[k]) {
      if (search_stamps_[landmark] == stamp || map_.landmark(landmark).removed) continue;
      search_stamps_[landmark] = stamp;
      landmarks->push_back(landmark);
    }
  }
}

void SlamSystem::RefreshLocalMap(KeyframeId seed) {
  // Rebuilt when the seed changes or the map has grown (a keyframe's landmarks, new ones).
  if (seed == local_seed_ && map_.num_landmarks() == local_built_landmarks_ &&
      map_.num_measurements() == local_built_measurements_) {
    return;
  }
  local_seed_ = seed;
  local_built_landmarks_ = map_.num_landmarks();
  local_built_measurements_ = map_.num_measurements();
  LocalLandmarks(seed, &local_landmarks_);
}

double SlamSystem::MaxCoarseRadius() const {
  return std::max(options_.min_coarse_radius_px, camera_width_ / 6.0);
}

double SlamSystem::MaxFineRadius() const {
  return std::max(options_.min_fine_radius_px, camera_width_ / 30.0);
}

void SlamSystem::ResetMotionModels(const Rigid3d& velocity) {
  constant_velocity_ = damped_velocity_ = velocity;
  constant_velocity_error_ = damped_velocity_error_ = 0.0;
}

void SlamSystem::UpdateSearchRadii(bool tracked, double fraction, double prediction_error,
                                   double coarse_error) {
  // A window a few times the median error of the prediction (the motion model's for the
  // coarse stage, the coarse stage's for the fine one). The errors found are at most the radius
  // searched, so a lost frame, or one that found far fewer landmarks than this sequence's
  // frames usually find, doubles it instead; "usually" is measured (the found fraction of
  // tracked frames, smoothed), as it differs between kinds of scene and camera.
  const double coarse_max = MaxCoarseRadius();
  const double fine_max = MaxFineRadius();
  const bool poor = !tracked || fraction < 0.6 * typical_fraction_;
  if (tracked) typical_fraction_ += 0.2 * (fraction - typical_fraction_);
  if (poor) {
    coarse_radius_ = std::min(coarse_max, 2.0 * coarse_radius_);
    fine_radius_ = std::min(fine_max, 2.0 * fine_radius_);
    return;
  }
  coarse_radius_ = std::clamp(std::max(4.0 * prediction_error, 0.5 * coarse_radius_),
                              options_.min_coarse_radius_px, coarse_max);
  fine_radius_ = std::clamp(std::max(4.0 * coarse_error, 0.5 * fine_radius_),
                            options_.min_fine_radius_px, fine_max);
}

void SlamSystem::UpdateMotionModels(const std::vector<Found>& found,
                                    const std::vector<bool>& inlier, const Rigid3d& T) {
  // Each model's error on this frame (the median pixel error of its prediction), smoothed over
  // the last few frames, then both models take in the measured motion.
  const double constant_error =
      MedianPredictionError(found, inlier, constant_velocity_ * T_camera_latest_);
  const double damped_error =
      MedianPredictionError(found, inlier, damped_velocity_ * T_camera_latest_);
  constexpr double kSmoothing = 0.3;
  constant_velocity_error_ += kSmoothing * (constant_error - constant_velocity_error_);
  damped_velocity_error_ += kSmoothing * (damped_error - damped_velocity_error_);
  const Rigid3d measured = T * T_camera_latest_.Inverse();  // T_current_previous.
  // Both average the measured motion with the previous velocity; only the damped one decays
  // (its steady state is 0.82 of a steady motion). The average matters: a velocity that is the
  // last measured motion alone feeds a frame's error into the next prediction undamped, and on
  // a rendered room with an exact map it ran away (1 m in 40 frames).
  constant_velocity_ = ExpSE3(Vector6d(0.5 * LogSE3(measured) + 0.5 * LogSE3(constant_velocity_)));
  damped_velocity_ =
      ExpSE3(Vector6d(0.9 * (0.5 * LogSE3(measured) + 0.5 * LogSE3(damped_velocity_))));
}

bool SlamSystem::Track(const ImagePyramid& pyramid, const std::vector<Corner>& corners,
                       const std::vector<CornerGrid>& grids, const CornerDescriptors* descriptors,
                       const Rigid3d& T_predicted, double coarse_radius, double fine_radius,
                       FrameResult* result) {
  Rigid3d T = T_predicted;
  result->coarse_radius_px = coarse_radius;
  result->fine_radius_px = fine_radius;
  std::vector<Found> found;
  std::vector<bool> inlier;
  const int coarse_attempted = SearchLandmarks(
      pyramid, corners, grids, T_latest_keyframe_, T, /*coarse=*/true, options_.coarse_features,
      coarse_radius, descriptors, &local_landmarks_, &found);
  if (coarse_attempted > 0 && static_cast<int>(found.size()) >= 10) {
    Rigid3d refined = T;
    if (OptimizeCameraPose(found, &refined, &inlier)) T = refined;
  }
  const Rigid3d T_coarse = T;
  found.clear();
  const int attempted =
      SearchLandmarks(pyramid, corners, grids, T_latest_keyframe_, T, /*coarse=*/false,
                      options_.fine_features, fine_radius, descriptors, &local_landmarks_, &found);
  result->attempted = attempted;
  if (static_cast<int>(found.size()) < options_.min_found ||
      !OptimizeCameraPose(found, &T, &inlier)) {
    result->found = static_cast<int>(found.size());
    result->message = "lost: " + std::to_string(found.size()) + " of " + std::to_string(attempted) +
                      " landmarks found";
    return false;
  }
  std::vector<Found> inliers;
  std::vector<double> depths;
  for (size_t i = 0; i < found.size(); ++i) {
    if (!inlier[i]) continue;
    inliers.push_back(found[i]);
    const Landmark& lm = map_.landmark(found[i].landmark);
    depths.push_back((T * (T_latest_keyframe_[lm.reference] * lm.position)).z());
  }
  result->found = static_cast<int>(inliers.size());
  const double fraction = attempted > 0 ? double(inliers.size()) / attempted : 0.0;
  if (fraction < options_.lost_fraction || result->found < options_.min_found) {
    result->message = "lost: tracking quality " + std::to_string(fraction);
    return false;
  }
  const bool good = fraction >= options_.good_fraction;
  UpdateMotionModels(found, inlier, T);
  UpdateSearchRadii(/*tracked=*/true, fraction, MedianPredictionError(found, inlier, T_predicted),
                    MedianPredictionError(found, inlier, T_coarse));
  // What the tracker still sees of the map: the landmarks found now against the most found in
  // a frame since the last keyframe (landmarks are made only in keyframes, so the count falls
  // as the view moves on from them).
  peak_found_ = std::max(peak_found_, result->found);
  result->reference_share = double(result->found) / peak_found_;
  T_camera_latest_ = T;
  // The next frame's local map grows from the keyframe that shares the most landmarks with
  // this one (the camera may have come back to older keyframes' views).
  std::vector<int> shared(map_.num_keyframes(), 0);
  for (const Found& f : inliers) {
    for (KeyframeId k : observers_[f.landmark]) ++shared[k];
  }
  tracking_seed_ =
      static_cast<KeyframeId>(std::max_element(shared.begin(), shared.end()) - shared.begin());
  // A keyframe needs good tracking, except when the view is running out of landmarks: then a
  // keyframe from the inliers left is what keeps the camera on the map (as ORB-SLAM does).
  const bool running_out = result->reference_share < options_.keyframe_reference_share &&
                           result->found >= 2 * options_.min_found;
  if ((good || running_out) && ShouldAddKeyframe(T, Median(depths), result->reference_share)) {
    const auto start = std::chrono::steady_clock::now();
    AddKeyframe(pyramid, corners, descriptors, grids, T, inliers, result);
    result->mapping_ms = MillisecondsSince(start);
  }
  return true;
}

bool SlamSystem::ShouldAddKeyframe(const Rigid3d& T_camera_latest, double median_depth,
                                   double reference_share) const {
  if (frames_since_keyframe_ + 1 < options_.min_frames_between_keyframes) return false;
  if (queue_.size() >= 3) return false;  // The mapper is behind: wait for it (PTAM's rule).
  if (!(median_depth > 0.0)) return false;
  // Distance from the camera centre to the nearest keyframe centre, against the scene depth.
  const Eigen::Vector3d center = T_camera_latest.Inverse().t;
  double nearest = std::numeric_limits<double>::max();
  for (KeyframeId k = 0; k < map_.num_keyframes(); ++k) {
    nearest = std::min(nearest, (T_latest_keyframe_[k].t - center).norm());
  }
  if (nearest > options_.keyframe_translation_ratio * median_depth) return true;
  // The view has moved on (the landmarks found are falling) with some baseline from the
  // reference keyframe: a new keyframe before the map runs out. The nearest keyframe may be
  // close and look elsewhere (a hand turning over a desk), so it does not count here.
  return reference_share < options_.keyframe_reference_share &&
         center.norm() > options_.keyframe_min_translation_ratio * median_depth;
}

LandmarkId SlamSystem::AddLandmark(KeyframeId keyframe, const Eigen::Vector3d& p_keyframe,
                                   const Eigen::Vector2d& pixel, int level) {
  LandmarkId id;
  if (options_.global_frame) {
    id = map_.AddLandmark(map_.root(), map_.T_root_keyframe(keyframe) * p_keyframe);
  } else {
    id = map_.AddLandmark(keyframe, p_keyframe);
  }
  sources_.push_back({kInvalidKeyframe, pixel, level});  // Set by the first measurement.
  appearances_.emplace_back();
  observers_.emplace_back();
  return id;
}

void SlamSystem::AddMeasurement(LandmarkId landmark, KeyframeId keyframe,
                                const Eigen::Vector2d& pixel, int level) {
  map_.AddMeasurement(landmark, keyframe, pixel, ImagePyramid::Scale(level));
  observers_[landmark].push_back(keyframe);
  if (keyframe_landmarks_.size() <= keyframe) keyframe_landmarks_.resize(keyframe + 1);
  keyframe_landmarks_[keyframe].push_back(landmark);

  // Patches are read from the newest keyframe that measured the landmark: the closest view to
  // the camera, so the warp stays near the identity (matters for forward motion).
  LandmarkSource& source = sources_[landmark];
  if (source.keyframe == kInvalidKeyframe || keyframe > source.keyframe) {
    source = {keyframe, pixel, level};
    // The descriptor of the keyframe's corner at the measurement, if it has one.
    const KeyframeData& data = keyframe_data_[keyframe];
    const double scale = ImagePyramid::Scale(level);
    const Eigen::Vector2f at = (pixel / scale).cast<float>();
    int nearest = -1;
    float nearest_distance = 1.5f;
    data.grids[level].ForEachInRadius(at, 1.5f, [&](int index, const Eigen::Vector2f& position) {
      const float d = (position - at).norm();
      if (d <= nearest_distance && data.descriptors.valid[index]) {
        nearest_distance = d;
        nearest = index;
      }
    });
    LandmarkAppearance& appearance = appearances_[landmark];
    if (nearest >= 0) {
      appearance.descriptor = data.descriptors.descriptors[nearest];
      appearance.valid = true;
    }
  }
}

void SlamSystem::AddKeyframe(const ImagePyramid& pyramid, std::vector<Corner> corners,
                             const CornerDescriptors* descriptors, std::vector<CornerGrid> grids,
                             const Rigid3d& T_camera_latest, const std::vector<Found>& found,
                             FrameResult* result) {
  // Parent by the paper's rule, from the landmarks this frame shares with each keyframe.
  const size_t n = map_.num_keyframes();
  std::vector<int> shared(n, 0);
  std::vector<int> children(n, 0);
  for (KeyframeId k = 0; k < n; ++k)
    children[k] = static_cast<int>(map_.keyframe(k).children.size());
  for (const Found& f : found) {
    for (KeyframeId k : observers_[f.landmark]) ++shared[k];
  }
  KeyframeId parent =
      options_.global_frame ? map_.root() : ChooseParent(shared, children, options_.tree);
  if (parent == kInvalidKeyframe) parent = latest_;
  const Rigid3d T_latest_camera = T_camera_latest.Inverse();
  const Rigid3d T_parent_new = T_latest_keyframe_[parent].Inverse() * T_latest_camera;
  const KeyframeId id = map_.AddKeyframe(parent, LogSE3(T_parent_new));
  map_.mutable_timestamp(id) = current_timestamp_;
  keyframe_data_.push_back(
      MakeKeyframeData(pyramid, std::move(corners), std::move(grids), descriptors));
  for (const Found& f : found) AddMeasurement(f.landmark, id, f.pixel, f.level);

  // The new keyframe becomes the tracking reference.
  T_latest_keyframe_.push_back(T_latest_camera);
  const Rigid3d T_new_latest = T_camera_latest;
  for (Rigid3d& T : T_latest_keyframe_) T = T_new_latest * T;
  latest_ = id;
  tracking_seed_ = id;
  T_camera_latest_ = Rigid3d::Identity();
  frames_since_keyframe_ = 0;
  peak_found_ = 0;
  result->new_keyframe = true;

  std::vector<double> depths;
  for (const Found& f : found) {
    const Landmark& lm = map_.landmark(f.landmark);
    depths.push_back((T_latest_keyframe_[lm.reference] * lm.position).z());
  }
  MappingJob job{id, Median(depths)};
  if (options_.threaded_mapping) {
    queue_.push_back(job);
    queue_changed_.notify_all();
  } else {
    MapKeyframe(job, nullptr, result);
  }
}

void SlamSystem::MapKeyframe(const MappingJob& job, std::unique_lock<std::mutex>* lock,
                             FrameResult* result) {
  // Search the new keyframe for every other landmark that should be visible in it (the tracker
  // searched at most fine_features of them), then triangulate new ones.
  const KeyframeId id = job.keyframe;
  if (options_.keyframe_search_budget > 0) {
    std::vector<Rigid3d> T_id_keyframe(map_.num_keyframes());
    const Rigid3d T_id_root = map_.T_root_keyframe(id).Inverse();
    for (KeyframeId k = 0; k < map_.num_keyframes(); ++k) {
      T_id_keyframe[k] = T_id_root * map_.T_root_keyframe(k);
    }
    std::vector<Found> all;
    for (size_t i = 0; i < map_.num_measurements(); ++i) {
      const Measurement& m = map_.measurements()[i];
      if (m.keyframe == id) all.push_back({m.landmark, m.pixel, 0});
    }
    const size_t known = all.size();
    const KeyframeData& data = keyframe_data_[id];
    std::vector<LandmarkId> keyframe_local;
    LocalLandmarks(id, &keyframe_local);
    SearchLandmarks(data.pyramid, data.corners, data.grids, T_id_keyframe, Rigid3d::Identity(),
                    /*coarse=*/false, options_.keyframe_search_budget,
                    options_.keyframe_search_radius_px, &data.descriptors, &keyframe_local, &all);
    for (size_t i = known; i < all.size(); ++i) {
      AddMeasurement(all[i].landmark, id, all[i].pixel, all[i].level);
    }
  }
  TriangulateNewLandmarks(id, job.median_depth);

  // The adjustment, timed as the adjuster call. Sequential: adjust, then flag and cull with
  // the adjusted values. Threaded: flag and cull with the values of the adjustments so far,
  // then hand the keyframe over without the lock (the adjuster takes it itself; a threaded one
  // returns at once and adjusts in threads of its own).
  if (lock == nullptr) {
    const auto start = std::chrono::steady_clock::now();
    adjuster_->OnKeyframeAdded(id);
    const double ms = MillisecondsSince(start);
    FlagOutliersAndCull();
    ba_ms_.push_back(ms);
    if (result != nullptr) result->ba_ms += ms;
  } else {
    FlagOutliersAndCull();
    lock->unlock();
    const auto start = std::chrono::steady_clock::now();
    adjuster_->OnKeyframeAdded(id);
    const double ms = MillisecondsSince(start);
    lock->lock();
    ba_ms_.push_back(ms);
    if (result != nullptr) result->ba_ms += ms;
  }
}

KeyframeId SlamSystem::NearestKeyframe(KeyframeId keyframe) const {
  const Eigen::Vector3d center = map_.T_root_keyframe(keyframe).t;
  KeyframeId best = kInvalidKeyframe;
  double best_distance = std::numeric_limits<double>::max();
  for (KeyframeId k = 0; k < map_.num_keyframes(); ++k) {
    if (k == keyframe) continue;
    const double d = (map_.T_root_keyframe(k).t - center).norm();
    if (d < best_distance) {
      best_distance = d;
      best = k;
    }
  }
  return best;
}

int SlamSystem::TriangulateNewLandmarks(KeyframeId new_keyframe, double median_depth) {
  const KeyframeId other = NearestKeyframe(new_keyframe);
  if (other == kInvalidKeyframe || !(median_depth > 0.0)) return 0;
  const KeyframeData& data = keyframe_data_[new_keyframe];
  const KeyframeData& other_data = keyframe_data_[other];
  const Rigid3d T_other_new = map_.T_a_b(other, new_keyframe);
  const int width = data.pyramid.levels[0].cols;
  const int height = data.pyramid.levels[0].rows;

  // Cells already holding a measurement of this keyframe are skipped.
  const int cell = 16;
  const int cells_x = (width + cell - 1) / cell;
  const int cells_y = (height + cell - 1) / cell;
  std::vector<char> occupied(cells_x * cells_y, 0);
  auto cell_of = [&](const Eigen::Vector2d& p) {
    const int x = std::clamp(static_cast<int>(p.x()) / cell, 0, cells_x - 1);
    const int y = std::clamp(static_cast<int>(p.y()) / cell, 0, cells_y - 1);
    return x + cells_x * y;
  };
  for (const Measurement& m : map_.measurements()) {
    if (m.keyframe == new_keyframe) occupied[cell_of(m.pixel)] = 1;
  }
  std::vector<const Corner*> candidates;
  for (const Corner& c : data.corners) candidates.push_back(&c);
  std::sort(candidates.begin(), candidates.end(),
            [](const Corner* a, const Corner* b) { return a->score > b->score; });

  const double min_depth = 0.25 * median_depth;
  const double max_depth = 4.0 * median_depth;
  int added = 0;
  WarpedPatch patch;
  for (const Corner* corner : candidates) {
    if (added >= options_.new_landmarks_per_keyframe) break;
    const Eigen::Vector2d pixel = corner->Level0();
    const int c = cell_of(pixel);
    if (occupied[c]) continue;
    Eigen::Vector2d normalized;
    if (!camera_.Unproject(pixel, &normalized)) continue;
    const Eigen::Vector3d ray(normalized.x(), normalized.y(), 1.0);
    // The epipolar segment in the other keyframe, sampled at steps of the search radius.
    const double radius = 3.0 * ImagePyramid::Scale(corner->level);
    Eigen::Vector2d near_px, far_px;
    if (!camera_.Project(T_other_new * (min_depth * ray), &near_px) ||
        !camera_.Project(T_other_new * (max_depth * ray), &far_px)) {
      continue;
    }
    const Eigen::Matrix2d warp = PatchWarp(camera_, median_depth * ray, T_other_new);
    if (!(warp.determinant() > 0.1)) continue;
    if (!patch.Build(data.pyramid, pixel, warp, corner->level, options_.patch)) continue;
    const double length = (far_px - near_px).norm();
    const int steps = std::min(200, static_cast<int>(length / radius) + 1);
    PatchMatch best;
    for (int s = 0; s <= steps; ++s) {
      const Eigen::Vector2d at = near_px + (far_px - near_px) * (double(s) / std::max(1, steps));
      if (at.x() < 0 || at.y() < 0 || at.x() >= width || at.y() >= height) continue;
      const PatchMatch match =
          SearchPatch(patch, other_data.pyramid, other_data.corners,
                      other_data.grids[patch.search_level()], at, radius, options_.patch);
      if (match.found && (!best.found || match.mean_zssd < best.mean_zssd)) best = match;
    }
    if (!best.found) continue;
    // Midpoint triangulation in the new keyframe's frame.
    Eigen::Vector2d other_normalized;
    if (!camera_.Unproject(best.pixel_level0, &other_normalized)) continue;
    const MidpointTriangulation triangulated = TriangulateMidpoint(
        ray, Eigen::Vector3d(other_normalized.x(), other_normalized.y(), 1.0), T_other_new);
    if (!triangulated.success) continue;
    const Eigen::Vector3d& X = triangulated.point_a;
    const double parallax = triangulated.parallax_deg;
    if (X.z() < min_depth || X.z() > max_depth || parallax < 0.5) continue;
    const Eigen::Vector3d X_other = T_other_new * X;
    Eigen::Vector2d uv1, uv2;
    if (X_other.z() <= 0 || !camera_.Project(X, &uv1) || !camera_.Project(X_other, &uv2)) continue;
    const double sigma = ImagePyramid::Scale(corner->level);
    if ((uv1 - pixel).norm() > 2.0 * sigma || (uv2 - best.pixel_level0).norm() > 2.0 * sigma) {
      continue;
    }
    const LandmarkId id = AddLandmark(new_keyframe, X, pixel, corner->level);
    AddMeasurement(id, new_keyframe, pixel, corner->level);
    AddMeasurement(id, other, best.pixel_level0, best.level);
    occupied[c] = 1;
    ++added;
  }
  return added;
}

void SlamSystem::FlagOutliersAndCull() {
  // Measurements beyond 3 sigma are outliers; landmarks left with fewer than two inlier
  // measurements, or with more outliers than inliers, are culled.
  std::vector<int> inliers(map_.num_landmarks(), 0), outliers(map_.num_landmarks(), 0);
  for (size_t i = 0; i < map_.num_measurements(); ++i) {
    const Measurement& m = map_.measurements()[i];
    const Landmark& lm = map_.landmark(m.landmark);
    if (lm.removed) continue;
    if (!m.outlier) {
      const Eigen::Vector3d p = map_.T_a_b(m.keyframe, lm.reference) * lm.position;
      Eigen::Vector2d uv;
      if (!camera_.Project(p, &uv) || (uv - m.pixel).norm() > 3.0 * m.sigma) {
        map_.mutable_measurement(i).outlier = true;
      }
    }
    (map_.measurements()[i].outlier ? outliers : inliers)[m.landmark]++;
  }
  std::vector<LandmarkId> cull;
  for (LandmarkId i = 0; i < map_.num_landmarks(); ++i) {
    if (map_.landmark(i).removed) continue;
    if (inliers[i] < 2 || outliers[i] > inliers[i]) cull.push_back(i);
  }
  map_.RemoveLandmarks(cull);
}

bool SlamSystem::Relocalise(const ImagePyramid& pyramid) {
  // PTAM's relocaliser: the keyframe whose small blurry image is closest (SSD), then try to
  // track from its pose with the coarse stage's wide search.
  const cv::Mat small = SmallBlurryImage(pyramid.levels[0]);
  double best = std::numeric_limits<double>::max();
  KeyframeId best_keyframe = kInvalidKeyframe;
  for (KeyframeId k = 0; k < map_.num_keyframes(); ++k) {
    const double d = cv::norm(small, keyframe_data_[k].small_blurry, cv::NORM_L2SQR);
    if (d < best) {
      best = d;
      best_keyframe = k;
    }
  }
  if (best_keyframe == kInvalidKeyframe) return false;
  // Camera at the keyframe: T_camera_latest = T_best_latest.
  T_camera_latest_ = T_latest_keyframe_[best_keyframe].Inverse();
  ResetMotionModels(Rigid3d::Identity());
  peak_found_ = 0;
  tracking_seed_ = best_keyframe;
  RefreshLocalMap(tracking_seed_);
  return true;
}

void SlamSystem::MappingLoop() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (true) {
    queue_changed_.wait(lock, [this] { return stop_ || !queue_.empty(); });
    if (queue_.empty()) return;  // Stopping, and nothing left to map.
    const MappingJob job = queue_.front();
    queue_.pop_front();
    mapping_busy_ = true;
    MapKeyframe(job, &lock, nullptr);
    mapping_busy_ = false;
    queue_changed_.notify_all();
  }
}

void SlamSystem::WaitForMapping() {
  if (options_.threaded_mapping) {
    std::unique_lock<std::mutex> lock(mutex_);
    queue_changed_.wait(lock, [this] { return queue_.empty() && !mapping_busy_; });
  }
  // Without the mutex: a threaded adjuster takes it to write its last results back.
  adjuster_->Flush();
  if (options_.threaded_mapping) {
    // The threaded mode flags and culls before each hand-over, so the adjuster's last results
    // have not been checked yet: check them, as the sequential mode does after every adjustment.
    std::lock_guard<std::mutex> lock(mutex_);
    FlagOutliersAndCull();
  }
}

MapAdjusterStats SlamSystem::mapping_stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return adjuster_->stats();
}

SlamSystem::~SlamSystem() {
  if (mapper_.joinable()) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    queue_changed_.notify_all();
    mapper_.join();
  }
  // The adjuster's threads, if any, go before the map and the mutex they use.
  adjuster_.reset();
}

bool SlamSystem::FinalAdjustment(AdjustmentSummary* summary, std::string* error) {
  return CompleteAdjustment(/*write_back=*/true, /*wait_for_mapping=*/true, summary, error);
}

bool SlamSystem::CheckpointAdjustment(AdjustmentSummary* summary, std::string* error,
                                      bool wait_for_mapping) {
  return CompleteAdjustment(/*write_back=*/false, wait_for_mapping, summary, error);
}

bool SlamSystem::CompleteAdjustment(bool write_back, bool wait_for_mapping,
                                    AdjustmentSummary* summary, std::string* error) {
  if (wait_for_mapping || write_back) WaitForMapping();
  std::unique_lock<std::mutex> lock(mutex_);
  if (!initialised_) {
    *error = "not initialised";
    return false;
  }
  BundleAdjusterOptions options = options_.ba;
  options.solver.max_num_iterations = std::max(options_.full_ba_iterations, 30);
  const auto start = std::chrono::steady_clock::now();
  if (!write_back) {
    Map copy = map_;
    lock.unlock();  // The copy is ours: the mapping threads may go on meanwhile.
    return Adjust(options, ProblemSelection(), &copy, summary, error);
  }
  const bool ok = Adjust(options, ProblemSelection(), &map_, summary, error);
  ba_ms_.push_back(MillisecondsSince(start));
  return ok;
}

Trajectory SlamSystem::KeyframeTrajectory() const {
  Trajectory out;
  for (KeyframeId k = 0; k < map_.num_keyframes(); ++k) {
    out.push_back({map_.keyframe(k).timestamp, map_.T_root_keyframe(k)});
  }
  return out;
}

}  // namespace rba
