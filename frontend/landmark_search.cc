#include "frontend/landmark_search.h"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>

#include "frontend/geometry.h"
#include "frontend/patch_search.h"

namespace rba {

std::vector<LandmarkSearcher::Candidate> LandmarkSearcher::Choose(
    const FrontendMap& map, const ImageFeatures& image,
    const std::vector<Rigid3d>& T_reference_keyframe, const Rigid3d& T_camera_reference,
    const SearchStage& stage, const std::vector<LandmarkId>* candidates) {
  const int width = image.pyramid->levels[0].cols;
  const int height = image.pyramid->levels[0].rows;
  const int num_levels = static_cast<int>(image.pyramid->levels.size());
  const size_t num_keyframes = T_reference_keyframe.size();
  // The camera's pose in the keyframes the candidates use, each computed once on first use
  // (the local map uses a few dozen keyframes, not the map's every one).
  if (camera_keyframe_stamp_.size() < num_keyframes) {
    camera_keyframe_stamp_.resize(num_keyframes, 0);
    T_camera_keyframe_.resize(num_keyframes);
  }
  ++stamp_;
  auto T_camera_keyframe = [&](KeyframeId k) -> const Rigid3d& {
    if (camera_keyframe_stamp_[k] != stamp_) {
      camera_keyframe_stamp_[k] = stamp_;
      T_camera_keyframe_[k] = T_camera_reference * T_reference_keyframe[k];
    }
    return T_camera_keyframe_[k];
  };

  // Project every candidate (every landmark when none are given) through its keyframe's cached
  // transform; bucket them in a coarse grid so that the budget spreads over the image.
  const int cell = 48;
  const int cells_x = (width + cell - 1) / cell;
  const int cells_y = (height + cell - 1) / cell;
  std::vector<std::vector<Projected>> buckets(cells_x * cells_y);
  const size_t num_candidates =
      candidates != nullptr ? candidates->size() : map.map().num_landmarks();
  // The candidates' landmarks are scattered over arrays of the map's size, mostly out of the
  // cache once the map is large: their data is prefetched a few candidates ahead.
  constexpr size_t kPrefetchAhead = 8;
  for (size_t n = 0; n < num_candidates; ++n) {
    const LandmarkId i = candidates != nullptr ? (*candidates)[n] : static_cast<LandmarkId>(n);
    if (candidates != nullptr && n + kPrefetchAhead < num_candidates) {
      const LandmarkId ahead = (*candidates)[n + kPrefetchAhead];
      __builtin_prefetch(&map.map().landmark(ahead));
      __builtin_prefetch(&map.source(ahead));
      marks_.Prefetch(ahead);
    }
    const Landmark& lm = map.map().landmark(i);
    if (lm.removed || marks_.marked(i)) continue;
    const LandmarkSource& source = map.source(i);
    if (lm.reference >= num_keyframes || source.keyframe >= num_keyframes) continue;
    const Eigen::Vector3d p = T_camera_keyframe(lm.reference) * lm.position;
    if (p.z() < 1e-3) continue;
    Eigen::Vector2d uv;
    if (!map.camera().Project(p, &uv)) continue;
    if (uv.x() < 8 || uv.y() < 8 || uv.x() > width - 9 || uv.y() > height - 9) continue;
    const int b = std::min(cells_x - 1, static_cast<int>(uv.x()) / cell) +
                  cells_x * std::min(cells_y - 1, static_cast<int>(uv.y()) / cell);
    buckets[b].push_back({i, uv});
  }
  // The patch warp from the source keyframe and the search level from its scale, for the
  // candidates taken only (most projected landmarks are not); false if the landmark is seen
  // from too different a scale or side, or has no coarse level for the coarse stage.
  auto evaluate = [&](const Projected& projected, Candidate* candidate) {
    const Landmark& lm = map.map().landmark(projected.id);
    const LandmarkSource& source = map.source(projected.id);
    const Rigid3d T_source_reference =
        T_reference_keyframe[source.keyframe].Inverse() * T_reference_keyframe[lm.reference];
    const Eigen::Vector3d p_source = T_source_reference * lm.position;
    if (p_source.z() < 1e-3) return false;
    const Eigen::Matrix2d warp =
        PatchWarp(map.camera(), p_source, T_camera_keyframe(source.keyframe));
    const double det = warp.determinant();
    if (!(det > 0.1) || det > 10.0) return false;
    const double scale = std::sqrt(det) * ImagePyramid::Scale(source.level);
    int level = std::clamp(static_cast<int>(std::lround(std::log2(std::max(scale, 1.0)))), 0,
                           num_levels - 1);
    if (stage.coarse && level < 2) {
      if (num_levels < 3) return false;
      level = std::min(num_levels - 1, 2);
    }
    *candidate = {projected.id, projected.pixel, warp, level};
    return true;
  };
  // Round-robin over the buckets until the budget is spent: each round takes the next
  // candidate of every bucket that passes `evaluate`.
  std::vector<Candidate> chosen;
  std::vector<size_t> cursor(buckets.size(), 0);
  while (static_cast<int>(chosen.size()) < stage.budget) {
    bool any = false;
    for (size_t b = 0; b < buckets.size(); ++b) {
      Candidate candidate;
      while (cursor[b] < buckets[b].size() && !evaluate(buckets[b][cursor[b]++], &candidate)) {
      }
      if (candidate.id == kInvalidLandmark) continue;
      chosen.push_back(candidate);
      any = true;
      if (static_cast<int>(chosen.size()) >= stage.budget) break;
    }
    if (!any) break;
  }
  return chosen;
}

int LandmarkSearcher::Search(const FrontendMap& map, const ImageFeatures& image,
                             const std::vector<Rigid3d>& T_reference_keyframe,
                             const Rigid3d& T_camera_reference, const SearchStage& stage,
                             const std::vector<LandmarkId>* candidates,
                             std::vector<FoundLandmark>* found) {
  // Landmarks already found are marked (no per-call array of the map's size).
  marks_.Start(map.map().num_landmarks());
  for (const FoundLandmark& f : *found) marks_.Mark(f.landmark);
  const std::vector<Candidate> chosen =
      Choose(map, image, T_reference_keyframe, T_camera_reference, stage, candidates);
  const int num_levels = static_cast<int>(image.pyramid->levels.size());
  const double radius = stage.radius;
  const CornerDescriptors* descriptors = image.descriptors;
  const std::vector<Corner>& corners = *image.corners;
  const std::vector<CornerGrid>& grids = *image.grids;
  // Patches, descriptors or both (SlamOptions::matcher); without the image's descriptors, or
  // for a landmark without one, patches only.
  const LandmarkMatcher matcher =
      descriptors != nullptr ? options_.matcher : LandmarkMatcher::kPatch;
  int attempted = 0;
  WarpedPatch patch;
  for (size_t i = 0; i < chosen.size(); ++i) {
    const Candidate& c = chosen[i];
    if (i + 1 < chosen.size() && matcher != LandmarkMatcher::kDescriptor) {
      const Candidate& next = chosen[i + 1];
      const LandmarkSource& next_source = map.source(next.id);
      WarpedPatch::Prefetch(map.image(next_source.keyframe).pyramid, next_source.pixel, next.warp,
                            next.level, options_.patch.patch_size);
    }
    const LandmarkAppearance& appearance = map.appearance(c.id);
    const bool describe = matcher != LandmarkMatcher::kPatch && appearance.valid;
    if (matcher == LandmarkMatcher::kDescriptor) {
      if (!describe) continue;
      ++attempted;
      DescriptorWindow window;
      window.center_level0 = c.pixel;
      window.radius_level0 = radius;
      window.min_level = std::max(0, c.level - 1);
      window.max_level = std::min(num_levels - 1, c.level + 1);
      const DescriptorMatch match =
          MatchInWindow(appearance.descriptor, window, corners, grids, *descriptors, options_.orb);
      if (match.found) {
        const Corner& corner = corners[match.corner_index];
        found->push_back({c.id, corner.Level0(), corner.level});
      }
      continue;
    }
    const LandmarkSource& source = map.source(c.id);
    if (!patch.Build(map.image(source.keyframe).pyramid, source.pixel, c.warp, c.level,
                     options_.patch)) {
      continue;
    }
    ++attempted;
    const PatchMatch match =
        SearchPatch(patch, *image.pyramid, corners, grids[patch.search_level()], c.pixel, radius,
                    options_.patch);
    const bool verified =
        !describe || !match.found || match.corner_index < 0 ||
        !descriptors->valid[match.corner_index] ||
        HammingDistance(appearance.descriptor, descriptors->descriptors[match.corner_index]) <=
            options_.max_verify_distance;
    if (match.found && verified) {
      found->push_back({c.id, match.pixel_level0, match.level});
    } else if (describe && !match.found) {
      // The patch found nothing here: the descriptor may (a changed view, a blurred frame).
      DescriptorWindow window;
      window.center_level0 = c.pixel;
      window.radius_level0 = radius;
      window.min_level = std::max(0, patch.search_level() - 1);
      window.max_level = std::min(num_levels - 1, patch.search_level() + 1);
      const DescriptorMatch second =
          MatchInWindow(appearance.descriptor, window, corners, grids, *descriptors, options_.orb);
      if (second.found) {
        const Corner& corner = corners[second.corner_index];
        found->push_back({c.id, corner.Level0(), corner.level});
      }
    }
  }
  return attempted;
}

}  // namespace rba
