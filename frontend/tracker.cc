#include "frontend/tracker.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "frontend/geometry.h"
#include "frontend/pose_optimizer.h"

namespace rba {

Tracker::Tracker(const SlamOptions& options)
    : options_(options), searcher_(options), relocaliser_(options.relocaliser) {}

void Tracker::SetImageWidth(double width) {
  camera_width_ = width;
  // Start wide; good frames narrow the windows down to what the motion needs.
  coarse_radius_ = MaxCoarseRadius();
  fine_radius_ = MaxFineRadius();
}

void Tracker::Start(KeyframeId latest, const Rigid3d& velocity, const Rigid3d& T_camera_latest) {
  latest_ = latest;
  tracking_seed_ = latest;
  peak_found_ = 0;
  T_camera_latest_ = T_camera_latest;
  ResetMotionModels(velocity);
  state_ = TrackingState::kTracking;
  frames_since_keyframe_ = 0;
}

TrackedFrame Tracker::Track(const FrontendMap& map, const ImageFeatures& image,
                            size_t keyframes_queued, FrameResult* result) {
  TrackedFrame tracked;
  // Transforms from every keyframe into the latest one, once per frame (not per point).
  // Each keyframe's pose in the root from its parent's, one exponential per keyframe (the
  // chain of every keyframe walked from scratch would cost the tree's depth for each).
  const Map& m = map.map();
  const size_t n = m.num_keyframes();
  T_root_keyframe_.resize(n);
  computed_.assign(n, 0);
  for (KeyframeId k = 0; k < n; ++k) {
    chain_.clear();
    KeyframeId j = k;
    while (j != kInvalidKeyframe && !computed_[j]) {
      chain_.push_back(j);
      j = m.keyframe(j).parent;
    }
    Rigid3d T = j == kInvalidKeyframe ? Rigid3d::Identity() : T_root_keyframe_[j];
    for (auto it = chain_.rbegin(); it != chain_.rend(); ++it) {
      if (m.keyframe(*it).parent != kInvalidKeyframe) T = T * m.T_parent_keyframe(*it);
      T_root_keyframe_[*it] = T;
      computed_[*it] = 1;
    }
  }
  T_latest_keyframe_.resize(n);
  const Rigid3d T_latest_root = T_root_keyframe_[latest_].Inverse();
  for (KeyframeId k = 0; k < n; ++k) T_latest_keyframe_[k] = T_latest_root * T_root_keyframe_[k];

  const bool was_lost = state_ == TrackingState::kLost;
  if (was_lost && !Relocalise(map, *image.pyramid)) {
    result->state = TrackingState::kLost;
    result->message = "lost: relocalisation found no matching keyframe view";
    return tracked;
  }
  ImageFeatures current = image;
  bool ok = TrackAttempts(map, &current, keyframes_queued, result, &tracked);
  if (!ok && was_lost && options_.descriptor_relocalisation &&
      RelocaliseByDescriptors(map, &current, result)) {
    const FrameResult relocalisation = *result;
    ok = TrackAttempts(map, &current, keyframes_queued, result, &tracked);
    result->relocalised_by_descriptors = ok;
    result->relocalisation_ms = relocalisation.relocalisation_ms;
    result->relocalisation_matches = relocalisation.relocalisation_matches;
    result->relocalisation_inliers = relocalisation.relocalisation_inliers;
  }
  if (ok && was_lost) {
    // A relocalised frame is tracked once more from the pose it was placed at: the first pass
    // searched from a keyframe's pose (or the descriptors' PnP pose) and found what it could in
    // its windows; from the refined pose it finds the frame's landmarks as any frame does. The
    // motion models stay at rest across it.
    const FrameResult first = *result;
    ResetMotionModels(Rigid3d::Identity());
    FrameResult refined;
    TrackedFrame refined_tracked;
    if (TrackAttempts(map, &current, keyframes_queued, &refined, &refined_tracked)) {
      refined.relocalised_by_descriptors = first.relocalised_by_descriptors;
      refined.relocalisation_ms = first.relocalisation_ms;
      refined.relocalisation_matches = first.relocalisation_matches;
      refined.relocalisation_inliers = first.relocalisation_inliers;
      refined.tracking_attempts += first.tracking_attempts;
      *result = refined;
      tracked = std::move(refined_tracked);
    }
    ResetMotionModels(Rigid3d::Identity());
  }
  result->relocalised = ok && was_lost;
  tracked.descriptors = current.descriptors;
  if (!ok) {
    UpdateSearchRadii(/*tracked=*/false, 0.0, 0.0, 0.0);
    state_ = TrackingState::kLost;
    result->state = state_;
    ResetMotionModels(Rigid3d::Identity());
    return tracked;
  }
  state_ = TrackingState::kTracking;
  result->state = state_;
  result->tracked = true;
  ++frames_since_keyframe_;
  return tracked;
}

bool Tracker::TrackAttempts(const FrontendMap& map, ImageFeatures* features,
                            size_t keyframes_queued, FrameResult* result, TrackedFrame* tracked) {
  // Only the landmarks near the tracking seed are searched (see LocalLandmarks).
  RefreshLocalMap(map, tracking_seed_ < map.map().num_keyframes() ? tracking_seed_ : latest_);
  // The motion model whose recent predictions were better, then, if the frame cannot be
  // tracked from it, the other one and no motion at all, with the widest windows: a sudden
  // change of motion costs a few searches instead of a relocalisation.
  const bool constant_first = constant_velocity_error_ <= damped_velocity_error_;
  const Rigid3d predictions[3] = {
      (constant_first ? constant_velocity_ : damped_velocity_) * T_camera_latest_,
      (constant_first ? damped_velocity_ : constant_velocity_) * T_camera_latest_,
      T_camera_latest_};
  // With the matcher kBoth, the image's descriptors are computed only when the patches alone
  // track the frame poorly (a blurred frame, a changed view): the same prediction is then tried
  // again with descriptors, and so are the retries.
  ImageFeatures& current = *features;
  const bool lazy = current.descriptors == nullptr && current.lazy_descriptors != nullptr;
  bool ok = false;
  int tries = 0;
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
    for (int pass = 0; pass < 2 && !ok; ++pass) {
      const bool patches_only = current.descriptors == nullptr;
      if (pass == 1 && !(lazy && patches_only)) break;
      if (pass == 1) {
        *current.lazy_descriptors =
            ComputeDescriptors(*current.pyramid, *current.corners, options_.orb);
        current.descriptors = current.lazy_descriptors;
      }
      FrameResult attempt_result;
      TrackedFrame attempt_tracked;
      ok = TrackFrom(map, current, predictions[attempt], coarse_radius, fine_radius,
                     keyframes_queued, /*accept_poor=*/!(lazy && current.descriptors == nullptr),
                     &attempt_result, &attempt_tracked);
      if (ok || tries == 0) {
        *result = attempt_result;
        *tracked = std::move(attempt_tracked);
      }
      result->tracking_attempts = ++tries;
    }
  }
  return ok;
}

bool Tracker::RelocaliseByDescriptors(const FrontendMap& map, ImageFeatures* current,
                                      FrameResult* result) {
  if (current->descriptors == nullptr) {
    if (current->lazy_descriptors == nullptr) return false;
    *current->lazy_descriptors =
        ComputeDescriptors(*current->pyramid, *current->corners, options_.orb);
    current->descriptors = current->lazy_descriptors;
  }
  const Relocalisation r = relocaliser_.Relocalise(map, *current->corners, *current->descriptors);
  result->relocalisation_ms = r.milliseconds;
  result->relocalisation_matches = r.matches;
  result->relocalisation_inliers = r.inliers;
  if (!r.success) return false;
  // The camera relative to the latest keyframe: T_camera_latest = T_camera_root T_root_latest.
  T_camera_latest_ = r.T_root_camera.Inverse() * T_root_keyframe_[latest_];
  ResetMotionModels(Rigid3d::Identity());
  peak_found_ = 0;
  tracking_seed_ = r.keyframe;
  return true;
}

void Tracker::OnKeyframeAdded(KeyframeId id) {
  // Every keyframe's pose in the new one, from the frame's pose in the old latest.
  T_latest_keyframe_.push_back(T_camera_latest_.Inverse());
  const Rigid3d T_new_latest = T_camera_latest_;
  for (Rigid3d& T : T_latest_keyframe_) T = T_new_latest * T;
  latest_ = id;
  tracking_seed_ = id;
  T_camera_latest_ = Rigid3d::Identity();
  frames_since_keyframe_ = 1;  // This frame.
  peak_found_ = 0;
}

bool Tracker::TrackFrom(const FrontendMap& map, const ImageFeatures& image,
                        const Rigid3d& T_predicted, double coarse_radius, double fine_radius,
                        size_t keyframes_queued, bool accept_poor, FrameResult* result,
                        TrackedFrame* tracked) {
  Rigid3d T = T_predicted;
  result->coarse_radius_px = coarse_radius;
  result->fine_radius_px = fine_radius;
  std::vector<FoundLandmark> found;
  std::vector<bool> inlier;
  const int coarse_attempted = searcher_.Search(
      map, image, T_latest_keyframe_, T, {/*coarse=*/true, options_.coarse_features, coarse_radius},
      &local_landmarks_, &found);
  if (coarse_attempted > 0 && static_cast<int>(found.size()) >= 10) {
    Rigid3d refined = T;
    if (OptimizeCameraPose(map, found, &refined, &inlier)) T = refined;
  }
  const Rigid3d T_coarse = T;
  found.clear();
  const int attempted = searcher_.Search(map, image, T_latest_keyframe_, T,
                                         {/*coarse=*/false, options_.fine_features, fine_radius},
                                         &local_landmarks_, &found);
  result->attempted = attempted;
  if (static_cast<int>(found.size()) < options_.min_found ||
      !OptimizeCameraPose(map, found, &T, &inlier)) {
    result->found = static_cast<int>(found.size());
    result->message = "lost: " + std::to_string(found.size()) + " of " + std::to_string(attempted) +
                      " landmarks found";
    return false;
  }
  std::vector<FoundLandmark> inliers;
  std::vector<double> depths;
  for (size_t i = 0; i < found.size(); ++i) {
    if (!inlier[i]) continue;
    inliers.push_back(found[i]);
    const Landmark& lm = map.map().landmark(found[i].landmark);
    depths.push_back((T * (T_latest_keyframe_[lm.reference] * lm.position)).z());
  }
  result->found = static_cast<int>(inliers.size());
  const double fraction = attempted > 0 ? double(inliers.size()) / attempted : 0.0;
  if (fraction < options_.lost_fraction || result->found < options_.min_found) {
    result->message = "lost: tracking quality " + std::to_string(fraction);
    return false;
  }
  if (!accept_poor && fraction < kPoorShare * typical_fraction_) {
    result->message = "poor: tracking quality " + std::to_string(fraction);
    return false;
  }
  const bool good = fraction >= options_.good_fraction;
  UpdateMotionModels(map, found, inlier, T);
  UpdateSearchRadii(/*tracked=*/true, fraction,
                    MedianPredictionError(map, found, inlier, T_predicted),
                    MedianPredictionError(map, found, inlier, T_coarse));
  // What the tracker still sees of the map: the landmarks found now against the most found in
  // a frame since the last keyframe (landmarks are made only in keyframes, so the count falls
  // as the view moves on from them).
  peak_found_ = std::max(peak_found_, result->found);
  result->reference_share = double(result->found) / peak_found_;
  T_camera_latest_ = T;
  // The next frame's local map grows from the keyframe that shares the most landmarks with
  // this one (the camera may have come back to older keyframes' views).
  std::vector<int> shared(map.map().num_keyframes(), 0);
  for (const FoundLandmark& f : inliers) {
    for (KeyframeId k : map.observers(f.landmark)) ++shared[k];
  }
  tracking_seed_ =
      static_cast<KeyframeId>(std::max_element(shared.begin(), shared.end()) - shared.begin());
  // A keyframe needs a pose the map can build on: good tracking, or at least 2 min_found
  // inliers, a pose well determined whatever share of the attempted landmarks they are. The
  // count serves a view whose found fraction stays low while its pose is sound (a camera moving
  // backward: what it saw stays in view, shrinking, while new ground enters at the borders),
  // and one running out of landmarks, where a keyframe from the inliers left is what keeps the
  // camera on the map (as ORB-SLAM does).
  const bool sound = result->found >= 2 * options_.min_found;
  tracked->tracked = true;
  tracked->make_keyframe =
      (good || sound) &&
      ShouldAddKeyframe(map.map(), T, Median(depths), result->reference_share, keyframes_queued);
  tracked->inliers = std::move(inliers);
  return true;
}

bool Tracker::OptimizeCameraPose(const FrontendMap& map, const std::vector<FoundLandmark>& found,
                                 Rigid3d* T_camera_latest, std::vector<bool>* inlier) const {
  std::vector<PoseObservation> observations;
  observations.reserve(found.size());
  for (const FoundLandmark& f : found) {
    const Landmark& lm = map.map().landmark(f.landmark);
    observations.push_back(
        {T_latest_keyframe_[lm.reference] * lm.position, f.pixel, ImagePyramid::Scale(f.level)});
  }
  const PoseResult pose = OptimizePose(map.camera(), observations, *T_camera_latest, options_.pose);
  if (!pose.success) return false;
  *T_camera_latest = pose.T_camera_reference;
  *inlier = pose.inlier;
  return true;
}

double Tracker::MedianPredictionError(const FrontendMap& map,
                                      const std::vector<FoundLandmark>& found,
                                      const std::vector<bool>& inlier,
                                      const Rigid3d& T_camera_latest) const {
  std::vector<double> errors;
  for (size_t i = 0; i < found.size(); ++i) {
    if (!inlier[i]) continue;
    const Landmark& lm = map.map().landmark(found[i].landmark);
    Eigen::Vector2d uv;
    if (map.camera().Project(T_camera_latest * (T_latest_keyframe_[lm.reference] * lm.position),
                             &uv)) {
      errors.push_back((uv - found[i].pixel).norm());
    }
  }
  return Median(errors);
}

void Tracker::RefreshLocalMap(const FrontendMap& map, KeyframeId seed) {
  // Rebuilt when the seed changes or the map has grown (a keyframe's landmarks, new ones).
  if (seed == local_seed_ && map.map().num_landmarks() == local_built_landmarks_ &&
      map.map().num_measurements() == local_built_measurements_) {
    return;
  }
  local_seed_ = seed;
  local_built_landmarks_ = map.map().num_landmarks();
  local_built_measurements_ = map.map().num_measurements();
  map.LocalLandmarks(seed, options_.local_covisible_keyframes, &local_scratch_, &local_landmarks_);
}

double Tracker::MaxCoarseRadius() const {
  return std::max(options_.min_coarse_radius_px, camera_width_ / 6.0);
}

double Tracker::MaxFineRadius() const {
  return std::max(options_.min_fine_radius_px, camera_width_ / 30.0);
}

void Tracker::ResetMotionModels(const Rigid3d& velocity) {
  constant_velocity_ = damped_velocity_ = velocity;
  constant_velocity_error_ = damped_velocity_error_ = 0.0;
}

void Tracker::UpdateSearchRadii(bool tracked, double fraction, double prediction_error,
                                double coarse_error) {
  // A window a few times the median error of the prediction (the motion model's for the
  // coarse stage, the coarse stage's for the fine one). The errors found are at most the radius
  // searched, so a lost frame, or one that found far fewer landmarks than this sequence's
  // frames usually find, doubles it instead; "usually" is measured (the found fraction of
  // tracked frames, smoothed), as it differs between kinds of scene and camera.
  const double coarse_max = MaxCoarseRadius();
  const double fine_max = MaxFineRadius();
  const bool poor = !tracked || fraction < kPoorShare * typical_fraction_;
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

void Tracker::UpdateMotionModels(const FrontendMap& map, const std::vector<FoundLandmark>& found,
                                 const std::vector<bool>& inlier, const Rigid3d& T) {
  // Each model's error on this frame (the median pixel error of its prediction), smoothed over
  // the last few frames, then both models take in the measured motion.
  const double constant_error =
      MedianPredictionError(map, found, inlier, constant_velocity_ * T_camera_latest_);
  const double damped_error =
      MedianPredictionError(map, found, inlier, damped_velocity_ * T_camera_latest_);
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

bool Tracker::ShouldAddKeyframe(const Map& map, const Rigid3d& T_camera_latest, double median_depth,
                                double reference_share, size_t keyframes_queued) const {
  if (frames_since_keyframe_ + 1 < options_.min_frames_between_keyframes) return false;
  if (keyframes_queued >= 3) return false;  // The mapper is behind: wait for it (PTAM's rule).
  if (!(median_depth > 0.0)) return false;
  // Distance from the camera centre to the nearest keyframe centre, against the scene depth.
  const Eigen::Vector3d center = T_camera_latest.Inverse().t;
  double nearest = std::numeric_limits<double>::max();
  for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
    nearest = std::min(nearest, (T_latest_keyframe_[k].t - center).norm());
  }
  if (nearest > options_.keyframe_translation_ratio * median_depth) return true;
  // The view has moved on (the landmarks found are falling) with some baseline from the
  // reference keyframe: a new keyframe before the map runs out. The nearest keyframe may be
  // close and look elsewhere (a hand turning over a desk), so it does not count here.
  return reference_share < options_.keyframe_reference_share &&
         center.norm() > options_.keyframe_min_translation_ratio * median_depth;
}

bool Tracker::Relocalise(const FrontendMap& map, const ImagePyramid& pyramid) {
  // PTAM's relocaliser: the keyframe whose small blurry image is closest (SSD), then try to
  // track from its pose with the coarse stage's wide search.
  const cv::Mat small = SmallBlurryImage(pyramid.levels[0]);
  double best = std::numeric_limits<double>::max();
  KeyframeId best_keyframe = kInvalidKeyframe;
  for (KeyframeId k = 0; k < map.map().num_keyframes(); ++k) {
    const double d = cv::norm(small, map.image(k).small_blurry, cv::NORM_L2SQR);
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
  RefreshLocalMap(map, tracking_seed_);
  return true;
}

}  // namespace rba
