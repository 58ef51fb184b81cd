#include "rba/colmap_io.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

namespace rba {
namespace {

// COLMAP's pixel centres are at half-integers, ours at integers.
constexpr double kPixelCentre = 0.5;

// A BAL camera looks down -z with y up; COLMAP's camera down +z with y down.
Rigid3d BalToColmapCamera() {
  Rigid3d flip;
  flip.R = Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();
  return flip;
}

std::string Number(double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.17g", value);
  return buffer;
}

// One camera's COLMAP line and how its measured pixels become COLMAP's.
struct CameraExport {
  std::string line;
  bool bal = false;
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();  // BAL: the principal point chosen.

  Eigen::Vector2d Pixel(const Eigen::Vector2d& measured) const {
    if (bal) return {centre.x() + measured.x(), centre.y() - measured.y()};
    return measured + Eigen::Vector2d::Constant(kPixelCentre);
  }
};

bool ExportCameras(const Map& map, const std::vector<ColmapCameraSize>& sizes,
                   std::vector<CameraExport>* cameras, std::string* error) {
  if (sizes.size() != map.num_cameras()) {
    *error = "COLMAP export: " + std::to_string(sizes.size()) + " camera sizes for " +
             std::to_string(map.num_cameras()) + " cameras";
    return false;
  }
  // A BAL camera's image must hold every pixel measured with it.
  std::vector<Eigen::Vector2d> extent(map.num_cameras(), Eigen::Vector2d::Zero());
  for (const Measurement& z : map.measurements()) {
    if (z.outlier) continue;
    Eigen::Vector2d& e = extent[map.keyframe(z.keyframe).camera];
    e = e.cwiseMax(z.pixel.cwiseAbs());
  }
  cameras->assign(map.num_cameras(), CameraExport());
  for (CameraId c = 0; c < map.num_cameras(); ++c) {
    const Camera& camera = map.camera(c);
    const std::vector<double>& k = camera.params;
    CameraExport& out = (*cameras)[c];
    std::ostringstream line;
    line << (c + 1) << " ";
    if (camera.model == CameraModel::kPinholeRadTan) {
      if (sizes[c].width <= 0 || sizes[c].height <= 0) {
        *error = "COLMAP export: camera " + std::to_string(c) + " has no image size";
        return false;
      }
      // OPENCV has k1, k2, p1, p2; FULL_OPENCV adds k3 (and k4-k6 of the rational model, 0 here).
      const bool k3 = k[8] != 0.0;
      line << (k3 ? "FULL_OPENCV " : "OPENCV ") << sizes[c].width << " " << sizes[c].height << " "
           << Number(k[0]) << " " << Number(k[1]) << " " << Number(k[2] + kPixelCentre) << " "
           << Number(k[3] + kPixelCentre) << " " << Number(k[4]) << " " << Number(k[5]) << " "
           << Number(k[6]) << " " << Number(k[7]);
      if (k3) line << " " << Number(k[8]) << " 0 0 0";
    } else if (camera.model == CameraModel::kBal) {
      const int width =
          sizes[c].width > 0 ? sizes[c].width : 2 * static_cast<int>(std::ceil(extent[c].x())) + 2;
      const int height = sizes[c].height > 0 ? sizes[c].height
                                             : 2 * static_cast<int>(std::ceil(extent[c].y())) + 2;
      out.bal = true;
      out.centre = Eigen::Vector2d(0.5 * width, 0.5 * height);
      line << "RADIAL " << width << " " << height << " " << Number(k[0]) << " "
           << Number(out.centre.x()) << " " << Number(out.centre.y()) << " " << Number(k[1]) << " "
           << Number(k[2]);
    } else {
      *error = std::string("COLMAP export: camera model '") + CameraModelName(camera.model) +
               "' has no COLMAP equivalent";
      return false;
    }
    out.line = line.str();
  }
  return true;
}

// "QW QX QY QZ TX TY TZ" of world-to-camera.
std::string PoseText(const Rigid3d& T_camera_world) {
  Eigen::Quaterniond q(T_camera_world.R);
  q.normalize();
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();
  return Number(q.w()) + " " + Number(q.x()) + " " + Number(q.y()) + " " + Number(q.z()) + " " +
         Number(T_camera_world.t.x()) + " " + Number(T_camera_world.t.y()) + " " +
         Number(T_camera_world.t.z());
}

}  // namespace

bool MapToColmapText(const Map& map, const std::vector<ColmapImageInfo>& images,
                     const std::vector<ColmapCameraSize>& sizes,
                     const std::vector<ColmapFrame>& frames, ColmapModelText* model,
                     std::string* error) {
  if (images.size() != map.num_keyframes()) {
    *error = "COLMAP export: " + std::to_string(images.size()) + " image names for " +
             std::to_string(map.num_keyframes()) + " keyframes";
    return false;
  }
  std::vector<CameraExport> cameras;
  if (!ExportCameras(map, sizes, &cameras, error)) return false;
  for (const ColmapFrame& frame : frames) {
    if (frame.camera >= map.num_cameras()) {
      *error = "COLMAP export: frame '" + frame.name + "' names camera " +
               std::to_string(frame.camera) + " of " + std::to_string(map.num_cameras());
      return false;
    }
  }
  auto camera_of_pose = [&](CameraId c, const Rigid3d& T_camera_root) {
    return cameras[c].bal ? BalToColmapCamera() * T_camera_root : T_camera_root;
  };

  // Each keyframe's pose, each landmark's inlier measurements.
  std::vector<Rigid3d> T_camera_root(map.num_keyframes());
  for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
    T_camera_root[k] = map.T_root_keyframe(k).Inverse();
  }
  std::vector<std::vector<size_t>> by_landmark(map.num_landmarks());
  std::vector<std::vector<size_t>> by_keyframe(map.num_keyframes());
  for (size_t m = 0; m < map.num_measurements(); ++m) {
    const Measurement& z = map.measurements()[m];
    if (z.outlier) continue;
    by_landmark[z.landmark].push_back(m);
    by_keyframe[z.keyframe].push_back(m);
  }
  // Index of measurement m among its image's 2D points.
  std::vector<size_t> point2d_index(map.num_measurements(), 0);
  for (const std::vector<size_t>& list : by_keyframe) {
    for (size_t j = 0; j < list.size(); ++j) point2d_index[list[j]] = j;
  }

  std::ostringstream cameras_text;
  cameras_text << "# Camera list with one line of data per camera:\n"
               << "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
               << "# Number of cameras: " << map.num_cameras() << "\n";
  for (const CameraExport& camera : cameras) cameras_text << camera.line << "\n";

  std::ostringstream images_text;
  images_text << "# Image list with two lines of data per image:\n"
              << "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
              << "#   POINTS2D[] as (X, Y, POINT3D_ID)\n"
              << "# Number of images: " << map.num_keyframes() + frames.size() << "\n";
  for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
    if (images[k].name.empty() || images[k].name.find_first_of(" \t\n") != std::string::npos) {
      *error = "COLMAP export: keyframe " + std::to_string(k) + "'s image name '" + images[k].name +
               "' is empty or holds whitespace";
      return false;
    }
    const CameraId c = map.keyframe(k).camera;
    images_text << (k + 1) << " " << PoseText(camera_of_pose(c, T_camera_root[k])) << " " << (c + 1)
                << " " << images[k].name << "\n";
    bool first = true;
    for (size_t m : by_keyframe[k]) {
      const Measurement& z = map.measurements()[m];
      const Eigen::Vector2d pixel = cameras[c].Pixel(z.pixel);
      const long long point = by_landmark[z.landmark].size() >= 2 ? z.landmark + 1LL : -1LL;
      images_text << (first ? "" : " ") << Number(pixel.x()) << " " << Number(pixel.y()) << " "
                  << point;
      first = false;
    }
    images_text << "\n";
  }
  for (size_t f = 0; f < frames.size(); ++f) {
    const ColmapFrame& frame = frames[f];
    images_text << (map.num_keyframes() + f + 1) << " "
                << PoseText(camera_of_pose(frame.camera, frame.T_root_camera.Inverse())) << " "
                << (frame.camera + 1) << " " << frame.name << "\n\n";
  }

  std::ostringstream points_text;
  int num_points = 0;
  std::ostringstream body;
  for (LandmarkId i = 0; i < map.num_landmarks(); ++i) {
    const std::vector<size_t>& track = by_landmark[i];
    if (track.size() < 2) continue;
    const Eigen::Vector3d p_root = map.PositionInRoot(i);
    double error_sum = 0.0;
    for (size_t m : track) {
      const Measurement& z = map.measurements()[m];
      Eigen::Vector2d predicted;
      const Camera& camera = map.camera(map.keyframe(z.keyframe).camera);
      camera.Project(T_camera_root[z.keyframe] * p_root, &predicted);
      error_sum += (predicted - z.pixel).norm();
    }
    body << (i + 1) << " " << Number(p_root.x()) << " " << Number(p_root.y()) << " "
         << Number(p_root.z()) << " 128 128 128 " << Number(error_sum / track.size());
    for (size_t m : track) {
      body << " " << (map.measurements()[m].keyframe + 1) << " " << point2d_index[m];
    }
    body << "\n";
    ++num_points;
  }
  points_text << "# 3D point list with one line of data per point:\n"
              << "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n"
              << "# Number of points: " << num_points << "\n"
              << body.str();

  model->cameras = cameras_text.str();
  model->images = images_text.str();
  model->points3D = points_text.str();
  model->num_points = num_points;
  return true;
}

}  // namespace rba
