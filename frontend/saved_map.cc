#include "frontend/saved_map.h"

#include <glog/logging.h>

#include <cstring>
#include <opencv2/imgcodecs.hpp>
#include <utility>

namespace rba {

MapFileContents SavedMapContents(const FrontendMap& frontend,
                                 std::vector<std::string> keyframe_names) {
  const Map& map = frontend.map();
  MapFileContents contents;
  contents.map = map;
  contents.keyframe_names = std::move(keyframe_names);
  contents.descriptors.resize(map.num_landmarks());
  contents.descriptor_valid.resize(map.num_landmarks());
  for (LandmarkId i = 0; i < map.num_landmarks(); ++i) {
    const LandmarkAppearance& appearance = frontend.appearance(i);
    contents.descriptor_valid[i] = appearance.valid ? 1 : 0;
    std::memcpy(contents.descriptors[i].data(), appearance.descriptor.bits.data(), 32);
  }
  for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
    // Level 0 of the pyramid is the image the keyframe was made from.
    std::vector<uchar> png;
    CHECK(cv::imencode(".png", frontend.image(k).pyramid.levels[0], png))
        << "PNG encoding of an 8-bit grayscale image failed";
    contents.keyframe_images.emplace_back(png.begin(), png.end());
  }
  return contents;
}

bool ReadSavedMap(const std::string& path, SavedMap* saved, std::string* error) {
  SavedMap out;
  if (!ReadMapFile(path, &out.contents, error)) return false;
  const size_t keyframes = out.contents.map.num_keyframes();
  if (keyframes == 0 || out.contents.keyframe_images.size() != keyframes) {
    *error = path + ": holds " + std::to_string(keyframes) + " keyframes and no keyframe images " +
             "(a map file from before version 3, or not written by rba_reconstruct); " +
             "localising against a map needs them: write it again with this version";
    return false;
  }
  for (size_t k = 0; k < keyframes; ++k) {
    const std::string& bytes = out.contents.keyframe_images[k];
    const cv::Mat encoded(1, static_cast<int>(bytes.size()), CV_8UC1,
                          const_cast<char*>(bytes.data()));
    cv::Mat image = cv::imdecode(encoded, cv::IMREAD_UNCHANGED);
    if (image.empty() || image.type() != CV_8UC1 ||
        (k > 0 && image.size() != out.keyframe_images[0].size())) {
      *error = path + ": keyframe " + std::to_string(k) +
               "'s image does not decode to 8-bit grayscale of the first one's size";
      return false;
    }
    out.keyframe_images.push_back(std::move(image));
  }
  *saved = std::move(out);
  return true;
}

}  // namespace rba
