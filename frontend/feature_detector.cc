#include "frontend/feature_detector.h"

#include <glog/logging.h>

#include <algorithm>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

namespace rba {

ImagePyramid ImagePyramid::Build(const cv::Mat& gray, int num_levels) {
  CHECK_EQ(gray.type(), CV_8UC1);
  ImagePyramid pyramid;
  pyramid.levels.push_back(gray);
  // 2x2 box averaging (as PTAM's halfSample): level-l pixel p covers level-0 pixels
  // [2^l p, 2^l (p + 1)), so its centre is (p + 0.5) 2^l - 0.5, the convention of
  // Corner::Level0. (cv::pyrDown would put it at 2^l p instead.)
  for (int level = 1; level < num_levels; ++level) {
    const cv::Mat& previous = pyramid.levels.back();
    cv::Mat half;
    cv::resize(previous, half, cv::Size(previous.cols / 2, previous.rows / 2), 0, 0,
               cv::INTER_AREA);
    pyramid.levels.push_back(half);
  }
  return pyramid;
}

bool FeatureDetectorOptions::Check(std::string* error) const {
  if (num_levels < 1 || num_levels > 6) {
    *error = "num_levels must be in [1, 6], got " + std::to_string(num_levels);
  } else if (threshold < 1 || min_threshold < 1 || min_threshold > threshold) {
    *error = "FAST thresholds must satisfy 1 <= min_threshold <= threshold, got " +
             std::to_string(min_threshold) + " and " + std::to_string(threshold);
  } else if (cell_size < 8 || per_cell < 1 || border < 3) {
    *error = "cell_size >= 8, per_cell >= 1, border >= 3 required";
  } else {
    return true;
  }
  return false;
}

std::vector<Corner> DetectCorners(const ImagePyramid& pyramid,
                                  const FeatureDetectorOptions& options) {
  // One FAST pass per level at the lower threshold, then the strongest per_cell corners of
  // every grid cell. A cell with enough corners above `threshold` keeps those (they are the
  // strongest); a cell with fewer is filled from the weaker ones, which is what a second pass
  // at min_threshold over that cell would add. One pass per level instead of one per cell.
  std::vector<Corner> corners;
  std::vector<cv::KeyPoint> keypoints;
  for (int level = 0; level < static_cast<int>(pyramid.levels.size()); ++level) {
    const cv::Mat& image = pyramid.levels[level];
    const int cell = std::max(16, options.cell_size >> level);
    const int b = options.border;
    if (image.cols <= 2 * b + 7 || image.rows <= 2 * b + 7) continue;
    keypoints.clear();
    cv::FAST(image, keypoints, options.min_threshold, /*nonmaxSuppression=*/true);
    const int cells_x = (image.cols - 2 * b + cell - 1) / cell;
    const int cells_y = (image.rows - 2 * b + cell - 1) / cell;
    std::vector<std::vector<const cv::KeyPoint*>> buckets(cells_x * cells_y);
    for (const cv::KeyPoint& k : keypoints) {
      const int x = static_cast<int>(k.pt.x);
      const int y = static_cast<int>(k.pt.y);
      if (x < b || y < b || x >= image.cols - b || y >= image.rows - b) continue;
      buckets[(x - b) / cell + cells_x * ((y - b) / cell)].push_back(&k);
    }
    for (auto& bucket : buckets) {
      const size_t keep = std::min<size_t>(options.per_cell, bucket.size());
      std::partial_sort(
          bucket.begin(), bucket.begin() + keep, bucket.end(),
          [](const cv::KeyPoint* a, const cv::KeyPoint* b) { return a->response > b->response; });
      for (size_t i = 0; i < keep; ++i) {
        Corner c;
        c.position = Eigen::Vector2f(bucket[i]->pt.x, bucket[i]->pt.y);
        c.level = level;
        c.score = bucket[i]->response;
        corners.push_back(c);
      }
    }
  }
  return corners;
}

}  // namespace rba
