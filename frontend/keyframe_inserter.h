// The keyframe inserter: a tracked frame becomes a keyframe of the map (its parent by the
// paper's rule, its image data, the measurements of the landmarks tracked in it); then the
// keyframe is searched for the other landmarks it should see, new landmarks are triangulated
// against the spatially nearest keyframe that sees the same place (NearestViewingKeyframe) by an
// epipolar patch search, and after an adjustment outlier measurements are flagged and their
// landmarks culled.
//
// Each call that takes the frontend map reads or changes it; the caller holds the map's lock
// (SlamSystem's mutex) through it. MatchNewLandmarks takes no map and needs no lock.
#ifndef FRONTEND_KEYFRAME_INSERTER_H_
#define FRONTEND_KEYFRAME_INSERTER_H_

#include <vector>

#include "frontend/frontend_map.h"
#include "frontend/landmark_search.h"
#include "frontend/patch_search.h"
#include "frontend/slam_options.h"

namespace rba {

// The keyframe nearest to `keyframe` by camera centre, kInvalidKeyframe if it is alone.
KeyframeId NearestKeyframe(const Map& map, KeyframeId keyframe);
// The keyframe to triangulate `keyframe`'s new landmarks against: the nearest by camera centre
// among those that share at least kViewingShare as many landmarks with it as the one that
// shares the most (NearestKeyframe when none shares any). A camera that comes back near a
// place looking the other way (a turn on a small loop) is near keyframes that see nothing of
// its view: an epipolar search there finds no match.
inline constexpr double kViewingShare = 0.25;
KeyframeId NearestViewingKeyframe(const FrontendMap& map, KeyframeId keyframe);

// Measurements beyond 3 sigma of their projection are flagged outliers; landmarks left with
// fewer than two inlier measurements, or with more outliers than inliers, are removed. Over the
// listed landmarks (each with every measurement of it), or over the whole map when null.
void FlagOutliersAndCull(const Camera& camera, const std::vector<LandmarkId>* landmarks, Map* map);

// The median depth of the landmarks found in a keyframe, given every keyframe's pose in it.
double MedianDepth(const Map& map, const std::vector<FoundLandmark>& found,
                   const std::vector<Rigid3d>& T_frame_keyframe);

// The epipolar scan of TriangulateNewLandmarks for one corner's patch: the points of the segment
// near_px .. far_px (level-0 pixels of `other`) at steps of at most `radius`, min(200,
// length / radius + 1) + 1 of them, those outside [0, width) x [0, height) skipped, are each
// searched with SearchPatch within `radius`, and the best found match (lowest mean_zssd, the
// first of equals) wins; not found (all default) if none is. Bit for bit the result of calling
// SearchPatch at every point, but each corner's ZSSD and refinement are computed once
// (SearchPatchOverCircles). The scratch is reused across calls (no allocation once grown).
struct EpipolarScanScratch {
  std::vector<Eigen::Vector2d> centers;
  PatchSearchScratch search;
};
PatchMatch ScanEpipolarSegment(const WarpedPatch& patch, const KeyframeImage& other,
                               const Eigen::Vector2d& near_px, const Eigen::Vector2d& far_px,
                               double radius, int width, int height,
                               const PatchSearchOptions& options, EpipolarScanScratch* scratch);

// TriangulateNewLandmarks in three phases, so that a mapping thread can run the epipolar
// scans, most of a keyframe's insertion, without the map's lock (the tracker then tracks beside
// it): PrepareTriangulation reads what the scans need from the map (under the lock), a plan
// that holds its own copies; MatchNewLandmarks scans and triangulates from the plan alone (no
// map, no lock); AddNewLandmarks adds the result to the map (under the lock). Run back to back
// they are TriangulateNewLandmarks, bit for bit.
struct TriangulationPlan {
  KeyframeId keyframe = kInvalidKeyframe;
  KeyframeId other = kInvalidKeyframe;  // kInvalidKeyframe: nothing to triangulate.
  double median_depth = 0.0;
  Camera camera;
  Rigid3d T_other_new;
  KeyframeImage data, other_data;  // Copies (the images' pixels are shared, never written).
  // 16-pixel cells (level 0) of the new keyframe, 1 where it measures a landmark already.
  int cells_x = 0;
  std::vector<char> occupied;
};
struct NewLandmark {
  Eigen::Vector3d X;  // In the new keyframe.
  Eigen::Vector2d pixel;
  int level = 0;
  Eigen::Vector2d other_pixel;
  int other_level = 0;
};

class KeyframeInserter {
 public:
  explicit KeyframeInserter(const SlamOptions& options);

  // Adds the frame (at T_camera_latest relative to keyframe `latest`, with every keyframe's
  // pose in `latest`) as a keyframe with its image, and measures the landmarks found in it;
  // returns its id. Without `descriptors` the keyframe waits for its corners' descriptors
  // (FrontendMap::SetKeyframeDescriptors), which SearchKeyframe needs.
  KeyframeId AddKeyframe(FrontendMap* map, KeyframeId latest,
                         const std::vector<Rigid3d>& T_latest_keyframe,
                         const Rigid3d& T_camera_latest, double timestamp,
                         const ImagePyramid& pyramid, std::vector<Corner> corners,
                         std::vector<CornerGrid> grids, const CornerDescriptors* descriptors,
                         const std::vector<FoundLandmark>& found);
  // Searches the keyframe for the landmarks of its local map not measured in it yet (at most
  // keyframe_search_budget), and measures those found; returns how many.
  int SearchKeyframe(FrontendMap* map, KeyframeId keyframe);
  // New landmarks from the keyframe's strongest corners in cells without a measurement,
  // matched along their epipolar segments (depths median_depth / 4 to 4 median_depth) in the
  // nearest keyframe and triangulated; returns how many.
  int TriangulateNewLandmarks(FrontendMap* map, KeyframeId keyframe, double median_depth);
  // Its three phases (TriangulationPlan).
  TriangulationPlan PrepareTriangulation(const FrontendMap& map, KeyframeId keyframe,
                                         double median_depth) const;
  std::vector<NewLandmark> MatchNewLandmarks(const TriangulationPlan& plan) const;
  int AddNewLandmarks(const TriangulationPlan& plan, const std::vector<NewLandmark>& found,
                      FrontendMap* map) const;
  // FlagOutliersAndCull after an adjustment, at a cost that does not grow with the map: over
  // the landmarks of the keyframe's local map (those a local adjustment moves) and the next
  // kCullSliceLandmarks of the map in turn (those a bulk or full adjustment moved), so that
  // every landmark is checked again every few keyframes.
  void FlagOutliersAndCullNear(const Camera& camera, FrontendMap* map, KeyframeId keyframe);

  static constexpr size_t kCullSliceLandmarks = 2000;

 private:
  SlamOptions options_;
  LandmarkSearcher searcher_;
  CovisibilityScratch local_scratch_;
  size_t cull_cursor_ = 0;  // The next landmark of the rolling slice.
};

}  // namespace rba

#endif  // FRONTEND_KEYFRAME_INSERTER_H_
