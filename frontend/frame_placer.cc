#include "frontend/frame_placer.h"

#include <vector>

#include "frontend/feature_detector.h"
#include "frontend/orb_descriptors.h"

namespace rba {

FramePlacer::FramePlacer(const SlamOptions& options) : options_(options), tracker_(options) {}

bool FramePlacer::Place(const FrontendMap& map, const cv::Mat& gray, Rigid3d* T_world_camera) {
  const ImagePyramid pyramid = ImagePyramid::Build(gray, options_.detector.num_levels);
  const std::vector<Corner> corners = DetectCorners(pyramid, options_.detector);
  const std::vector<CornerGrid> grids = MakeGrids(pyramid, corners);
  CornerDescriptors descriptors;
  ImageFeatures image{&pyramid, &corners, &grids, nullptr, nullptr};
  if (options_.matcher == LandmarkMatcher::kDescriptor) {
    descriptors = ComputeDescriptors(pyramid, corners, options_.orb);
    image.descriptors = &descriptors;
  } else if (options_.matcher == LandmarkMatcher::kBoth) {
    image.lazy_descriptors = &descriptors;  // As SlamSystem gives the tracker its frames.
  }
  // Every frame from scratch: lost, at the newest keyframe, the radii at their widest.
  const KeyframeId newest = static_cast<KeyframeId>(map.map().num_keyframes() - 1);
  tracker_.SetImageWidth(gray.cols);
  tracker_.Start(newest, Rigid3d::Identity());
  tracker_.ForgetPose();
  FrameResult result;
  if (!tracker_.Track(map, image, /*keyframes_queued=*/0, &result).tracked) return false;
  *T_world_camera =
      map.map().T_root_keyframe(tracker_.latest()) * tracker_.T_camera_latest().Inverse();
  return true;
}

}  // namespace rba
