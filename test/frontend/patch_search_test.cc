#include "frontend/patch_search.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>
#include <random>
#include <vector>

#include "frontend/corner_grid.h"
#include "frontend/feature_detector.h"

namespace rba {
namespace {

constexpr int kWidth = 640;
constexpr int kHeight = 480;
constexpr int kLevels = 4;
constexpr int kSupersample = 4;

// Random axis-aligned rectangles of random intensity on grey, rendered at 4x the resolution and
// blurred there (sigma 0.7 image pixels), to be box-filtered down as by a sensor (Downsample).
cv::Mat TexturedImageHighRes(uint32_t seed) {
  constexpr int s = kSupersample;
  std::mt19937 rng(seed);
  cv::Mat image(kHeight * s, kWidth * s, CV_8UC1, cv::Scalar(128));
  std::uniform_int_distribution<int> x(-20 * s, kWidth * s), y(-20 * s, kHeight * s),
      size(4 * s, 40 * s), value(0, 255);
  for (int i = 0; i < 1500; ++i) {
    cv::rectangle(image, cv::Rect(x(rng), y(rng), size(rng), size(rng)), cv::Scalar(value(rng)),
                  cv::FILLED);
  }
  cv::GaussianBlur(image, image, cv::Size(0, 0), 0.7 * s);
  return image;
}

cv::Mat Downsample(const cv::Mat& high_res) {
  cv::Mat image;
  cv::resize(high_res, image, cv::Size(kWidth, kHeight), 0, 0, cv::INTER_AREA);
  return image;
}

// The image of the high-resolution texture moved by the image-pixel affine map x -> A x + t
// (pixel centres at integers), made with cv::warpAffine at the high resolution: image pixel x
// is the mean of high-resolution pixels s x .. s x + s - 1, centred at s x + (s - 1) / 2.
cv::Mat WarpedImage(const cv::Mat& high_res, const Eigen::Matrix2d& A, const Eigen::Vector2d& t) {
  const double s = kSupersample, c = (s - 1) / 2;
  const Eigen::Vector2d t_high =
      s * t + c * (Eigen::Vector2d::Ones() - A * Eigen::Vector2d::Ones());
  const cv::Mat M =
      (cv::Mat_<double>(2, 3) << A(0, 0), A(0, 1), t_high.x(), A(1, 0), A(1, 1), t_high.y());
  cv::Mat warped;
  cv::warpAffine(high_res, warped, M, high_res.size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  return Downsample(warped);
}

Eigen::Matrix2d Rotation(double degrees) {
  const double a = degrees * M_PI / 180.0;
  Eigen::Matrix2d R;
  R << std::cos(a), -std::sin(a), std::sin(a), std::cos(a);
  return R;
}

struct Scene {
  ImagePyramid keyframe;
  ImagePyramid current;
  std::vector<Corner> keyframe_corners;
  std::vector<Corner> current_corners;
  std::vector<CornerGrid> grids;  // Of the current image, per level.
};

Scene MakeScene(const cv::Mat& keyframe, const cv::Mat& current) {
  Scene scene;
  scene.keyframe = ImagePyramid::Build(keyframe, kLevels);
  scene.current = ImagePyramid::Build(current, kLevels);
  const FeatureDetectorOptions detector;
  scene.keyframe_corners = DetectCorners(scene.keyframe, detector);
  // More candidates in the current image than a keyframe keeps, so that a landmark's corner is
  // rarely missing from them (with the default 4 per cell about 1 in 5 is).
  FeatureDetectorOptions current_detector;
  current_detector.per_cell = 16;
  scene.current_corners = DetectCorners(scene.current, current_detector);
  for (int level = 0; level < kLevels; ++level) {
    const cv::Mat& image = scene.current.levels[level];
    scene.grids.emplace_back(scene.current_corners, level, image.cols, image.rows);
  }
  return scene;
}

struct Accuracy {
  int tried = 0;
  int found = 0;
  std::vector<double> errors;  // Level-0 pixels, of the found matches.
  double Quantile(double q) const {
    std::vector<double> e = errors;
    std::sort(e.begin(), e.end());
    return e.empty() ? 1e9 : e[std::min<size_t>(e.size() - 1, static_cast<size_t>(q * e.size()))];
  }
};

// Matches the keyframe's corners of `corner_level` (as landmarks) into the current image related
// by x_current = A x_keyframe + t, searching at search_level from a prediction off by
// `prediction_error` (level-0 pixels) with a radius of `radius` search-level pixels.
Accuracy MatchAll(const Scene& scene, const Eigen::Matrix2d& A, const Eigen::Vector2d& t,
                  int corner_level, int search_level, const Eigen::Vector2d& prediction_error,
                  double radius = 10, const PatchSearchOptions& options = PatchSearchOptions()) {
  Accuracy accuracy;
  const double margin = 40;
  for (const Corner& corner : scene.keyframe_corners) {
    if (corner.level != corner_level) continue;
    const Eigen::Vector2d source = corner.Level0();
    const Eigen::Vector2d truth = A * source + t;
    if (truth.x() < margin || truth.y() < margin || truth.x() > kWidth - margin ||
        truth.y() > kHeight - margin) {
      continue;
    }
    WarpedPatch patch;
    if (!patch.Build(scene.keyframe, source, A, search_level, options)) continue;
    ++accuracy.tried;
    const PatchMatch match =
        SearchPatch(patch, scene.current, scene.current_corners, scene.grids[search_level],
                    truth + prediction_error, radius * ImagePyramid::Scale(search_level), options);
    EXPECT_EQ(match.level, search_level);
    if (!match.found) continue;
    ++accuracy.found;
    accuracy.errors.push_back((match.pixel_level0 - truth).norm());
  }
  return accuracy;
}

void Print(const char* what, const Accuracy& a) {
  std::printf("%s: %d of %d found; error median %.3f, 90%% %.3f, 95%% %.3f level-0 px\n", what,
              a.found, a.tried, a.Quantile(0.5), a.Quantile(0.9), a.Quantile(0.95));
}

TEST(CornerGridTest, QueryEqualsBruteForce) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> x(-5, 325), y(-5, 245), radius(0, 40);
  std::uniform_int_distribution<int> level(0, 2);
  std::vector<Corner> corners(3000);
  for (Corner& c : corners) {
    c.level = level(rng);
    c.position = Eigen::Vector2f(std::round(x(rng)), y(rng));  // Integers and not.
  }
  for (int cell : {16, 7, 50}) {
    const CornerGrid grid(corners, 1, 320, 240, cell);
    EXPECT_EQ(grid.level(), 1);
    EXPECT_EQ(grid.size(), std::count_if(corners.begin(), corners.end(),
                                         [](const Corner& c) { return c.level == 1; }));
    std::vector<int> got;
    int total = 0;
    for (int q = 0; q < 500; ++q) {
      const Eigen::Vector2f center(x(rng) * 1.1f - 10, y(rng) * 1.1f - 10);
      const float r = q == 0 ? 0.0f : radius(rng);
      grid.Query(center, r, &got);
      std::sort(got.begin(), got.end());
      std::vector<int> expected;
      for (size_t i = 0; i < corners.size(); ++i) {
        if (corners[i].level == 1 && (corners[i].position - center).squaredNorm() <= r * r) {
          expected.push_back(static_cast<int>(i));
        }
      }
      ASSERT_EQ(got, expected) << "cell " << cell << " query " << q;
      total += static_cast<int>(got.size());
    }
    EXPECT_GT(total, 5000);  // The queries were not mostly empty.
  }
  const CornerGrid empty;
  std::vector<int> got = {1, 2};
  empty.Query(Eigen::Vector2f(10, 10), 100, &got);
  EXPECT_TRUE(got.empty());
}

TEST(PatchSearchTest, OptionsCheck) {
  PatchSearchOptions options;
  std::string error;
  EXPECT_TRUE(options.Check(&error));
  options.patch_size = 7;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_EQ(error, "patch_size must be even and in [4, 16], got 7");
  options = PatchSearchOptions();
  options.max_relative_zssd = 0;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_EQ(error, "max_relative_zssd must be positive, got 0.000000");
  options = PatchSearchOptions();
  options.subpixel_iterations = -1;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_EQ(error, "subpixel_iterations must be >= 0, got -1");
}

TEST(PatchSearchTest, BuildChoosesTheSourceLevelByScaleAndRejectsBadPatches) {
  const ImagePyramid pyramid = ImagePyramid::Build(Downsample(TexturedImageHighRes(5)), kLevels);
  const PatchSearchOptions options;
  const Eigen::Vector2d pixel(320, 240);
  const Eigen::Matrix2d I = Eigen::Matrix2d::Identity();
  struct Case {
    double scale;
    int search_level;
    int source_level;
  };
  // round(search_level - log2(det A) / 2), clamped to [0, 3].
  for (const Case& c :
       {Case{1, 0, 0}, Case{1, 2, 2}, Case{2, 1, 0}, Case{0.5, 0, 1}, Case{0.5, 1, 2},
        Case{0.25, 1, 3}, Case{0.125, 1, 3}, Case{4, 0, 0}, Case{1.3, 1, 1}, Case{1.5, 1, 0}}) {
    WarpedPatch patch;
    ASSERT_TRUE(patch.Build(pyramid, pixel, c.scale * Rotation(20), c.search_level, options));
    EXPECT_EQ(patch.source_level(), c.source_level) << c.scale << " " << c.search_level;
    EXPECT_EQ(patch.search_level(), c.search_level);
    EXPECT_EQ(patch.patch_size(), 8);
  }
  WarpedPatch patch;
  EXPECT_FALSE(patch.Build(pyramid, Eigen::Vector2d(3, 240), I, 0, options));  // Off the image.
  EXPECT_FALSE(patch.Build(pyramid, Eigen::Vector2d(320, 476), I, 0, options));
  EXPECT_FALSE(patch.Build(pyramid, Eigen::Vector2d(20, 240), I, 2, options));  // 5 px at level 2.
  EXPECT_TRUE(patch.Build(pyramid, Eigen::Vector2d(20, 240), I, 0, options));
  EXPECT_FALSE(patch.Build(pyramid, pixel, Eigen::Vector2d(1, -1).asDiagonal(), 0, options));
  EXPECT_TRUE(patch.Build(pyramid, pixel, -I, 0, options));  // Half a turn, not a reflection.
  EXPECT_FALSE(patch.Build(pyramid, pixel, Eigen::Matrix2d::Zero(), 0, options));
  const ImagePyramid flat = ImagePyramid::Build(cv::Mat(480, 640, CV_8UC1, cv::Scalar(90)), 2);
  EXPECT_FALSE(patch.Build(flat, pixel, I, 0, options));  // Textureless.
}

// Prefetch is only a hint: it stays inside the image wherever the patch is (off the image,
// on its border, with a degenerate warp), and a patch built after it is the same patch.
TEST(PatchSearchTest, PrefetchStaysInTheImageAndChangesNoPatch) {
  const ImagePyramid pyramid = ImagePyramid::Build(Downsample(TexturedImageHighRes(5)), kLevels);
  const PatchSearchOptions options;
  const Eigen::Matrix2d I = Eigen::Matrix2d::Identity();
  for (const Eigen::Vector2d& pixel :
       {Eigen::Vector2d(-500, -500), Eigen::Vector2d(0, 0), Eigen::Vector2d(639, 479),
        Eigen::Vector2d(5000, 240), Eigen::Vector2d(320, std::nan(""))}) {
    for (const Eigen::Matrix2d& A : {Eigen::Matrix2d(I), Eigen::Matrix2d(0.01 * I),
                                     Eigen::Matrix2d(100 * I), Eigen::Matrix2d::Zero().eval()}) {
      for (int level = 0; level < kLevels; ++level) {
        WarpedPatch::Prefetch(pyramid, pixel, A, level, options.patch_size);
      }
    }
  }
  WarpedPatch plain, prefetched;
  const Eigen::Vector2d pixel(301.3, 222.8);
  const Eigen::Matrix2d A = 0.8 * Rotation(30);
  ASSERT_TRUE(plain.Build(pyramid, pixel, A, 1, options));
  WarpedPatch::Prefetch(pyramid, pixel, A, 1, options.patch_size);
  ASSERT_TRUE(prefetched.Build(pyramid, pixel, A, 1, options));
  EXPECT_EQ(prefetched.source_level(), plain.source_level());
  for (int dy = -5; dy <= 4; ++dy) {
    for (int dx = -5; dx <= 4; ++dx) EXPECT_EQ(prefetched.At(dx, dy), plain.At(dx, dy));
  }
}

TEST(PatchSearchTest, SubpixelShiftAtEveryLevel) {
  const cv::Mat texture = TexturedImageHighRes(1);
  const Eigen::Vector2d t(3.3, -2.7);
  const Scene scene =
      MakeScene(Downsample(texture), WarpedImage(texture, Eigen::Matrix2d::Identity(), t));
  for (int level = 0; level < 3; ++level) {
    const double s = ImagePyramid::Scale(level);
    const Accuracy a = MatchAll(scene, Eigen::Matrix2d::Identity(), t, level, level,
                                Eigen::Vector2d(1.5, -1.0) * s);
    Print(("shift (3.3, -2.7), level " + std::to_string(level)).c_str(), a);
    EXPECT_GT(a.tried, level == 2 ? 150 : 700);
    EXPECT_GE(a.found, 0.75 * a.tried) << "level " << level;
    // Within 0.1 pixels of the search level (0.1, 0.2, 0.4 level-0 pixels).
    EXPECT_LT(a.Quantile(0.95), 0.1 * s) << "level " << level;
  }
  // Without the refinement the match is the corner (error ~ the subpixel part of t).
  PatchSearchOptions corner_only;
  corner_only.subpixel_iterations = 0;
  const Accuracy a = MatchAll(scene, Eigen::Matrix2d::Identity(), t, 0, 0, Eigen::Vector2d::Zero(),
                              10, corner_only);
  EXPECT_GT(a.Quantile(0.5), 0.3);
}

TEST(PatchSearchTest, RotationAndScale) {
  const cv::Mat texture = TexturedImageHighRes(2);
  const Eigen::Matrix2d A = 1.2 * Rotation(10);
  const Eigen::Vector2d center(kWidth / 2.0, kHeight / 2.0);
  const Eigen::Vector2d t = center - A * center + Eigen::Vector2d(0.4, -0.3);
  const Scene scene = MakeScene(Downsample(texture), WarpedImage(texture, A, t));
  const Accuracy a = MatchAll(scene, A, t, 0, 0, Eigen::Vector2d(-2.0, 1.0));
  Print("1.2 R(10 deg), level 0", a);
  EXPECT_GT(a.tried, 400);
  EXPECT_GE(a.found, 0.75 * a.tried);
  EXPECT_LT(a.Quantile(0.95), 0.3);
  // The unwarped patch does not match as well: the warp is what makes it work.
  const Accuracy unwarped = [&] {
    Accuracy u;
    const PatchSearchOptions options;
    for (const Corner& corner : scene.keyframe_corners) {
      if (corner.level != 0) continue;
      const Eigen::Vector2d truth = A * corner.Level0() + t;
      if ((truth - center).cwiseAbs().maxCoeff() > 180) continue;
      WarpedPatch patch;
      if (!patch.Build(scene.keyframe, corner.Level0(), Eigen::Matrix2d::Identity(), 0, options)) {
        continue;
      }
      ++u.tried;
      const PatchMatch m = SearchPatch(patch, scene.current, scene.current_corners, scene.grids[0],
                                       truth, 10, options);
      if (m.found && (m.pixel_level0 - truth).norm() < 0.3) ++u.found;
    }
    return u;
  }();
  std::printf("unwarped: %d of %d within 0.3 px\n", unwarped.found, unwarped.tried);
  EXPECT_LT(unwarped.found, 0.5 * unwarped.tried);
}

// Scale changes that take the template from another level than the search level (the pyramid's
// 2x2 box filter keeps the levels consistent with Corner::Level0).
TEST(PatchSearchTest, ScaleChangeAcrossLevels) {
  const cv::Mat texture = TexturedImageHighRes(4);
  const Eigen::Vector2d center(kWidth / 2.0, kHeight / 2.0);
  struct Case {
    double scale;
    int corner_level;
    int search_level;
  };
  // Zooming out by 2 from the keyframe, a landmark is best taken from the keyframe's corners of
  // a coarser level: structure of the finest level does not survive.
  for (const Case& c : {Case{2.0, 0, 1}, Case{0.5, 1, 0}, Case{0.5, 2, 1}, Case{1.6, 0, 0}}) {
    const Eigen::Matrix2d A = c.scale * Rotation(5);
    const Eigen::Vector2d t = center - A * center + Eigen::Vector2d(0.3, 0.6);
    const Scene scene = MakeScene(Downsample(texture), WarpedImage(texture, A, t));
    const double s = ImagePyramid::Scale(c.search_level);
    const Accuracy a =
        MatchAll(scene, A, t, c.corner_level, c.search_level, Eigen::Vector2d(1.0, 1.0) * s);
    char what[100];
    std::snprintf(what, sizeof(what), "scale %.1f, corners of level %d, search level %d", c.scale,
                  c.corner_level, c.search_level);
    Print(what, a);
    EXPECT_GT(a.tried, 50) << what;
    EXPECT_GE(a.found, 0.6 * a.tried) << what;
    EXPECT_LT(a.Quantile(0.9), 0.3 * s) << what;
  }
}

TEST(PatchSearchTest, RejectsDissimilarPatches) {
  const cv::Mat keyframe = Downsample(TexturedImageHighRes(3));
  const Eigen::Matrix2d I = Eigen::Matrix2d::Identity();
  // The negative: the only corners within 2 px of the prediction are the landmark's own,
  // inverted. (A thin bar's inverted edge can look like its other edge, a few pixels away,
  // which the refinement may reach: hence a rate, measured 1 in ~2000.)
  cv::Mat negative;
  cv::subtract(cv::Scalar(255), keyframe, negative);
  const Scene inverted = MakeScene(keyframe, negative);
  // Another texture, rotated by 45 degrees: diamonds where the template has square corners.
  const cv::Mat other = Downsample(TexturedImageHighRes(4));
  cv::Mat rotated;
  cv::warpAffine(other, rotated, cv::getRotationMatrix2D(cv::Point2f(320, 240), 45, 1.0),
                 other.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
  const Scene elsewhere = MakeScene(keyframe, rotated);
  for (int level = 0; level < 3; ++level) {
    const Accuracy a =
        MatchAll(inverted, I, Eigen::Vector2d::Zero(), level, level, Eigen::Vector2d::Zero(), 2);
    EXPECT_GT(a.tried, 150);
    EXPECT_LE(a.found, 0.005 * a.tried) << "level " << level;
    const Accuracy b =
        MatchAll(elsewhere, I, Eigen::Vector2d::Zero(), level, level, Eigen::Vector2d::Zero(), 10);
    std::printf("level %d: %d of %d inverted and %d of %d in another texture matched\n", level,
                a.found, a.tried, b.found, b.tried);
    EXPECT_LE(b.found, 0.03 * b.tried) << "level " << level;  // Measured 0.4 to 2.5%.
  }
}

// Many patches of one scaled and rotated view: nearly all found (4170 of 4340 measured). The
// time per call is a benchmark's matter (BENCHMARKS.md), not a test's.
TEST(PatchSearchTest, ManyPatchesOfAWarpedViewAreFound) {
  const cv::Mat texture = TexturedImageHighRes(1);
  const Eigen::Vector2d t(3.3, -2.7);
  const Scene scene =
      MakeScene(Downsample(texture), WarpedImage(texture, Eigen::Matrix2d::Identity(), t));
  const PatchSearchOptions options;
  std::vector<Eigen::Vector2d> sources;
  for (const Corner& c : scene.keyframe_corners) {
    if (c.level == 0 && c.position.x() > 40 && c.position.y() > 40 && c.position.x() < 600 &&
        c.position.y() < 440) {
      sources.push_back(c.Level0());
    }
  }
  ASSERT_GT(sources.size(), 500u);
  const Eigen::Matrix2d A = 1.05 * Rotation(3);
  int found = 0, calls = 0;
  for (int repeat = 0; repeat < 5; ++repeat) {  // Each repeat the same: builds and searches.
    for (const Eigen::Vector2d& source : sources) {
      WarpedPatch patch;
      if (!patch.Build(scene.keyframe, source, A, 0, options)) continue;
      const PatchMatch m = SearchPatch(patch, scene.current, scene.current_corners, scene.grids[0],
                                       source + t, 10, options);
      found += m.found;
      ++calls;
    }
  }
  EXPECT_GT(calls, 4000);
  EXPECT_GE(found, 0.9 * calls);
}

}  // namespace
}  // namespace rba
