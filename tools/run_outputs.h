// The outputs of a run, written by one writer that every tool uses: trajectory.txt and
// keyframes.txt (TUM format, camera in world), map.ply (landmarks and keyframe centres) and
// report.json. Every file is written to a temporary name and renamed into place.
#ifndef TOOLS_RUN_OUTPUTS_H_
#define TOOLS_RUN_OUTPUTS_H_

#include <string>

#include "rba/map.h"
#include "rba/stamped_pose.h"
#include "tools/json_report.h"

namespace rba {

struct RunOutputs {
  Trajectory trajectory;               // trajectory.txt (always written, possibly empty).
  Trajectory keyframes;                // keyframes.txt, when a map exists.
  const Map* map = nullptr;            // map.ply, when not null.
  const JsonReport* report = nullptr;  // report.json, when not null.
};

// mkdir -p; false with the path in *error.
bool MakeDirectories(const std::string& path, std::string* error);

// A binary-free ASCII PLY of the non-removed landmarks (white) and keyframe centres (red), in
// the map's root frame.
std::string MapToPly(const Map& map);

bool WriteRunOutputs(const std::string& directory, const RunOutputs& outputs, std::string* error);

}  // namespace rba

#endif  // TOOLS_RUN_OUTPUTS_H_
