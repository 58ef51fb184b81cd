// Seeded synthetic scenes with ground truth, for testing and benchmarking the bundle adjusters.
//
// A scene is a camera trajectory through textured surfaces (walls and ground) on which the
// landmarks are random points. Every keyframe measures the landmarks it sees with Gaussian pixel
// noise, and a chosen share of the measurements is replaced by outliers. The result is a
// relative-frame Map (the tree of the parent rule, landmarks in their first observers) whose
// poses and positions are the ground truth, with the same truth in the world frame beside it.
//
// The scene is built in a frame with z up, ground at z = 0 and the camera 1.5 m above it
// (camera axes: x right, y down, z forward), then re-expressed relative to keyframe 0, whose
// frame is the world frame. Trajectories:
//
//  - kExplore: a gently curving street 8 m wide between 6 m walls; the camera advances along
//    it, looking ahead and swinging slowly up to ~15 degrees to either side, so it always sees
//    new structure. Walls are not tested for occlusion: along this street they cannot hide
//    each other within ~25 m, beyond the default max_range.
//  - kLoop: laps around a circle inside a cylindrical wall 6 m high, 10 m beyond the circle, the
//    camera facing outward onto the wall and the ground in front of it. A lap takes
//    clamp((num_keyframes - 1) / 2, 16, 100) keyframes, so there are at least 2 laps when
//    num_keyframes >= 40 (and ~1.8 laps at 30): old landmarks are observed again.
//  - kTurn90: an L-shaped corridor 10 m wide and 4 m high (walls, floor and ceiling): a straight
//    leg, a left turn of 90 degrees over 6 keyframes (fewer if num_keyframes < 7) on a tight
//    radius, then another straight leg as long as the first. The inner corner occludes what
//    lies behind it.
//
// Poses get small seeded jitter (position sigma min(0.1 * keyframe_spacing, 0.05) m per axis,
// rotation sigma 0.01 rad per axis) so that the problem is not degenerate. Landmarks are
// uniform on the surfaces with landmark_density points per square metre over the region the
// trajectory can see, so their number grows linearly with the length of the trajectory
// (kLoop's region is bounded: more laps add measurements, not landmarks).
//
// A landmark is visible from a keyframe when it is at least 0.1 m in front (z > 0.1), no
// farther than max_range from the camera centre, on the front side of its surface and seen at
// most 80 degrees away from the surface normal, not occluded (kTurn90), and projected by
// Camera::Project inside [0, image_width) x [0, image_height), within the radius where the
// radial distortion is still monotonic. Candidates come from a 2-D grid over the ground plane,
// so generation costs O(num_keyframes) (500 keyframes take a few tens of milliseconds).
//
// Randomness: independent std::mt19937_64 streams derived from options.seed for the geometry
// (poses, landmarks) and the measurements (noise, outliers), so that changing pixel_noise or
// outlier_fraction leaves the geometry unchanged, and the outlier choice does not depend on
// pixel_noise. The same options give bitwise the same scene (on the same standard library).
#ifndef RBA_SYNTHETIC_SCENE_H_
#define RBA_SYNTHETIC_SCENE_H_

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "rba/camera.h"
#include "rba/keyframe_tree.h"
#include "rba/map.h"
#include "rba/se3.h"

namespace rba {

enum class SyntheticTrajectory { kExplore, kLoop, kTurn90 };

// "explore", "loop" or "turn90".
const char* SyntheticTrajectoryName(SyntheticTrajectory trajectory);
// Parses "explore" | "loop" | "turn90"; false (and *out untouched) on anything else.
bool ParseSyntheticTrajectory(const std::string& name, SyntheticTrajectory* out);

struct SyntheticSceneOptions {
  SyntheticTrajectory trajectory = SyntheticTrajectory::kExplore;
  int num_keyframes = 30;
  double keyframe_spacing = 0.2;  // Metres between consecutive keyframes (along the path).
  // Landmarks per square metre of surface. With the defaults a keyframe sees ~150-300 landmarks
  // (kExplore), ~130-190 (kLoop), ~200-350 and down to ~70 in the corner (kTurn90).
  double landmark_density = 1.5;
  int image_width = 640;
  int image_height = 480;
  // Must be a PinholeRadTan camera (looking down +z). Default: mild barrel distortion.
  Camera camera = Camera::PinholeRadTan(500, 500, 320, 240, -0.1, 0.01, 0.0005, -0.0003);
  double pixel_noise = 0.5;       // Standard deviation of the pixel noise, pixels (0: exact).
  double outlier_fraction = 0.0;  // Probability that a measurement is replaced by a uniformly
                                  // random pixel inside the image; in [0, 1).
  int min_observations = 2;       // Landmarks measured by fewer keyframes are dropped (>= 1).
  double max_range = 20.0;        // Visibility: farthest distance from the camera centre, m.
  ParentRuleOptions tree;         // The parent rule that builds the relative-frame tree.
  uint64_t seed = 1;

  // Validates every field; on failure sets *error (if not null) to a message naming the field
  // and its value.
  bool Check(std::string* error) const;
};

struct SyntheticScene {
  // The scene in the relative frame: ToRelativeFrame(global map, options.tree), i.e. the tree
  // of CovisibilityTreeParents and every landmark in its first observer (FirstObservers). One
  // camera (options.camera). Poses and positions are the ground truth; measurements are noisy
  // (with outliers), added in keyframe order and, within a keyframe, in landmark order. Each
  // measurement's sigma is options.pixel_noise (1 when pixel_noise is 0), its `outlier` flag is
  // left false (it is the solvers' to set); the truth is in `outlier` below. Keyframe
  // timestamps are their indices (seconds).
  Map map;
  // Per measurement of map: whether it was replaced by an outlier.
  std::vector<bool> outlier;
  // Ground-truth poses in the world frame, which is keyframe 0's frame (T_world_keyframe[0] is
  // the identity). Equal to map.T_root_keyframe(k) up to rounding.
  std::vector<Rigid3d> T_world_keyframe;
  // Ground-truth landmark positions in the world frame, indexed like map.landmarks().
  std::vector<Eigen::Vector3d> landmarks_world;
};

// Generates the scene described by options into *scene (which must not be null). Returns false
// with *error (if not null) set when the options are invalid (see Check), when the scene would
// exceed 50 million landmarks, or when some keyframe would see fewer than 30 landmarks after the
// landmarks with fewer than min_observations measurements are dropped (the message names the
// keyframe and its count); *scene is then left empty.
bool GenerateSyntheticScene(const SyntheticSceneOptions& options, SyntheticScene* scene,
                            std::string* error);

// A perturbed starting point for a solver, in place: every non-root keyframe's twist gets its
// rotation left-multiplied by exp(d), d ~ N(0, rotation_sigma^2 I) (rad), and its translational
// part rho (first three components) offset by N(0, translation_sigma^2 I) (m); every landmark
// position is offset by N(0, point_sigma^2 I) (m, in its reference frame). The root is untouched,
// and afterwards rho of the scale-anchor keyframe (the child of the root with the lowest id) is
// rescaled to its original norm, so that the gauge (root fixed, |rho| of that keyframe fixed)
// matches the unperturbed map. Seeded and deterministic; the sigmas must be >= 0.
void PerturbMap(double rotation_sigma, double translation_sigma, double point_sigma, uint64_t seed,
                Map* map);

}  // namespace rba

#endif  // RBA_SYNTHETIC_SCENE_H_
