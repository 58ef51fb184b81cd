#include "frontend/orb_descriptors.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "frontend/corner_grid.h"
#include "frontend/feature_detector.h"
#include "frontend/patch_search.h"

namespace rba {
namespace {

constexpr int kWidth = 640;
constexpr int kHeight = 480;
constexpr int kLevels = 4;
constexpr int kSupersample = 4;

// Random rectangles of random intensity on grey (cv::RNG, the same on every platform), rendered
// at 4x the resolution and blurred there (sigma 0.7 image pixels), to be box-filtered down.
cv::Mat TextureHighRes(uint64_t seed) {
  constexpr int s = kSupersample;
  cv::RNG rng(seed);
  cv::Mat image(kHeight * s, kWidth * s, CV_8UC1, cv::Scalar(128));
  for (int i = 0; i < 1500; ++i) {
    const int x = rng.uniform(-20 * s, kWidth * s), y = rng.uniform(-20 * s, kHeight * s);
    const int w = rng.uniform(4 * s, 40 * s), h = rng.uniform(4 * s, 40 * s);
    cv::rectangle(image, cv::Rect(x, y, w, h), cv::Scalar(rng.uniform(0, 256)), cv::FILLED);
  }
  cv::GaussianBlur(image, image, cv::Size(0, 0), 0.7 * s);
  return image;
}

cv::Mat Downsample(const cv::Mat& high_res) {
  cv::Mat image;
  cv::resize(high_res, image, cv::Size(high_res.cols / kSupersample, high_res.rows / kSupersample),
             0, 0, cv::INTER_AREA);
  return image;
}

// The image of the high-resolution texture moved by the image-pixel affine map x -> A x + t
// (pixel centres at integers): image pixel x is the mean of high-resolution pixels s x .. s x +
// s - 1, centred at s x + (s - 1) / 2.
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

// An image with everything the matcher needs.
struct Frame {
  ImagePyramid pyramid;
  std::vector<Corner> corners;
  std::vector<CornerGrid> grids;  // Per level.
  CornerDescriptors descriptors;
};

Frame MakeFrame(const cv::Mat& image, const OrbDescriptorOptions& options = {}) {
  Frame frame;
  frame.pyramid = ImagePyramid::Build(image, kLevels);
  frame.corners = DetectCorners(frame.pyramid, FeatureDetectorOptions());
  for (int level = 0; level < kLevels; ++level) {
    const cv::Mat& l = frame.pyramid.levels[level];
    frame.grids.emplace_back(frame.corners, level, l.cols, l.rows);
  }
  frame.descriptors = ComputeDescriptors(frame.pyramid, frame.corners, options);
  return frame;
}

// Index of the corner of `level` at level-0 pixel p (within tolerance level-0 pixels), the
// nearest if several; -1 if none.
int CornerNear(const Frame& frame, const Eigen::Vector2d& p, int level, double tolerance) {
  int best = -1;
  double best_distance = tolerance;
  for (size_t i = 0; i < frame.corners.size(); ++i) {
    if (frame.corners[i].level != level) continue;
    const double d = (frame.corners[i].Level0() - p).norm();
    if (d <= best_distance) best = static_cast<int>(i), best_distance = d;
  }
  return best;
}

bool Inside(const Eigen::Vector2d& p, double margin) {
  return p.x() >= margin && p.y() >= margin && p.x() <= kWidth - 1 - margin &&
         p.y() <= kHeight - 1 - margin;
}

DescriptorWindow Window(const Eigen::Vector2d& center, double radius, int min_level,
                        int max_level) {
  DescriptorWindow window;
  window.center_level0 = center;
  window.radius_level0 = radius;
  window.min_level = min_level;
  window.max_level = max_level;
  return window;
}

cv::Ptr<cv::ORB> Orb(int border) {
  return cv::ORB::create(1000, 1.2f, /*nlevels=*/1, /*edgeThreshold=*/border, 0, 2,
                         cv::ORB::HARRIS_SCORE, /*patchSize=*/31);
}

TEST(OrbDescriptorsTest, OptionsCheck) {
  OrbDescriptorOptions options;
  std::string error;
  EXPECT_TRUE(options.Check(&error));
  options.border = 15;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_EQ(error, "border must be >= 16, got 15");
  options = OrbDescriptorOptions();
  options.max_distance = 257;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_EQ(error, "max_distance must be in [0, 256], got 257");
  options = OrbDescriptorOptions();
  options.max_ratio = 0;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_EQ(error, "max_ratio must be in (0, 1], got 0.000000");
  options.max_ratio = 1;
  EXPECT_TRUE(options.Check(&error));
}

TEST(OrbDescriptorsTest, HammingDistanceCountsDifferingBits) {
  OrbDescriptor a, b;
  EXPECT_EQ(HammingDistance(a, b), 0);
  cv::RNG rng(3);
  for (uint64_t& word : a.bits) word = (uint64_t{rng.next()} << 32) | rng.next();
  b = a;
  EXPECT_EQ(HammingDistance(a, b), 0);
  for (int bit : {0, 63, 64, 130, 200, 255}) b.bits[bit / 64] ^= uint64_t{1} << (bit % 64);
  EXPECT_EQ(HammingDistance(a, b), 6);
  EXPECT_EQ(HammingDistance(b, a), 6);
  for (uint64_t& word : b.bits) word = ~word;
  EXPECT_EQ(HammingDistance(a, b), 256 - 6);
}

// The orientation is ORB's: equal to the angle cv::ORB's detector gives its own keypoints.
TEST(OrbDescriptorsTest, IntensityCentroidAngleEqualsOpenCvOrb) {
  const cv::Mat image = Downsample(TextureHighRes(1));
  std::vector<cv::KeyPoint> keypoints;
  Orb(31)->detect(image, keypoints);
  ASSERT_GT(keypoints.size(), 500u);
  for (const cv::KeyPoint& k : keypoints) {
    ASSERT_EQ(k.pt.x, std::round(k.pt.x));  // One level: FAST's integer pixels.
    EXPECT_EQ(IntensityCentroidAngle(image, cvRound(k.pt.x), cvRound(k.pt.y)), k.angle)
        << k.pt.x << " " << k.pt.y;
  }
  // It turns with the image: a quarter turn clockwise (y down) adds 90 degrees.
  cv::Mat turned;
  cv::rotate(image, turned, cv::ROTATE_90_CLOCKWISE);  // (x, y) -> (rows - 1 - y, x).
  for (const cv::KeyPoint& k : keypoints) {
    const int x = cvRound(k.pt.x), y = cvRound(k.pt.y);
    const float a = IntensityCentroidAngle(image, x, y);
    const float b = IntensityCentroidAngle(turned, image.rows - 1 - y, x);
    const float difference = std::remainder(b - a - 90.0f, 360.0f);
    EXPECT_LT(std::abs(difference), 0.7f) << a << " " << b;  // fastAtan2: ~0.3 degrees.
  }
}

// One compute per level on the frontend's pyramid gives what cv::ORB gives its own keypoints on
// that level's image, bit for bit.
TEST(OrbDescriptorsTest, DescriptorsEqualOpenCvDetectAndCompute) {
  const ImagePyramid pyramid = ImagePyramid::Build(Downsample(TextureHighRes(2)), 3);
  const OrbDescriptorOptions options;
  for (int level : {0, 1}) {
    std::vector<cv::KeyPoint> keypoints;
    cv::Mat expected;
    Orb(options.border)
        ->detectAndCompute(pyramid.levels[level], cv::noArray(), keypoints, expected);
    ASSERT_GT(keypoints.size(), level == 0 ? 500u : 200u);
    // Corners of the other levels too, so that levels are kept apart.
    std::vector<Corner> corners = DetectCorners(pyramid, FeatureDetectorOptions());
    const size_t first = corners.size();
    for (const cv::KeyPoint& k : keypoints) {
      Corner c;
      c.position = Eigen::Vector2f(k.pt.x, k.pt.y);
      c.level = level;
      corners.push_back(c);
    }
    const CornerDescriptors got = ComputeDescriptors(pyramid, corners, options);
    ASSERT_EQ(got.descriptors.size(), corners.size());
    for (size_t k = 0; k < keypoints.size(); ++k) {
      ASSERT_TRUE(got.valid[first + k]);
      EXPECT_EQ(got.angles[first + k], keypoints[k].angle);
      OrbDescriptor orb;
      std::memcpy(orb.bits.data(), expected.ptr<uint8_t>(static_cast<int>(k)), 32);
      EXPECT_EQ(HammingDistance(got.descriptors[first + k], orb), 0)
          << "level " << level << " keypoint " << k;
    }
  }
}

TEST(OrbDescriptorsTest, BorderCornersAreInvalid) {
  const ImagePyramid pyramid = ImagePyramid::Build(Downsample(TextureHighRes(3)), 3);
  for (int border : {19, 31}) {
    OrbDescriptorOptions options;
    options.border = border;
    std::vector<Corner> corners;
    std::vector<bool> expected;
    for (int level = 0; level < 3; ++level) {
      const int w = pyramid.levels[level].cols, h = pyramid.levels[level].rows;
      const float b = static_cast<float>(border);
      // x at and around both borders, y in the middle; then the same for y.
      for (float v : {b - 1, b - 0.5f, b, b + 0.5f, w - b - 1, w - b - 0.5f, w - b, w - b + 1}) {
        Corner c;
        c.level = level;
        c.position = Eigen::Vector2f(v, h / 2);
        corners.push_back(c);
        expected.push_back(v >= b && v < w - b);
      }
      for (float v : {b - 1, b, h - b - 1, h - b}) {
        Corner c;
        c.level = level;
        c.position = Eigen::Vector2f(w / 2, v);
        corners.push_back(c);
        expected.push_back(v >= b && v < h - b);
      }
    }
    const CornerDescriptors got = ComputeDescriptors(pyramid, corners, options);
    ASSERT_EQ(got.valid.size(), corners.size());
    for (size_t i = 0; i < corners.size(); ++i) {
      EXPECT_EQ(static_cast<bool>(got.valid[i]), expected[i])
          << "border " << border << " level " << corners[i].level << " at "
          << corners[i].position.transpose();
      if (!got.valid[i]) {
        EXPECT_EQ(got.descriptors[i], OrbDescriptor());
        EXPECT_EQ(got.angles[i], -1.0f);
      } else {
        EXPECT_GE(got.angles[i], 0.0f);
      }
    }
    EXPECT_EQ(got.NumValid(), std::count(expected.begin(), expected.end(), true));
  }
  // No corners, and corners all on the border: empty and all invalid.
  EXPECT_TRUE(ComputeDescriptors(pyramid, {}, OrbDescriptorOptions()).valid.empty());
  Corner c;
  c.position = Eigen::Vector2f(2, 2);
  EXPECT_EQ(ComputeDescriptors(pyramid, {c, c}, OrbDescriptorOptions()).NumValid(), 0);
}

// A translated copy, by whole pixels of every level tested (the 2x2 box pyramid then shifts
// exactly too): each corner's descriptor finds its own corner in the copy, with a window of one
// level or of three.
TEST(OrbDescriptorsTest, MatchesItselfInShiftedImage) {
  const cv::Mat image = Downsample(TextureHighRes(4));
  const Eigen::Vector2d t(8, -4);
  cv::Mat shifted;
  const cv::Mat M = (cv::Mat_<double>(2, 3) << 1, 0, t.x(), 0, 1, t.y());
  cv::warpAffine(image, shifted, M, image.size(), cv::INTER_NEAREST, cv::BORDER_REPLICATE);
  const Frame a = MakeFrame(image), b = MakeFrame(shifted);
  for (int level = 0; level < 3; ++level) {
    const double s = ImagePyramid::Scale(level);
    int tried = 0, correct = 0, correct_multilevel = 0, exact = 0;
    for (size_t i = 0; i < a.corners.size(); ++i) {
      if (a.corners[i].level != level || !a.descriptors.valid[i]) continue;
      const Eigen::Vector2d truth = a.corners[i].Level0() + t;
      const int counterpart = CornerNear(b, truth, level, 0.01);
      if (counterpart < 0 || !b.descriptors.valid[counterpart]) continue;
      ++tried;
      const Eigen::Vector2d prediction = truth + Eigen::Vector2d(2, -1.5) * s;
      const DescriptorMatch m =
          MatchInWindow(a.descriptors.descriptors[i], Window(prediction, 10 * s, level, level),
                        b.corners, b.grids, b.descriptors, OrbDescriptorOptions());
      correct += m.found && m.corner_index == counterpart;
      exact += m.found && m.distance == 0;
      const DescriptorMatch m3 =
          MatchInWindow(a.descriptors.descriptors[i], Window(prediction, 10 * s, 0, 2), b.corners,
                        b.grids, b.descriptors, OrbDescriptorOptions());
      correct_multilevel += m3.found && m3.corner_index == counterpart;
    }
    std::printf(
        "shift (8, -4), level %d: %d of %d correct (%d with levels 0-2), %d at distance 0\n", level,
        correct, tried, correct_multilevel, exact);
    EXPECT_GT(tried, level == 2 ? 60 : 400) << "level " << level;
    EXPECT_GE(correct, 0.97 * tried) << "level " << level;
    EXPECT_GE(correct_multilevel, 0.95 * tried) << "level " << level;
    EXPECT_GE(exact, 0.8 * tried) << "level " << level;  // Unless ORB's mirrored border is sampled.
  }
}

// Rotated and scaled about the centre, and moved by a fraction of a pixel: the corners that have
// a counterpart (a corner of the same level within 1.5 level pixels of the true position) are
// mostly matched to it, and few matches are wrong. 1.1 R(10 deg) is within what BRIEF bears
// unrotated; R(45 deg) is not, and needs the orientation.
TEST(OrbDescriptorsTest, MatchesRotatedAndScaledCopy) {
  const cv::Mat texture = TextureHighRes(5);
  const Eigen::Vector2d center(kWidth / 2.0, kHeight / 2.0);
  const Frame a = MakeFrame(Downsample(texture));
  struct Case {
    double degrees;
    double scale;
  };
  for (const Case& c : {Case{10, 1.1}, Case{45, 1.0}}) {
    const Eigen::Matrix2d A = c.scale * Rotation(c.degrees);
    const Eigen::Vector2d t = center - A * center + Eigen::Vector2d(0.4, -0.3);
    const Frame b = MakeFrame(WarpedImage(texture, A, t));
    for (int level = 0; level < 2; ++level) {
      const double s = ImagePyramid::Scale(level);
      int tried = 0, correct = 0, wrong = 0;
      for (size_t i = 0; i < a.corners.size(); ++i) {
        if (a.corners[i].level != level || !a.descriptors.valid[i]) continue;
        const Eigen::Vector2d truth = A * a.corners[i].Level0() + t;
        if (!Inside(truth, 25 * s)) continue;
        if (CornerNear(b, truth, level, 1.5 * s) < 0) continue;
        ++tried;
        const DescriptorMatch m =
            MatchInWindow(a.descriptors.descriptors[i],
                          Window(truth + Eigen::Vector2d(-3, 2) * s, 12 * s, level, level),
                          b.corners, b.grids, b.descriptors, OrbDescriptorOptions());
        if (!m.found) continue;
        const bool right = (b.corners[m.corner_index].Level0() - truth).norm() <= 1.5 * s;
        correct += right;
        wrong += !right;
      }
      std::printf("%.1f R(%.0f deg), level %d: %d of %d correct, %d wrong\n", c.scale, c.degrees,
                  level, correct, tried, wrong);
      EXPECT_GT(tried, level == 0 ? 400 : 150) << c.degrees << " deg, level " << level;
      EXPECT_GT(correct, 0.7 * tried) << c.degrees << " deg, level " << level;
      EXPECT_LT(wrong, 0.03 * (correct + wrong)) << c.degrees << " deg, level " << level;
    }
  }
}

// Descriptors of different corners whose patches do not overlap are far apart: about half the
// bits differ, and few are within the matching threshold (measured 0.16% of pairs: corners of
// rectangles alike in angle and contrast look alike, hence the window and the ratio test).
TEST(OrbDescriptorsTest, DifferentCornersAreFarApart) {
  const Frame frame = MakeFrame(Downsample(TextureHighRes(6)));
  const OrbDescriptorOptions options;
  std::vector<int> distances;
  for (size_t i = 0; i < frame.corners.size(); ++i) {
    if (frame.corners[i].level != 0 || !frame.descriptors.valid[i]) continue;
    for (size_t j = i + 1; j < frame.corners.size(); ++j) {
      if (frame.corners[j].level != 0 || !frame.descriptors.valid[j]) continue;
      if ((frame.corners[i].position - frame.corners[j].position).norm() < 40) continue;
      distances.push_back(
          HammingDistance(frame.descriptors.descriptors[i], frame.descriptors.descriptors[j]));
    }
  }
  ASSERT_GT(distances.size(), 100000u);
  std::sort(distances.begin(), distances.end());
  const auto quantile = [&](double q) {
    return distances[static_cast<size_t>(q * distances.size())];
  };
  const double within = static_cast<double>(std::upper_bound(distances.begin(), distances.end(),
                                                             options.max_distance) -
                                            distances.begin()) /
                        distances.size();
  std::printf("%zu pairs: distance 0.1%% %d, 1%% %d, median %d; %.5f%% within %d\n",
              distances.size(), quantile(0.001), quantile(0.01), quantile(0.5), 100 * within,
              options.max_distance);
  EXPECT_GT(quantile(0.5), 110);  // Measured 124.
  EXPECT_GT(quantile(0.01), 55);  // Measured 63.
  EXPECT_LT(within, 0.005);
}

// Every match lies within the window, and equals the brute-force search over all corners.
TEST(OrbDescriptorsTest, WindowIsRespectedAndEqualsBruteForce) {
  const Frame frame = MakeFrame(Downsample(TextureHighRes(7)));
  const OrbDescriptorOptions options;
  // The corner itself, just outside the window, is never returned, although its distance is 0.
  int outside_tried = 0;
  for (size_t i = 0; i < frame.corners.size(); i += 7) {
    if (!frame.descriptors.valid[i]) continue;
    const int level = frame.corners[i].level;
    const double radius = 8 * ImagePyramid::Scale(level);
    const Eigen::Vector2d center =
        frame.corners[i].Level0() + Eigen::Vector2d(0.6, -0.8) * (radius + 0.05);
    const DescriptorMatch m =
        MatchInWindow(frame.descriptors.descriptors[i], Window(center, radius, level, level),
                      frame.corners, frame.grids, frame.descriptors, options);
    EXPECT_NE(m.corner_index, static_cast<int>(i));
    if (m.corner_index >= 0) {
      EXPECT_GT(m.distance, 0);
    }
    const DescriptorMatch inside =
        MatchInWindow(frame.descriptors.descriptors[i], Window(center, radius + 0.1, level, level),
                      frame.corners, frame.grids, frame.descriptors, options);
    EXPECT_EQ(inside.corner_index, static_cast<int>(i));
    EXPECT_EQ(inside.distance, 0);
    ++outside_tried;
  }
  EXPECT_GT(outside_tried, 200);

  cv::RNG rng(8);
  int found = 0;
  for (int q = 0; q < 3000; ++q) {
    const int source = rng.uniform(0, static_cast<int>(frame.corners.size()));
    const OrbDescriptor& d = frame.descriptors.descriptors[source];
    const int min_level = rng.uniform(0, kLevels), max_level = rng.uniform(min_level, kLevels);
    const DescriptorWindow window =
        Window(frame.corners[source].Level0() +
                   Eigen::Vector2d(rng.uniform(-30.0, 30.0), rng.uniform(-30.0, 30.0)),
               rng.uniform(0.0, 60.0), min_level, max_level);
    const DescriptorMatch m =
        MatchInWindow(d, window, frame.corners, frame.grids, frame.descriptors, options);
    // Brute force: per level best and second (a level's radius and centre as CornerGrid's).
    DescriptorMatch expected;
    for (int level = min_level; level <= max_level; ++level) {
      const double s = ImagePyramid::Scale(level);
      const Eigen::Vector2f c = LevelFromLevel0(window.center_level0, level).cast<float>();
      const float r = static_cast<float>(window.radius_level0 / s);
      int best = 257, second = 257, index = -1;
      for (size_t i = 0; i < frame.corners.size(); ++i) {
        if (frame.corners[i].level != level || !frame.descriptors.valid[i]) continue;
        if ((frame.corners[i].position - c).squaredNorm() > r * r) continue;
        const int h = HammingDistance(d, frame.descriptors.descriptors[i]);
        if (h < best) {
          second = best, best = h, index = static_cast<int>(i);
        } else if (h < second) {
          second = h;
        }
      }
      if (best < expected.distance) {
        expected.distance = best, expected.second_distance = second, expected.corner_index = index;
      }
    }
    ASSERT_EQ(m.distance, expected.distance) << "query " << q;
    ASSERT_EQ(m.second_distance, expected.second_distance) << "query " << q;
    // A tie for the best within a level is broken by the order of the visit.
    if (m.distance < m.second_distance) {
      ASSERT_EQ(m.corner_index, expected.corner_index);
    }
    ASSERT_EQ(m.corner_index >= 0, expected.corner_index >= 0);
    ASSERT_EQ(m.found, m.corner_index >= 0 && m.distance <= options.max_distance &&
                           m.distance < options.max_ratio * m.second_distance);
    if (m.corner_index >= 0) {
      const Corner& c = frame.corners[m.corner_index];
      EXPECT_LE((c.Level0() - window.center_level0).norm(), window.radius_level0 + 1e-3);
      EXPECT_TRUE(c.level >= min_level && c.level <= max_level);
    }
    found += m.found;
  }
  EXPECT_GT(found, 500);  // The queries were not mostly empty.
}

// A periodic texture: a corner's descriptor has an exact repeat one period away. A window over
// one copy matches it; a window over two is ambiguous and rejected, for any max_ratio.
TEST(OrbDescriptorsTest, RatioTestRejectsRepeats) {
  constexpr int kPeriod = 40;  // Divides the image size.
  const cv::Mat tile = Downsample(TextureHighRes(9))(cv::Rect(200, 200, kPeriod, kPeriod));
  cv::Mat periodic;
  cv::repeat(tile, kHeight / kPeriod, kWidth / kPeriod, periodic);
  const Frame frame = MakeFrame(periodic);
  int tried = 0, single = 0, rejected = 0, rejected_at_ratio_1 = 0;
  OrbDescriptorOptions ratio_1;
  ratio_1.max_ratio = 1;
  for (size_t i = 0; i < frame.corners.size(); ++i) {
    if (frame.corners[i].level != 0 || !frame.descriptors.valid[i]) continue;
    const Eigen::Vector2d p = frame.corners[i].Level0();
    const Eigen::Vector2d repeat = p + Eigen::Vector2d(kPeriod, 0);
    // Both copies with everything ORB samples (the pattern and the blur) inside the image.
    if (!Inside(p, 25) || !Inside(repeat, 25)) continue;
    const int copy = CornerNear(frame, repeat, 0, 0.01);
    if (copy < 0) continue;
    ++tried;
    const OrbDescriptor& d = frame.descriptors.descriptors[i];
    ASSERT_EQ(HammingDistance(d, frame.descriptors.descriptors[copy]), 0);
    const DescriptorMatch one = MatchInWindow(d, Window(p, 16, 0, 0), frame.corners, frame.grids,
                                              frame.descriptors, OrbDescriptorOptions());
    single += one.found && one.corner_index == static_cast<int>(i);
    const DescriptorWindow both =
        Window(p + Eigen::Vector2d(kPeriod / 2, 0), kPeriod / 2 + 1, 0, 0);
    const DescriptorMatch two = MatchInWindow(d, both, frame.corners, frame.grids,
                                              frame.descriptors, OrbDescriptorOptions());
    EXPECT_EQ(two.distance, 0);
    EXPECT_EQ(two.second_distance, 0);
    rejected += !two.found;
    rejected_at_ratio_1 +=
        !MatchInWindow(d, both, frame.corners, frame.grids, frame.descriptors, ratio_1).found;
  }
  std::printf("periodic texture: %d corners with a repeat; %d matched alone, %d rejected\n", tried,
              single, rejected);
  EXPECT_GT(tried, 100);
  EXPECT_GE(single, 0.95 * tried);
  EXPECT_EQ(rejected, tried);
  EXPECT_EQ(rejected_at_ratio_1, tried);
}

}  // namespace
}  // namespace rba
