// A deterministic ray-casting renderer of textured scenes (a room with boxes, or a street with
// facades and objects), with exact ground truth: the project's built-in image input for the
// frontend and its end-to-end tests.
//
// Scenes (world frame: z up, metres), chosen by RenderOptions::scene:
//  - kRoom: a box-shaped room [0, 8] x [0, 6] x [0, 3] whose four walls, floor and ceiling are
//    textured planes, and eight boxes standing on the floor (four in a cluster around the room
//    centre (4, 3), four near the walls; some rotated about z), each a set of five textured
//    planar faces.
//  - kStreet: a U-shaped street for RenderScenario::kDrive: three straight streets 16 m wide
//    between facades 12 m tall (each building set back 0-3 m from the building line, with
//    returns between), joined by two left turns, closed by walls at both ends, under a sky
//    (a plane at the roofs with a faint cloud texture, so that every ray hits something). On the
//    road: dashed centre and solid edge lines; along the kerbs and on the pavements: parked cars,
//    posts, bins and kiosks (boxes). See MakeTrajectory for where the drive runs.
// The layouts are fixed, so that the trajectories of MakeTrajectory fit every scene; the seed
// chooses the textures.
//
// Textures are procedural and deterministic from the seed (a SplitMix64 stream per face and no
// standard-library distributions, whose output differs between standard libraries): a smooth
// low-frequency base, then rectangles, checker fragments, ellipses and rotated quadrilaterals
// from 0.6 m down to 2.5 cm, each contrasting with what it is painted on, and a fine grain.
// They are stored at kTexelsPerMetre (boxes, seen from closer: twice that) with a mip pyramid.
// The street's surfaces are seen from 2 m to a hundred metres away: their shapes are 1.5-3 times
// larger, stored at 40 texels per metre (objects 60), and toned: dark asphalt on the
// carriageways, lighter paving, a gray level per building (with windows painted on its front)
// and per object; the sky has only a smooth base.
//
// Rendering: each pixel's ray comes from Camera::Unproject (so the image has the camera's lens
// distortion; the rays of an image size and camera are computed once and cached), is
// intersected with every planar face (nearest hit: boxes occlude walls and each other; boxes and
// the street's faces are culled per 16 x 16 tile by their bounds in the image) and samples the
// face's texture trilinearly at the mip level of the pixel's footprint on the surface, which
// removes texture aliasing on distant or oblique surfaces. Pixels on a geometric edge (a
// neighbour sees another face) are supersampled with supersample x supersample rays. Output is
// 8-bit gray, with optional pixel noise drawn from a stream seeded by (seed, frame index): zero
// mean, standard deviation noise_sigma, nearly Gaussian (a sum of four uniforms). A 640 x 480
// frame of the room takes ~15-25 ms on one core (scene construction ~0.2 s), of the street ~1.4
// times that (more of it is oblique; construction ~1.5 s).
//
// Pixel convention: integer pixel coordinates are pixel centres (the default cx = 319.5 is the
// centre of a 640-wide image). Depth is the z coordinate in the camera frame, so the point of
// pixel (u, v) is p_camera = depth * [x, y, 1] with (x, y) = Camera::Unproject((u, v)).
//
//   RenderOptions options;                      // 640 x 480, fx = fy = 450, mild distortion
//   SyntheticRoom room(options);                // builds the textures (~0.2 s)
//   Trajectory trajectory = MakeTrajectory(RenderScenario::kExplore);
//   cv::Mat image = room.Render(trajectory[0].T_world_camera);
//   cv::Mat depth = room.RenderDepth(trajectory[0].T_world_camera);
//   WriteSequence(room, trajectory, options, "/tmp/explore", &error);  // TUM layout
//
//   options.scene = ScenarioScene(RenderScenario::kDrive);  // kStreet
//   SyntheticRoom street(options);
//   WriteSequence(street, MakeTrajectory(RenderScenario::kDrive), options, "/tmp/drive", &error);
#ifndef FRONTEND_SYNTHETIC_RENDERER_H_
#define FRONTEND_SYNTHETIC_RENDERER_H_

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "rba/camera.h"
#include "rba/se3.h"
#include "rba/stamped_pose.h"

namespace rba {

// The scenes of SyntheticRoom (see above).
enum class RenderScene { kRoom, kStreet };

// "room" or "street".
const char* RenderSceneName(RenderScene scene);

struct RenderOptions {
  int width = 640;
  int height = 480;
  // Must be a PinholeRadTan camera.
  Camera camera = Camera::PinholeRadTan(450.0, 450.0, 319.5, 239.5, -0.05, 0.01, 0.0, 0.0);
  // The scene SyntheticRoom builds.
  RenderScene scene = RenderScene::kRoom;
  // Scene textures (SyntheticRoom) and pixel noise.
  uint64_t seed = 1;
  // Standard deviation of the pixel noise, gray levels (0: none).
  double noise_sigma = 0.0;
  // Rays per axis for pixels on a geometric edge (1: one ray per pixel everywhere), in [1, 4].
  int supersample = 2;

  // False with a message when a field is out of range or the camera is not PinholeRadTan.
  bool Check(std::string* error) const;
};

// The default options at another image size: the default camera scaled by width / 640 (focal
// lengths) with the principal point at the image centre ((width - 1) / 2, (height - 1) / 2).
RenderOptions DefaultRenderOptions(int width, int height);

// A textured planar rectangle of the scene: the points origin + a u_axis + b v_axis with
// a in [0, u_size], b in [0, v_size], seen from the side of `normal`.
struct SceneFace {
  Eigen::Vector3d origin;
  Eigen::Vector3d u_axis;  // Unit.
  Eigen::Vector3d v_axis;  // Unit, orthogonal to u_axis.
  Eigen::Vector3d normal;  // Unit, towards the free space.
  double u_size = 0.0;
  double v_size = 0.0;
  int box = -1;  // The box the face belongs to; -1 for walls, floor, ceiling, road and sky.
};

// The scene of options.scene (the room or the street) and its textures. Immutable after
// construction: all methods are const and safe to call from several threads. Movable, not
// copyable (the textures take ~15 MB for the room, ~55 MB for the street).
class SyntheticRoom {
 public:
  // The room (RenderScene::kRoom).
  static constexpr double kSizeX = 8.0;  // Room extent along x, m.
  static constexpr double kSizeY = 6.0;
  static constexpr double kSizeZ = 3.0;             // Floor at z = 0, ceiling at z = kSizeZ.
  static constexpr double kTexelsPerMetre = 200.0;  // Room surfaces; boxes have twice this.

  // Builds options.scene with textures from options.seed and caches the rays of options' image.
  // CHECKs that options.Check() passes (a programmer error otherwise).
  explicit SyntheticRoom(const RenderOptions& options = RenderOptions());
  ~SyntheticRoom();
  SyntheticRoom(SyntheticRoom&&) noexcept;
  SyntheticRoom& operator=(SyntheticRoom&&) noexcept;

  const RenderOptions& options() const;
  RenderScene scene() const;
  // The scene's own faces first, then five per box (its four sides and its top). The room's are
  // x = 0, x = kSizeX, y = 0, y = kSizeY, floor, ceiling; the street's are its facades and
  // returns, its two end walls, three pieces of road and the sky. Every face is seen from the
  // side of its normal only.
  const std::vector<SceneFace>& faces() const;
  int num_boxes() const;

  // True if p is inside the room (the street, between the facades at the building line) and
  // outside every box, at least `margin` from all of them.
  bool IsFree(const Eigen::Vector3d& p_world, double margin) const;

  // The view from a camera pose inside the scene (CV_8UC1, options() size and camera), with
  // options().noise_sigma noise from the stream of (options().seed, frame_index). A box that
  // contains the camera is not drawn; outside the room the image is black (outside the
  // street, walls are seen through from behind).
  cv::Mat Render(const Rigid3d& T_world_camera, int frame_index = 0) const;
  // The same scene through other image options (size, camera, noise, supersampling); the rays
  // of the last such options are cached. options.seed seeds only the noise here, and
  // options.scene is not used.
  cv::Mat Render(const Rigid3d& T_world_camera, const RenderOptions& options,
                 int frame_index) const;

  // Depth (z in the camera frame, m) of each pixel centre of options()' image, CV_64FC1, 0 where
  // nothing is hit. Exactly the geometry that Render samples at pixel centres.
  cv::Mat RenderDepth(const Rigid3d& T_world_camera) const;
  // Depth at any (sub-)pixel of options()' camera; false if Unproject fails or nothing is hit.
  bool Depth(const Rigid3d& T_world_camera, const Eigen::Vector2d& pixel, double* depth) const;

  // The nearest face hit by the ray origin + t direction, t > 0: t and the face index into
  // faces(). False if nothing is hit.
  bool CastRay(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction, double* t,
               int* face) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Camera trajectories (T_world_camera, timestamps i / ScenarioFrameRate(scenario) s), smooth,
// with a small deterministic jitter (~1 mm, ~0.1 deg at 1-3 Hz). Each keeps the camera at least
// 0.3 m from every surface and box and at least ~1 m from whatever it looks at. The room's
// (30 Hz) each start with a sideways translation (parallax for a monocular initialiser within
// the first 20 frames).
//
//  - kExplore: counter-clockwise around the box cluster on a rounded rectangle ~1.35 m from the
//    walls at ~1.5 cm per frame, looking inwards at the boxes with the walls behind them and
//    sweeping +-50 deg about the sideways direction (so the motion always has parallax).
//    Default 300 frames (~4.5 m).
//  - kLoops: clockwise laps of an ellipse (semi-axes 2.0 and 1.55 m) around the box cluster,
//    looking inwards, 540 frames a lap (~2 cm per frame). Default 1620 frames: 3 laps.
//  - kTurn90: a straight leg along y = 4.6 looking sideways at the box cluster, a sharp right
//    turn of 90 deg in 30 frames (1 s, radius 0.3 m; min(30, num_frames / 3) frames for short
//    trajectories), then a straight leg along x = 6.6, looking at the cluster again. The turn is
//    in the middle of the trajectory; legs at ~1.6 cm per frame (slower if num_frames would not
//    fit the room). Default 300 frames.
//  - kLong: clockwise laps of a slowly breathing rounded rectangle ~1.3-1.7 m from the walls at
//    ~1.5 cm per frame, looking outwards at the walls and the boxes along them, sweeping +-65
//    deg (from ahead along the wall to behind), with height and pitch varying. Default 3000
//    frames (~45 m, ~3 laps).
//  - kDrive (the street, 10 Hz): a forward-looking car camera 1.5 m above the road, level,
//    looking along the direction of travel, 1.5 m right of the street's axis at 1 m per frame
//    (10 m/s): 80 m along +x from the origin, a left turn of 90 deg in 30 m (3 s; the heading
//    follows (pi/2) (u - sin(2 pi u) / (2 pi)), u in [0, 1]: no jump in the yaw rate), 80 m
//    along +y, a second left turn, then along -x to 25 m before the end wall. Default 300
//    frames (299 m); fewer frames drive the start of the route, more drive all of it slower.
//  - kKidnap (the room): the camera is carried off and comes back. A quarter of the frames are
//    the exploration's first ones; then it jumps (one frame to the next) to a place it has not
//    seen, 1.2 m from the wall y = 0 behind its start and looking at it, walks a quarter of the
//    frames sideways along it (x from 2.2 to 4.0 m, sweeping +-20 deg), makes a half turn on a
//    small loop (a quarter, looking outwards from the loop, so the camera moves across its
//    view) that ends at the exploration's first pose, and repeats the exploration's first frames
//    (the rest). Default 480 frames (4 x 4 s; the jump after frame 119).
enum class RenderScenario { kExplore, kLoops, kTurn90, kLong, kDrive, kKidnap };

// "explore", "loops", "turn90", "long", "drive" or "kidnap".
const char* RenderScenarioName(RenderScenario scenario);
// Parses a name of RenderScenarioName; false (and *out untouched) on anything else.
bool ParseRenderScenario(const std::string& name, RenderScenario* out);
// The scenario's default length (see above).
int DefaultFrameCount(RenderScenario scenario);
// Frames per second of the scenario's timestamps: 10 for kDrive, 30 for the others.
double ScenarioFrameRate(RenderScenario scenario);
// The scene the scenario's trajectory runs through: kStreet for kDrive, kRoom for the others.
RenderScene ScenarioScene(RenderScenario scenario);

// num_frames <= 0 means DefaultFrameCount(scenario).
Trajectory MakeTrajectory(RenderScenario scenario, int num_frames = 0);

struct WriteSequenceStats {
  int frames = 0;
  double render_seconds = 0.0;  // Total time in Render.
  double write_seconds = 0.0;   // Total time encoding and writing the files.
};

// Renders the trajectory through `options` (see the second Render) and writes a TUM-style
// sequence into dir (created if needed):
//   rgb/%06d.png       one 8-bit gray PNG per pose, frame i seeded with noise stream i;
//   rgb.txt            "# timestamp filename" then "timestamp rgb/000000.png" lines;
//   groundtruth.txt    "# timestamp tx ty tz qx qy qz qw" then one line per pose (camera in
//                      world, qw >= 0);
//   calibration.yaml   "%YAML:1.0" then key: value lines width, height, fx, fy, cx, cy, k1,
//                      k2, p1, p2 (readable by cv::FileStorage).
// Timestamps are written with %.6f. Each file is written to a temporary name and renamed into
// place (rba/atomic_file.h). False with a message naming the path on the first failure.
bool WriteSequence(const SyntheticRoom& room, const Trajectory& trajectory,
                   const RenderOptions& options, const std::string& dir, std::string* error,
                   WriteSequenceStats* stats = nullptr);

// Takes each file of a sequence, by its name in the sequence's folder ("rgb/000000.png",
// "rgb.txt", ...); false with a message in *error stops the writing.
using SequenceFileSink =
    std::function<bool(const std::string& name, const std::string& contents, std::string* error)>;
// The same files, handed to `sink` in the order above (the images, then the three lists), for
// a caller that writes them as a set (rba_render, through tools/output_set.h).
bool WriteSequence(const SyntheticRoom& room, const Trajectory& trajectory,
                   const RenderOptions& options, const SequenceFileSink& sink, std::string* error,
                   WriteSequenceStats* stats = nullptr);

}  // namespace rba

#endif  // FRONTEND_SYNTHETIC_RENDERER_H_
