// PTAM's patch search: a landmark's appearance, sampled from a keyframe and warped by the affine
// map between the keyframe and the current image, is looked for among the FAST corners of the
// current image near the landmark's predicted pixel, by zero-mean SSD, then refined to subpixel.
//
// Pixel conventions: a level-l pixel p is the level-0 pixel (p + 0.5) 2^l - 0.5, as in
// Corner::Level0 (LevelFromLevel0 / Level0FromLevel below). A patch of n x n pixels (n even) is
// centred like PTAM's: offsets -n/2 .. n/2 - 1 from the landmark's pixel, so a candidate at an
// integer corner is compared with integer image pixels and no interpolation.
#ifndef FRONTEND_PATCH_SEARCH_H_
#define FRONTEND_PATCH_SEARCH_H_

#include <Eigen/Core>
#include <string>
#include <vector>

#include "frontend/corner_grid.h"
#include "frontend/feature_detector.h"

namespace rba {

class PatchSearchScratch;

struct PatchSearchOptions {
  int patch_size = 8;  // PTAM's 8x8 patch; even, in [4, kMaxPatchSize].
  // Acceptance threshold on the per-pixel mean of the zero-mean SSD at the refined position, in
  // squared 8-bit intensity levels: sum(((I - mean I) - (T - mean T))^2) / n^2. PTAM's value (500,
  // an RMS difference of ~22 levels per pixel). Correct matches (forward-backward consistent)
  // between real frames (EuRoC V1_01, VAMR desk) stay below ~80 at the 99th percentile, matches
  // of unrelated texture are mostly above (hundreds to thousands). With subpixel_iterations = 0
  // it is applied at the corner, where correct matches score much higher (the landmark is often
  // a pixel off the nearest corner).
  float max_mean_zssd = 500.0f;
  // Acceptance threshold on the ZSSD relative to the two patches' own variation,
  // ZSSD / (sum (T - mean T)^2 + sum (I - mean I)^2) = 1 - 2 cov / (var T + var I): 0 for a
  // perfect match, ~1 for unrelated patches, 2 for an inverted one. Without it a low-contrast
  // template (from the detector's lower threshold) would pass max_mean_zssd against anything
  // similarly flat. Correct matches between real frames: 99th percentile 0.02 to 0.22 (the
  // highest for dim, noisy EuRoC patches at level 0).
  float max_relative_zssd = 0.3f;
  // Inverse-compositional Gauss-Newton iterations refining the translation (and an intensity
  // offset) from the best corner; 0 returns the corner position. A match whose refinement does
  // not converge within these iterations is rejected (as in PTAM).
  int subpixel_iterations = 10;
  float subpixel_convergence = 0.03f;  // Converged when a step is below this (level pixels).
  // Rejected if refined farther than this from its corner (level pixels). The refinement
  // converges from a few pixels (the landmark's own corner is often missing from the current
  // image's corners, and a neighbouring one the best), and the ZSSD tests catch drift.
  float max_subpixel_shift = 4.0f;
  bool Check(std::string* error) const;
};

inline constexpr int kMaxPatchSize = 16;

inline Eigen::Vector2d LevelFromLevel0(const Eigen::Vector2d& p, int level) {
  const double s = ImagePyramid::Scale(level);
  return Eigen::Vector2d((p.x() + 0.5) / s - 0.5, (p.y() + 0.5) / s - 0.5);
}

inline Eigen::Vector2d Level0FromLevel(const Eigen::Vector2d& p, int level) {
  const double s = ImagePyramid::Scale(level);
  return Eigen::Vector2d((p.x() + 0.5) * s - 0.5, (p.y() + 0.5) * s - 0.5);
}

struct PatchMatch {
  bool found = false;
  Eigen::Vector2d pixel_level0 = Eigen::Vector2d::Zero();  // Refined match, level-0 pixels.
  // Per-pixel ZSSD at the refined position (the value compared with max_mean_zssd); that of the
  // best corner when the refinement failed or was not asked for. 0 if no corner was in range.
  float mean_zssd = 0;
  float relative_zssd = 0;  // See PatchSearchOptions::max_relative_zssd; set with mean_zssd.
  int level = 0;            // The search level.
  int corner_index = -1;    // Index into `corners` of the best corner, -1 if none was in range.
};

// A template patch: sampled from a keyframe's pyramid around a landmark's pixel, warped by the
// affine map from keyframe pixels to current-image pixels so that it looks as the landmark should
// look in the current image at `search_level`. Holds everything in fixed arrays (no allocation;
// ~3.4 kB), so it can be built on the stack per landmark or cached.
class WarpedPatch {
 public:
  // source: keyframe pyramid; source_pixel: landmark's level-0 pixel in the keyframe; A: 2x2
  // Jacobian d(current level-0 pixel)/d(keyframe level-0 pixel) at the landmark; search_level:
  // pyramid level of the current image to search at.
  //
  // One template pixel is 2^search_level current level-0 pixels, i.e. 2^search_level A^-1
  // keyframe level-0 pixels; the source level is the one where that footprint has unit area:
  // round(search_level - log2(det A) / 2), clamped to the source pyramid (PTAM's choice). The
  // template is sampled bilinearly with a one-pixel ring for its gradients.
  //
  // Returns false if the patch falls outside the source image, A is singular, reflecting or not
  // finite, or the template is textureless (no gradient in some direction), which could never be
  // matched or refined.
  bool Build(const ImagePyramid& source, const Eigen::Vector2d& source_pixel,
             const Eigen::Matrix2d& A, int search_level, const PatchSearchOptions& options);

  // Asks the memory system for the source pixels that Build with the same arguments will read
  // (a hint; changes nothing): the patches of a search come from many keyframes' pyramids,
  // which are mostly out of the cache, so the search prefetches the next patch while it builds
  // and searches this one.
  static void Prefetch(const ImagePyramid& source, const Eigen::Vector2d& source_pixel,
                       const Eigen::Matrix2d& A, int search_level, int patch_size);

  int search_level() const { return search_level_; }
  int source_level() const { return source_level_; }
  int patch_size() const { return size_; }
  // Template intensity (mean-subtracted) at patch offset (dx, dy), each in [-n/2 - 1, n/2].
  float At(int dx, int dy) const {
    return values_[(dy + size_ / 2 + 1) * kStride + dx + size_ / 2 + 1];
  }

 private:
  friend PatchMatch SearchPatch(const WarpedPatch&, const ImagePyramid&, const std::vector<Corner>&,
                                const CornerGrid&, const Eigen::Vector2d&, double,
                                const PatchSearchOptions&);
  friend PatchMatch SearchPatchOverCircles(const WarpedPatch&, const ImagePyramid&,
                                           const std::vector<Corner>&, const CornerGrid&,
                                           const std::vector<Eigen::Vector2d>&, double,
                                           const PatchSearchOptions&, PatchSearchScratch*);
  static constexpr int kStride = kMaxPatchSize + 2;

  // SearchPatch's two stages. The ZSSD of the patch centred on the integer pixel (x, y) of
  // `image` (which holds the whole patch), and the image patch's sum of squares about its mean.
  float CornerZssd(const cv::Mat& image, int x, int y, float* image_squares) const;
  // The match refined from the best corner (`corner_index`, at (x, y) of `image`, the search
  // level, with CornerZssd's zssd and image_squares): SearchPatch's result.
  PatchMatch RefineCorner(const cv::Mat& image, int corner_index, int x, int y, float zssd,
                          float image_squares, const PatchSearchOptions& options) const;

  // (n + 2)^2 mean-subtracted samples, row-major with stride kStride; the patch proper is rows
  // and columns 1..n. Left uninitialised until Build (it is large and written in full there).
  float values_[kStride * kStride];
  // The template's gradients (central differences of values_) over the patch proper, row-major
  // with stride kMaxPatchSize: constant for the refinement's every iteration.
  float gradient_x_[kMaxPatchSize * kMaxPatchSize];
  float gradient_y_[kMaxPatchSize * kMaxPatchSize];
  float sum_squares_ = 0;  // Sum over the patch of values_^2.
  // Inverse of the constant inverse-compositional Hessian sum [gx gy 1]^T [gx gy 1].
  Eigen::Matrix3f h_inverse_ = Eigen::Matrix3f::Zero();
  int size_ = 0;
  int search_level_ = 0;
  int source_level_ = 0;
};

// Searches the current pyramid at patch.search_level() for the corner within `radius_level0`
// (level-0 pixels) of `predicted_level0` whose neighbourhood best matches the patch by zero-mean
// SSD, then refines it to subpixel by inverse-compositional Gauss-Newton on the translation and
// an intensity offset, with the image sampled by cubic convolution, and accepts it by the ZSSD
// at the refined position. `grid` is the CornerGrid of that level over `corners`. Corners too
// close to the image border for the patch are skipped. found is false when no corner is in
// range, the refinement leaves the image, moves more than max_subpixel_shift from the corner or
// does not converge, or the ZSSD exceeds max_mean_zssd or max_relative_zssd.
// No allocation; a few microseconds per call (see patch_search_test for the measured cost).
PatchMatch SearchPatch(const WarpedPatch& patch, const ImagePyramid& current,
                       const std::vector<Corner>& corners, const CornerGrid& grid,
                       const Eigen::Vector2d& predicted_level0, double radius_level0,
                       const PatchSearchOptions& options);

// The per-corner results of one patch against one image, kept by SearchPatchOverCircles for the
// length of a call; reused across calls, it allocates only when a call has more corners than any
// before it.
class PatchSearchScratch {
 private:
  friend PatchMatch SearchPatchOverCircles(const WarpedPatch&, const ImagePyramid&,
                                           const std::vector<Corner>&, const CornerGrid&,
                                           const std::vector<Eigen::Vector2d>&, double,
                                           const PatchSearchOptions&, PatchSearchScratch*);
  struct Scored {  // A corner's CornerZssd (of the current call when stamp is its generation).
    unsigned stamp = 0;
    bool inside = false;  // Far enough from the border for the patch; zssd is set only if so.
    int x = 0, y = 0;     // Its pixel at the search level.
    float zssd = 0;
    float image_squares = 0;
  };
  struct Refined {  // A corner's RefineCorner (of the current call when stamp is its generation).
    unsigned stamp = 0;
    PatchMatch match;
  };
  void Begin(size_t num_corners);

  unsigned generation_ = 0;
  std::vector<Scored> scored_;
  std::vector<Refined> refined_;
};

// The best SearchPatch over several search circles of the same radius, as the epipolar search
// of new landmarks asks (KeyframeInserter::TriangulateNewLandmarks): bit for bit the PatchMatch
// of
//   PatchMatch best;
//   for (const Eigen::Vector2d& c : centers_level0) {
//     const PatchMatch m = SearchPatch(patch, current, corners, grid, c, radius_level0, options);
//     if (m.found && (!best.found || m.mean_zssd < best.mean_zssd)) best = m;
//   }
// (not found, all default, when no circle's match is found), but each corner's ZSSD and each
// refinement computed once however many circles share them. A circle's best corner is chosen as
// SearchPatch chooses it (the first of the lowest ZSSD in ForEachInRadius' order, corners too
// near the border skipped), and SearchPatch's result is a function of the patch and that corner
// alone, so it is kept per corner. Circles a radius apart overlap and neighbouring ones often
// share their best corner: on KITTI 06 this computes 60 % of the loop's ZSSDs and 63 % of its
// refinements (which take most of the time).
PatchMatch SearchPatchOverCircles(const WarpedPatch& patch, const ImagePyramid& current,
                                  const std::vector<Corner>& corners, const CornerGrid& grid,
                                  const std::vector<Eigen::Vector2d>& centers_level0,
                                  double radius_level0, const PatchSearchOptions& options,
                                  PatchSearchScratch* scratch);

}  // namespace rba

#endif  // FRONTEND_PATCH_SEARCH_H_
