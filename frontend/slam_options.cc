#include "frontend/slam_options.h"

#include <cmath>

namespace rba {

PtamAdjusterOptions PtamOptionsFrom(const SlamOptions& options) {
  PtamAdjusterOptions ptam;
  ptam.ba = options.ba;
  ptam.local_ba_neighbours = options.local_ba_neighbours;
  ptam.full_ba_interval = options.full_ba_interval;
  ptam.local_ba_iterations = options.local_ba_iterations;
  ptam.full_ba_iterations = options.full_ba_iterations;
  return ptam;
}

const char* LandmarkMatcherName(LandmarkMatcher matcher) {
  switch (matcher) {
    case LandmarkMatcher::kPatch:
      return "patch";
    case LandmarkMatcher::kDescriptor:
      return "descriptor";
    case LandmarkMatcher::kBoth:
      return "both";
  }
  return "unknown";
}

bool ParseLandmarkMatcher(const std::string& name, LandmarkMatcher* out) {
  for (LandmarkMatcher m :
       {LandmarkMatcher::kPatch, LandmarkMatcher::kDescriptor, LandmarkMatcher::kBoth}) {
    if (name == LandmarkMatcherName(m)) {
      *out = m;
      return true;
    }
  }
  return false;
}

const char* TrackingStateName(TrackingState state) {
  switch (state) {
    case TrackingState::kNotInitialised:
      return "not_initialised";
    case TrackingState::kTracking:
      return "tracking";
    case TrackingState::kLost:
      return "lost";
  }
  return "unknown";
}

bool SlamOptions::Check(std::string* error) const {
  if (!detector.Check(error) || !orb.Check(error) || !relocaliser.Check(error) ||
      !pose.Check(error) || !two_view.Check(error) || !tree.Check(error) || !ba.Check(error) ||
      !PtamOptionsFrom(*this).Check(error)) {
    return false;
  }
  if (coarse_features < 6 || fine_features < coarse_features) {
    *error = "need 6 <= coarse_features <= fine_features";
  } else if (local_covisible_keyframes < 2) {
    *error =
        "local_covisible_keyframes must be >= 2, got " + std::to_string(local_covisible_keyframes);
  } else if (max_verify_distance < 0 || max_verify_distance > kOrbDescriptorBits) {
    *error = "max_verify_distance must be in [0, 256], got " + std::to_string(max_verify_distance);
  } else if (min_frames_between_keyframes < 1) {
    *error = "min_frames_between_keyframes must be >= 1, got " +
             std::to_string(min_frames_between_keyframes);
  } else if (!(keyframe_translation_ratio > 0.0) || !std::isfinite(keyframe_translation_ratio)) {
    *error = "keyframe_translation_ratio must be finite and > 0";
  } else if (!(keyframe_reference_share >= 0.0 && keyframe_reference_share <= 1.0)) {
    *error = "keyframe_reference_share must be in [0, 1]";
  } else if (!(keyframe_min_translation_ratio >= 0.0) ||
             !(keyframe_min_translation_ratio <= keyframe_translation_ratio)) {
    *error = "need 0 <= keyframe_min_translation_ratio <= keyframe_translation_ratio";
  } else if (!(coarse_radius_px >= 0.0) || !(fine_radius_px >= 0.0) ||
             !std::isfinite(coarse_radius_px) || !std::isfinite(fine_radius_px)) {
    *error = "coarse_radius_px and fine_radius_px must be >= 0 (0: adaptive) and finite";
  } else if (!(min_coarse_radius_px > 0.0) || !(min_fine_radius_px > 0.0) ||
             !std::isfinite(min_coarse_radius_px) || !std::isfinite(min_fine_radius_px)) {
    *error = "min_coarse_radius_px and min_fine_radius_px must be finite and > 0";
  } else if (!(lost_fraction < good_fraction) || good_fraction > 1.0 || lost_fraction < 0.0) {
    *error = "need 0 <= lost_fraction < good_fraction <= 1";
  } else if (keyframe_search_budget < 0) {
    *error = "keyframe_search_budget must be >= 0 (0: only the landmarks tracked), got " +
             std::to_string(keyframe_search_budget);
  } else if (!(keyframe_search_radius_px > 0.0) || !std::isfinite(keyframe_search_radius_px)) {
    *error = "keyframe_search_radius_px must be finite and > 0";
  } else if (new_landmarks_per_keyframe < 0) {
    *error = "new_landmarks_per_keyframe must be >= 0, got " +
             std::to_string(new_landmarks_per_keyframe);
  } else if (final_ba_threads < 1) {
    *error = "final_ba_threads must be >= 1, got " + std::to_string(final_ba_threads);
  } else if (finishing_threads < 1) {
    *error = "finishing_threads must be >= 1, got " + std::to_string(finishing_threads);
  } else if (triangulation_threads < 1) {
    *error = "triangulation_threads must be >= 1, got " + std::to_string(triangulation_threads);
  } else if (init_min_frames < 1 || init_max_frames <= init_min_frames) {
    *error = "need 1 <= init_min_frames < init_max_frames";
  } else {
    return true;
  }
  return false;
}

}  // namespace rba
