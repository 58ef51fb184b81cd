// A map with pinhole radial-tangential cameras (a reconstruction of the frontend) as a BAL
// problem (rba/bal_io.h), so that any BAL solver can take it.
//
// BAL's camera has one focal length f and two radial terms, no principal point, no tangential
// terms, and looks down -z with image y up. Each measurement is undistorted with its camera
// (Camera::Unproject) to the normalised point (x, y) and written as the BAL pixel (f x, -f y),
// with f the mean of fx and fy and k1 = k2 = 0: the BAL problem's reprojection error is the
// original's in the undistorted image, to within the focal lengths' ratio. Each keyframe is
// a BAL camera turned by 180 degrees about its x axis; coordinates stay those of the map's root
// (BalScene::T_world_root turns BAL's root back into it). Outlier measurements are left out, and
// one that cannot be undistorted (far outside the field the distortion model is valid in).
#ifndef RBA_BAL_EXPORT_H_
#define RBA_BAL_EXPORT_H_

#include <string>

#include "rba/bal_io.h"
#include "rba/map.h"

namespace rba {

// The BAL scene of `map`: keyframe k is BAL camera k, landmark i BAL point i. False with a
// message if a camera is not pinhole radial-tangential or the map has no keyframe.
bool PinholeMapToBal(const Map& map, BalScene* scene, std::string* error);

}  // namespace rba

#endif  // RBA_BAL_EXPORT_H_
