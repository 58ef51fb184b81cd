#include "tools/run_outputs.h"

#include <glog/logging.h>

#include <sstream>

#include "rba/bal_export.h"
#include "rba/bal_io.h"
#include "rba/map_file.h"
#include "rba/trajectory_io.h"

namespace rba {

std::string MapToPly(const Map& map, const std::vector<std::array<uint8_t, 3>>& colours) {
  CHECK(colours.empty() || colours.size() == map.num_landmarks());
  size_t landmarks = 0;
  for (const Landmark& lm : map.landmarks()) landmarks += lm.removed ? 0 : 1;
  std::ostringstream out;
  out.precision(9);
  out << "ply\nformat ascii 1.0\ncomment rba map: landmarks ("
      << (colours.empty() ? "white" : "their reference keyframe's colour")
      << "), keyframe centres (red)\n"
      << "element vertex " << landmarks + map.num_keyframes() << "\n"
      << "property float x\nproperty float y\nproperty float z\n"
      << "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n";
  for (LandmarkId i = 0; i < map.num_landmarks(); ++i) {
    if (map.landmark(i).removed) continue;
    const Eigen::Vector3d p = map.PositionInRoot(i);
    const std::array<uint8_t, 3> rgb =
        colours.empty() ? std::array<uint8_t, 3>{255, 255, 255} : colours[i];
    out << p.x() << " " << p.y() << " " << p.z() << " " << int{rgb[0]} << " " << int{rgb[1]} << " "
        << int{rgb[2]} << "\n";
  }
  for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
    const Eigen::Vector3d c = map.T_root_keyframe(k).t;
    out << c.x() << " " << c.y() << " " << c.z() << " 255 0 0\n";
  }
  return out.str();
}

std::vector<std::string> RunOutputNames() {
  return {"trajectory.txt",    "keyframes.txt",       "map.ply",    "colmap/cameras.txt",
          "colmap/images.txt", "colmap/points3D.txt", "map.rbamap", "map_bal.txt"};
}

bool AddRunOutputs(const RunOutputs& outputs, OutputSet* set, std::string* error) {
  if (!set->Add("trajectory.txt", TumTrajectoryToString(outputs.trajectory), error)) return false;
  if (outputs.map_file != nullptr) {
    const Map& map = outputs.map_file->map;
    if (!set->Add("keyframes.txt", TumTrajectoryToString(outputs.keyframes), error)) return false;
    if (!set->Add("map.ply", MapToPly(map, outputs.landmark_colours), error)) return false;
    std::vector<ColmapImageInfo> images;
    for (const std::string& name : outputs.map_file->keyframe_names) images.push_back({name});
    const std::vector<ColmapCameraSize> sizes(map.num_cameras(),
                                              {outputs.image_width, outputs.image_height});
    ColmapModelText colmap;
    if (!MapToColmapText(map, images, sizes, outputs.colmap_frames, &colmap, error) ||
        !set->Add("colmap/cameras.txt", colmap.cameras, error) ||
        !set->Add("colmap/images.txt", colmap.images, error) ||
        !set->Add("colmap/points3D.txt", colmap.points3D, error)) {
      return false;
    }
    std::string bytes;
    if (!EncodeMapFile(*outputs.map_file, &bytes, error) || !set->Add("map.rbamap", bytes, error)) {
      return false;
    }
    if (outputs.export_bal) {
      BalScene bal;
      std::string text;
      if (!PinholeMapToBal(map, &bal, error) ||
          !FormatBal(set->PathOf("map_bal.txt"), bal.map, bal.T_world_root, &text, error) ||
          !set->Add("map_bal.txt", text, error)) {
        return false;
      }
    }
  }
  return true;
}

}  // namespace rba
