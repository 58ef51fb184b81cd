#include "frontend/relocaliser.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <map>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/flann.hpp>
#include <unordered_map>
#include <utility>

#include "frontend/pose_optimizer.h"

namespace rba {

bool RelocaliserOptions::Check(std::string* error) const {
  if (max_distance < 0 || max_distance > kOrbDescriptorBits) {
    *error = "relocaliser max_distance must be in [0, 256], got " + std::to_string(max_distance);
  } else if (!(ratio > 0.0 && ratio <= 1.0)) {
    *error = "relocaliser ratio must be in (0, 1]";
  } else if (candidate_keyframes < 1 || covisible_keyframes < 0) {
    *error = "relocaliser candidate_keyframes must be >= 1 and covisible_keyframes >= 0";
  } else if (!(ransac_threshold_px > 0.0) || ransac_iterations < 1) {
    *error = "relocaliser ransac_threshold_px must be > 0 and ransac_iterations >= 1";
  } else if (min_inliers < 6 || min_pnp_inliers < 6) {
    *error = "relocaliser min_inliers and min_pnp_inliers must be >= 6, got " +
             std::to_string(min_inliers) + " and " + std::to_string(min_pnp_inliers);
  } else {
    return true;
  }
  return false;
}

Relocaliser::Relocaliser(const RelocaliserOptions& options) : options_(options) {}

Relocaliser::~Relocaliser() = default;

namespace {

void CopyDescriptor(const OrbDescriptor& descriptor, uchar* row) {
  std::memcpy(row, descriptor.bits.data(), sizeof(descriptor.bits));
}

}  // namespace

void Relocaliser::UpdateIndex(const FrontendMap& map) {
  const size_t n = map.map().num_landmarks();
  // Landmarks are only appended between rebuilds; a smaller map (culled) renumbers them.
  if (index_ != nullptr && n >= landmarks_at_build_ && n < landmarks_at_build_ + n / 10 + 1) {
    return;
  }
  indexed_landmarks_.clear();
  for (LandmarkId i = 0; i < n; ++i) {
    if (map.appearance(i).valid) indexed_landmarks_.push_back(i);
  }
  landmarks_at_build_ = n;
  index_.reset();
  if (indexed_landmarks_.empty()) return;
  indexed_descriptors_.create(static_cast<int>(indexed_landmarks_.size()), 32, CV_8U);
  for (size_t j = 0; j < indexed_landmarks_.size(); ++j) {
    CopyDescriptor(map.appearance(indexed_landmarks_[j]).descriptor,
                   indexed_descriptors_.ptr<uchar>(static_cast<int>(j)));
  }
  // 12 tables of 20-bit keys, probing neighbouring buckets (OpenCV's suggested start for ORB).
  index_ = std::make_unique<cv::flann::Index>(
      indexed_descriptors_, cv::flann::LshIndexParams(12, 20, 2), cvflann::FLANN_DIST_HAMMING);
}

std::vector<Relocaliser::Match> Relocaliser::MatchCorners(const FrontendMap& map,
                                                          const CornerDescriptors& descriptors) {
  std::vector<int> corners;
  for (size_t c = 0; c < descriptors.valid.size(); ++c) {
    if (descriptors.valid[c]) corners.push_back(static_cast<int>(c));
  }
  std::vector<Match> matches;
  if (corners.empty()) return matches;
  cv::Mat queries(static_cast<int>(corners.size()), 32, CV_8U);
  for (size_t q = 0; q < corners.size(); ++q) {
    CopyDescriptor(descriptors.descriptors[corners[q]], queries.ptr<uchar>(static_cast<int>(q)));
  }
  cv::Mat indices, distances;
  if (index_ != nullptr) {
    index_->knnSearch(queries, indices, distances, 2, cv::flann::SearchParams(32));
  }
  const size_t n = map.map().num_landmarks();
  for (size_t q = 0; q < corners.size(); ++q) {
    const OrbDescriptor& d = descriptors.descriptors[corners[q]];
    // The two nearest landmarks: from the index, then those added since it was built.
    int best = kOrbDescriptorBits + 1, second = kOrbDescriptorBits + 1;
    LandmarkId best_landmark = kInvalidLandmark;
    auto consider = [&](LandmarkId landmark, int distance) {
      if (distance < best) {
        second = best;
        best = distance;
        best_landmark = landmark;
      } else if (distance < second) {
        second = distance;
      }
    };
    if (index_ != nullptr) {
      for (int k = 0; k < 2; ++k) {
        const int j = indices.at<int>(static_cast<int>(q), k);
        if (j < 0 || static_cast<size_t>(j) >= indexed_landmarks_.size()) continue;
        const LandmarkId landmark = indexed_landmarks_[j];
        consider(landmark, HammingDistance(d, map.appearance(landmark).descriptor));
      }
    }
    for (LandmarkId i = static_cast<LandmarkId>(landmarks_at_build_); i < n; ++i) {
      if (map.appearance(i).valid) consider(i, HammingDistance(d, map.appearance(i).descriptor));
    }
    if (best_landmark != kInvalidLandmark && best <= options_.max_distance &&
        best < options_.ratio * second) {
      matches.push_back({best_landmark, corners[q]});
    }
  }
  return matches;
}

bool Relocaliser::TryCandidate(const FrontendMap& map, KeyframeId candidate,
                               const std::vector<Corner>& corners,
                               const CornerDescriptors& descriptors,
                               const std::vector<Match>& matches, Relocalisation* result) const {
  const Map& m = map.map();
  std::vector<char> nearby(m.num_keyframes(), 0);
  nearby[candidate] = 1;
  for (KeyframeId k : map.CovisibleKeyframes(candidate, options_.covisible_keyframes)) {
    nearby[k] = 1;
  }
  const Camera& camera = map.camera();
  std::vector<cv::Point3d> points;
  std::vector<cv::Point2d> normalized;
  std::vector<PoseObservation> observations;
  std::vector<const Match*> observed;  // The match of each observation.
  for (const Match& match : matches) {
    const std::vector<KeyframeId>& observers = map.observers(match.landmark);
    if (std::none_of(observers.begin(), observers.end(),
                     [&nearby](KeyframeId k) { return nearby[k] != 0; })) {
      continue;
    }
    const Corner& corner = corners[match.corner];
    const Eigen::Vector2d pixel = corner.Level0();
    Eigen::Vector2d x;
    if (!camera.Unproject(pixel, &x)) continue;
    const Eigen::Vector3d p = m.PositionInRoot(match.landmark);
    points.emplace_back(p.x(), p.y(), p.z());
    normalized.emplace_back(x.x(), x.y());
    observations.push_back({p, pixel, ImagePyramid::Scale(corner.level)});
    observed.push_back(&match);
  }
  // Fewer matches than min_inliers may still give a first pose (min_pnp_inliers), which the
  // landmarks projected at it then confirm or not (below).
  const int min_first = std::min(options_.min_inliers, options_.min_pnp_inliers);
  if (static_cast<int>(points.size()) < min_first) return false;
  cv::Mat rvec, tvec;
  std::vector<int> ransac_inliers;
  const double focal = 0.5 * (camera.params[0] + camera.params[1]);
  if (!cv::solvePnPRansac(points, normalized, cv::Mat::eye(3, 3, CV_64F), cv::noArray(), rvec, tvec,
                          /*useExtrinsicGuess=*/false, options_.ransac_iterations,
                          static_cast<float>(options_.ransac_threshold_px / focal), 0.999,
                          ransac_inliers, cv::SOLVEPNP_EPNP) ||
      static_cast<int>(ransac_inliers.size()) < min_first) {
    return false;
  }
  cv::Mat R_cv;
  cv::Rodrigues(rvec, R_cv);
  Rigid3d T_camera_root;
  cv::cv2eigen(R_cv, T_camera_root.R);
  T_camera_root.t = Eigen::Vector3d(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2));
  // Refined on every nearby match (the robust loss weighs the RANSAC outliers down again).
  PoseOptimizerOptions pose;
  pose.loss = PoseRobustLoss::kTukey;
  pose.min_inliers = min_first;
  const PoseResult refined = OptimizePose(camera, observations, T_camera_root, pose);
  if (!refined.success || refined.num_inliers < min_first) return false;
  Relocalisation found;
  found.T_root_camera = refined.T_camera_reference.Inverse();
  found.keyframe = candidate;
  found.inliers = refined.num_inliers;
  std::unordered_map<LandmarkId, int> paired;  // Two corners matched to one landmark: the first.
  for (size_t i = 0; i < observations.size(); ++i) {
    if (refined.inlier[i] && paired.emplace(observed[i]->landmark, 0).second) {
      found.inlier_matches.push_back(
          {observed[i]->landmark, observed[i]->corner, observations[i].point});
    }
  }
  if (found.inliers < options_.min_inliers) {
    // Too few to accept: the place's landmarks projected at the pose, each paired with a corner
    // near its projection that matches its descriptor, and the pose optimised again on all of
    // them. A right pose gathers many; a wrong one, few.
    AddProjectedMatches(map, corners, descriptors, &found);
    found.guided = true;
    std::vector<PoseObservation> all;
    for (const RelocalisationInlier& m : found.inlier_matches) {
      all.push_back(
          {m.p_root, corners[m.corner].Level0(), ImagePyramid::Scale(corners[m.corner].level)});
    }
    pose.min_inliers = options_.min_inliers;
    const PoseResult confirmed = OptimizePose(camera, all, refined.T_camera_reference, pose);
    if (!confirmed.success || confirmed.num_inliers < options_.min_inliers) return false;
    found.T_root_camera = confirmed.T_camera_reference.Inverse();
    found.inliers = confirmed.num_inliers;
    std::vector<RelocalisationInlier> kept;
    for (size_t i = 0; i < all.size(); ++i) {
      if (confirmed.inlier[i]) kept.push_back(found.inlier_matches[i]);
    }
    found.inlier_matches = std::move(kept);
  }
  result->success = true;
  result->T_root_camera = found.T_root_camera;
  result->keyframe = candidate;
  result->inliers = found.inliers;
  result->inlier_matches = std::move(found.inlier_matches);
  result->guided = found.guided;
  return true;
}

namespace {

// The corners with descriptors by level-0 position, in square cells, for the corners near a
// point.
class CornerCells {
 public:
  CornerCells(const std::vector<Corner>& corners, const CornerDescriptors& descriptors,
              double max_radius_level0) {
    for (size_t c = 0; c < corners.size(); ++c) {
      if (!descriptors.valid[c]) continue;
      const Eigen::Vector2d p = corners[c].Level0();
      cells_[Key(Cell(p.x()), Cell(p.y()))].push_back(static_cast<int>(c));
    }
    reach_ = static_cast<int>(std::ceil(max_radius_level0 / kCell));
  }
  // Calls visit(corner) for every corner within max_radius_level0 of `pixel`'s cell (and more).
  template <typename Visitor>
  void ForEachNear(const Eigen::Vector2d& pixel, Visitor&& visit) const {
    // A projection far outside any image (a point just in front of the camera) has no corner
    // near it, and its cell would not fit an int.
    if (!(std::abs(pixel.x()) < 1e7 && std::abs(pixel.y()) < 1e7)) return;
    const int cx = Cell(pixel.x()), cy = Cell(pixel.y());
    for (int dy = -reach_; dy <= reach_; ++dy) {
      for (int dx = -reach_; dx <= reach_; ++dx) {
        const auto it = cells_.find(Key(cx + dx, cy + dy));
        if (it == cells_.end()) continue;
        for (int c : it->second) visit(c);
      }
    }
  }

 private:
  static constexpr double kCell = 16.0;  // Pixels.
  static int Cell(double x) { return static_cast<int>(std::floor(x / kCell)); }
  // The two cell coordinates' bits side by side (negative ones too: no shift of a negative).
  static uint64_t Key(int x, int y) {
    return (uint64_t{static_cast<uint32_t>(x)} << 32) | static_cast<uint32_t>(y);
  }
  std::unordered_map<uint64_t, std::vector<int>> cells_;
  int reach_ = 1;
};

}  // namespace

void Relocaliser::AddProjectedMatches(const FrontendMap& map, const std::vector<Corner>& corners,
                                      const CornerDescriptors& descriptors,
                                      Relocalisation* result) const {
  int top_level = 0;
  for (const Corner& c : corners) top_level = std::max(top_level, c.level);
  const CornerCells cells(corners, descriptors,
                          options_.ransac_threshold_px * ImagePyramid::Scale(top_level));
  std::vector<char> corner_taken(corners.size(), 0);
  std::unordered_map<LandmarkId, int> taken;  // Landmarks paired already.
  for (const RelocalisationInlier& m : result->inlier_matches) {
    corner_taken[m.corner] = 1;
    taken[m.landmark] = m.corner;
  }
  // Each landmark of the place, at its best corner; a corner claimed twice goes to the closer
  // descriptor.
  CovisibilityScratch scratch;
  std::vector<LandmarkId> landmarks;
  map.LocalLandmarks(result->keyframe, options_.covisible_keyframes, &scratch, &landmarks);
  const Rigid3d T_camera_root = result->T_root_camera.Inverse();
  struct Claim {
    LandmarkId landmark = kInvalidLandmark;
    int distance = kOrbDescriptorBits + 1;
    Eigen::Vector3d p_root;
  };
  std::map<int, Claim> claims;  // By corner, in corner order.
  for (LandmarkId l : landmarks) {
    if (taken.count(l) != 0 || !map.appearance(l).valid) continue;
    const Eigen::Vector3d p_root = map.map().PositionInRoot(l);
    const Eigen::Vector3d p = T_camera_root * p_root;
    Eigen::Vector2d pixel;
    if (p.z() <= 0.0 || !map.camera().Project(p, &pixel)) continue;
    int best = options_.max_distance + 1, best_corner = -1;
    cells.ForEachNear(pixel, [&](int c) {
      if (corner_taken[c] ||
          (corners[c].Level0() - pixel).norm() >
              options_.ransac_threshold_px * ImagePyramid::Scale(corners[c].level)) {
        return;
      }
      const int d = HammingDistance(descriptors.descriptors[c], map.appearance(l).descriptor);
      if (d < best) {
        best = d;
        best_corner = c;
      }
    });
    if (best_corner < 0) continue;
    Claim& claim = claims[best_corner];
    if (best < claim.distance) claim = {l, best, p_root};
  }
  for (const auto& [corner, claim] : claims) {
    result->inlier_matches.push_back({claim.landmark, corner, claim.p_root});
  }
}

Relocalisation Relocaliser::Relocalise(const FrontendMap& map, const std::vector<Corner>& corners,
                                       const CornerDescriptors& descriptors) {
  const auto start = std::chrono::steady_clock::now();
  Relocalisation result;
  UpdateIndex(map);
  const std::vector<Match> matches = MatchCorners(map, descriptors);
  result.matches = static_cast<int>(matches.size());
  // Votes: each matched landmark for every keyframe that measures it.
  std::unordered_map<KeyframeId, int> votes;
  for (const Match& match : matches) {
    for (KeyframeId k : map.observers(match.landmark)) ++votes[k];
  }
  std::vector<std::pair<int, KeyframeId>> ranked;
  for (const auto& [k, count] : votes) ranked.emplace_back(-count, k);
  std::sort(ranked.begin(), ranked.end());
  for (const auto& [negative_votes, candidate] : ranked) {
    if (result.candidates_tried >= options_.candidate_keyframes) break;
    if (-negative_votes < std::min(options_.min_inliers, options_.min_pnp_inliers)) break;
    ++result.candidates_tried;
    if (TryCandidate(map, candidate, corners, descriptors, matches, &result)) {
      if (options_.project_landmarks && !result.guided) {
        AddProjectedMatches(map, corners, descriptors, &result);
      }
      break;
    }
  }
  result.milliseconds =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  return result;
}

}  // namespace rba
