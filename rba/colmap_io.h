// A map as a COLMAP text model (cameras.txt, images.txt, points3D.txt; COLMAP's "Output
// format" documentation), so that dense reconstruction, NeRF or Gaussian-splatting tools that
// start from a COLMAP model can take a reconstruction of ours.
//
// Conventions. COLMAP's world is the map's root keyframe frame; an image's pose is
// world-to-camera (x_camera = R x_world + t, R as a unit quaternion qw qx qy qz). Ids start at
// 1: camera c is c + 1, keyframe k is image k + 1, landmark i is point i + 1. Measurements
// flagged as outliers are left out; a landmark keeps its id with the inlier measurements that
// remain, and one with fewer than two is left out (a COLMAP point is triangulated from at least
// two images). The pinhole radial-tangential camera is COLMAP's OPENCV model with the same
// parameters; a BAL camera (looking down -z, pixels about the image centre with y up) is
// COLMAP's RADIAL model looking down +z: its pose is turned by 180 degrees about x and its
// pixels moved to (cx + u, cy - v) with the principal point at the centre of an image that holds
// every measurement. COLMAP puts the centre of the top-left pixel at (0.5, 0.5), the library (as
// OpenCV) at (0, 0): pinhole pixels and principal points are shifted by half a pixel.
#ifndef RBA_COLMAP_IO_H_
#define RBA_COLMAP_IO_H_

#include <string>
#include <vector>

#include "rba/map.h"

namespace rba {

struct ColmapImageInfo {
  std::string name;  // The image file's name, as COLMAP's NAME (relative to an image folder).
};

// A tracked frame that is not a keyframe, written as an image with its pose and no points
// (for the tools that want every frame).
struct ColmapFrame {
  std::string name;
  Rigid3d T_root_camera;
  CameraId camera = 0;
};

struct ColmapCameraSize {
  int width = 0;   // Image size of the camera, pixels; 0 for a BAL camera (derived from the
  int height = 0;  // measurements) and required for a pinhole one.
};

struct ColmapModelText {
  std::string cameras;   // cameras.txt
  std::string images;    // images.txt
  std::string points3D;  // points3D.txt
  int num_points = 0;    // Points written (landmarks with two or more inlier measurements).
};

// The model of `map`, with `images[k]` the name of keyframe k's image and `sizes[c]` camera c's
// image size. False with a message for a size or name missing, or a camera model COLMAP does not
// have. Reprojection errors (points3D.txt's ERROR) are the mean pixel distance of each point's
// inlier measurements.
// `frames` follow the keyframes as images keyframes + 1, ... .
bool MapToColmapText(const Map& map, const std::vector<ColmapImageInfo>& images,
                     const std::vector<ColmapCameraSize>& sizes,
                     const std::vector<ColmapFrame>& frames, ColmapModelText* model,
                     std::string* error);

}  // namespace rba

#endif  // RBA_COLMAP_IO_H_
