#include "tools/map_colours.h"

#include <cmath>
#include <cstdint>
#include <opencv2/core.hpp>

namespace rba {

bool LandmarkColours(const Map& map, Dataset& dataset, const std::vector<size_t>& keyframe_frames,
                     std::array<uint8_t, 3> fallback, std::vector<std::array<uint8_t, 3>>* colours,
                     std::string* error) {
  colours->assign(map.num_landmarks(), fallback);
  // Per keyframe, the landmarks it is the reference of, each with its pixel there.
  std::vector<std::vector<std::pair<LandmarkId, Eigen::Vector2d>>> wanted(map.num_keyframes());
  std::vector<uint8_t> found(map.num_landmarks(), 0);
  for (const Measurement& z : map.measurements()) {
    const Landmark& lm = map.landmark(z.landmark);
    if (z.outlier || lm.removed || found[z.landmark] || z.keyframe != lm.reference) continue;
    found[z.landmark] = 1;
    wanted[z.keyframe].emplace_back(z.landmark, z.pixel);
  }
  cv::Mat image;
  for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
    if (wanted[k].empty() || k >= keyframe_frames.size() || keyframe_frames[k] == SIZE_MAX) {
      continue;
    }
    if (!dataset.LoadColourImage(keyframe_frames[k], &image, error)) return false;
    for (const auto& [landmark, pixel] : wanted[k]) {
      const int x = static_cast<int>(std::lround(pixel.x()));
      const int y = static_cast<int>(std::lround(pixel.y()));
      if (x < 0 || y < 0 || x >= image.cols || y >= image.rows) continue;
      const cv::Vec3b bgr = image.at<cv::Vec3b>(y, x);
      (*colours)[landmark] = {bgr[2], bgr[1], bgr[0]};
    }
  }
  return true;
}

}  // namespace rba
