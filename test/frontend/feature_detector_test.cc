#include "frontend/feature_detector.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <opencv2/imgproc.hpp>
#include <random>
#include <string>
#include <vector>

namespace rba {
namespace {

constexpr int kWidth = 640;
constexpr int kHeight = 480;
// A flat patch and a low-contrast patch (contrast 16 levels, blurred: below the FAST threshold
// of 20, above the retry threshold of 7), each a block of 4 x 3 level-0 cells of 32 px (the cell
// grid starts at the border, 8 px).
const cv::Rect kFlat(8 + 32 * 2, 8 + 32 * 9, 32 * 4, 32 * 3);
const cv::Rect kLowContrast(8 + 32 * 12, 8 + 32 * 9, 32 * 4, 32 * 3);

void DrawRectangles(std::mt19937* rng, const cv::Rect& area, int count, int max_size, int min_value,
                    int max_value, cv::Mat* image) {
  std::uniform_int_distribution<int> x(area.x - max_size / 2, area.br().x),
      y(area.y - max_size / 2, area.br().y), size(4, max_size), value(min_value, max_value);
  cv::Mat roi = (*image)(area);
  for (int i = 0; i < count; ++i) {
    const cv::Rect r(x(*rng) - area.x, y(*rng) - area.y, size(*rng), size(*rng));
    cv::rectangle(roi, r, cv::Scalar(value(*rng)), cv::FILLED);
  }
}

// Random rectangles over the image (fixed seed), with the flat and low-contrast patches.
cv::Mat TestImage() {
  std::mt19937 rng(42);
  cv::Mat image(kHeight, kWidth, CV_8UC1, cv::Scalar(128));
  DrawRectangles(&rng, cv::Rect(0, 0, kWidth, kHeight), 1500, 40, 0, 255, &image);
  image(kFlat).setTo(cv::Scalar(128));
  image(kLowContrast).setTo(cv::Scalar(128));
  // Sparse rectangles 16 levels above the grey (where they overlap, no edge).
  DrawRectangles(&rng, kLowContrast, 50, 20, 144, 144, &image);
  cv::GaussianBlur(image, image, cv::Size(0, 0), 0.7);
  return image;
}

bool Inside(const Eigen::Vector2d& p, const cv::Rect& r, double margin) {
  return p.x() >= r.x + margin && p.y() >= r.y + margin && p.x() < r.br().x - margin &&
         p.y() < r.br().y - margin;
}

int CountInside(const std::vector<Corner>& corners, const cv::Rect& r, double margin) {
  return static_cast<int>(std::count_if(corners.begin(), corners.end(), [&](const Corner& c) {
    return c.level == 0 && Inside(c.position.cast<double>(), r, margin);
  }));
}

// The detector's cell of a corner at its level, as (level, cell x, cell y).
std::tuple<int, int, int> CellOf(const Corner& c, const FeatureDetectorOptions& options) {
  const int cell = std::max(16, options.cell_size >> c.level);
  return {c.level, static_cast<int>(c.position.x() - options.border) / cell,
          static_cast<int>(c.position.y() - options.border) / cell};
}

TEST(FeatureDetectorTest, PyramidHalvesEachLevel) {
  const ImagePyramid pyramid = ImagePyramid::Build(TestImage(), 4);
  ASSERT_EQ(pyramid.levels.size(), 4u);
  for (int level = 0; level < 4; ++level) {
    EXPECT_EQ(pyramid.levels[level].cols, kWidth >> level);
    EXPECT_EQ(pyramid.levels[level].rows, kHeight >> level);
    EXPECT_EQ(ImagePyramid::Scale(level), 1 << level);
  }
}

TEST(FeatureDetectorTest, CornersOnEveryLevelSpreadOverTheCells) {
  const FeatureDetectorOptions options;
  const ImagePyramid pyramid = ImagePyramid::Build(TestImage(), options.num_levels);
  const std::vector<Corner> corners = DetectCorners(pyramid, options);
  std::map<std::tuple<int, int, int>, std::vector<const Corner*>> cells;
  std::vector<int> per_level(options.num_levels, 0);
  for (const Corner& c : corners) {
    ASSERT_GE(c.level, 0);
    ASSERT_LT(c.level, options.num_levels);
    ++per_level[c.level];
    cells[CellOf(c, options)].push_back(&c);
  }
  for (int level = 0; level < options.num_levels; ++level) {
    EXPECT_GT(per_level[level], level == 3 ? 20 : 100) << "level " << level;
  }
  // At most per_cell a cell, strongest first.
  for (const auto& [cell, members] : cells) {
    EXPECT_LE(static_cast<int>(members.size()), options.per_cell);
    for (size_t i = 1; i < members.size(); ++i) EXPECT_GE(members[i - 1]->score, members[i]->score);
  }
  // Every full level-0 cell with texture (all but the flat patch's) has corners, most of them
  // per_cell; the flat patch has none but at its rim (blur and the FAST ring reach 4 px in).
  int full = 0, textured = 0;
  for (int y0 = options.border; y0 + options.cell_size <= kHeight - options.border;
       y0 += options.cell_size) {
    for (int x0 = options.border; x0 + options.cell_size <= kWidth - options.border;
         x0 += options.cell_size) {
      const cv::Rect cell(x0, y0, options.cell_size, options.cell_size);
      const auto it = cells.find({0, (x0 - options.border) / options.cell_size,
                                  (y0 - options.border) / options.cell_size});
      const int count = it == cells.end() ? 0 : static_cast<int>(it->second.size());
      if ((cell & kFlat) == cell) continue;
      ++textured;
      EXPECT_GE(count, 1) << "textured cell at " << x0 << ", " << y0 << " has no corner";
      full += count == options.per_cell;
    }
  }
  EXPECT_GT(textured, 200);
  EXPECT_GT(full, 0.9 * textured);
  EXPECT_EQ(CountInside(corners, kFlat, 4), 0);
  EXPECT_GT(CountInside(corners, kFlat, -4), 0);  // The rim is textured.
}

TEST(FeatureDetectorTest, NoCornerWithinTheBorder) {
  for (int border : {8, 4, 13}) {
    FeatureDetectorOptions options;
    options.border = border;
    const ImagePyramid pyramid = ImagePyramid::Build(TestImage(), options.num_levels);
    const std::vector<Corner> corners = DetectCorners(pyramid, options);
    ASSERT_GT(corners.size(), 1000u);
    int near = 0;  // Within 2 px of the border: the border is reached, not kept clear.
    for (const Corner& c : corners) {
      const cv::Mat& image = pyramid.levels[c.level];
      EXPECT_GE(c.position.x(), border);
      EXPECT_GE(c.position.y(), border);
      EXPECT_LT(c.position.x(), image.cols - border);
      EXPECT_LT(c.position.y(), image.rows - border);
      near += c.position.x() < border + 2 || c.position.y() < border + 2;
    }
    EXPECT_GT(near, 0) << border;
  }
}

TEST(FeatureDetectorTest, LowerThresholdRecoversLowContrastCorners) {
  const ImagePyramid pyramid = ImagePyramid::Build(TestImage(), 4);
  const FeatureDetectorOptions with_retry;
  FeatureDetectorOptions without_retry;
  without_retry.min_threshold = without_retry.threshold;
  const std::vector<Corner> a = DetectCorners(pyramid, without_retry);
  const std::vector<Corner> b = DetectCorners(pyramid, with_retry);
  // Each of the patch's 12 cells has corners with the retry, none without (but at the rim).
  EXPECT_EQ(CountInside(a, kLowContrast, 6), 0);
  for (int y0 = kLowContrast.y; y0 < kLowContrast.br().y; y0 += 32) {
    for (int x0 = kLowContrast.x; x0 < kLowContrast.br().x; x0 += 32) {
      const cv::Rect cell(x0, y0, 32, 32);
      EXPECT_GE(CountInside(b, cell, 0), 1) << "low-contrast cell at " << x0 << ", " << y0;
    }
  }
  // The lower threshold only fills cells with too few corners: a cell that has per_cell corners
  // at the threshold keeps corners at or above it (the same ones, up to FAST's non-maximum
  // suppression, which sees more candidates at the lower threshold).
  std::map<std::tuple<int, int, int>, std::vector<float>> scores_b;
  std::map<std::tuple<int, int, int>, int> count_a;
  for (const Corner& c : a) ++count_a[CellOf(c, without_retry)];
  for (const Corner& c : b) scores_b[CellOf(c, with_retry)].push_back(c.score);
  int same = 0;
  for (const auto& [cell, count] : count_a) {
    if (count < without_retry.per_cell) {
      EXPECT_GE(static_cast<int>(scores_b[cell].size()), count);
      continue;
    }
    for (float score : scores_b[cell]) EXPECT_GE(score, without_retry.threshold);
    ++same;
  }
  EXPECT_GT(same, 300);
}

TEST(FeatureDetectorTest, OptionsCheck) {
  FeatureDetectorOptions options;
  std::string error;
  EXPECT_TRUE(options.Check(&error));
  options.num_levels = 0;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_EQ(error, "num_levels must be in [1, 6], got 0");
  options = FeatureDetectorOptions();
  options.min_threshold = 25;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_EQ(error, "FAST thresholds must satisfy 1 <= min_threshold <= threshold, got 25 and 20");
  options = FeatureDetectorOptions();
  options.border = 2;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_EQ(error, "cell_size >= 8, per_cell >= 1, border >= 3 required");
}

// A level-l pixel p should be the level-0 pixel (p + 0.5) 2^l - 0.5 (Corner::Level0, and the
// patch search's LevelFromLevel0 / Level0FromLevel). That holds for 2x2 box averaging (PTAM's
// halfSample, cv::resize INTER_AREA); cv::pyrDown centres level-l pixel p at level-0 2^l p, so
// corners of level l are off by 0.5, 1.5, 3.5 px at levels 1, 2, 3 and a patch matched across
// levels by 0.25 to 0.7 px. Disabled until ImagePyramid::Build and Corner::Level0 agree.
TEST(FeatureDetectorTest, PyramidLevelsFollowTheLevel0Convention) {
  cv::Mat blob(256, 256, CV_8UC1);
  const double x0 = 100.0, y0 = 120.0;
  for (int y = 0; y < blob.rows; ++y) {
    for (int x = 0; x < blob.cols; ++x) {
      const double r2 = (x - x0) * (x - x0) + (y - y0) * (y - y0);
      blob.at<uint8_t>(y, x) = cv::saturate_cast<uint8_t>(250 * std::exp(-r2 / (2 * 64.0)));
    }
  }
  const ImagePyramid pyramid = ImagePyramid::Build(blob, 4);
  for (int level = 1; level < 4; ++level) {
    const cv::Moments m = cv::moments(pyramid.levels[level]);
    Corner c;
    c.level = level;
    c.position = Eigen::Vector2f(m.m10 / m.m00, m.m01 / m.m00);
    EXPECT_NEAR(c.Level0().x(), x0, 0.1) << "level " << level;
    EXPECT_NEAR(c.Level0().y(), y0, 0.1) << "level " << level;
  }
}

}  // namespace
}  // namespace rba
