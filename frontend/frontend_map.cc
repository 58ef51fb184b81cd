#include "frontend/frontend_map.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <iterator>
#include <sstream>
#include <utility>

#include "frontend/geometry.h"

namespace rba {

std::vector<CornerGrid> MakeGrids(const ImagePyramid& pyramid, const std::vector<Corner>& corners) {
  std::vector<CornerGrid> grids;
  for (int level = 0; level < static_cast<int>(pyramid.levels.size()); ++level) {
    grids.emplace_back(corners, level, pyramid.levels[level].cols, pyramid.levels[level].rows);
  }
  return grids;
}

FrontendMap::FrontendMap(const Camera& camera, bool global_frame, const OrbDescriptorOptions& orb)
    : camera_(camera), global_frame_(global_frame), orb_(orb) {
  map_.AddCamera(camera_);
}

void FrontendMap::Reset() {
  map_ = Map();
  map_.AddCamera(camera_);
}

bool FrontendMap::Restore(Map map, const std::vector<cv::Mat>& keyframe_images,
                          const FeatureDetectorOptions& detector, std::string* error) {
  if (map.num_cameras() != 1 || map.camera(0).model != camera_.model ||
      map.camera(0).params.size() != camera_.params.size()) {
    *error = "the map has " + std::to_string(map.num_cameras()) +
             " cameras or another camera model; the frontend needs its one pinhole camera";
    return false;
  }
  static const char* const kNames[] = {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"};
  for (size_t i = 0; i < camera_.params.size(); ++i) {
    const double a = map.camera(0).params[i], b = camera_.params[i];
    if (std::abs(a - b) > 1e-6 * std::max({1.0, std::abs(a), std::abs(b)})) {
      std::ostringstream message;
      message.precision(9);
      message << "the map's camera is not this sequence's: "
              << (i < std::size(kNames) ? kNames[i] : "a parameter") << " is " << a
              << " in the map, " << b << " here";
      *error = message.str();
      return false;
    }
  }
  if (map.num_keyframes() == 0 || keyframe_images.size() != map.num_keyframes()) {
    *error = "the map has " + std::to_string(map.num_keyframes()) + " keyframes and " +
             std::to_string(keyframe_images.size()) + " keyframe images";
    return false;
  }
  for (size_t k = 0; k < keyframe_images.size(); ++k) {
    const cv::Mat& image = keyframe_images[k];
    const cv::Mat& first = keyframe_images[0];
    if (image.empty() || image.type() != CV_8UC1 || image.size() != first.size()) {
      *error = "keyframe " + std::to_string(k) + "'s image is " + std::to_string(image.cols) + "x" +
               std::to_string(image.rows) + " with " + std::to_string(image.channels()) +
               " channels; keyframe 0's is " + std::to_string(first.cols) + "x" +
               std::to_string(first.rows) + ", and all must be 8-bit grayscale";
      return false;
    }
  }
  map_ = std::move(map);
  images_.clear();
  sources_.clear();
  appearances_.clear();
  observers_.clear();
  keyframe_landmarks_.clear();
  for (const cv::Mat& image : keyframe_images) AddKeyframeImage(image, detector);
  sources_.resize(map_.num_landmarks());
  appearances_.resize(map_.num_landmarks());
  observers_.resize(map_.num_landmarks());
  keyframe_landmarks_.resize(map_.num_keyframes());
  const int max_level = std::max(detector.num_levels - 1, 0);
  for (const Measurement& z : map_.measurements()) {
    // Measurements keep their level as sigma = 2^level.
    const int level = std::clamp(static_cast<int>(std::lround(std::log2(z.sigma))), 0, max_level);
    IndexMeasurement(z.landmark, z.keyframe, z.pixel, level);
  }
  return true;
}

void FrontendMap::AddKeyframeImage(const ImagePyramid& pyramid, std::vector<Corner> corners,
                                   std::vector<CornerGrid> grids,
                                   const CornerDescriptors* descriptors) {
  AddKeyframeImageWithoutDescriptors(pyramid, std::move(corners), std::move(grids));
  KeyframeImage& image = images_.back();
  image.descriptors =
      descriptors != nullptr ? *descriptors : ComputeDescriptors(pyramid, image.corners, orb_);
  image.has_descriptors = true;
}

void FrontendMap::AddKeyframeImageWithoutDescriptors(const ImagePyramid& pyramid,
                                                     std::vector<Corner> corners,
                                                     std::vector<CornerGrid> grids) {
  KeyframeImage image;
  image.pyramid = pyramid;
  image.corners = std::move(corners);
  image.grids = std::move(grids);
  image.small_blurry = SmallBlurryImage(pyramid.levels[0]);
  images_.push_back(std::move(image));
}

void FrontendMap::SetKeyframeDescriptors(KeyframeId keyframe, CornerDescriptors descriptors) {
  KeyframeImage& image = images_[keyframe];
  CHECK(!image.has_descriptors) << "keyframe " << keyframe << " already has its descriptors";
  CHECK_EQ(descriptors.valid.size(), image.corners.size());
  image.descriptors = std::move(descriptors);
  image.has_descriptors = true;
  if (keyframe >= keyframe_landmarks_.size()) return;
  for (LandmarkId landmark : keyframe_landmarks_[keyframe]) {
    if (sources_[landmark].keyframe == keyframe) TakeSourceDescriptor(landmark);
  }
}

void FrontendMap::AddKeyframeImage(const cv::Mat& gray, const FeatureDetectorOptions& detector) {
  const ImagePyramid pyramid = ImagePyramid::Build(gray, detector.num_levels);
  std::vector<Corner> corners = DetectCorners(pyramid, detector);
  std::vector<CornerGrid> grids = MakeGrids(pyramid, corners);
  AddKeyframeImage(pyramid, std::move(corners), std::move(grids));
}

LandmarkId FrontendMap::AddLandmark(KeyframeId keyframe, const Eigen::Vector3d& p_keyframe,
                                    const Eigen::Vector2d& pixel, int level) {
  LandmarkId id;
  if (global_frame_) {
    id = map_.AddLandmark(map_.root(), map_.T_root_keyframe(keyframe) * p_keyframe);
  } else {
    id = map_.AddLandmark(keyframe, p_keyframe);
  }
  sources_.push_back({kInvalidKeyframe, pixel, level});  // Set by the first measurement.
  appearances_.emplace_back();
  observers_.emplace_back();
  return id;
}

void FrontendMap::AddMeasurement(LandmarkId landmark, KeyframeId keyframe,
                                 const Eigen::Vector2d& pixel, int level) {
  map_.AddMeasurement(landmark, keyframe, pixel, ImagePyramid::Scale(level));
  IndexMeasurement(landmark, keyframe, pixel, level);
}

void FrontendMap::IndexMeasurement(LandmarkId landmark, KeyframeId keyframe,
                                   const Eigen::Vector2d& pixel, int level) {
  observers_[landmark].push_back(keyframe);
  if (keyframe_landmarks_.size() <= keyframe) keyframe_landmarks_.resize(keyframe + 1);
  keyframe_landmarks_[keyframe].push_back(landmark);

  // Patches are read from the newest keyframe that measured the landmark: the closest view to
  // the camera, so the warp stays near the identity (matters for forward motion).
  LandmarkSource& source = sources_[landmark];
  if (source.keyframe == kInvalidKeyframe || keyframe > source.keyframe) {
    source = {keyframe, pixel, level};
    TakeSourceDescriptor(landmark);
  }
}

void FrontendMap::TakeSourceDescriptor(LandmarkId landmark) {
  const LandmarkSource& source = sources_[landmark];
  const KeyframeImage& image = images_[source.keyframe];
  if (!image.has_descriptors) return;  // SetKeyframeDescriptors comes back to it.
  const Eigen::Vector2f at = (source.pixel / ImagePyramid::Scale(source.level)).cast<float>();
  int nearest = -1;
  float nearest_distance = 1.5f;
  image.grids[source.level].ForEachInRadius(
      at, 1.5f, [&](int index, const Eigen::Vector2f& position) {
        const float d = (position - at).norm();
        if (d <= nearest_distance && image.descriptors.valid[index]) {
          nearest_distance = d;
          nearest = index;
        }
      });
  LandmarkAppearance& appearance = appearances_[landmark];
  if (nearest >= 0) {
    appearance.descriptor = image.descriptors.descriptors[nearest];
    appearance.valid = true;
  }
}

std::vector<KeyframeId> FrontendMap::CovisibleKeyframes(KeyframeId keyframe, size_t max_count,
                                                        CovisibilityScratch* scratch) const {
  // Counted in a dense per-keyframe array (a hash map cost several times more per observer,
  // and the observers read grow with the landmarks' revisits).
  std::vector<int>& shared = scratch->shared;
  std::vector<KeyframeId>& touched = scratch->touched;
  if (shared.size() < map_.num_keyframes()) shared.resize(map_.num_keyframes(), 0);
  touched.clear();
  if (keyframe < keyframe_landmarks_.size()) {
    for (LandmarkId landmark : keyframe_landmarks_[keyframe]) {
      if (map_.landmark(landmark).removed) continue;
      for (KeyframeId k : observers_[landmark]) {
        if (k == keyframe) continue;
        if (shared[k]++ == 0) touched.push_back(k);
      }
    }
  }
  std::vector<std::pair<int, KeyframeId>> ranked;
  ranked.reserve(touched.size());
  for (KeyframeId k : touched) {
    ranked.emplace_back(-shared[k], k);
    shared[k] = 0;
  }
  const size_t count = std::min(max_count, ranked.size());
  std::partial_sort(ranked.begin(), ranked.begin() + count, ranked.end());
  std::vector<KeyframeId> out(count);
  for (size_t i = 0; i < count; ++i) out[i] = ranked[i].second;
  return out;
}

std::vector<KeyframeId> FrontendMap::CovisibleKeyframes(KeyframeId keyframe,
                                                        size_t max_count) const {
  CovisibilityScratch scratch;
  return CovisibleKeyframes(keyframe, max_count, &scratch);
}

void FrontendMap::LocalLandmarks(KeyframeId seed, int covisible, CovisibilityScratch* scratch,
                                 std::vector<LandmarkId>* landmarks) const {
  std::vector<KeyframeId> keyframes = {seed};
  for (KeyframeId k : CovisibleKeyframes(seed, covisible, scratch)) keyframes.push_back(k);
  const size_t first_ring = keyframes.size();
  for (size_t i = 1; i < first_ring; ++i) {
    for (KeyframeId k : CovisibleKeyframes(keyframes[i], covisible / 2, scratch)) {
      if (std::find(keyframes.begin(), keyframes.end(), k) == keyframes.end()) {
        keyframes.push_back(k);
      }
    }
  }
  LandmarkMarks* marks = &scratch->marks;
  marks->Start(map_.num_landmarks());
  landmarks->clear();
  for (KeyframeId k : keyframes) {
    if (k >= keyframe_landmarks_.size()) continue;
    for (LandmarkId landmark : keyframe_landmarks_[k]) {
      if (marks->marked(landmark) || map_.landmark(landmark).removed) continue;
      marks->Mark(landmark);
      landmarks->push_back(landmark);
    }
  }
}

}  // namespace rba
