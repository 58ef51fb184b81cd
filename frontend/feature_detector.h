// FAST corners (OpenCV) on an image pyramid, spread over the image by a grid: every cell keeps
// its strongest corners, and a cell with too few is searched again at a lower threshold.
#ifndef FRONTEND_FEATURE_DETECTOR_H_
#define FRONTEND_FEATURE_DETECTOR_H_

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace rba {

// An image pyramid: level 0 is the input (8-bit gray), each level half the previous, by 2x2
// box averaging.
struct ImagePyramid {
  std::vector<cv::Mat> levels;
  static ImagePyramid Build(const cv::Mat& gray, int num_levels);
  // Scale of a level relative to level 0 (level 1: 2).
  static double Scale(int level) { return static_cast<double>(1 << level); }
};

struct Corner {
  Eigen::Vector2f position;  // In the pixel coordinates of its level.
  int level = 0;
  float score = 0.0f;
  // Position in level-0 pixels.
  Eigen::Vector2d Level0() const {
    const double s = ImagePyramid::Scale(level);
    return Eigen::Vector2d((position.x() + 0.5) * s - 0.5, (position.y() + 0.5) * s - 0.5);
  }
};

struct FeatureDetectorOptions {
  int num_levels = 4;
  int threshold = 20;     // FAST threshold.
  int min_threshold = 7;  // Retry threshold for cells with too few corners.
  int cell_size = 32;     // Grid cell size at level 0; halves with each level (min 16).
  int per_cell = 4;       // Corners kept per cell at level 0.
  int border = 8;         // No corner closer to the border than this (patch half size).
  bool Check(std::string* error) const;
};

// Corners of every level, strongest first within each cell.
std::vector<Corner> DetectCorners(const ImagePyramid& pyramid,
                                  const FeatureDetectorOptions& options);

}  // namespace rba

#endif  // FRONTEND_FEATURE_DETECTOR_H_
