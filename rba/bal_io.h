// Reading and writing Bundle Adjustment in the Large (BAL, Snavely) problems.
//
// The text format:
//   num_cameras num_points num_observations
//   camera_index point_index x y             (num_observations lines)
//   R[0] R[1] R[2] t[0] t[1] t[2] f k1 k2    (9 numbers per camera, usually one per line)
//   X Y Z                                    (3 numbers per point, usually one per line)
// R is an angle-axis rotation and P = R * X + t maps a world point into the camera; the pixel
// is f (1 + k1 |p|^2 + k2 |p|^4) p with p = -P / P_z (rba::BalModel). Blank lines are allowed
// anywhere; each observation must be on a line of its own; the camera and point numbers may be
// laid out with any whitespace.
#ifndef RBA_BAL_IO_H_
#define RBA_BAL_IO_H_

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "rba/map.h"
#include "rba/se3.h"

namespace rba {

// A BAL problem as a global-frame map.
struct BalScene {
  // Star tree rooted at keyframe 0 (= BAL camera 0); keyframe k is BAL camera k and uses
  // camera k (Camera::Bal(f, k1, k2)); every landmark refers to keyframe 0, so that all
  // coordinates are in camera 0's frame. Landmark i is BAL point i; the measurements are the
  // observations in file order, with sigma 1.
  Map map;
  // BAL world frame <- root (camera 0) frame: write results back in BAL coordinates with it.
  Rigid3d T_world_root;
};

// Reads a BAL text file into *scene (which is overwritten only on success). On failure returns
// false and sets *error (if not null) to "<path>:<line>: <what was wrong>", with the 1-based
// line number: missing or unreadable file, bad header, truncated file, indices out of range or
// negative, non-numeric or non-finite numbers, trailing content after the last point.
// Points with no observation are allowed.
bool ReadBal(const std::string& path, BalScene* scene, std::string* error);

// One BAL observation: point `point` seen by camera `camera` at `pixel` (x, y).
struct BalObservation {
  uint32_t camera = 0;
  uint32_t point = 0;
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
};

// A BAL problem given as numbers instead of a file (bindings, generated problems): `cameras`
// holds 9 numbers per camera in the file's order (R, t, f, k1, k2), `points` 3 per point. The
// scene is the one ReadBal makes of the same numbers. Returns false and sets *error (if not
// null) naming the array, its row and the value at fault: sizes that are no multiple of 9 or 3,
// no camera, a number that is not finite, an index out of range. *scene is set only on success.
bool MakeBalScene(const std::vector<double>& cameras, const std::vector<double>& points,
                  const std::vector<BalObservation>& observations, BalScene* scene,
                  std::string* error);

// Writes a map with any keyframe tree and any landmark references as a BAL file in the world
// frame given by T_world_root (world <- root keyframe): one BAL camera per keyframe (in id
// order, each with the parameters of the keyframe's camera, which must be a Bal camera), one
// point per landmark, one observation per measurement (outliers included, in map order).
// Numbers are written with 17 significant digits, so that reading the file back gives the same
// doubles up to the rounding of the frame changes. The file is written to a temporary file
// beside `path` and renamed over it (rba/atomic_file.h), so that a failure leaves no partial
// file behind. Returns false and sets *error (if not null) to a message naming the path on
// failure.
bool WriteBal(const std::string& path, const Map& map, const Rigid3d& T_world_root,
              std::string* error);
// The text WriteBal writes, for a caller that writes it itself (`path` only names the file in
// messages); the same checks.
bool FormatBal(const std::string& path, const Map& map, const Rigid3d& T_world_root,
               std::string* text, std::string* error);

}  // namespace rba

#endif  // RBA_BAL_IO_H_
