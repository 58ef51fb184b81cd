#include "tools/run_outputs.h"

#include <sys/stat.h>

#include <cerrno>
#include <cstring>
#include <sstream>

#include "rba/trajectory_io.h"

namespace rba {

bool MakeDirectories(const std::string& path, std::string* error) {
  std::string partial;
  std::stringstream parts(path);
  std::string part;
  if (!path.empty() && path[0] == '/') partial = "/";
  while (std::getline(parts, part, '/')) {
    if (part.empty()) continue;
    partial += part + "/";
    if (mkdir(partial.c_str(), 0755) != 0 && errno != EEXIST) {
      *error = "cannot create directory " + partial + ": " + std::strerror(errno);
      return false;
    }
  }
  struct stat info;
  if (stat(path.c_str(), &info) != 0 || !S_ISDIR(info.st_mode)) {
    *error = path + " is not a directory";
    return false;
  }
  return true;
}

std::string MapToPly(const Map& map) {
  size_t landmarks = 0;
  for (const Landmark& lm : map.landmarks()) landmarks += lm.removed ? 0 : 1;
  std::ostringstream out;
  out.precision(9);
  out << "ply\nformat ascii 1.0\ncomment rba map: landmarks (white), keyframe centres (red)\n"
      << "element vertex " << landmarks + map.num_keyframes() << "\n"
      << "property float x\nproperty float y\nproperty float z\n"
      << "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n";
  for (LandmarkId i = 0; i < map.num_landmarks(); ++i) {
    if (map.landmark(i).removed) continue;
    const Eigen::Vector3d p = map.PositionInRoot(i);
    out << p.x() << " " << p.y() << " " << p.z() << " 255 255 255\n";
  }
  for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
    const Eigen::Vector3d c = map.T_root_keyframe(k).t;
    out << c.x() << " " << c.y() << " " << c.z() << " 255 0 0\n";
  }
  return out.str();
}

bool WriteRunOutputs(const std::string& directory, const RunOutputs& outputs, std::string* error) {
  if (!MakeDirectories(directory, error)) return false;
  const std::string dir = directory + "/";
  if (!WriteTumTrajectory(dir + "trajectory.txt", outputs.trajectory, error)) return false;
  if (outputs.map != nullptr) {
    if (!WriteTumTrajectory(dir + "keyframes.txt", outputs.keyframes, error)) return false;
    if (!WriteFileAtomically(dir + "map.ply", MapToPly(*outputs.map), error)) return false;
  }
  if (outputs.report != nullptr && !outputs.report->Write(dir + "report.json", error)) {
    return false;
  }
  return true;
}

}  // namespace rba
