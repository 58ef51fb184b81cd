// The outputs of a reconstruction: trajectory.txt and keyframes.txt (TUM format, camera in
// world) and map.ply (landmarks and keyframe centres), added to the run's OutputSet
// (tools/output_set.h), which writes them with the report as one set.
#ifndef TOOLS_RUN_OUTPUTS_H_
#define TOOLS_RUN_OUTPUTS_H_

#include <string>
#include <vector>

#include "rba/map.h"
#include "rba/stamped_pose.h"
#include "tools/output_set.h"

namespace rba {

struct RunOutputs {
  Trajectory trajectory;               // trajectory.txt (always written, possibly empty).
  Trajectory keyframes;                // keyframes.txt, when a map exists.
  const Map* map = nullptr;            // map.ply, when not null.
};

// The names AddRunOutputs may add.
std::vector<std::string> RunOutputNames();

// A binary-free ASCII PLY of the non-removed landmarks (white) and keyframe centres (red), in
// the map's root frame.
std::string MapToPly(const Map& map);

// Adds trajectory.txt, and keyframes.txt and map.ply when there is a map; false with the path
// at fault in *error.
bool AddRunOutputs(const RunOutputs& outputs, OutputSet* set, std::string* error);

}  // namespace rba

#endif  // TOOLS_RUN_OUTPUTS_H_
