#include "frontend/patch_search.h"

#include <glog/logging.h>

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>

namespace rba {

namespace {

// Below this mean squared gradient (intensity levels^2 per pixel^2) along its weakest direction
// a template is textureless: its subpixel Hessian is singular and its ZSSD near zero everywhere.
constexpr float kMinMeanGradientEnergy = 0.05f;

// Zero-mean SSD of the n x n image patch with top-left (x0, y0) against a mean-subtracted
// template t (stride `stride`, first pixel at t[0]) whose sum of squares is t_squares; also the
// image patch's sum of squares about its mean.
float Zssd(const cv::Mat& image, int x0, int y0, int n, const float* t, int stride, float t_squares,
           float* image_squares) {
  int sum = 0;
  int sum_squares = 0;
  float cross = 0.0f;
  for (int r = 0; r < n; ++r) {
    const uint8_t* row = image.ptr<uint8_t>(y0 + r) + x0;
    const float* tr = t + r * stride;
    for (int c = 0; c < n; ++c) {
      const int v = row[c];
      sum += v;
      sum_squares += v * v;
      cross += static_cast<float>(v) * tr[c];
    }
  }
  // sum((I - mean I) - T)^2 with sum T = 0.
  const float n2 = static_cast<float>(n * n);
  *image_squares = static_cast<float>(sum_squares) - static_cast<float>(sum) * sum / n2;
  return *image_squares + t_squares - 2.0f * cross;
}

// Keys' cubic convolution weights (a = -1/2, Catmull-Rom) of the taps at -1, 0, 1, 2 for a
// sample at fraction f in [0, 1).
void CubicWeights(float f, float* w) {
  const float f2 = f * f, f3 = f2 * f;
  w[0] = -0.5f * f3 + f2 - 0.5f * f;
  w[1] = 1.5f * f3 - 2.5f * f2 + 1.0f;
  w[2] = -1.5f * f3 + 2.0f * f2 + 0.5f * f;
  w[3] = 0.5f * f3 - 0.5f * f2;
}

}  // namespace

bool PatchSearchOptions::Check(std::string* error) const {
  if (patch_size < 4 || patch_size > kMaxPatchSize || patch_size % 2 != 0) {
    *error = "patch_size must be even and in [4, " + std::to_string(kMaxPatchSize) + "], got " +
             std::to_string(patch_size);
  } else if (!(max_mean_zssd > 0)) {
    *error = "max_mean_zssd must be positive, got " + std::to_string(max_mean_zssd);
  } else if (!(max_relative_zssd > 0)) {
    *error = "max_relative_zssd must be positive, got " + std::to_string(max_relative_zssd);
  } else if (subpixel_iterations < 0) {
    *error = "subpixel_iterations must be >= 0, got " + std::to_string(subpixel_iterations);
  } else if (!(subpixel_convergence > 0) || !(max_subpixel_shift > 0)) {
    *error = "subpixel_convergence and max_subpixel_shift must be positive";
  } else {
    return true;
  }
  return false;
}

namespace {

// The source level of WarpedPatch::Build for a warp of determinant det.
int SourceLevel(double det, int search_level, int num_levels) {
  return std::clamp(static_cast<int>(std::lround(search_level - 0.5 * std::log2(det))), 0,
                    num_levels - 1);
}

}  // namespace

void WarpedPatch::Prefetch(const ImagePyramid& source, const Eigen::Vector2d& source_pixel,
                           const Eigen::Matrix2d& A, int search_level, int patch_size) {
  const double det = A.determinant();
  if (source.levels.empty() || !(det > 1e-12) || !source_pixel.allFinite()) return;
  const int level = SourceLevel(det, search_level, static_cast<int>(source.levels.size()));
  const cv::Mat& image = source.levels[level];
  const Eigen::Vector2d center = LevelFromLevel0(source_pixel, level);
  // The template pixels have about unit size at the source level: its rows around the centre,
  // a pixel of margin for the warp's rotation.
  const int h = patch_size / 2 + 2;
  const int x0 = std::clamp(static_cast<int>(center.x()) - h, 0, image.cols - 1);
  const int x1 = std::clamp(static_cast<int>(center.x()) + h, 0, image.cols - 1);
  const int y0 = std::clamp(static_cast<int>(center.y()) - h, 0, image.rows - 1);
  const int y1 = std::clamp(static_cast<int>(center.y()) + h, 0, image.rows - 1);
  for (int y = y0; y <= y1; ++y) {
    const uint8_t* row = image.ptr<uint8_t>(y);
    __builtin_prefetch(row + x0);
    __builtin_prefetch(row + x1);
  }
}

bool WarpedPatch::Build(const ImagePyramid& source, const Eigen::Vector2d& source_pixel,
                        const Eigen::Matrix2d& A, int search_level,
                        const PatchSearchOptions& options) {
  const int n = options.patch_size;
  CHECK(n >= 4 && n <= kMaxPatchSize && n % 2 == 0) << "bad patch_size " << n;
  CHECK(!source.levels.empty());
  CHECK_GE(search_level, 0);
  size_ = 0;  // Invalid until the end.
  const double det = A.determinant();
  if (!A.allFinite() || !source_pixel.allFinite() || !(det > 1e-12)) return false;

  // The source level whose pixels have the footprint of a template pixel.
  const int num_levels = static_cast<int>(source.levels.size());
  const int level = SourceLevel(det, search_level, num_levels);
  const cv::Mat& image = source.levels[level];
  CHECK_EQ(image.type(), CV_8UC1);
  // Template offsets (search-level pixels) to source-level pixels.
  const Eigen::Matrix2d M = A.inverse() * std::ldexp(1.0, search_level - level);
  const Eigen::Vector2d center = LevelFromLevel0(source_pixel, level);

  // Samples at offsets -h-1 .. h; the extremes of an affine image are at the grid's corners.
  const int h = n / 2;
  double min_x = std::numeric_limits<double>::infinity(), max_x = -min_x;
  double min_y = min_x, max_y = -min_x;
  for (int dy : {-h - 1, h}) {
    for (int dx : {-h - 1, h}) {
      const Eigen::Vector2d q = center + M * Eigen::Vector2d(dx, dy);
      min_x = std::min(min_x, q.x()), max_x = std::max(max_x, q.x());
      min_y = std::min(min_y, q.y()), max_y = std::max(max_y, q.y());
    }
  }
  // Bilinear interpolation reads floor(q) and floor(q) + 1.
  if (min_x < 0 || min_y < 0 || max_x >= image.cols - 1 || max_y >= image.rows - 1) return false;

  const float m00 = static_cast<float>(M(0, 0)), m01 = static_cast<float>(M(0, 1));
  const float m10 = static_cast<float>(M(1, 0)), m11 = static_cast<float>(M(1, 1));
  const int m = n + 2;
  for (int r = 0; r < m; ++r) {
    const float dy = static_cast<float>(r - h - 1);
    float* out = values_ + r * kStride;
    for (int c = 0; c < m; ++c) {
      const float dx = static_cast<float>(c - h - 1);
      const float x = static_cast<float>(center.x()) + m00 * dx + m01 * dy;
      const float y = static_cast<float>(center.y()) + m10 * dx + m11 * dy;
      const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);  // x, y >= 0.
      const float fx = x - x0, fy = y - y0;
      const uint8_t* p0 = image.ptr<uint8_t>(y0) + x0;
      const uint8_t* p1 = p0 + image.step[0];
      out[c] = (1 - fy) * ((1 - fx) * p0[0] + fx * p0[1]) + fy * ((1 - fx) * p1[0] + fx * p1[1]);
    }
  }

  // Mean-subtract with the mean of the patch proper (the ring shares it; gradients unchanged).
  float sum = 0;
  for (int r = 1; r <= n; ++r) {
    for (int c = 1; c <= n; ++c) sum += values_[r * kStride + c];
  }
  const float mean = sum / static_cast<float>(n * n);
  for (int r = 0; r < m; ++r) {
    for (int c = 0; c < m; ++c) values_[r * kStride + c] -= mean;
  }

  // Sum of squares, the gradients (central differences, kept for the refinement) and the
  // Hessian sum [gx gy 1]^T [gx gy 1] of the inverse-compositional refinement: its five
  // distinct sums, in double (sums of up to 256 products of gradients ~100).
  double squares = 0;
  double gxx = 0, gxy = 0, gyy = 0, sum_gx = 0, sum_gy = 0;
  for (int r = 1; r <= n; ++r) {
    float* gx_row = gradient_x_ + (r - 1) * kMaxPatchSize;
    float* gy_row = gradient_y_ + (r - 1) * kMaxPatchSize;
    for (int c = 1; c <= n; ++c) {
      const float* v = values_ + r * kStride + c;
      squares += static_cast<double>(v[0]) * v[0];
      gx_row[c - 1] = 0.5f * (v[1] - v[-1]);
      gy_row[c - 1] = 0.5f * (v[kStride] - v[-kStride]);
      const double gx = 0.5 * (v[1] - v[-1]), gy = 0.5 * (v[kStride] - v[-kStride]);
      gxx += gx * gx;
      gxy += gx * gy;
      gyy += gy * gy;
      sum_gx += gx;
      sum_gy += gy;
    }
  }
  Eigen::Matrix3d H;
  H << gxx, gxy, sum_gx, gxy, gyy, sum_gy, sum_gx, sum_gy, static_cast<double>(n * n);
  // The weakest eigenvalue of the gradients' covariance (the Schur complement of the offset).
  const double n2 = n * n;
  const double a = H(0, 0) - H(0, 2) * H(0, 2) / n2;
  const double b = H(0, 1) - H(0, 2) * H(1, 2) / n2;
  const double d = H(1, 1) - H(1, 2) * H(1, 2) / n2;
  const double weakest = 0.5 * (a + d) - std::sqrt(0.25 * (a - d) * (a - d) + b * b);
  if (!(weakest > kMinMeanGradientEnergy * n2)) return false;

  h_inverse_ = H.inverse().cast<float>();
  sum_squares_ = static_cast<float>(squares);
  search_level_ = search_level;
  source_level_ = level;
  size_ = n;
  return true;
}

float WarpedPatch::CornerZssd(const cv::Mat& image, int x, int y, float* image_squares) const {
  const int h = size_ / 2;
  const float* t = values_ + kStride + 1;  // The patch proper, offset (-h, -h).
  return Zssd(image, x - h, y - h, size_, t, kStride, sum_squares_, image_squares);
}

PatchMatch WarpedPatch::RefineCorner(const cv::Mat& image, int corner_index, int best_x, int best_y,
                                     float best_zssd, float best_image_squares,
                                     const PatchSearchOptions& options) const {
  const int n = size_;
  const int h = n / 2;
  const float* t = values_ + kStride + 1;  // The patch proper, offset (-h, -h).
  PatchMatch match;
  match.level = search_level_;
  match.corner_index = corner_index;
  match.mean_zssd = best_zssd / static_cast<float>(n * n);
  match.pixel_level0 = Level0FromLevel(Eigen::Vector2d(best_x, best_y), search_level_);
  if (options.subpixel_iterations == 0) {
    match.relative_zssd = best_zssd / std::max(sum_squares_ + best_image_squares, 1e-6f);
    match.found = match.mean_zssd <= options.max_mean_zssd &&
                  match.relative_zssd <= options.max_relative_zssd;
    return match;
  }

  // Inverse compositional: linearise the template, T(o + delta) + beta ~= I(p + o), solve
  // [delta; beta] = H^-1 sum [g; 1] (I(p + o) - T(o)), then p <- p - delta. The image is
  // sampled by separable cubic convolution (Catmull-Rom): its weights are the same for every
  // pixel (translation only), and bilinear sampling would blur the image by a different amount
  // at each fraction, which biases the estimate by up to ~0.1 px on sharp texture.
  float px = static_cast<float>(best_x), py = static_cast<float>(best_y);
  bool converged = false;
  const float max_shift2 = options.max_subpixel_shift * options.max_subpixel_shift;
  const float convergence2 = options.subpixel_convergence * options.subpixel_convergence;
  const float inv_n2 = 1.0f / static_cast<float>(n * n);
  float refined_zssd = best_zssd;
  float image_squares = 0;
  for (int iteration = 0; iteration < options.subpixel_iterations; ++iteration) {
    const int x0 = static_cast<int>(std::floor(px)), y0 = static_cast<int>(std::floor(py));
    // Taps at x0 - 1 .. x0 + 2 for every patch column x0 - h .. x0 + h - 1.
    if (x0 - h - 1 < 0 || y0 - h - 1 < 0 || x0 + h + 1 >= image.cols || y0 + h + 1 >= image.rows) {
      return match;
    }
    float wx[4], wy[4];
    CubicWeights(px - x0, wx);
    CubicWeights(py - y0, wy);
    float rows[kMaxPatchSize + 3][kMaxPatchSize];
    for (int r = 0; r < n + 3; ++r) {
      const uint8_t* q = image.ptr<uint8_t>(y0 - h - 1 + r) + (x0 - h - 1);
      for (int c = 0; c < n; ++c) {
        rows[r][c] = wx[0] * q[c] + wx[1] * q[c + 1] + wx[2] * q[c + 2] + wx[3] * q[c + 3];
      }
    }
    float b0 = 0, b1 = 0, b2 = 0, e2 = 0, v1 = 0, v2 = 0;
    for (int r = 0; r < n; ++r) {
      const float* tr = t + r * kStride;
      const float* gx = gradient_x_ + r * kMaxPatchSize;
      const float* gy = gradient_y_ + r * kMaxPatchSize;
      for (int c = 0; c < n; ++c) {
        const float value = wy[0] * rows[r][c] + wy[1] * rows[r + 1][c] + wy[2] * rows[r + 2][c] +
                            wy[3] * rows[r + 3][c];
        const float e = value - tr[c];
        b0 += gx[c] * e;
        b1 += gy[c] * e;
        b2 += e;
        e2 += e * e;
        v1 += value;
        v2 += value * value;
      }
    }
    refined_zssd = e2 - b2 * b2 * inv_n2;   // The ZSSD at (px, py).
    image_squares = v2 - v1 * v1 * inv_n2;  // sum (I - mean I)^2 at (px, py).
    const Eigen::Vector3f delta = h_inverse_ * Eigen::Vector3f(b0, b1, b2);
    px -= delta(0);
    py -= delta(1);
    const float sx = px - best_x, sy = py - best_y;
    if (!(sx * sx + sy * sy <= max_shift2)) return match;  // Also catches NaN.
    if (delta(0) * delta(0) + delta(1) * delta(1) < convergence2) {
      converged = true;
      break;
    }
  }
  if (!converged) return match;
  match.mean_zssd = refined_zssd * inv_n2;
  match.relative_zssd = refined_zssd / std::max(sum_squares_ + image_squares, 1e-6f);
  match.pixel_level0 = Level0FromLevel(Eigen::Vector2d(px, py), search_level_);
  match.found =
      match.mean_zssd <= options.max_mean_zssd && match.relative_zssd <= options.max_relative_zssd;
  return match;
}

namespace {

// The image a search of `patch` looks in (the current pyramid's level at the patch's search
// level), after the checks every search makes of its arguments.
const cv::Mat& SearchImage(const WarpedPatch& patch, const ImagePyramid& current,
                           const CornerGrid& grid, const char* caller) {
  CHECK_GT(patch.patch_size(), 0) << caller << " with a WarpedPatch that was not built";
  const int level = patch.search_level();
  CHECK_LT(level, static_cast<int>(current.levels.size()));
  CHECK_EQ(grid.level(), level) << "the CornerGrid is of another level";
  const cv::Mat& image = current.levels[level];
  CHECK_EQ(image.type(), CV_8UC1);
  return image;
}

}  // namespace

PatchMatch SearchPatch(const WarpedPatch& patch, const ImagePyramid& current,
                       const std::vector<Corner>& corners, const CornerGrid& grid,
                       const Eigen::Vector2d& predicted_level0, double radius_level0,
                       const PatchSearchOptions& options) {
  const cv::Mat& image = SearchImage(patch, current, grid, "SearchPatch");
  const int level = patch.search_level_;
  const int h = patch.size_ / 2;

  const Eigen::Vector2f center = LevelFromLevel0(predicted_level0, level).cast<float>();
  const float radius = static_cast<float>(radius_level0 / ImagePyramid::Scale(level));

  // The best corner by ZSSD. Corner positions of a level are integers (FAST).
  float best_zssd = std::numeric_limits<float>::infinity();
  float best_image_squares = 0;
  int best_x = 0, best_y = 0, best_index = -1;
  grid.ForEachInRadius(center, radius, [&](int index, const Eigen::Vector2f& position) {
    DCHECK_LT(index, static_cast<int>(corners.size()));
    const int x = static_cast<int>(std::lround(position.x()));
    const int y = static_cast<int>(std::lround(position.y()));
    if (x - h < 0 || y - h < 0 || x + h > image.cols || y + h > image.rows) return;
    float image_squares;
    const float zssd = patch.CornerZssd(image, x, y, &image_squares);
    if (zssd < best_zssd) {
      best_zssd = zssd;
      best_image_squares = image_squares;
      best_x = x, best_y = y;
      best_index = index;
    }
  });
  (void)corners;  // Only for the indices (checked in debug builds).
  if (best_index < 0) {
    PatchMatch match;
    match.level = level;
    return match;
  }
  return patch.RefineCorner(image, best_index, best_x, best_y, best_zssd, best_image_squares,
                            options);
}

void PatchSearchScratch::Begin(size_t num_corners) {
  if (scored_.size() < num_corners) scored_.resize(num_corners);
  if (refined_.size() < num_corners) refined_.resize(num_corners);
  if (++generation_ == 0) {  // Wrapped: no stamp may equal a future generation.
    for (Scored& s : scored_) s.stamp = 0;
    for (Refined& r : refined_) r.stamp = 0;
    generation_ = 1;
  }
}

PatchMatch SearchPatchOverCircles(const WarpedPatch& patch, const ImagePyramid& current,
                                  const std::vector<Corner>& corners, const CornerGrid& grid,
                                  const std::vector<Eigen::Vector2d>& centers_level0,
                                  double radius_level0, const PatchSearchOptions& options,
                                  PatchSearchScratch* scratch) {
  const cv::Mat& image = SearchImage(patch, current, grid, "SearchPatchOverCircles");
  const int level = patch.search_level_;
  const int h = patch.size_ / 2;
  scratch->Begin(corners.size());
  const unsigned generation = scratch->generation_;
  const float radius = static_cast<float>(radius_level0 / ImagePyramid::Scale(level));

  PatchMatch best;
  for (const Eigen::Vector2d& predicted_level0 : centers_level0) {
    // SearchPatch's choice of the best corner, each corner's ZSSD computed at its first circle.
    const Eigen::Vector2f center = LevelFromLevel0(predicted_level0, level).cast<float>();
    float best_zssd = std::numeric_limits<float>::infinity();
    int best_index = -1;
    grid.ForEachInRadius(center, radius, [&](int index, const Eigen::Vector2f& position) {
      DCHECK_LT(index, static_cast<int>(corners.size()));
      PatchSearchScratch::Scored& scored = scratch->scored_[index];
      if (scored.stamp != generation) {
        scored.stamp = generation;
        const int x = static_cast<int>(std::lround(position.x()));
        const int y = static_cast<int>(std::lround(position.y()));
        scored.x = x, scored.y = y;
        scored.inside = !(x - h < 0 || y - h < 0 || x + h > image.cols || y + h > image.rows);
        if (scored.inside) scored.zssd = patch.CornerZssd(image, x, y, &scored.image_squares);
      }
      if (scored.inside && scored.zssd < best_zssd) {
        best_zssd = scored.zssd;
        best_index = index;
      }
    });
    if (best_index < 0) continue;  // SearchPatch's match is not found.
    PatchSearchScratch::Refined& refined = scratch->refined_[best_index];
    if (refined.stamp != generation) {
      refined.stamp = generation;
      const PatchSearchScratch::Scored& scored = scratch->scored_[best_index];
      refined.match = patch.RefineCorner(image, best_index, scored.x, scored.y, scored.zssd,
                                         scored.image_squares, options);
    }
    const PatchMatch& match = refined.match;
    if (match.found && (!best.found || match.mean_zssd < best.mean_zssd)) best = match;
  }
  return best;
}

}  // namespace rba
