#include "frontend/orb_descriptors.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <opencv2/features2d.hpp>

#include "frontend/patch_search.h"

namespace rba {

namespace {

// ORB's patch: 31x31 pattern, orientation over the disc of radius 15.
constexpr int kPatchSize = 31;
constexpr int kDiscRadius = kPatchSize / 2;
constexpr int kDescriptorBytes = 32;
static_assert(sizeof(OrbDescriptor) == kDescriptorBytes, "OrbDescriptor must be ORB's 32 bytes");

// Half-widths of the rows v = 0..15 of ORB's orientation disc: round(sqrt(r^2 - v^2)) near the
// centre, and the transpose of those rows above 45 degrees, so that the disc is symmetric under
// swapping x and y (a rotated patch then covers the same pixels).
std::array<int, kDiscRadius + 1> DiscHalfWidths() {
  const int r = kDiscRadius;
  std::array<int, kDiscRadius + 1> round_widths{};
  for (int v = 0; v <= r; ++v) {
    round_widths[v] = static_cast<int>(std::lround(std::sqrt(static_cast<double>(r * r - v * v))));
  }
  std::array<int, kDiscRadius + 1> widths = round_widths;
  const int transposed_from = static_cast<int>(std::ceil(r * std::sqrt(2.0) / 2));
  for (int v = transposed_from; v <= r; ++v) {
    int u = 0;  // The last column whose height reaches row v.
    while (u + 1 <= r && round_widths[u + 1] >= v) ++u;
    widths[v] = u;
  }
  return widths;
}

}  // namespace

bool OrbDescriptorOptions::Check(std::string* error) const {
  if (border < kDiscRadius + 1) {
    *error =
        "border must be >= " + std::to_string(kDiscRadius + 1) + ", got " + std::to_string(border);
  } else if (max_distance < 0 || max_distance > kOrbDescriptorBits) {
    *error = "max_distance must be in [0, 256], got " + std::to_string(max_distance);
  } else if (!(max_ratio > 0 && max_ratio <= 1)) {
    *error = "max_ratio must be in (0, 1], got " + std::to_string(max_ratio);
  } else {
    return true;
  }
  return false;
}

int CornerDescriptors::NumValid() const {
  return static_cast<int>(std::count(valid.begin(), valid.end(), uint8_t{1}));
}

float IntensityCentroidAngle(const cv::Mat& image, int x, int y) {
  static const std::array<int, kDiscRadius + 1> kWidths = DiscHalfWidths();
  CHECK_EQ(image.type(), CV_8UC1);
  CHECK(x >= kDiscRadius && y >= kDiscRadius && x < image.cols - kDiscRadius &&
        y < image.rows - kDiscRadius)
      << "disc around (" << x << ", " << y << ") outside a " << image.cols << "x" << image.rows
      << " image";
  const uint8_t* center = image.ptr<uint8_t>(y) + x;
  const int step = static_cast<int>(image.step[0]);
  int m10 = 0, m01 = 0;  // Sums of u I and v I, u rightwards and v downwards.
  for (int u = -kDiscRadius; u <= kDiscRadius; ++u) m10 += u * center[u];
  for (int v = 1; v <= kDiscRadius; ++v) {
    const uint8_t* below = center + v * step;
    const uint8_t* above = center - v * step;
    int difference = 0;  // Sum of I(u, v) - I(u, -v) over the row pair.
    for (int u = -kWidths[v]; u <= kWidths[v]; ++u) {
      difference += below[u] - above[u];
      m10 += u * (below[u] + above[u]);
    }
    m01 += v * difference;
  }
  return cv::fastAtan2(static_cast<float>(m01), static_cast<float>(m10));
}

CornerDescriptors ComputeDescriptors(const ImagePyramid& pyramid,
                                     const std::vector<Corner>& corners,
                                     const OrbDescriptorOptions& options) {
  std::string error;
  CHECK(options.Check(&error)) << error;
  const int num_levels = static_cast<int>(pyramid.levels.size());
  CHECK(num_levels > 0 || corners.empty()) << "corners of an empty pyramid";
  CornerDescriptors out;
  out.descriptors.assign(corners.size(), OrbDescriptor());
  out.valid.assign(corners.size(), 0);
  out.angles.assign(corners.size(), -1.0f);

  // Only compute() is used: the pattern and blur of ORB, with no detection (nfeatures, the
  // scale factor, levels and scores matter only to detection). edgeThreshold is the border.
  const cv::Ptr<cv::ORB> orb =
      cv::ORB::create(/*nfeatures=*/500, /*scaleFactor=*/2.0f,
                      /*nlevels=*/1, /*edgeThreshold=*/options.border,
                      /*firstLevel=*/0, /*WTA_K=*/2, cv::ORB::HARRIS_SCORE, kPatchSize);
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat rows;
  for (int level = 0; level < num_levels; ++level) {
    const cv::Mat& image = pyramid.levels[level];
    CHECK_EQ(image.type(), CV_8UC1);
    const float b = static_cast<float>(options.border);
    keypoints.clear();
    for (size_t i = 0; i < corners.size(); ++i) {
      const Corner& corner = corners[i];
      CHECK(corner.level >= 0 && corner.level < num_levels) << "corner level " << corner.level;
      if (corner.level != level) continue;
      const float x = corner.position.x(), y = corner.position.y();
      // OpenCV's test (KeyPointsFilter::runByImageBorder), so that compute drops none.
      if (!(x >= b && y >= b && x < image.cols - b && y < image.rows - b)) continue;
      // ORB samples at the rounded position (cvRound: to nearest, ties to even).
      const float angle = IntensityCentroidAngle(image, cvRound(x), cvRound(y));
      keypoints.emplace_back(cv::Point2f(x, y), static_cast<float>(kPatchSize), angle, corner.score,
                             /*octave=*/0, /*class_id=*/static_cast<int>(i));
    }
    if (keypoints.empty()) continue;
    orb->compute(image, keypoints, rows);
    // compute() may drop or reorder keypoints; class_id names each row's corner.
    CHECK_EQ(rows.rows, static_cast<int>(keypoints.size()));
    CHECK(rows.type() == CV_8UC1 && rows.cols == kDescriptorBytes);
    for (int k = 0; k < rows.rows; ++k) {
      const int i = keypoints[k].class_id;
      std::memcpy(out.descriptors[i].bits.data(), rows.ptr<uint8_t>(k), kDescriptorBytes);
      out.valid[i] = 1;
      out.angles[i] = keypoints[k].angle;
    }
  }
  return out;
}

DescriptorMatch MatchInWindow(const OrbDescriptor& descriptor, const DescriptorWindow& window,
                              const std::vector<Corner>& corners,
                              const std::vector<CornerGrid>& grids,
                              const CornerDescriptors& descriptors,
                              const OrbDescriptorOptions& options) {
  CHECK(window.min_level >= 0 && window.min_level <= window.max_level)
      << "levels " << window.min_level << ".." << window.max_level;
  CHECK_LT(window.max_level, static_cast<int>(grids.size()));
  CHECK_EQ(descriptors.descriptors.size(), corners.size());
  CHECK_EQ(descriptors.valid.size(), corners.size());
  DescriptorMatch best;
  for (int level = window.min_level; level <= window.max_level; ++level) {
    const CornerGrid& grid = grids[level];
    CHECK_EQ(grid.level(), level);
    const double s = ImagePyramid::Scale(level);
    const Eigen::Vector2f center = LevelFromLevel0(window.center_level0, level).cast<float>();
    int level_best = kOrbDescriptorBits + 1, level_second = kOrbDescriptorBits + 1;
    int level_index = -1;
    grid.ForEachInRadius(center, static_cast<float>(window.radius_level0 / s),
                         [&](int index, const Eigen::Vector2f&) {
                           if (!descriptors.valid[index]) return;
                           const int d =
                               HammingDistance(descriptor, descriptors.descriptors[index]);
                           if (d < level_best) {
                             level_second = level_best;
                             level_best = d;
                             level_index = index;
                           } else if (d < level_second) {
                             level_second = d;
                           }
                         });
    if (level_best < best.distance) {
      best.corner_index = level_index;
      best.distance = level_best;
      best.second_distance = level_second;
    }
  }
  best.found = best.corner_index >= 0 && best.distance <= options.max_distance &&
               best.distance < options.max_ratio * best.second_distance;
  return best;
}

}  // namespace rba
