// ScanEpipolarSegment and SearchPatchOverCircles against the loops they replace (a SearchPatch
// at every point of the segment, the best found match kept): the same PatchMatch bit for bit
// (every field compared with ==), on rendered keyframes scanned as TriangulateNewLandmarks scans
// them, on real KITTI frames along random segments, and with every corner's ZSSD tied with
// another corner's.
#include <gtest/gtest.h>

#include <Eigen/LU>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <string>
#include <vector>

#include "frontend/geometry.h"
#include "frontend/keyframe_inserter.h"
#include "frontend/patch_search.h"
#include "frontend/synthetic_renderer.h"
#include "test/support/data_dir.h"

namespace rba {
namespace {

// TriangulateNewLandmarks' scan before ScanEpipolarSegment, verbatim.
PatchMatch PlainScan(const WarpedPatch& patch, const KeyframeImage& other,
                     const Eigen::Vector2d& near_px, const Eigen::Vector2d& far_px, double radius,
                     int width, int height, const PatchSearchOptions& options) {
  const double length = (far_px - near_px).norm();
  const int steps = std::min(200, static_cast<int>(length / radius) + 1);
  PatchMatch best;
  for (int s = 0; s <= steps; ++s) {
    const Eigen::Vector2d at = near_px + (far_px - near_px) * (double(s) / std::max(1, steps));
    if (at.x() < 0 || at.y() < 0 || at.x() >= width || at.y() >= height) continue;
    const PatchMatch match = SearchPatch(patch, other.pyramid, other.corners,
                                         other.grids[patch.search_level()], at, radius, options);
    if (match.found && (!best.found || match.mean_zssd < best.mean_zssd)) best = match;
  }
  return best;
}

// The loop SearchPatchOverCircles stands for.
PatchMatch PlainOverCircles(const WarpedPatch& patch, const KeyframeImage& image,
                            const std::vector<Eigen::Vector2d>& centers, double radius,
                            const PatchSearchOptions& options) {
  PatchMatch best;
  for (const Eigen::Vector2d& c : centers) {
    const PatchMatch m = SearchPatch(patch, image.pyramid, image.corners,
                                     image.grids[patch.search_level()], c, radius, options);
    if (m.found && (!best.found || m.mean_zssd < best.mean_zssd)) best = m;
  }
  return best;
}

// Every field equal, the floats exactly.
::testing::AssertionResult Same(const PatchMatch& expected, const PatchMatch& got) {
  if (expected.found == got.found && expected.pixel_level0 == got.pixel_level0 &&
      expected.mean_zssd == got.mean_zssd && expected.relative_zssd == got.relative_zssd &&
      expected.level == got.level && expected.corner_index == got.corner_index) {
    return ::testing::AssertionSuccess();
  }
  char text[400];
  std::snprintf(text, sizeof(text),
                "expected found %d pixel (%.9g, %.9g) zssd %.9g relative %.9g level %d corner %d; "
                "got found %d pixel (%.9g, %.9g) zssd %.9g relative %.9g level %d corner %d",
                expected.found, expected.pixel_level0.x(), expected.pixel_level0.y(),
                expected.mean_zssd, expected.relative_zssd, expected.level, expected.corner_index,
                got.found, got.pixel_level0.x(), got.pixel_level0.y(), got.mean_zssd,
                got.relative_zssd, got.level, got.corner_index);
  return ::testing::AssertionFailure() << text;
}

KeyframeImage MakeImage(const cv::Mat& gray, const FeatureDetectorOptions& detector) {
  KeyframeImage image;
  image.pyramid = ImagePyramid::Build(gray, detector.num_levels);
  image.corners = DetectCorners(image.pyramid, detector);
  image.grids = MakeGrids(image.pyramid, image.corners);
  return image;
}

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

// Two rendered keyframes 22 cm apart with exact poses, scanned as TriangulateNewLandmarks scans
// them (every corner of keyframe 1, its patch warped by the median depth, its segment from a
// quarter to four times that depth in keyframe 0), with the default options and two others.
TEST(EpipolarScanTest, RenderedKeyframesScanAsTheLoopDid) {
  RenderOptions render = DefaultRenderOptions(640, 480);
  render.noise_sigma = 1.0;
  const SyntheticRoom room(render);
  const Trajectory truth = MakeTrajectory(RenderScenario::kExplore, 16);
  const Rigid3d T_world_0 = truth[0].T_world_camera;
  const Rigid3d T_world_1 = truth[15].T_world_camera;
  const Rigid3d T_0_1 = T_world_0.Inverse() * T_world_1;
  const SlamOptions slam;
  const KeyframeImage other = MakeImage(room.Render(T_world_0, 0), slam.detector);
  const KeyframeImage image = MakeImage(room.Render(T_world_1, 15), slam.detector);
  const Camera& camera = render.camera;
  const int width = image.pyramid.levels[0].cols, height = image.pyramid.levels[0].rows;
  const cv::Mat depth_1 = room.RenderDepth(T_world_1);
  std::vector<double> depths;
  for (int y = 0; y < depth_1.rows; y += 4) {
    for (int x = 0; x < depth_1.cols; x += 4) {
      if (depth_1.at<double>(y, x) > 0.0) depths.push_back(depth_1.at<double>(y, x));
    }
  }
  const double median_depth = Median(depths);

  PatchSearchOptions corner_only = slam.patch;
  corner_only.subpixel_iterations = 0;
  PatchSearchOptions small = slam.patch;
  small.patch_size = 4;
  small.max_subpixel_shift = 1.5f;
  EpipolarScanScratch scratch;  // Shared by every scan.
  double plain_seconds = 0, scan_seconds = 0;
  for (const PatchSearchOptions& options : {slam.patch, corner_only, small}) {
    int scans = 0, found = 0;
    WarpedPatch patch;
    for (const Corner& corner : image.corners) {
      const Eigen::Vector2d pixel = corner.Level0();
      Eigen::Vector2d normalized, near_px, far_px;
      if (!camera.Unproject(pixel, &normalized)) continue;
      const Eigen::Vector3d ray(normalized.x(), normalized.y(), 1.0);
      const double radius = 3.0 * ImagePyramid::Scale(corner.level);
      if (!camera.Project(T_0_1 * (0.25 * median_depth * ray), &near_px) ||
          !camera.Project(T_0_1 * (4.0 * median_depth * ray), &far_px)) {
        continue;
      }
      const Eigen::Matrix2d warp = PatchWarp(camera, median_depth * ray, T_0_1);
      if (!(warp.determinant() > 0.1)) continue;
      if (!patch.Build(image.pyramid, pixel, warp, corner.level, options)) continue;
      auto start = std::chrono::steady_clock::now();
      const PatchMatch expected =
          PlainScan(patch, other, near_px, far_px, radius, width, height, options);
      plain_seconds += Seconds(start);
      start = std::chrono::steady_clock::now();
      const PatchMatch got = ScanEpipolarSegment(patch, other, near_px, far_px, radius, width,
                                                 height, options, &scratch);
      scan_seconds += Seconds(start);
      ASSERT_TRUE(Same(expected, got))
          << "corner at " << pixel.transpose() << " level " << corner.level << ", patch size "
          << options.patch_size << ", " << options.subpixel_iterations << " iterations";
      ++scans;
      found += got.found;
    }
    std::printf("patch %d, %d iterations: %d scans, %d found\n", options.patch_size,
                options.subpixel_iterations, scans, found);
    EXPECT_GT(scans, 1000);
    EXPECT_GT(found, scans / 4);  // Not a comparison of empty results.
  }
  std::printf("plain loop %.1f ms, ScanEpipolarSegment %.1f ms\n", 1e3 * plain_seconds,
              1e3 * scan_seconds);
}

// Two KITTI frames (06, 0 and 2): corners of frame 0, their patches unwarped or slightly warped,
// scanned along random segments of frame 2 near, through and beyond where they are: short and
// long (up to the 200-step cap and past the image), at the triangulation's radius and others.
TEST(EpipolarScanTest, RealFramesRandomSegmentsScanAsTheLoopDid) {
  const std::string dir = test::DataPath("kitti/odometry_06_first51/sequences/06/image_0/");
  RBA_REQUIRE_DATA_FILE(dir + "000000.png");
  RBA_REQUIRE_DATA_FILE(dir + "000002.png");
  const SlamOptions slam;
  const KeyframeImage image =
      MakeImage(cv::imread(dir + "000000.png", cv::IMREAD_GRAYSCALE), slam.detector);
  const KeyframeImage other =
      MakeImage(cv::imread(dir + "000002.png", cv::IMREAD_GRAYSCALE), slam.detector);
  const int width = other.pyramid.levels[0].cols, height = other.pyramid.levels[0].rows;
  std::mt19937 rng(15);
  std::normal_distribution<double> offset(0.0, 15.0), shear(0.0, 0.08);
  std::uniform_real_distribution<double> angle(0.0, 2.0 * M_PI), length(0.0, 900.0), unit(0.0, 1.0);
  PatchSearchOptions corner_only = slam.patch;
  corner_only.subpixel_iterations = 0;
  PatchSearchOptions large = slam.patch;
  large.patch_size = 16;
  large.subpixel_iterations = 5;
  EpipolarScanScratch scratch;
  for (const PatchSearchOptions& options : {slam.patch, corner_only, large}) {
    int scans = 0, found = 0;
    WarpedPatch patch;
    for (size_t i = 0; i < image.corners.size(); ++i) {
      const Corner& corner = image.corners[i];
      const Eigen::Vector2d pixel = corner.Level0();
      Eigen::Matrix2d warp = Eigen::Matrix2d::Identity();
      if (unit(rng) < 0.5) warp += Eigen::Matrix2d::NullaryExpr([&] { return shear(rng); });
      if (!patch.Build(image.pyramid, pixel, warp, corner.level, options)) continue;
      // Half the segments through the corner's own pixel (near its match two frames on), the
      // rest through a point near it; every direction, up to 900 px long.
      const bool through = unit(rng) < 0.5;
      const double dx = offset(rng), dy = offset(rng);  // In this order on every compiler.
      const Eigen::Vector2d start = through ? pixel : pixel + Eigen::Vector2d(dx, dy);
      const double a = angle(rng);
      const Eigen::Vector2d direction(std::cos(a), std::sin(a));
      const double l = unit(rng) < 0.2 ? length(rng) / 30 : length(rng);
      const bool from_near = unit(rng) < 0.5;
      const Eigen::Vector2d near_px = from_near ? start : start - 0.5 * l * direction;
      const Eigen::Vector2d far_px =
          from_near ? start + l * direction : start + 0.5 * l * direction;
      const double scale = ImagePyramid::Scale(corner.level);
      const double radius = unit(rng) < 0.7 ? 3.0 * scale : (1.0 + 11.0 * unit(rng)) * scale;
      const PatchMatch expected =
          PlainScan(patch, other, near_px, far_px, radius, width, height, options);
      const PatchMatch got = ScanEpipolarSegment(patch, other, near_px, far_px, radius, width,
                                                 height, options, &scratch);
      ASSERT_TRUE(Same(expected, got))
          << "corner " << i << " at " << pixel.transpose() << ", segment " << near_px.transpose()
          << " to " << far_px.transpose() << ", radius " << radius << ", patch size "
          << options.patch_size << ", " << options.subpixel_iterations << " iterations";
      ++scans;
      found += got.found;
    }
    std::printf("patch %d, %d iterations: %d scans, %d found\n", options.patch_size,
                options.subpixel_iterations, scans, found);
    EXPECT_GT(scans, 2000);
    EXPECT_GT(found, 80);  // Measured 194 to 420: low-contrast KITTI patches are rejected.
  }
}

// Every corner listed twice (the grid over the doubled list): each ZSSD is tied with its twin's,
// and the first in ForEachInRadius' order must win as in SearchPatch. Centres anywhere (in and
// out of the image, repeated, unordered); the scratch shared with images of more and fewer
// corners.
TEST(EpipolarScanTest, OverCirclesBreaksTiesAndTakesAnyCentres) {
  RenderOptions render = DefaultRenderOptions(640, 480);
  render.noise_sigma = 1.0;
  const SyntheticRoom room(render);
  const Trajectory truth = MakeTrajectory(RenderScenario::kExplore, 16);
  const SlamOptions slam;
  const KeyframeImage source = MakeImage(room.Render(truth[0].T_world_camera, 0), slam.detector);
  const KeyframeImage single = MakeImage(room.Render(truth[6].T_world_camera, 6), slam.detector);
  KeyframeImage doubled = single;
  doubled.corners.insert(doubled.corners.end(), single.corners.begin(), single.corners.end());
  std::shuffle(doubled.corners.begin(), doubled.corners.end(), std::mt19937(3));
  doubled.grids = MakeGrids(doubled.pyramid, doubled.corners);
  KeyframeImage few = single;
  few.corners.resize(single.corners.size() / 3);
  few.grids = MakeGrids(few.pyramid, few.corners);

  std::mt19937 rng(16);
  std::uniform_real_distribution<double> x(-30, 670), y(-30, 510), unit(0, 1);
  std::normal_distribution<double> offset(0.0, 6.0);
  PatchSearchScratch scratch;
  int calls = 0, found = 0, tied = 0;
  WarpedPatch patch;
  for (size_t i = 0; i < source.corners.size(); ++i) {
    const Corner& corner = source.corners[i];
    if (!patch.Build(source.pyramid, corner.Level0(), Eigen::Matrix2d::Identity(), corner.level,
                     slam.patch)) {
      continue;
    }
    const double radius = (0.5 + 8.0 * unit(rng)) * ImagePyramid::Scale(corner.level);
    std::vector<Eigen::Vector2d> centers;
    const int n = static_cast<int>(40 * unit(rng));
    for (int k = 0; k < n; ++k) {
      if (k > 0 && unit(rng) < 0.2) {
        centers.push_back(centers[static_cast<size_t>(unit(rng) * k)]);  // A repeat.
      } else if (unit(rng) < 0.6) {
        const double dx = offset(rng), dy = offset(rng);
        centers.push_back(corner.Level0() + Eigen::Vector2d(dx, dy));
      } else {
        const double cx = x(rng), cy = y(rng);
        centers.push_back(Eigen::Vector2d(cx, cy));
      }
    }
    const KeyframeImage* images[] = {&doubled, &single, &few};
    for (const KeyframeImage* image : images) {
      const PatchMatch expected = PlainOverCircles(patch, *image, centers, radius, slam.patch);
      const PatchMatch got = SearchPatchOverCircles(patch, image->pyramid, image->corners,
                                                    image->grids[patch.search_level()], centers,
                                                    radius, slam.patch, &scratch);
      ASSERT_TRUE(Same(expected, got)) << "corner " << i << ", " << centers.size() << " centres";
      ++calls;
      found += got.found;
      if (image == &doubled) tied += got.found;  // Its twin had the same ZSSD.
    }
  }
  std::printf("%d calls, %d found, %d ties broken\n", calls, found, tied);
  EXPECT_GT(calls, 3000);
  EXPECT_GT(found, calls / 10);
  EXPECT_GT(tied, 100);
  // No circle, or none with a corner: not found, all default.
  const PatchMatch none =
      SearchPatchOverCircles(patch, single.pyramid, single.corners,
                             single.grids[patch.search_level()], {}, 3.0, slam.patch, &scratch);
  EXPECT_TRUE(Same(PatchMatch(), none));
}

}  // namespace
}  // namespace rba
