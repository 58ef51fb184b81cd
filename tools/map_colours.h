// The colour of each landmark for map.ply: its reference keyframe's image (the dataset's frame,
// read again in colour) at the landmark's measurement there.
#ifndef TOOLS_MAP_COLOURS_H_
#define TOOLS_MAP_COLOURS_H_

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "frontend/dataset.h"
#include "rba/map.h"

namespace rba {

// Per landmark of `map`, RGB. `keyframe_frames[k]` is keyframe k's frame in `dataset`, or
// SIZE_MAX when unknown. A landmark whose reference keyframe has no image or no inlier
// measurement of it keeps `fallback`. False, with the image at fault in *error, when an image
// cannot be read (the colours read so far are kept).
bool LandmarkColours(const Map& map, Dataset& dataset, const std::vector<size_t>& keyframe_frames,
                     std::array<uint8_t, 3> fallback, std::vector<std::array<uint8_t, 3>>* colours,
                     std::string* error);

}  // namespace rba

#endif  // TOOLS_MAP_COLOURS_H_
