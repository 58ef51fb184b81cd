// A map to keep and localise against again (issue 13): the frontend's map written as a map
// file (rba/map_file.h) with what a later run needs to track against it, the image of each
// keyframe (lossless PNG), and read back into a SlamSystem (SlamSystem::LoadMap), which
// recomputes the keyframes' pyramids, corners and descriptors from those images.
//
//   SavedMap saved;
//   if (!ReadSavedMap("out/map.rbamap", &saved, &error)) ...
//   slam.LoadMap(std::move(saved.contents.map), saved.keyframe_images, &error);
#ifndef FRONTEND_SAVED_MAP_H_
#define FRONTEND_SAVED_MAP_H_

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "frontend/frontend_map.h"
#include "rba/map_file.h"

namespace rba {

// The map file's contents for the frontend's map: the map, every keyframe's image as PNG and
// every landmark's descriptor; `keyframe_names` (empty, or one per keyframe) as given.
MapFileContents SavedMapContents(const FrontendMap& frontend,
                                 std::vector<std::string> keyframe_names);

struct SavedMap {
  MapFileContents contents;
  std::vector<cv::Mat> keyframe_images;  // Decoded, one per keyframe, 8-bit grayscale.
};

// Reads a map file and decodes its keyframe images; false with a message naming the file when
// it cannot be read (rba/map_file.h), holds no images (written before version 3, or not by the
// frontend) or an image that does not decode to grayscale of one size. *saved is changed only
// on success.
bool ReadSavedMap(const std::string& path, SavedMap* saved, std::string* error);

}  // namespace rba

#endif  // FRONTEND_SAVED_MAP_H_
