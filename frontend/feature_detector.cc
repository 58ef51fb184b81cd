#include "frontend/feature_detector.h"

#include <algorithm>

#include <glog/logging.h>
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
  std::vector<Corner> corners;
  std::vector<cv::KeyPoint> keypoints;
  for (int level = 0; level < static_cast<int>(pyramid.levels.size()); ++level) {
    const cv::Mat& image = pyramid.levels[level];
    const int cell = std::max(16, options.cell_size >> level);
    const int b = options.border;
    for (int y0 = b; y0 < image.rows - b; y0 += cell) {
      for (int x0 = b; x0 < image.cols - b; x0 += cell) {
        const cv::Rect roi(x0, y0, std::min(cell, image.cols - b - x0),
                           std::min(cell, image.rows - b - y0));
        if (roi.width < 7 || roi.height < 7) continue;
        // FAST needs a 3-pixel ring: detect on the cell grown by 3, keep those inside the cell.
        const cv::Rect grown = (roi + cv::Size(6, 6)) - cv::Point(3, 3);
        const cv::Rect padded = grown & cv::Rect(0, 0, image.cols, image.rows);
        for (int threshold : {options.threshold, options.min_threshold}) {
          keypoints.clear();
          cv::FAST(image(padded), keypoints, threshold, /*nonmaxSuppression=*/true);
          const cv::Point offset = padded.tl();
          keypoints.erase(std::remove_if(keypoints.begin(), keypoints.end(),
                                         [&](const cv::KeyPoint& k) {
                                           return !roi.contains(cv::Point(k.pt) + offset);
                                         }),
                          keypoints.end());
          if (static_cast<int>(keypoints.size()) >= options.per_cell || threshold == options.min_threshold) {
            break;
          }
        }
        std::sort(keypoints.begin(), keypoints.end(),
                  [](const cv::KeyPoint& a, const cv::KeyPoint& b) { return a.response > b.response; });
        const int keep = std::min<int>(options.per_cell, keypoints.size());
        for (int i = 0; i < keep; ++i) {
          Corner c;
          c.position = Eigen::Vector2f(keypoints[i].pt.x + padded.x, keypoints[i].pt.y + padded.y);
          c.level = level;
          c.score = keypoints[i].response;
          corners.push_back(c);
        }
      }
    }
  }
  return corners;
}

}  // namespace rba
