// Frames a run did not place, placed afterwards in its finished map (an offline run places
// every frame it can): the frames before the two-view initialisation, and those of a loss that
// no relocalisation ended in time. Each frame is given to a tracker of its own that starts
// lost, so it is relocalised as a lost camera is (the keyframe with the closest small blurry
// image, else the corners' descriptors, PnP in RANSAC: frontend/relocaliser.h) and then
// tracked from there against the map's landmarks; the map is read, never changed.
#ifndef FRONTEND_FRAME_PLACER_H_
#define FRONTEND_FRAME_PLACER_H_

#include <opencv2/core.hpp>

#include "frontend/frontend_map.h"
#include "frontend/slam_options.h"
#include "frontend/tracker.h"

namespace rba {

class FramePlacer {
 public:
  // The options of the run that made the map.
  explicit FramePlacer(const SlamOptions& options);

  // Places an 8-bit grayscale frame in `map` (initialised, at least one keyframe): true with
  // the camera in the map's root frame, false when it cannot be placed.
  bool Place(const FrontendMap& map, const cv::Mat& gray, Rigid3d* T_world_camera);

 private:
  SlamOptions options_;
  Tracker tracker_;
};

}  // namespace rba

#endif  // FRONTEND_FRAME_PLACER_H_
