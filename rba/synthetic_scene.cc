#include "rba/synthetic_scene.h"

#include <glog/logging.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <sstream>
#include <unordered_map>
#include <utility>

namespace rba {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Scene constants (metres, radians); see the header for the layout.
constexpr double kCameraHeight = 1.5;
constexpr double kWallHeight = 6.0;
constexpr double kBackMargin = 3.0;  // Surfaces start this far behind the first keyframe.
constexpr double kExploreHalfWidth = 4.0;
constexpr double kExploreHeadingAmplitude = 0.2;  // Path heading: A sin(2 pi s / P).
constexpr double kExploreHeadingPeriod = 50.0;
constexpr double kExploreYawAmplitude = 0.25;  // Camera yaw relative to the path.
constexpr double kExploreYawPeriod = 23.0;
constexpr double kExplorePathStep = 0.05;  // Arc-length step of the tabulated path.
constexpr double kLoopWallDistance = 10.0;
constexpr double kLoopMinKeyframesPerLap = 16.0;
constexpr double kLoopMaxKeyframesPerLap = 100.0;
constexpr double kTurnHalfWidth = 5.0;
constexpr double kTurnHeight = 4.0;  // Walls and ceiling of the turn90 corridor.
constexpr int kTurnSteps = 6;        // Keyframe steps that make the 90-degree turn.

constexpr double kMaxPositionJitter = 0.05;
constexpr double kPositionJitterPerSpacing = 0.1;
constexpr double kRotationJitter = 0.01;

constexpr double kMinDepth = 0.1;
constexpr double kMinIncidenceCos = 0.17364817766693033;  // cos(80 degrees).
constexpr int kMinLandmarksPerKeyframe = 30;
constexpr double kMaxLandmarks = 5e7;

// Seed-sequence tags of the independent random streams.
constexpr uint64_t kGeometryStream = 0x67656f6d;     // "geom"
constexpr uint64_t kMeasurementStream = 0x6d656173;  // "meas"
constexpr uint64_t kPerturbStream = 0x70657274;      // "pert"

class Random {
 public:
  Random(uint64_t seed, uint64_t stream) {
    std::seed_seq seq{static_cast<uint32_t>(seed), static_cast<uint32_t>(seed >> 32),
                      static_cast<uint32_t>(stream)};
    engine_.seed(seq);
  }
  double Normal() { return normal_(engine_); }
  double Uniform(double lo, double hi) { return lo + (hi - lo) * uniform_(engine_); }
  Eigen::Vector3d Normal3() {
    // Sequenced explicitly: the order of function arguments is unspecified.
    const double x = Normal();
    const double y = Normal();
    const double z = Normal();
    return {x, y, z};
  }

 private:
  std::mt19937_64 engine_;
  std::normal_distribution<double> normal_{0.0, 1.0};
  std::uniform_real_distribution<double> uniform_{0.0, 1.0};
};

// A point on a surface, in the scene frame, with the surface's unit normal on its visible side.
struct Surfel {
  Eigen::Vector3d position;
  Eigen::Vector3d normal;
};

// A vertical wall from the ground to the top of the scene above the segment a-b, which hides
// what lies behind it. Rays between points of the scene stay within its height, so a 2-D segment
// test decides occlusion.
struct Occluder {
  Eigen::Vector2d a;
  Eigen::Vector2d b;
};

struct SceneGeometry {
  std::vector<Rigid3d> T_scene_camera;
  std::vector<Surfel> surfels;
  std::vector<Occluder> occluders;
};

// Camera orientation looking horizontally along `yaw` (rad, from the scene x axis), upright.
Eigen::Matrix3d LookAlong(double yaw) {
  const Eigen::Vector3d z(std::cos(yaw), std::sin(yaw), 0.0);
  const Eigen::Vector3d y(0.0, 0.0, -1.0);
  Eigen::Matrix3d R;
  R.col(0) = y.cross(z);
  R.col(1) = y;
  R.col(2) = z;
  return R;
}

void AddCamera(const Eigen::Vector2d& xy, double yaw, double position_jitter, Random* random,
               SceneGeometry* geometry) {
  Rigid3d T;
  const Eigen::Vector3d dp = position_jitter * random->Normal3();
  const Eigen::Vector3d dphi = kRotationJitter * random->Normal3();
  T.t = Eigen::Vector3d(xy.x(), xy.y(), kCameraHeight) + dp;
  T.R = ExpSO3(dphi) * LookAlong(yaw);
  geometry->T_scene_camera.push_back(T);
}

// Number of points for an area; fractional parts round at random so the mean is exact.
size_t PointCount(double density, double area, Random* random) {
  const double n = density * std::max(area, 0.0);
  const double whole = std::floor(n);
  return static_cast<size_t>(whole) + (random->Uniform(0.0, 1.0) < n - whole ? 1 : 0);
}

// Uniform points on the horizontal rectangle [x0, x1] x [y0, y1] at height z, facing up
// (ground, facing = 1) or down (ceiling, facing = -1).
void AddHorizontalRectangle(double x0, double x1, double y0, double y1, double z, double facing,
                            double density, Random* random, SceneGeometry* geometry) {
  if (x1 <= x0 || y1 <= y0) return;
  const size_t n = PointCount(density, (x1 - x0) * (y1 - y0), random);
  for (size_t i = 0; i < n; ++i) {
    const double x = random->Uniform(x0, x1);
    const double y = random->Uniform(y0, y1);
    geometry->surfels.push_back({{x, y, z}, {0.0, 0.0, facing}});
  }
}

// Uniform points on the wall of the given height above the segment a-b, facing `normal`
// (horizontal).
void AddWall(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& normal,
             double height, double density, Random* random, SceneGeometry* geometry) {
  const double length = (b - a).norm();
  if (length <= 0.0) return;
  const size_t n = PointCount(density, length * height, random);
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector2d xy = a + random->Uniform(0.0, 1.0) * (b - a);
    const double z = random->Uniform(0.0, height);
    geometry->surfels.push_back({{xy.x(), xy.y(), z}, {normal.x(), normal.y(), 0.0}});
  }
}

// The explore street: a centreline with heading A sin(2 pi s / P), tabulated by arc length s
// from s_begin (<= 0) to s_end, with s = 0 (the first keyframe) at the origin.
class ExplorePath {
 public:
  ExplorePath(double s_begin, double s_end) {
    const int before = static_cast<int>(std::ceil(-s_begin / kExplorePathStep));
    const int after = static_cast<int>(std::ceil(s_end / kExplorePathStep));
    s_first_ = -before * kExplorePathStep;
    points_.assign(before + after + 1, Eigen::Vector2d::Zero());
    // Midpoint integration from the origin in both directions.
    for (int i = before; i < before + after; ++i) {
      points_[i + 1] = points_[i] + Step(s_first_ + (i + 0.5) * kExplorePathStep);
    }
    for (int i = before; i > 0; --i) {
      points_[i - 1] = points_[i] - Step(s_first_ + (i - 0.5) * kExplorePathStep);
    }
  }

  static double Heading(double s) {
    return kExploreHeadingAmplitude * std::sin(2.0 * kPi * s / kExploreHeadingPeriod);
  }
  // Unit normal to the left of the direction of travel.
  static Eigen::Vector2d Normal(double s) {
    const double heading = Heading(s);
    return {-std::sin(heading), std::cos(heading)};
  }
  Eigen::Vector2d Position(double s) const {
    const double u = (s - s_first_) / kExplorePathStep;
    const int i =
        std::clamp(static_cast<int>(std::floor(u)), 0, static_cast<int>(points_.size()) - 2);
    const double f = u - i;
    return (1.0 - f) * points_[i] + f * points_[i + 1];
  }

 private:
  static Eigen::Vector2d Step(double s) {
    const double heading = Heading(s);
    return kExplorePathStep * Eigen::Vector2d(std::cos(heading), std::sin(heading));
  }

  double s_first_;
  std::vector<Eigen::Vector2d> points_;
};

SceneGeometry ExploreGeometry(const SyntheticSceneOptions& options, double position_jitter,
                              Random* random) {
  SceneGeometry geometry;
  const double length = (options.num_keyframes - 1) * options.keyframe_spacing;
  const double s_begin = -kBackMargin;
  const double s_end = length + options.max_range + 1.0;
  const ExplorePath path(s_begin, s_end);
  for (int k = 0; k < options.num_keyframes; ++k) {
    const double s = k * options.keyframe_spacing;
    const double yaw = ExplorePath::Heading(s) +
                       kExploreYawAmplitude * std::sin(2.0 * kPi * s / kExploreYawPeriod);
    AddCamera(path.Position(s), yaw, position_jitter, random, &geometry);
  }
  // Walls on both sides and the ground between them, sampled by arc length along the
  // centreline (the curvature changes the areas by under 2 percent).
  const double span = s_end - s_begin;
  for (const double side : {-1.0, 1.0}) {
    const size_t n = PointCount(options.landmark_density, span * kWallHeight, random);
    for (size_t i = 0; i < n; ++i) {
      const double s = random->Uniform(s_begin, s_end);
      const double z = random->Uniform(0.0, kWallHeight);
      const Eigen::Vector2d normal = ExplorePath::Normal(s);
      const Eigen::Vector2d xy = path.Position(s) + side * kExploreHalfWidth * normal;
      geometry.surfels.push_back(
          {{xy.x(), xy.y(), z}, {-side * normal.x(), -side * normal.y(), 0}});
    }
  }
  const size_t n = PointCount(options.landmark_density, span * 2.0 * kExploreHalfWidth, random);
  for (size_t i = 0; i < n; ++i) {
    const double s = random->Uniform(s_begin, s_end);
    const double u = random->Uniform(-kExploreHalfWidth, kExploreHalfWidth);
    const Eigen::Vector2d xy = path.Position(s) + u * ExplorePath::Normal(s);
    geometry.surfels.push_back({{xy.x(), xy.y(), 0.0}, Eigen::Vector3d::UnitZ()});
  }
  return geometry;
}

// Keyframes per lap of the loop trajectory.
double LoopKeyframesPerLap(int num_keyframes) {
  return std::clamp((num_keyframes - 1) / 2.0, kLoopMinKeyframesPerLap, kLoopMaxKeyframesPerLap);
}

SceneGeometry LoopGeometry(const SyntheticSceneOptions& options, double position_jitter,
                           Random* random) {
  SceneGeometry geometry;
  const double circumference =
      LoopKeyframesPerLap(options.num_keyframes) * options.keyframe_spacing;
  const double radius = circumference / (2.0 * kPi);
  const double wall_radius = radius + kLoopWallDistance;
  // Counter-clockwise from (radius, 0), facing outward.
  for (int k = 0; k < options.num_keyframes; ++k) {
    const double angle = k * options.keyframe_spacing / radius;
    const Eigen::Vector2d xy = radius * Eigen::Vector2d(std::cos(angle), std::sin(angle));
    AddCamera(xy, angle, position_jitter, random, &geometry);
  }
  const size_t n_wall =
      PointCount(options.landmark_density, 2.0 * kPi * wall_radius * kWallHeight, random);
  for (size_t i = 0; i < n_wall; ++i) {
    const double angle = random->Uniform(0.0, 2.0 * kPi);
    const double z = random->Uniform(0.0, kWallHeight);
    const Eigen::Vector3d radial(std::cos(angle), std::sin(angle), 0.0);
    geometry.surfels.push_back({wall_radius * radial + Eigen::Vector3d(0, 0, z), -radial});
  }
  // The ground between the circle (cameras face outward) and the wall.
  const double inner = std::max(0.0, radius - 1.0);
  const size_t n_ground = PointCount(options.landmark_density,
                                     kPi * (wall_radius * wall_radius - inner * inner), random);
  for (size_t i = 0; i < n_ground; ++i) {
    const double r = std::sqrt(random->Uniform(inner * inner, wall_radius * wall_radius));
    const double angle = random->Uniform(0.0, 2.0 * kPi);
    geometry.surfels.push_back(
        {{r * std::cos(angle), r * std::sin(angle), 0.0}, Eigen::Vector3d::UnitZ()});
  }
  return geometry;
}

SceneGeometry Turn90Geometry(const SyntheticSceneOptions& options, double position_jitter,
                             Random* random) {
  SceneGeometry geometry;
  const double spacing = options.keyframe_spacing;
  const int turn_steps = std::min(kTurnSteps, options.num_keyframes - 1);
  const double arc = turn_steps * spacing;
  const double turn_radius = arc / (kPi / 2.0);
  const double length = (options.num_keyframes - 1) * spacing;
  const double leg1 = std::max(0.0, (length - arc) / 2.0);
  const double leg2 = std::max(0.0, length - arc - leg1);
  // First leg along +x from the origin, the turn around (leg1, turn_radius), the second leg
  // along +y on x = corner_x.
  for (int k = 0; k < options.num_keyframes; ++k) {
    const double s = k * spacing;
    Eigen::Vector2d xy;
    double yaw;
    if (s <= leg1) {
      xy = {s, 0.0};
      yaw = 0.0;
    } else if (s <= leg1 + arc) {
      yaw = (s - leg1) / turn_radius;
      xy = {leg1 + turn_radius * std::sin(yaw), turn_radius * (1.0 - std::cos(yaw))};
    } else {
      xy = {leg1 + turn_radius, turn_radius + (s - leg1 - arc)};
      yaw = kPi / 2.0;
    }
    AddCamera(xy, yaw, position_jitter, random, &geometry);
  }
  const double w = kTurnHalfWidth;
  const double corner_x = leg1 + turn_radius;
  const double x_begin = std::min(-kBackMargin, corner_x - w);
  const double y_end = turn_radius + leg2 + options.max_range + 1.0;
  const double density = options.landmark_density;
  const Eigen::Vector2d inner_corner(corner_x - w, w);
  // Outer walls: the right wall of the first leg, then the far wall that becomes the right
  // wall of the second leg.
  const double h = kTurnHeight;
  AddWall({x_begin, -w}, {corner_x + w, -w}, {0, 1}, h, density, random, &geometry);
  AddWall({corner_x + w, -w}, {corner_x + w, y_end}, {-1, 0}, h, density, random, &geometry);
  // Inner walls, which meet at the inner corner and occlude.
  AddWall({x_begin, w}, inner_corner, {0, -1}, h, density, random, &geometry);
  AddWall(inner_corner, {corner_x - w, y_end}, {1, 0}, h, density, random, &geometry);
  geometry.occluders.push_back({{x_begin, w}, inner_corner});
  geometry.occluders.push_back({inner_corner, {corner_x - w, y_end}});
  // Floor and ceiling of both legs.
  for (const auto& [z, facing] : {std::pair(0.0, 1.0), std::pair(h, -1.0)}) {
    AddHorizontalRectangle(x_begin, corner_x + w, -w, w, z, facing, density, random, &geometry);
    AddHorizontalRectangle(corner_x - w, corner_x + w, w, y_end, z, facing, density, random,
                           &geometry);
  }
  return geometry;
}

// Whether the segment from c to p crosses an occluder before reaching p.
bool Occluded(const Eigen::Vector2d& c, const Eigen::Vector2d& p,
              const std::vector<Occluder>& occluders) {
  const Eigen::Vector2d d = p - c;
  for (const Occluder& o : occluders) {
    const Eigen::Vector2d e = o.b - o.a;
    const double denominator = d.x() * e.y() - d.y() * e.x();
    if (std::abs(denominator) < 1e-12) continue;  // Parallel.
    const Eigen::Vector2d ac = o.a - c;
    const double t = (ac.x() * e.y() - ac.y() * e.x()) / denominator;  // Along c-p.
    const double u = (ac.x() * d.y() - ac.y() * d.x()) / denominator;  // Along a-b.
    // t < 1 - eps: a point on the occluder itself is not hidden by it.
    if (t > 0.0 && t < 1.0 - 1e-9 && u >= 0.0 && u <= 1.0) return true;
  }
  return false;
}

// The largest r^2 = x^2 + y^2 (normalised coordinates) up to which the radial distortion
// r (1 + k1 r^2 + k2 r^4) increases: beyond it the projection folds back and far-off points
// would land inside the image.
double MonotonicRadiusSquared(double k1, double k2) {
  // d/dr [r (1 + k1 u + k2 u^2)] = 1 + 3 k1 u + 5 k2 u^2 with u = r^2; its first positive root.
  const double a = 5.0 * k2;
  const double b = 3.0 * k1;
  double root = std::numeric_limits<double>::infinity();
  if (std::abs(a) < 1e-300) {
    if (b < 0.0) root = -1.0 / b;
  } else {
    const double discriminant = b * b - 4.0 * a;
    if (discriminant >= 0.0) {
      const double q = std::sqrt(discriminant);
      for (const double u : {(-b - q) / (2.0 * a), (-b + q) / (2.0 * a)}) {
        if (u > 0.0) root = std::min(root, u);
      }
    }
  }
  return root;
}

// Grid cells on the ground plane holding surfel indices.
class Grid {
 public:
  Grid(const std::vector<Surfel>& surfels, double cell) : cell_(cell) {
    for (size_t i = 0; i < surfels.size(); ++i) {
      cells_[Key(Index(surfels[i].position.x()), Index(surfels[i].position.y()))].push_back(
          static_cast<uint32_t>(i));
    }
  }
  // Calls f(index) for every surfel whose cell meets the square of half-side r around c.
  template <typename F>
  void ForEachNear(const Eigen::Vector2d& c, double r, F f) const {
    const int64_t x0 = Index(c.x() - r), x1 = Index(c.x() + r);
    const int64_t y0 = Index(c.y() - r), y1 = Index(c.y() + r);
    for (int64_t x = x0; x <= x1; ++x) {
      for (int64_t y = y0; y <= y1; ++y) {
        const auto it = cells_.find(Key(x, y));
        if (it == cells_.end()) continue;
        for (const uint32_t i : it->second) f(i);
      }
    }
  }

 private:
  int64_t Index(double v) const { return static_cast<int64_t>(std::floor(v / cell_)); }
  static uint64_t Key(int64_t x, int64_t y) {
    return (static_cast<uint64_t>(static_cast<uint32_t>(x)) << 32) |
           static_cast<uint64_t>(static_cast<uint32_t>(y));
  }
  double cell_;
  std::unordered_map<uint64_t, std::vector<uint32_t>> cells_;
};

struct Observation {
  uint32_t surfel;
  Eigen::Vector2d pixel;  // Exact projection.
};

template <typename T>
std::string Str(const T& value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

bool Fail(const std::string& message, std::string* error) {
  if (error != nullptr) *error = message;
  return false;
}

}  // namespace

const char* SyntheticTrajectoryName(SyntheticTrajectory trajectory) {
  switch (trajectory) {
    case SyntheticTrajectory::kExplore:
      return "explore";
    case SyntheticTrajectory::kLoop:
      return "loop";
    case SyntheticTrajectory::kTurn90:
      return "turn90";
  }
  return "unknown";
}

bool ParseSyntheticTrajectory(const std::string& name, SyntheticTrajectory* out) {
  for (const SyntheticTrajectory t :
       {SyntheticTrajectory::kExplore, SyntheticTrajectory::kLoop, SyntheticTrajectory::kTurn90}) {
    if (name == SyntheticTrajectoryName(t)) {
      *out = t;
      return true;
    }
  }
  return false;
}

bool SyntheticSceneOptions::Check(std::string* error) const {
  auto fail = [error](const std::string& message) { return Fail(message, error); };
  if (trajectory != SyntheticTrajectory::kExplore && trajectory != SyntheticTrajectory::kLoop &&
      trajectory != SyntheticTrajectory::kTurn90) {
    return fail("trajectory: unknown value " + Str(static_cast<int>(trajectory)));
  }
  if (num_keyframes < 2 || num_keyframes > 10000000) {
    return fail("num_keyframes must be in [2, 10000000], got " + Str(num_keyframes));
  }
  if (!(keyframe_spacing > 0.0) || !std::isfinite(keyframe_spacing)) {
    return fail("keyframe_spacing must be > 0 and finite, got " + Str(keyframe_spacing));
  }
  if (!(landmark_density > 0.0) || !std::isfinite(landmark_density)) {
    return fail("landmark_density must be > 0 and finite, got " + Str(landmark_density));
  }
  if (image_width <= 0) return fail("image_width must be > 0, got " + Str(image_width));
  if (image_height <= 0) return fail("image_height must be > 0, got " + Str(image_height));
  if (camera.model != CameraModel::kPinholeRadTan) {
    return fail(std::string("camera.model must be PinholeRadTan, got ") +
                CameraModelName(camera.model));
  }
  if (camera.params.size() != PinholeRadTanModel::kNumParams) {
    return fail("camera.params must have " + Str(PinholeRadTanModel::kNumParams) + " values, got " +
                Str(camera.params.size()));
  }
  for (size_t i = 0; i < camera.params.size(); ++i) {
    if (!std::isfinite(camera.params[i])) {
      return fail("camera.params[" + Str(i) + "] must be finite, got " + Str(camera.params[i]));
    }
  }
  if (camera.params[8] != 0.0) {  // The visibility bound below knows k1 and k2 only.
    return fail("camera k3 (params[8]) must be 0 for a synthetic scene, got " +
                Str(camera.params[8]));
  }
  if (!(camera.params[0] > 0.0) || !(camera.params[1] > 0.0)) {
    return fail("camera focal lengths (params[0], params[1]) must be > 0, got " +
                Str(camera.params[0]) + ", " + Str(camera.params[1]));
  }
  if (!(pixel_noise >= 0.0) || !std::isfinite(pixel_noise)) {
    return fail("pixel_noise must be >= 0 and finite, got " + Str(pixel_noise));
  }
  if (!(outlier_fraction >= 0.0 && outlier_fraction < 1.0)) {
    return fail("outlier_fraction must be in [0, 1), got " + Str(outlier_fraction));
  }
  if (min_observations < 1) {
    return fail("min_observations must be >= 1, got " + Str(min_observations));
  }
  if (!(max_range > kMinDepth) || !std::isfinite(max_range)) {
    return fail("max_range must be > " + Str(kMinDepth) + " and finite, got " + Str(max_range));
  }
  std::string tree_error;
  if (!tree.Check(&tree_error)) return fail("tree." + tree_error);
  return true;
}

bool GenerateSyntheticScene(const SyntheticSceneOptions& options, SyntheticScene* scene,
                            std::string* error) {
  CHECK(scene != nullptr);
  *scene = SyntheticScene();
  if (!options.Check(error)) return false;
  const int num_keyframes = options.num_keyframes;

  // Rough landmark count, to refuse absurd option combinations before allocating.
  {
    const double length = (num_keyframes - 1) * options.keyframe_spacing;
    double area = 0.0;
    switch (options.trajectory) {
      case SyntheticTrajectory::kExplore:
        area = (length + options.max_range + kBackMargin) *
               (2.0 * kWallHeight + 2.0 * kExploreHalfWidth);
        break;
      case SyntheticTrajectory::kLoop: {
        const double wall_radius =
            LoopKeyframesPerLap(num_keyframes) * options.keyframe_spacing / (2.0 * kPi) +
            kLoopWallDistance;
        area = 2.0 * kPi * wall_radius * kWallHeight + kPi * wall_radius * wall_radius;
        break;
      }
      case SyntheticTrajectory::kTurn90:
        area = (length + options.max_range + kBackMargin + 4.0 * kTurnHalfWidth) *
               (2.0 * kTurnHeight + 4.0 * kTurnHalfWidth);
        break;
    }
    if (options.landmark_density * area > kMaxLandmarks) {
      return Fail("landmark_density " + Str(options.landmark_density) + " over ~" + Str(area) +
                      " m^2 of surface would exceed " + Str(kMaxLandmarks) + " landmarks",
                  error);
    }
  }

  // Geometry in the scene frame.
  Random geometry_random(options.seed, kGeometryStream);
  const double position_jitter =
      std::min(kPositionJitterPerSpacing * options.keyframe_spacing, kMaxPositionJitter);
  SceneGeometry geometry;
  switch (options.trajectory) {
    case SyntheticTrajectory::kExplore:
      geometry = ExploreGeometry(options, position_jitter, &geometry_random);
      break;
    case SyntheticTrajectory::kLoop:
      geometry = LoopGeometry(options, position_jitter, &geometry_random);
      break;
    case SyntheticTrajectory::kTurn90:
      geometry = Turn90Geometry(options, position_jitter, &geometry_random);
      break;
  }
  CHECK_EQ(geometry.T_scene_camera.size(), static_cast<size_t>(num_keyframes));

  // Re-express in the world frame (keyframe 0's).
  const Rigid3d T_world_scene = geometry.T_scene_camera[0].Inverse();
  std::vector<Rigid3d> T_world_keyframe(num_keyframes);
  std::vector<Rigid3d> T_keyframe_world(num_keyframes);
  for (int k = 0; k < num_keyframes; ++k) {
    T_world_keyframe[k] = k == 0 ? Rigid3d::Identity() : T_world_scene * geometry.T_scene_camera[k];
    T_keyframe_world[k] = T_world_keyframe[k].Inverse();
  }
  const size_t num_surfels = geometry.surfels.size();
  std::vector<Eigen::Vector3d> points_world(num_surfels);
  for (size_t i = 0; i < num_surfels; ++i) {
    points_world[i] = T_world_scene * geometry.surfels[i].position;
  }

  // Visibility, with candidates from the grid around each camera centre.
  const Camera& camera = options.camera;
  const double max_r2 = MonotonicRadiusSquared(camera.params[4], camera.params[5]);
  const double max_range2 = options.max_range * options.max_range;
  const Grid grid(geometry.surfels, std::max(0.5, options.max_range / 2.0));
  std::vector<std::vector<Observation>> observations(num_keyframes);
  std::vector<int> num_observers(num_surfels, 0);
  for (int k = 0; k < num_keyframes; ++k) {
    const Eigen::Vector3d c = geometry.T_scene_camera[k].t;
    const Rigid3d& T_kw = T_keyframe_world[k];
    std::vector<Observation>& seen = observations[k];
    grid.ForEachNear(c.head<2>(), options.max_range, [&](uint32_t i) {
      const Surfel& surfel = geometry.surfels[i];
      const Eigen::Vector3d to_camera = c - surfel.position;
      const double range2 = to_camera.squaredNorm();
      if (range2 > max_range2) return;
      // Front side, not grazing.
      if (surfel.normal.dot(to_camera) < kMinIncidenceCos * std::sqrt(range2)) return;
      const Eigen::Vector3d p = T_kw * points_world[i];
      if (p.z() <= kMinDepth) return;
      if ((p.x() * p.x() + p.y() * p.y()) >= max_r2 * p.z() * p.z()) return;
      Eigen::Vector2d pixel;
      if (!camera.Project(p, &pixel)) return;
      if (!(pixel.x() >= 0.0 && pixel.x() < options.image_width && pixel.y() >= 0.0 &&
            pixel.y() < options.image_height)) {
        return;
      }
      if (!geometry.occluders.empty() &&
          Occluded(c.head<2>(), surfel.position.head<2>(), geometry.occluders)) {
        return;
      }
      seen.push_back({i, pixel});
    });
    std::sort(seen.begin(), seen.end(),
              [](const Observation& a, const Observation& b) { return a.surfel < b.surfel; });
    for (const Observation& o : seen) ++num_observers[o.surfel];
  }

  // Keep the landmarks seen often enough, numbered densely in surfel order.
  std::vector<LandmarkId> landmark_of(num_surfels, kInvalidLandmark);
  std::vector<Eigen::Vector3d> landmarks_world;
  for (size_t i = 0; i < num_surfels; ++i) {
    if (num_observers[i] >= options.min_observations) {
      landmark_of[i] = static_cast<LandmarkId>(landmarks_world.size());
      landmarks_world.push_back(points_world[i]);
    }
  }
  for (int k = 0; k < num_keyframes; ++k) {
    int count = 0;
    for (const Observation& o : observations[k]) count += landmark_of[o.surfel] != kInvalidLandmark;
    if (count < kMinLandmarksPerKeyframe) {
      return Fail("keyframe " + Str(k) + " sees " + Str(count) + " landmarks (with >= " +
                      Str(options.min_observations) + " observations), fewer than " +
                      Str(kMinLandmarksPerKeyframe) + "; raise landmark_density (" +
                      Str(options.landmark_density) + ") or max_range (" + Str(options.max_range) +
                      "), or lower keyframe_spacing (" + Str(options.keyframe_spacing) + ")",
                  error);
    }
  }

  // The global-frame map, then its relative-frame twin.
  Map global;
  global.AddCamera(camera);
  for (int k = 0; k < num_keyframes; ++k) {
    const KeyframeId id =
        global.AddKeyframe(k == 0 ? kInvalidKeyframe : KeyframeId(0),
                           k == 0 ? Vector6d::Zero().eval() : LogSE3(T_world_keyframe[k]));
    global.mutable_timestamp(id) = k;
  }
  for (const Eigen::Vector3d& p : landmarks_world) global.AddLandmark(0, p);
  Random measurement_random(options.seed, kMeasurementStream);
  const double sigma = options.pixel_noise > 0.0 ? options.pixel_noise : 1.0;
  std::vector<bool> outlier;
  for (int k = 0; k < num_keyframes; ++k) {
    for (const Observation& o : observations[k]) {
      const LandmarkId id = landmark_of[o.surfel];
      if (id == kInvalidLandmark) continue;
      // Every measurement draws the same numbers whatever the options, so that the noise and
      // the outlier choice do not depend on each other.
      const double nx = measurement_random.Normal();
      const double ny = measurement_random.Normal();
      const bool is_outlier = measurement_random.Uniform(0.0, 1.0) < options.outlier_fraction;
      const double ux = measurement_random.Uniform(0.0, options.image_width);
      const double uy = measurement_random.Uniform(0.0, options.image_height);
      const Eigen::Vector2d pixel =
          is_outlier ? Eigen::Vector2d(ux, uy)
                     : Eigen::Vector2d(o.pixel + options.pixel_noise * Eigen::Vector2d(nx, ny));
      global.AddMeasurement(id, static_cast<KeyframeId>(k), pixel, sigma);
      outlier.push_back(is_outlier);
    }
  }

  scene->map = ToRelativeFrame(global, options.tree);
  scene->outlier = std::move(outlier);
  scene->T_world_keyframe = std::move(T_world_keyframe);
  scene->landmarks_world = std::move(landmarks_world);
  return true;
}

void PerturbMap(double rotation_sigma, double translation_sigma, double point_sigma, uint64_t seed,
                Map* map) {
  CHECK(map != nullptr);
  CHECK_GE(rotation_sigma, 0.0);
  CHECK_GE(translation_sigma, 0.0);
  CHECK_GE(point_sigma, 0.0);
  if (map->num_keyframes() == 0) return;
  Random random(seed, kPerturbStream);
  const KeyframeId root = map->root();
  const std::vector<KeyframeId>& root_children = map->keyframe(root).children;
  const KeyframeId anchor = root_children.empty()
                                ? kInvalidKeyframe
                                : *std::min_element(root_children.begin(), root_children.end());
  const double anchor_norm = anchor == kInvalidKeyframe
                                 ? 0.0
                                 : map->keyframe(anchor).twist_parent_keyframe.head<3>().norm();
  for (KeyframeId k = 0; k < map->num_keyframes(); ++k) {
    if (k == root) continue;
    Vector6d& twist = map->mutable_twist(k);
    const Eigen::Vector3d d_rho = translation_sigma * random.Normal3();
    const Eigen::Vector3d d_phi = rotation_sigma * random.Normal3();
    const Eigen::Vector3d phi = twist.tail<3>();
    twist.head<3>() += d_rho;
    twist.tail<3>() = LogSO3(Eigen::Matrix3d(ExpSO3(d_phi) * ExpSO3(phi)));
  }
  if (anchor != kInvalidKeyframe) {
    Vector6d& twist = map->mutable_twist(anchor);
    const double norm = twist.head<3>().norm();
    if (norm > 0.0) twist.head<3>() *= anchor_norm / norm;
  }
  for (LandmarkId i = 0; i < map->num_landmarks(); ++i) {
    map->mutable_position(i) += point_sigma * random.Normal3();
  }
}

}  // namespace rba
