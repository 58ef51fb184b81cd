// The search for map landmarks in an image, shared by the tracker (each frame) and the keyframe
// inserter (each new keyframe): each candidate landmark is projected, its patch warped from the
// keyframe it is read from (or its descriptor taken), and matched near the projection; the
// budget is spread over the image.
#ifndef FRONTEND_LANDMARK_SEARCH_H_
#define FRONTEND_LANDMARK_SEARCH_H_

#include <vector>

#include "frontend/frontend_map.h"
#include "frontend/slam_options.h"

namespace rba {

// An image's features as the search reads them (not owned).
struct ImageFeatures {
  const ImagePyramid* pyramid = nullptr;
  const std::vector<Corner>* corners = nullptr;
  const std::vector<CornerGrid>* grids = nullptr;
  const CornerDescriptors* descriptors = nullptr;  // Of the corners; null: patches only.
  // Where the tracker may compute the descriptors when patches alone do poorly (null: never).
  CornerDescriptors* lazy_descriptors = nullptr;
};

struct SearchStage {
  bool coarse = false;  // Search at pyramid level 2 or above only.
  int budget = 0;       // Landmarks attempted at most.
  double radius = 0.0;  // Level-0 pixels around each projection.
};

class LandmarkSearcher {
 public:
  explicit LandmarkSearcher(const SlamOptions& options) : options_(options) {}

  // Searches landmarks (`candidates`, or every landmark when null) for a camera at
  // T_camera_reference, given every keyframe's pose in the reference frame; appends what it
  // found to `found` (skipping landmarks already there) and returns the number attempted.
  int Search(const FrontendMap& map, const ImageFeatures& image,
             const std::vector<Rigid3d>& T_reference_keyframe, const Rigid3d& T_camera_reference,
             const SearchStage& stage, const std::vector<LandmarkId>* candidates,
             std::vector<FoundLandmark>* found);

 private:
  struct Projected {  // A landmark that projects into the image.
    LandmarkId id;
    Eigen::Vector2d pixel;
  };
  struct Candidate {  // ... taken for the search, with its patch warp and search level.
    LandmarkId id = kInvalidLandmark;
    Eigen::Vector2d pixel;
    Eigen::Matrix2d warp;
    int level = 0;
  };
  // The candidates that project into the image, with their warps and levels, spread over a
  // coarse grid round-robin until the budget is spent.
  std::vector<Candidate> Choose(const FrontendMap& map, const ImageFeatures& image,
                                const std::vector<Rigid3d>& T_reference_keyframe,
                                const Rigid3d& T_camera_reference, const SearchStage& stage,
                                const std::vector<LandmarkId>* candidates);

  SlamOptions options_;
  LandmarkMarks marks_;  // Landmarks already found.
  // Choose's scratch: the camera's pose per keyframe, valid where its stamp is stamp_.
  std::vector<Rigid3d> T_camera_keyframe_;
  std::vector<uint32_t> camera_keyframe_stamp_;
  uint32_t stamp_ = 0;
};

}  // namespace rba

#endif  // FRONTEND_LANDMARK_SEARCH_H_
