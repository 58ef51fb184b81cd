// ORB descriptors (OpenCV's rotated BRIEF, 256 bits) of the FAST corners of DetectCorners, and
// their search in a window of an image's corners: a landmark's appearance beside its warped
// patch (patch_search.h), comparable without knowing the warp.
//
// Descriptors are computed on the frontend's own pyramid, at each corner's level, by one
// cv::ORB::compute call per level. Given keypoints, OpenCV 4.6 does not compute their
// orientation: it samples the pattern rotated by KeyPoint::angle as given (-1 degree, the
// default, moves no pattern point to another pixel: upright BRIEF). ComputeDescriptors sets it
// first by ORB's intensity centroid (IntensityCentroidAngle, identical to what cv::ORB's detector
// assigns). OpenCV also drops keypoints within its edgeThreshold of the border; here those
// corners are kept in place and marked invalid.
#ifndef FRONTEND_ORB_DESCRIPTORS_H_
#define FRONTEND_ORB_DESCRIPTORS_H_

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "frontend/corner_grid.h"
#include "frontend/feature_detector.h"

namespace rba {

// 256 bits, as cv::ORB's 32 bytes in memory order (byte k of ORB's row is byte k of bits).
struct OrbDescriptor {
  std::array<uint64_t, 4> bits = {0, 0, 0, 0};
  bool operator==(const OrbDescriptor& other) const { return bits == other.bits; }
};

inline constexpr int kOrbDescriptorBits = 256;

// Number of differing bits, in [0, 256].
inline int HammingDistance(const OrbDescriptor& a, const OrbDescriptor& b) {
  return __builtin_popcountll(a.bits[0] ^ b.bits[0]) + __builtin_popcountll(a.bits[1] ^ b.bits[1]) +
         __builtin_popcountll(a.bits[2] ^ b.bits[2]) + __builtin_popcountll(a.bits[3] ^ b.bits[3]);
}

struct OrbDescriptorOptions {
  // Corners closer than this to their level's border (level pixels; kept if border <= x <
  // width - border, as OpenCV's edgeThreshold) get no descriptor. ORB's pattern reaches 13 pixels
  // from the corner, 18 when rotated, and the orientation disc 15; at least 16 (the disc must
  // lie inside the image). From 16 to 18 the pattern may sample OpenCV's mirrored border.
  int border = 19;
  // A match is accepted if its Hamming distance is at most this (ORB-SLAM's TH_LOW, 50 bits).
  int max_distance = 50;
  // ... and less than max_ratio times the second best distance among the window's corners of the
  // best one's level (ORB-SLAM's nearest-neighbour ratio); 1 rejects only ties, as of a repeat.
  float max_ratio = 0.8f;
  bool Check(std::string* error) const;
};

// Descriptors of a frame's corners, indexed like the corners.
struct CornerDescriptors {
  std::vector<OrbDescriptor> descriptors;  // All zero where !valid.
  std::vector<uint8_t> valid;              // 1 if the corner has a descriptor.
  std::vector<float> angles;  // Orientation, degrees in [0, 360) as cv::KeyPoint; -1 if !valid.
  int NumValid() const;
};

// ORB's orientation of the point (x, y) of `image` (8-bit gray, unblurred): the direction from
// the point to the intensity centroid of the disc of radius 15 around it, by cv::fastAtan2, in
// degrees [0, 360). The disc must lie inside the image (CHECKed).
float IntensityCentroidAngle(const cv::Mat& image, int x, int y);

// Descriptors of `corners` (from DetectCorners on `pyramid`): for each level, the orientations,
// then one cv::ORB::compute on that level's image (ORB blurs it with a 7x7 Gaussian, sigma 2, and
// samples its 31x31 pattern rotated by the orientation). Corners outside `options.border` are
// invalid. Every corner's level must exist in the pyramid. ~0.8 us per corner (1.8 ms for the
// ~2200 corners of a 752x480 EuRoC frame, a fifth of it the orientations).
CornerDescriptors ComputeDescriptors(const ImagePyramid& pyramid,
                                     const std::vector<Corner>& corners,
                                     const OrbDescriptorOptions& options);

// Where to look: corners of levels min_level..max_level (inclusive) whose level-0 position is
// within radius_level0 of center_level0 (at level l: radius_level0 / 2^l around the centre's
// level-l pixel, as in SearchPatch).
struct DescriptorWindow {
  Eigen::Vector2d center_level0 = Eigen::Vector2d::Zero();
  double radius_level0 = 0;
  int min_level = 0;
  int max_level = 0;
};

struct DescriptorMatch {
  bool found = false;     // The best passed max_distance and max_ratio.
  int corner_index = -1;  // Best valid corner in the window (also when !found); -1 if none.
  int distance = kOrbDescriptorBits + 1;         // Its Hamming distance (257 if none).
  int second_distance = kOrbDescriptorBits + 1;  // Second best on the best's level (257 if none).
};

// The valid corner in `window` whose descriptor is nearest to `descriptor`, by CornerGrid radius
// queries. Ties go to the lower level, then to the first in the grid's cell order. Corners of the
// same point on other levels do not enter the ratio test (as in ORB-SLAM). grids: one per level
// over `corners` (grids[l].level() == l) up to at least window.max_level; descriptors: from
// ComputeDescriptors on `corners`. No allocation.
DescriptorMatch MatchInWindow(const OrbDescriptor& descriptor, const DescriptorWindow& window,
                              const std::vector<Corner>& corners,
                              const std::vector<CornerGrid>& grids,
                              const CornerDescriptors& descriptors,
                              const OrbDescriptorOptions& options);

}  // namespace rba

#endif  // FRONTEND_ORB_DESCRIPTORS_H_
