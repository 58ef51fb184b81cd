// The frontend's map: the relative-frame map (rba/map.h) and what the frontend keeps beside it,
// per keyframe its image data (pyramid, corners, their grids and descriptors, the small blurry
// image) and per landmark where its patch is read from, its descriptor, and which keyframes
// measure it. The tracker, the keyframe inserter and the mapping thread share one FrontendMap,
// owned by SlamSystem and guarded by SlamSystem's one mutex (see there): none of them keeps a
// copy of it, and every change goes through AddKeyframeImage, AddLandmark and AddMeasurement
// (or, for the adjusters and culling, the Map itself), so the side data stays in step.
#ifndef FRONTEND_FRONTEND_MAP_H_
#define FRONTEND_FRONTEND_MAP_H_

#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "frontend/corner_grid.h"
#include "frontend/feature_detector.h"
#include "frontend/orb_descriptors.h"
#include "rba/map.h"

namespace rba {

struct KeyframeImage {
  ImagePyramid pyramid;
  std::vector<Corner> corners;
  std::vector<CornerGrid> grids;  // One per level.
  cv::Mat small_blurry;           // For relocalisation (zero-mean, 40x30, blurred).
  CornerDescriptors descriptors;  // Of the corners.
  bool has_descriptors = false;   // False: `descriptors` is empty, not computed yet.
};

struct LandmarkSource {  // Where the landmark's patch is read from.
  KeyframeId keyframe = kInvalidKeyframe;
  Eigen::Vector2d pixel;
  int level = 0;
};

struct LandmarkAppearance {  // A landmark's descriptor, from its newest keyframe view.
  OrbDescriptor descriptor;
  bool valid = false;
};

struct FoundLandmark {  // A landmark found in an image.
  LandmarkId landmark;
  Eigen::Vector2d pixel;  // Level-0 pixels.
  int level;
};

// One grid of the corners per pyramid level.
std::vector<CornerGrid> MakeGrids(const ImagePyramid& pyramid, const std::vector<Corner>& corners);

// Marks on landmarks that are cleared in O(1): Start() before each pass.
class LandmarkMarks {
 public:
  void Start(size_t num_landmarks) {
    stamps_.resize(num_landmarks, 0);
    ++stamp_;
  }
  bool marked(LandmarkId landmark) const { return stamps_[landmark] == stamp_; }
  void Mark(LandmarkId landmark) { stamps_[landmark] = stamp_; }
  void Prefetch(LandmarkId landmark) const { __builtin_prefetch(&stamps_[landmark]); }

 private:
  std::vector<uint32_t> stamps_;
  uint32_t stamp_ = 0;
};

// Scratch of the covisibility queries, kept by their caller between calls so that a query
// costs what it reads (the landmarks of a few keyframes and their observers), not the map's
// size: marks on landmarks, and per keyframe a count that is 0 between queries.
struct CovisibilityScratch {
  LandmarkMarks marks;
  std::vector<int> shared;          // Per keyframe.
  std::vector<KeyframeId> touched;  // The keyframes whose count a query made non-zero.
};

class FrontendMap {
 public:
  // global_frame: new landmarks are anchored in the root keyframe (a star tree) instead of the
  // keyframe that first sees them. orb: for the descriptors of keyframe corners.
  FrontendMap(const Camera& camera, bool global_frame, const OrbDescriptorOptions& orb);

  const Camera& camera() const { return camera_; }
  // The map object lives as long as this (Reset assigns to it), so an adjuster may keep its
  // address.
  Map& map() { return map_; }
  const Map& map() const { return map_; }
  // An empty map with the camera (before an initial map is built into it).
  void Reset();
  // Replaces the contents with a saved map (map.rbamap) and the image each of its keyframes
  // was made from (8-bit grayscale, all of one size): the keyframes' pyramids, corners and
  // descriptors are computed again with `detector`, and the landmarks' patch sources,
  // descriptors and observers rebuilt by going through the measurements in their order, as
  // they were built. False with the reason, the map unchanged, when the map's camera is not
  // this one or the images do not fit it.
  bool Restore(Map map, const std::vector<cv::Mat>& keyframe_images,
               const FeatureDetectorOptions& detector, std::string* error);

  // The image data of the map's next keyframe (keyframes are added to the map by the caller);
  // computes the corners' descriptors unless given.
  void AddKeyframeImage(const ImagePyramid& pyramid, std::vector<Corner> corners,
                        std::vector<CornerGrid> grids,
                        const CornerDescriptors* descriptors = nullptr);
  // The same without the descriptors, for a caller that computes them elsewhere (the mapping
  // thread, off the tracker's path) and adds them with SetKeyframeDescriptors. Until then the
  // landmarks measured in the keyframe keep the descriptor of their previous view.
  void AddKeyframeImageWithoutDescriptors(const ImagePyramid& pyramid, std::vector<Corner> corners,
                                          std::vector<CornerGrid> grids);
  bool has_descriptors(KeyframeId keyframe) const { return images_[keyframe].has_descriptors; }
  // The keyframe's corner descriptors (ComputeDescriptors with orb() on its pyramid and
  // corners), once; the landmarks whose patch source it is take their descriptor from it, as
  // AddMeasurement would have given them.
  void SetKeyframeDescriptors(KeyframeId keyframe, CornerDescriptors descriptors);
  const OrbDescriptorOptions& orb() const { return orb_; }
  // The same from an image: its pyramid and corners detected with `detector`.
  void AddKeyframeImage(const cv::Mat& gray, const FeatureDetectorOptions& detector);
  LandmarkId AddLandmark(KeyframeId keyframe, const Eigen::Vector3d& p_keyframe,
                         const Eigen::Vector2d& pixel, int level);
  // The measurement in the map, the observers, and the patch source and descriptor when
  // `keyframe` is the newest to measure the landmark.
  void AddMeasurement(LandmarkId landmark, KeyframeId keyframe, const Eigen::Vector2d& pixel,
                      int level);

  const KeyframeImage& image(KeyframeId keyframe) const { return images_[keyframe]; }
  const LandmarkSource& source(LandmarkId landmark) const { return sources_[landmark]; }
  const LandmarkAppearance& appearance(LandmarkId landmark) const { return appearances_[landmark]; }
  const std::vector<KeyframeId>& observers(LandmarkId landmark) const {
    return observers_[landmark];
  }

  // The keyframes that share the most landmarks with `keyframe`, most first (ties: the lower
  // id first).
  std::vector<KeyframeId> CovisibleKeyframes(KeyframeId keyframe, size_t max_count,
                                             CovisibilityScratch* scratch) const;
  std::vector<KeyframeId> CovisibleKeyframes(KeyframeId keyframe, size_t max_count) const;
  // The landmarks of `seed`, of its `covisible` most covisible keyframes and of covisible / 2
  // of each of theirs: what a camera near the seed can see, whatever the size of the map.
  void LocalLandmarks(KeyframeId seed, int covisible, CovisibilityScratch* scratch,
                      std::vector<LandmarkId>* landmarks) const;

 private:
  // The side data of a measurement already in the map (see AddMeasurement).
  void IndexMeasurement(LandmarkId landmark, KeyframeId keyframe, const Eigen::Vector2d& pixel,
                        int level);
  // The landmark's descriptor from its patch source's corner at the source pixel (within 1.5
  // pixels of its level), if the source keyframe has descriptors and such a corner has one.
  void TakeSourceDescriptor(LandmarkId landmark);

  Camera camera_;
  bool global_frame_;
  OrbDescriptorOptions orb_;
  Map map_;
  std::vector<KeyframeImage> images_;                        // Per keyframe.
  std::vector<LandmarkSource> sources_;                      // Per landmark.
  std::vector<LandmarkAppearance> appearances_;              // Per landmark.
  std::vector<std::vector<KeyframeId>> observers_;           // Per landmark.
  std::vector<std::vector<LandmarkId>> keyframe_landmarks_;  // Per keyframe, its measurements'.
};

}  // namespace rba

#endif  // FRONTEND_FRONTEND_MAP_H_
