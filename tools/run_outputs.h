// The outputs of a reconstruction: trajectory.txt and keyframes.txt (TUM format, camera in
// world), map.ply (landmarks, coloured from the keyframe images, and keyframe centres), the map as
// a COLMAP text model in colmap/ (rba/colmap_io.h), as a binary map file map.rbamap
// (rba/map_file.h) and, when asked, as a BAL problem map_bal.txt (rba/bal_export.h), added to the
// run's OutputSet (tools/output_set.h), which writes them with the report as one set.
#ifndef TOOLS_RUN_OUTPUTS_H_
#define TOOLS_RUN_OUTPUTS_H_

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "rba/colmap_io.h"
#include "rba/map.h"
#include "rba/map_file.h"
#include "rba/stamped_pose.h"
#include "tools/output_set.h"

namespace rba {

struct RunOutputs {
  Trajectory trajectory;  // trajectory.txt (always written, possibly empty).
  Trajectory keyframes;   // keyframes.txt, when a map exists.
  // map.rbamap, and its map for map.ply and colmap/, when not null: the map with, per
  // keyframe, its image's name in the dataset (COLMAP's NAME) and whatever else the map file
  // keeps (frontend/saved_map.h).
  const MapFileContents* map_file = nullptr;
  int image_width = 0;  // The camera's image size (COLMAP's cameras.txt).
  int image_height = 0;
  // Tracked frames that are not keyframes, as COLMAP images without points (empty: keyframes
  // only).
  std::vector<ColmapFrame> colmap_frames;
  bool export_bal = false;  // map_bal.txt.
  // Per landmark, its colour in map.ply (RGB; empty: every landmark white).
  std::vector<std::array<uint8_t, 3>> landmark_colours;
};

// The names AddRunOutputs may add.
std::vector<std::string> RunOutputNames();

// An ASCII PLY of the non-removed landmarks (in `colours`, one RGB per landmark, or white when
// it is empty) and the keyframe centres (red), in the map's root frame.
std::string MapToPly(const Map& map, const std::vector<std::array<uint8_t, 3>>& colours = {});

// Adds trajectory.txt, and with a map keyframes.txt, map.ply, colmap/*.txt, map.rbamap and
// (export_bal) map_bal.txt; false with the output at fault in *error.
bool AddRunOutputs(const RunOutputs& outputs, OutputSet* set, std::string* error);

}  // namespace rba

#endif  // TOOLS_RUN_OUTPUTS_H_
