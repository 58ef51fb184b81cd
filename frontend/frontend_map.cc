#include "frontend/frontend_map.h"

#include <algorithm>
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

void FrontendMap::AddKeyframeImage(const ImagePyramid& pyramid, std::vector<Corner> corners,
                                   std::vector<CornerGrid> grids,
                                   const CornerDescriptors* descriptors) {
  KeyframeImage image;
  image.pyramid = pyramid;
  image.corners = std::move(corners);
  image.grids = std::move(grids);
  image.small_blurry = SmallBlurryImage(pyramid.levels[0]);
  image.descriptors =
      descriptors != nullptr ? *descriptors : ComputeDescriptors(pyramid, image.corners, orb_);
  images_.push_back(std::move(image));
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
  observers_[landmark].push_back(keyframe);
  if (keyframe_landmarks_.size() <= keyframe) keyframe_landmarks_.resize(keyframe + 1);
  keyframe_landmarks_[keyframe].push_back(landmark);

  // Patches are read from the newest keyframe that measured the landmark: the closest view to
  // the camera, so the warp stays near the identity (matters for forward motion).
  LandmarkSource& source = sources_[landmark];
  if (source.keyframe == kInvalidKeyframe || keyframe > source.keyframe) {
    source = {keyframe, pixel, level};
    // The descriptor of the keyframe's corner at the measurement, if it has one.
    const KeyframeImage& image = images_[keyframe];
    const double scale = ImagePyramid::Scale(level);
    const Eigen::Vector2f at = (pixel / scale).cast<float>();
    int nearest = -1;
    float nearest_distance = 1.5f;
    image.grids[level].ForEachInRadius(at, 1.5f, [&](int index, const Eigen::Vector2f& position) {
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
