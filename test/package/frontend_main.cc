// The installed frontend from an outside project: FAST corners on a small synthetic image.
#include <cstdio>
#include <opencv2/imgproc.hpp>

#include "frontend/feature_detector.h"

int main() {
  cv::Mat image(240, 320, CV_8UC1, cv::Scalar(40));
  for (int i = 0; i < 12; ++i) {
    cv::rectangle(image, cv::Rect(20 + 24 * i, 30 + 13 * (i % 5), 15, 15), cv::Scalar(220), -1);
  }
  const rba::ImagePyramid pyramid = rba::ImagePyramid::Build(image, 2);
  const std::vector<rba::Corner> corners =
      rba::DetectCorners(pyramid, rba::FeatureDetectorOptions());
  std::printf("%zu corners\n", corners.size());
  return corners.size() >= 8 ? 0 : 1;  // A link-and-run check; detection is tested in the tree.
}
