#include "frontend/synthetic_renderer.h"

#include <glog/logging.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <functional>
#include <limits>
#include <mutex>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <utility>

#include "rba/atomic_file.h"

namespace rba {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
constexpr double kFrameRate = 30.0;  // Of the room's scenarios (the drive: kDriveFrameRate).
constexpr int kNumMipLevels = 6;     // Texture sizes are padded to a multiple of 2^(levels - 1).
constexpr int kTileSize = 16;        // Culling tiles, pixels.
constexpr int kMaxAnisotropy = 3;    // Texture samples per pixel along an oblique footprint.
constexpr int kNumRoomFaces = 6;

// SplitMix64: a small generator whose output is defined by its arithmetic alone, so textures,
// noise and jitter are the same on every platform (std:: distributions are not).
class Rng {
 public:
  explicit Rng(uint64_t seed) : state_(seed) {}
  uint64_t Next() {
    uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  double Uniform() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  // In [lo, hi).
  int Int(int lo, int hi) { return lo + static_cast<int>(Uniform() * (hi - lo)); }
  // Zero mean, unit variance, roughly normal (a sum of four uniforms, so within +-3.47): one
  // draw per call.
  float FastGaussian() {
    const uint64_t r = Next();
    const int sum = static_cast<int>(r & 0xFFFF) + static_cast<int>((r >> 16) & 0xFFFF) +
                    static_cast<int>((r >> 32) & 0xFFFF) + static_cast<int>(r >> 48);
    // Four uniforms on [0, 1) have mean 2 and variance 1/3.
    return static_cast<float>((sum * (1.0 / 65536.0) - 2.0) * 1.7320508075688772);
  }

 private:
  uint64_t state_;
};

uint64_t MixSeed(uint64_t a, uint64_t b) {
  Rng rng(a * 0xD1B54A32D192ED03ull + b * 0x9E3779B97F4A7C15ull + 0x632BE59BD9B4E019ull);
  rng.Next();
  return rng.Next();
}

// ---------------------------------------------------------------------------------------------
// Textures.

// A value that stands out from `background` (sometimes only faintly).
float Contrasting(float background, Rng* rng) {
  const double delta = rng->Uniform() < 0.2 ? rng->Uniform(12, 30) : rng->Uniform(40, 110);
  const double sign = rng->Uniform() < 0.5 ? -1.0 : 1.0;
  double value = background + sign * delta;
  if (value < 0.0 || value > 255.0) value = background - sign * delta;
  return static_cast<float>(std::clamp(value, 0.0, 255.0));
}

// Paints more onto a texture before its grain, drawing from the texture's stream.
using TexturePainter = std::function<void(cv::Mat* texture, Rng* rng)>;

// A procedural texture (CV_32F, gray levels) of width x height texels at ppm texels per metre;
// `detail` multiplies the number of shapes smaller than 10 cm (before scaling), and every length
// (the base grid, the shapes) is `scale` times that of the room's textures.
cv::Mat GenerateTexture(int width, int height, double ppm, double detail, uint64_t seed,
                        double scale = 1.0, const TexturePainter& painter = nullptr) {
  Rng rng(seed);
  // A smooth base: random levels on a ~0.5 m grid, interpolated bicubically.
  const int coarse_w = std::max(2, static_cast<int>(width / (0.5 * scale * ppm)) + 2);
  const int coarse_h = std::max(2, static_cast<int>(height / (0.5 * scale * ppm)) + 2);
  cv::Mat coarse(coarse_h, coarse_w, CV_32F);
  for (int y = 0; y < coarse_h; ++y) {
    for (int x = 0; x < coarse_w; ++x) coarse.at<float>(y, x) = rng.Uniform(70, 185);
  }
  cv::Mat texture;
  cv::resize(coarse, texture, cv::Size(width, height), 0, 0, cv::INTER_CUBIC);

  // Shapes from large to small, painted over each other, so that every scale keeps corners.
  struct Scale {
    double size;     // Typical extent, m.
    double density;  // Shapes per size^2 of surface.
  };
  static constexpr Scale kScales[] = {{0.6, 0.6},   {0.35, 0.5},  {0.2, 0.35},  {0.12, 0.22},
                                      {0.07, 0.12}, {0.04, 0.06}, {0.025, 0.04}};
  const double area = width * height / (ppm * ppm);
  for (const Scale& shape_scale : kScales) {
    const double size = shape_scale.size * scale;
    const double density =
        shape_scale.size < 0.1 ? detail * shape_scale.density : shape_scale.density;
    const int count = static_cast<int>(std::lround(density * area / (size * size)));
    for (int i = 0; i < count; ++i) {
      const double w = size * ppm * rng.Uniform(0.4, 1.6);
      const double h = size * ppm * rng.Uniform(0.4, 1.6);
      const double cx = rng.Uniform(0, width);
      const double cy = rng.Uniform(0, height);
      const int ix = std::clamp(static_cast<int>(cx), 0, width - 1);
      const int iy = std::clamp(static_cast<int>(cy), 0, height - 1);
      const float background = texture.at<float>(iy, ix);
      const float value = Contrasting(background, &rng);
      const double kind = rng.Uniform();
      if (kind < 0.55) {
        const cv::Point tl(static_cast<int>(cx - w / 2), static_cast<int>(cy - h / 2));
        const cv::Point br(static_cast<int>(cx + w / 2), static_cast<int>(cy + h / 2));
        cv::rectangle(texture, tl, br, cv::Scalar(value), cv::FILLED, cv::LINE_8);
      } else if (kind < 0.7) {
        // A checkerboard fragment of two levels.
        const float other = Contrasting(value, &rng);
        const int cells_x = rng.Int(2, 6);
        const int cells_y = rng.Int(2, 6);
        const double cell = std::max(2.0, std::min(w, h) / std::max(cells_x, cells_y) * 1.5);
        const double x0 = cx - cells_x * cell / 2;
        const double y0 = cy - cells_y * cell / 2;
        for (int gy = 0; gy < cells_y; ++gy) {
          for (int gx = 0; gx < cells_x; ++gx) {
            const cv::Point tl(static_cast<int>(x0 + gx * cell), static_cast<int>(y0 + gy * cell));
            const cv::Point br(static_cast<int>(x0 + (gx + 1) * cell) - 1,
                               static_cast<int>(y0 + (gy + 1) * cell) - 1);
            cv::rectangle(texture, tl, br, cv::Scalar((gx + gy) % 2 == 0 ? value : other),
                          cv::FILLED, cv::LINE_8);
          }
        }
      } else if (kind < 0.85) {
        cv::ellipse(texture, cv::Point(static_cast<int>(cx), static_cast<int>(cy)),
                    cv::Size(static_cast<int>(w / 2), static_cast<int>(h / 2)), rng.Uniform(0, 180),
                    0, 360, cv::Scalar(value), cv::FILLED, cv::LINE_8);
      } else {
        // A rotated quadrilateral (a rectangle or, with one corner pulled, a kite).
        const double angle = rng.Uniform(0, kPi);
        const double c = std::cos(angle);
        const double s = std::sin(angle);
        std::array<cv::Point, 4> corners;
        const double hx[] = {-w / 2, w / 2, w / 2, -w / 2};
        const double hy[] = {-h / 2, -h / 2, h / 2, h / 2};
        const double pull = rng.Uniform() < 0.5 ? rng.Uniform(0.3, 1.0) : 1.0;
        for (int k = 0; k < 4; ++k) {
          const double f = k == 2 ? pull : 1.0;
          corners[k] = cv::Point(static_cast<int>(cx + f * (c * hx[k] - s * hy[k])),
                                 static_cast<int>(cy + f * (s * hx[k] + c * hy[k])));
        }
        cv::fillConvexPoly(texture, corners.data(), 4, cv::Scalar(value), cv::LINE_8);
      }
    }
  }

  if (painter) painter(&texture, &rng);
  // Fine grain, then the valid range.
  constexpr float kGrainSigma = 3.0f;
  for (int y = 0; y < height; ++y) {
    float* row = texture.ptr<float>(y);
    for (int x = 0; x < width; ++x) {
      row[x] = std::clamp(row[x] + kGrainSigma * rng.FastGaussian(), 0.0f, 255.0f);
    }
  }
  return texture;
}

// An overcast sky (CV_32F) of width x height texels at ppm texels per metre: bright, smooth
// clouds on a ~12 m grid and a faint grain, no shapes.
cv::Mat GenerateSkyTexture(int width, int height, double ppm, uint64_t seed) {
  Rng rng(seed);
  constexpr double kCloudSpacing = 12.0;  // m.
  const int coarse_w = std::max(2, static_cast<int>(width / (kCloudSpacing * ppm)) + 2);
  const int coarse_h = std::max(2, static_cast<int>(height / (kCloudSpacing * ppm)) + 2);
  cv::Mat coarse(coarse_h, coarse_w, CV_32F);
  for (int y = 0; y < coarse_h; ++y) {
    for (int x = 0; x < coarse_w; ++x) coarse.at<float>(y, x) = rng.Uniform(180, 235);
  }
  cv::Mat texture;
  cv::resize(coarse, texture, cv::Size(width, height), 0, 0, cv::INTER_CUBIC);
  for (int y = 0; y < height; ++y) {
    float* row = texture.ptr<float>(y);
    for (int x = 0; x < width; ++x) {
      row[x] = std::clamp(row[x] + 1.5f * rng.FastGaussian(), 0.0f, 255.0f);
    }
  }
  return texture;
}

// Gray level `mean` and `contrast` times the texture's deviation from mid-gray.
void Tone(double mean, double contrast, cv::Mat* texture) {
  texture->convertTo(*texture, CV_32F, contrast, mean - contrast * 128.0);
}

// A texture's mip pyramid, 8-bit. Level l has texel i centred at (i + 0.5) 2^l / ppm metres.
struct MipTexture {
  struct Level {
    const uint8_t* data = nullptr;
    int step = 0;
    float texels_per_metre = 0.0f;
    float max_x = 0.0f;  // Largest coordinate whose bilinear 2 x 2 neighbourhood is inside.
    float max_y = 0.0f;
  };
  std::vector<cv::Mat> mats;
  std::array<Level, kNumMipLevels> levels;

  float texels_per_metre = 0.0f;  // Of level 0.

  MipTexture(const cv::Mat& texture32f, double ppm) : texels_per_metre(static_cast<float>(ppm)) {
    cv::Mat current = texture32f;
    const cv::Mat kernel = (cv::Mat_<float>(1, 3) << 0.25f, 0.5f, 0.25f);
    for (int l = 0; l < kNumMipLevels; ++l) {
      if (l > 0) {
        // [1 2 1] / 4 then a 2 x 2 mean: the centred [1 3 3 1] / 8 filter.
        cv::Mat blurred;
        cv::sepFilter2D(current, blurred, CV_32F, kernel, kernel, cv::Point(-1, -1), 0,
                        cv::BORDER_REFLECT);
        cv::resize(blurred, current, cv::Size(current.cols / 2, current.rows / 2), 0, 0,
                   cv::INTER_AREA);
      }
      cv::Mat level8;
      current.convertTo(level8, CV_8U);
      mats.push_back(level8);
      Level& level = levels[l];
      level.data = level8.ptr<uint8_t>(0);
      level.step = static_cast<int>(level8.step[0]);
      level.texels_per_metre = static_cast<float>(ppm / (1 << l));
      level.max_x = level8.cols - 1.001f;
      level.max_y = level8.rows - 1.001f;
    }
  }

  // Bilinear sample of a level at face coordinates (a, b), metres, clamped to the edge.
  static float Bilinear(const Level& level, float a, float b) {
    const float x = std::min(std::max(a * level.texels_per_metre - 0.5f, 0.0f), level.max_x);
    const float y = std::min(std::max(b * level.texels_per_metre - 0.5f, 0.0f), level.max_y);
    const int x0 = static_cast<int>(x);
    const int y0 = static_cast<int>(y);
    const float fx = x - x0;
    const float fy = y - y0;
    const uint8_t* r0 = level.data + y0 * level.step + x0;
    const uint8_t* r1 = r0 + level.step;
    const float top = r0[0] + fx * (r0[1] - r0[0]);
    const float bottom = r1[0] + fx * (r1[1] - r1[0]);
    return top + fy * (bottom - top);
  }

  // Trilinear sample at face coordinates (a, b) and mip level `lod` (log2 of the footprint in
  // level-0 texels).
  float Sample(float a, float b, float lod) const {
    if (!(lod > 0.0f)) return Bilinear(levels[0], a, b);
    if (lod >= kNumMipLevels - 1) return Bilinear(levels[kNumMipLevels - 1], a, b);
    const int l = static_cast<int>(lod);
    const float f = lod - l;
    const float v0 = Bilinear(levels[l], a, b);
    const float v1 = Bilinear(levels[l + 1], a, b);
    return v0 + f * (v1 - v0);
  }
};

// log2(x) for x > 0 to ~0.01 (plenty for choosing a mip level), by the exponent bits and a
// quadratic in the mantissa.
inline float FastLog2(double value) {
  const float x = static_cast<float>(value);
  uint32_t bits;
  std::memcpy(&bits, &x, sizeof(bits));
  const int exponent = static_cast<int>((bits >> 23) & 0xFF) - 127;
  bits = (bits & 0x007FFFFFu) | 0x3F800000u;  // The mantissa in [1, 2).
  float m;
  std::memcpy(&m, &bits, sizeof(m));
  return exponent + (-0.34484843f * m + 2.02466578f) * m - 0.67487759f;
}

int PaddedTexels(double metres, double ppm) {
  constexpr int kMultiple = 1 << (kNumMipLevels - 1);
  const int texels = static_cast<int>(std::ceil(metres * ppm));
  return std::max(2, (texels + kMultiple - 1) / kMultiple) * kMultiple;
}

// ---------------------------------------------------------------------------------------------
// Geometry.

struct Box {
  Eigen::Vector2d center;
  double half_x, half_y, height;
  double cos_yaw, sin_yaw;
  int first_face;
};

struct BoxSpec {
  double x, y, size_x, size_y, height, yaw_deg;
};

// The room's fixed layout: a cluster around its centre, and boxes along the walls.
constexpr BoxSpec kBoxes[] = {
    {3.55, 2.65, 0.8, 0.6, 1.0, 0.0},   {4.45, 3.35, 0.6, 0.6, 1.6, 25.0},
    {4.4, 2.45, 0.5, 0.4, 0.55, -15.0}, {3.5, 3.45, 0.45, 0.45, 0.75, 40.0},
    {0.4, 3.0, 0.5, 1.2, 0.9, 0.0},     {7.5, 0.55, 0.6, 0.6, 1.3, 12.0},
    {5.8, 5.6, 1.0, 0.5, 0.6, 0.0},     {1.2, 0.5, 0.7, 0.5, 0.8, -20.0},
};

SceneFace MakeFace(const Eigen::Vector3d& origin, const Eigen::Vector3d& u_edge,
                   const Eigen::Vector3d& v_edge, const Eigen::Vector3d& normal, int box) {
  SceneFace face;
  face.origin = origin;
  face.u_size = u_edge.norm();
  face.v_size = v_edge.norm();
  face.u_axis = u_edge / face.u_size;
  face.v_axis = v_edge / face.v_size;
  face.normal = normal.normalized();
  face.box = box;
  return face;
}

// A vertical face of the given width and height, with its bottom edge centred at `bottom`, seen
// from `normal` (horizontal): u runs to the viewer's right, v up.
SceneFace VerticalFace(const Eigen::Vector3d& bottom, const Eigen::Vector3d& normal, double width,
                       double height, int box) {
  const Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d right = (-normal).cross(up).normalized();
  return MakeFace(bottom - right * (width / 2), right * width, up * height, normal, box);
}

// Adds a box standing on the floor and its five faces, in the order of CastBox's local faces:
// -x, +x, -y, +y, top.
void AddBox(const BoxSpec& spec, std::vector<SceneFace>* faces, std::vector<Box>* boxes) {
  Box box;
  const int index = static_cast<int>(boxes->size());
  box.center = Eigen::Vector2d(spec.x, spec.y);
  box.half_x = spec.size_x / 2;
  box.half_y = spec.size_y / 2;
  box.height = spec.height;
  box.cos_yaw = std::cos(spec.yaw_deg * kDeg);
  box.sin_yaw = std::sin(spec.yaw_deg * kDeg);
  box.first_face = static_cast<int>(faces->size());
  const Eigen::Vector3d bx(box.cos_yaw, box.sin_yaw, 0.0);  // Box axes in the world.
  const Eigen::Vector3d by(-box.sin_yaw, box.cos_yaw, 0.0);
  const Eigen::Vector3d ez = Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d base(spec.x, spec.y, 0.0);
  faces->push_back(VerticalFace(base - bx * box.half_x, -bx, spec.size_y, spec.height, index));
  faces->push_back(VerticalFace(base + bx * box.half_x, bx, spec.size_y, spec.height, index));
  faces->push_back(VerticalFace(base - by * box.half_y, -by, spec.size_x, spec.height, index));
  faces->push_back(VerticalFace(base + by * box.half_y, by, spec.size_x, spec.height, index));
  faces->push_back(MakeFace(base - bx * box.half_x - by * box.half_y + ez * spec.height,
                            bx * spec.size_x, by * spec.size_y, ez, index));
  boxes->push_back(box);
}

// ---------------------------------------------------------------------------------------------
// The drive's route and the street around it (RenderScene::kStreet).

constexpr double kDriveFrameRate = 10.0;
constexpr double kDriveStep = 1.0;        // m per frame of the default drive (10 m/s).
constexpr int kDriveFrames = 300;         // Default length: 299 m.
constexpr double kDriveLeg = 80.0;        // The first two straights, m.
constexpr double kDriveTurn = 30.0;       // Arc length of each 90-degree turn (3 s), m.
constexpr double kDriveHeight = 1.5;      // Camera above the road, m.
constexpr double kLaneOffset = 1.5;       // The route runs this far right of the street's axis.
constexpr double kBuildingLine = 8.0;     // Axis to the building line (the facades), m.
constexpr double kKerb = 5.0;             // Axis to the kerb, m.
constexpr double kMaxSetback = 3.0;       // Buildings stand up to this far behind the line.
constexpr double kFacadeHeight = 12.0;    // Facades, and the sky above the street.
constexpr double kStartClearance = 20.0;  // The start wall behind the first frame, m.
constexpr double kEndClearance = 25.0;    // The end wall ahead of the last default frame, m.
constexpr double kObjectClearance = 1.5;  // Objects stay this far from the route, m.
constexpr uint64_t kStreetLayoutSeed = 0x57EE7ull;  // The layout is fixed; seeds pick textures.

// The heading change after the fraction u of a turn, rad: the yaw rate rises and falls as
// 1 - cos(2 pi u), peaking at twice its mean.
double TurnHeading(double u) { return 0.5 * kPi * (u - std::sin(2 * kPi * u) / (2 * kPi)); }

// Where a turn leads after arc length s: along the heading at its start, and to the left
// (Simpson's rule).
Eigen::Vector2d TurnDisplacement(double s) {
  constexpr int kIntervals = 256;  // Even.
  const double h = s / kIntervals;
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  for (int k = 0; k <= kIntervals; ++k) {
    const double heading = TurnHeading(k * h / kDriveTurn);
    const double weight = (k == 0 || k == kIntervals) ? 1.0 : (k % 2 == 1 ? 4.0 : 2.0);
    sum += weight * Eigen::Vector2d(std::cos(heading), std::sin(heading));
  }
  return sum * (h / 3.0);
}

struct RoutePoint {
  Eigen::Vector2d xy;
  double heading = 0.0;  // From +x towards +y, rad.
};

// The route by arc length s >= 0: from the origin along +x, a left turn, along +y, a left turn,
// then along -x without end.
RoutePoint DriveRoute(double s) {
  constexpr double kPieces[] = {kDriveLeg, kDriveTurn, kDriveLeg, kDriveTurn};
  RoutePoint start;
  start.xy = Eigen::Vector2d::Zero();
  for (int k = 0; k < 4; ++k) {
    const Eigen::Vector2d forward(std::cos(start.heading), std::sin(start.heading));
    const Eigen::Vector2d left(-forward.y(), forward.x());
    const bool turn = k % 2 == 1;
    if (s <= kPieces[k]) {
      if (!turn) return {start.xy + s * forward, start.heading};
      const Eigen::Vector2d d = TurnDisplacement(s);
      return {start.xy + d.x() * forward + d.y() * left,
              start.heading + TurnHeading(s / kDriveTurn)};
    }
    if (turn) {
      const Eigen::Vector2d d = TurnDisplacement(kDriveTurn);
      start.xy += d.x() * forward + d.y() * left;
      start.heading += 0.5 * kPi;
    } else {
      start.xy += kPieces[k] * forward;
    }
    s -= kPieces[k];
  }
  return {start.xy + s * Eigen::Vector2d(std::cos(start.heading), std::sin(start.heading)),
          start.heading};
}

double DriveLength() { return (kDriveFrames - 1) * kDriveStep; }

struct Rect {
  double x0, y0, x1, y1;
};

// The street's building lines and ends, from the route: leg 1 runs along +x (the route at
// y = 0), leg 2 along +y (the route at x = route_x2), leg 3 along -x (at y = route_y3); each
// street's axis is kLaneOffset left of the route.
struct StreetPlan {
  double route_x2, route_y3;
  double y1_right, y1_left;  // Leg 1's building lines.
  double x2_left, x2_right;  // Leg 2's.
  double y3_left, y3_right;  // Leg 3's.
  double x_start, x_end;     // The walls closing legs 1 and 3.
  Rect free[3];              // Each leg between its building lines and ends.
};

StreetPlan MakeStreetPlan() {
  StreetPlan plan;
  plan.route_x2 = DriveRoute(kDriveLeg + kDriveTurn).xy.x();
  plan.route_y3 = DriveRoute(2 * (kDriveLeg + kDriveTurn)).xy.y();
  const double axis_offset = kBuildingLine - kLaneOffset;  // Route to the far building line.
  plan.y1_right = -kBuildingLine + kLaneOffset;
  plan.y1_left = kBuildingLine + kLaneOffset;
  plan.x2_left = plan.route_x2 - kLaneOffset - kBuildingLine;
  plan.x2_right = plan.route_x2 + axis_offset;
  plan.y3_left = plan.route_y3 - kLaneOffset - kBuildingLine;
  plan.y3_right = plan.route_y3 + axis_offset;
  plan.x_start = -kStartClearance;
  plan.x_end = DriveRoute(DriveLength()).xy.x() - kEndClearance;
  plan.free[0] = {plan.x_start, plan.y1_right, plan.x2_right, plan.y1_left};
  plan.free[1] = {plan.x2_left, plan.y1_right, plan.x2_right, plan.y3_right};
  plan.free[2] = {plan.x_end, plan.y3_left, plan.x2_right, plan.y3_right};
  return plan;
}

// Paint on the road: a world rectangle (z = 0) and its gray level.
struct RoadMark {
  Rect rect;
  float value;
};

// Which texture a face gets.
enum class Surface { kRoomWall, kRoomBox, kFacade, kRoad, kSky, kStreetObject };

struct SurfaceTexture {
  double texels_per_metre;
  double detail;  // See GenerateTexture.
  double scale;
};

// Room surfaces are seen from 0.3-8 m, its boxes from closer: twice the texel density and more
// fine detail. The street's are seen from 2-100 m, its facades from 5 m and more.
SurfaceTexture TextureOf(Surface surface) {
  constexpr double kRoom = SyntheticRoom::kTexelsPerMetre;
  switch (surface) {
    case Surface::kRoomWall:
      return {kRoom, 1.0, 1.0};
    case Surface::kRoomBox:
      return {2 * kRoom, 3.0, 1.0};
    case Surface::kFacade:
      return {40.0, 1.0, 3.0};
    case Surface::kRoad:
      return {40.0, 0.3, 2.0};
    case Surface::kSky:
      return {3.0, 0.0, 1.0};
    case Surface::kStreetObject:
      return {60.0, 2.0, 1.5};
  }
  return {kRoom, 1.0, 1.0};
}

struct StreetLayout {
  StreetPlan plan;
  std::vector<SceneFace> faces;    // Facades, returns, end walls, road pieces, sky (box -1).
  std::vector<Surface> surfaces;   // Of each face.
  std::vector<Rect> carriageways;  // The rest of the road is pavement.
  std::vector<RoadMark> marks;
  std::vector<BoxSpec> objects;
};

// The facades along a building line from a to b, the street on the side of `inward`: buildings
// 8-20 m wide, each set back 0-kMaxSetback (the first and the last not, so that corners meet),
// with a return wall between neighbours of different setbacks.
void AddBuildingLine(const Eigen::Vector2d& a, const Eigen::Vector2d& b,
                     const Eigen::Vector2d& inward, Rng* rng, StreetLayout* layout) {
  const double length = (b - a).norm();
  const Eigen::Vector2d along = (b - a) / length;
  std::vector<double> cuts = {0.0};
  while (length - cuts.back() > 26.0) cuts.push_back(cuts.back() + rng->Uniform(8.0, 20.0));
  cuts.push_back(length);
  std::vector<double> setbacks(cuts.size() - 1, 0.0);
  for (size_t j = 1; j + 1 < setbacks.size(); ++j) {
    if (rng->Uniform() < 0.7) setbacks[j] = 0.5 * std::round(rng->Uniform(1.0, 2 * kMaxSetback));
  }
  const Eigen::Vector3d normal(inward.x(), inward.y(), 0.0);
  const Eigen::Vector3d along3(along.x(), along.y(), 0.0);
  const Eigen::Vector3d a3(a.x(), a.y(), 0.0);
  for (size_t j = 0; j < setbacks.size(); ++j) {
    const Eigen::Vector3d bottom =
        a3 + along3 * (0.5 * (cuts[j] + cuts[j + 1])) - normal * setbacks[j];
    layout->faces.push_back(VerticalFace(bottom, normal, cuts[j + 1] - cuts[j], kFacadeHeight, -1));
    layout->surfaces.push_back(Surface::kFacade);
    if (j + 1 == setbacks.size() || setbacks[j] == setbacks[j + 1]) continue;
    // The return faces the deeper building's recess.
    const double lo = std::min(setbacks[j], setbacks[j + 1]);
    const double hi = std::max(setbacks[j], setbacks[j + 1]);
    const Eigen::Vector3d return_normal = setbacks[j + 1] > setbacks[j] ? along3 : -along3;
    layout->faces.push_back(VerticalFace(a3 + along3 * cuts[j + 1] - normal * (0.5 * (lo + hi)),
                                         return_normal, hi - lo, kFacadeHeight, -1));
    layout->surfaces.push_back(Surface::kFacade);
  }
}

// Distance from p (xy) to an object's footprint, 0 inside.
double DistanceToFootprint(const BoxSpec& spec, const Eigen::Vector2d& p) {
  const double c = std::cos(spec.yaw_deg * kDeg);
  const double s = std::sin(spec.yaw_deg * kDeg);
  const Eigen::Vector2d q = p - Eigen::Vector2d(spec.x, spec.y);
  const double dx = std::max(std::abs(c * q.x() + s * q.y()) - spec.size_x / 2, 0.0);
  const double dy = std::max(std::abs(-s * q.x() + c * q.y()) - spec.size_y / 2, 0.0);
  return std::hypot(dx, dy);
}

// Distance from p to a face's rectangle.
double DistanceToFace(const SceneFace& face, const Eigen::Vector3d& p) {
  const Eigen::Vector3d q = p - face.origin;
  const double a = std::clamp(q.dot(face.u_axis), 0.0, face.u_size);
  const double b = std::clamp(q.dot(face.v_axis), 0.0, face.v_size);
  return (q - a * face.u_axis - b * face.v_axis).norm();
}

// Objects along one side of a street (its axis through `axis` along `along`, `side` = +1 on
// the left, -1 on the right), between axis coordinates [from, to]: three rows, each a walk with
// random gaps. Kerb lane: parked cars; by the kerb: posts and bins; by the facades: kiosks,
// bins and crates. The rows do not overlap, and objects too near the route are left out.
void AddStreetObjects(const Eigen::Vector2d& axis, const Eigen::Vector2d& along, double side,
                      double from, double to, const std::vector<Eigen::Vector2d>& route, Rng* rng,
                      StreetLayout* layout) {
  const Eigen::Vector2d left(-along.y(), along.x());
  const double along_yaw = std::atan2(along.y(), along.x()) / kDeg;
  auto place = [&](double s, double lateral, double length, double width, double height,
                   double yaw_deg) {
    const Eigen::Vector2d xy = axis + s * along + side * lateral * left;
    const BoxSpec spec{xy.x(), xy.y(), length, width, height, along_yaw + yaw_deg};
    for (const Eigen::Vector2d& p : route) {
      if (DistanceToFootprint(spec, p) < kObjectClearance) return;
    }
    layout->objects.push_back(spec);
  };
  // Parked cars, 1.7-1.95 m wide, centred 4.4 m from the axis.
  for (double s = from + rng->Uniform(0.0, 8.0); s < to - 5.0;) {
    const double length = rng->Uniform(3.8, 4.9);
    place(s + length / 2, kKerb - 0.6, length, rng->Uniform(1.7, 1.95), rng->Uniform(1.35, 1.65),
          rng->Uniform(-2.0, 2.0));
    s += length + (rng->Uniform() < 0.7 ? rng->Uniform(0.8, 3.0) : rng->Uniform(6.0, 16.0));
  }
  // Posts (0.25-0.4 m square, 3.5-6 m tall) and bins, 5.8 m from the axis.
  for (double s = from + rng->Uniform(0.0, 6.0); s < to - 1.0;) {
    if (rng->Uniform() < 0.65) {
      const double size = rng->Uniform(0.25, 0.4);
      place(s, kKerb + 0.8, size, size, rng->Uniform(3.5, 6.0), rng->Uniform(0.0, 90.0));
    } else {
      place(s, kKerb + 0.8, rng->Uniform(0.35, 0.5), rng->Uniform(0.35, 0.5),
            rng->Uniform(0.8, 1.2), rng->Uniform(-20.0, 20.0));
    }
    s += rng->Uniform(5.0, 16.0);
  }
  // Kiosks, shelters, crates, 7.05 m from the axis (within 1.4 m across).
  for (double s = from + rng->Uniform(0.0, 20.0); s < to - 4.0;) {
    if (rng->Uniform() < 0.5) {
      const double length = rng->Uniform(2.0, 4.0);
      place(s + length / 2, kBuildingLine - 0.95, length, rng->Uniform(1.1, 1.4),
            rng->Uniform(2.2, 3.0), rng->Uniform(-5.0, 5.0));
      s += length;
    } else {
      place(s, kBuildingLine - 0.95, rng->Uniform(0.5, 1.2), rng->Uniform(0.5, 1.0),
            rng->Uniform(0.6, 1.5), rng->Uniform(-5.0, 5.0));
    }
    s += rng->Uniform(6.0, 25.0);
  }
}

// Lane markings along a straight: a dashed centre line (3 m of every 9 m) and edge lines 0.3 m
// inside the kerbs, from axis coordinate `from` to `to`.
void AddRoadMarks(const Eigen::Vector2d& axis, const Eigen::Vector2d& along, double from, double to,
                  StreetLayout* layout) {
  const Eigen::Vector2d left(-along.y(), along.x());
  auto mark = [&](double s0, double s1, double lateral, double width, float value) {
    const Eigen::Vector2d p0 = axis + s0 * along + (lateral - width / 2) * left;
    const Eigen::Vector2d p1 = axis + s1 * along + (lateral + width / 2) * left;
    layout->marks.push_back({{std::min(p0.x(), p1.x()), std::min(p0.y(), p1.y()),
                              std::max(p0.x(), p1.x()), std::max(p0.y(), p1.y())},
                             value});
  };
  for (double s = from; s + 3.0 <= to; s += 9.0) mark(s, s + 3.0, 0.0, 0.15, 225.0f);
  mark(from, to, -(kKerb - 0.3), 0.12, 210.0f);
  mark(from, to, kKerb - 0.3, 0.12, 210.0f);
}

// The whole street: building lines, end walls, road, sky, markings and objects.
StreetLayout MakeStreetLayout() {
  StreetLayout layout;
  layout.plan = MakeStreetPlan();
  const StreetPlan& p = layout.plan;
  Rng rng(kStreetLayoutSeed);
  using V2 = Eigen::Vector2d;
  // Outer (right-hand) lines, then inner ones; each along the direction of travel.
  AddBuildingLine(V2(p.x_start, p.y1_right), V2(p.x2_right, p.y1_right), V2(0, 1), &rng, &layout);
  AddBuildingLine(V2(p.x2_right, p.y1_right), V2(p.x2_right, p.y3_right), V2(-1, 0), &rng, &layout);
  AddBuildingLine(V2(p.x2_right, p.y3_right), V2(p.x_end, p.y3_right), V2(0, -1), &rng, &layout);
  AddBuildingLine(V2(p.x_start, p.y1_left), V2(p.x2_left, p.y1_left), V2(0, -1), &rng, &layout);
  AddBuildingLine(V2(p.x2_left, p.y1_left), V2(p.x2_left, p.y3_left), V2(1, 0), &rng, &layout);
  AddBuildingLine(V2(p.x2_left, p.y3_left), V2(p.x_end, p.y3_left), V2(0, 1), &rng, &layout);
  const Eigen::Vector3d ex = Eigen::Vector3d::UnitX();
  const Eigen::Vector3d ey = Eigen::Vector3d::UnitY();
  const Eigen::Vector3d ez = Eigen::Vector3d::UnitZ();
  const double width1 = p.y1_left - p.y1_right;
  const double width3 = p.y3_right - p.y3_left;
  layout.faces.push_back(VerticalFace(Eigen::Vector3d(p.x_start, 0.5 * (p.y1_left + p.y1_right), 0),
                                      ex, width1, kFacadeHeight, -1));
  layout.faces.push_back(VerticalFace(Eigen::Vector3d(p.x_end, 0.5 * (p.y3_left + p.y3_right), 0),
                                      ex, width3, kFacadeHeight, -1));
  layout.surfaces.insert(layout.surfaces.end(), 2, Surface::kFacade);
  // Three pieces of road that tile the streets and the recesses behind the building lines.
  const double m = kMaxSetback;
  const Rect road[] = {{p.x_start, p.y1_right - m, p.x2_right + m, p.y1_left + m},
                       {p.x2_left - m, p.y1_left + m, p.x2_right + m, p.y3_left - m},
                       {p.x_end, p.y3_left - m, p.x2_right + m, p.y3_right + m}};
  for (const Rect& r : road) {
    layout.faces.push_back(
        MakeFace(Eigen::Vector3d(r.x0, r.y0, 0.0), ex * (r.x1 - r.x0), ey * (r.y1 - r.y0), ez, -1));
    layout.surfaces.push_back(Surface::kRoad);
  }
  const Rect sky = {p.x_end, p.y1_right - m, p.x2_right + m, p.y3_right + m};
  layout.faces.push_back(MakeFace(Eigen::Vector3d(sky.x0, sky.y0, kFacadeHeight),
                                  ex * (sky.x1 - sky.x0), ey * (sky.y1 - sky.y0), -ez, -1));
  layout.surfaces.push_back(Surface::kSky);

  // Markings and objects along the straights (not across the junctions).
  const double axis1 = kLaneOffset;
  const double axis2 = p.route_x2 - kLaneOffset;
  const double axis3 = p.route_y3 - kLaneOffset;
  layout.carriageways = {{p.x_start, axis1 - kKerb, axis2 + kKerb, axis1 + kKerb},
                         {axis2 - kKerb, axis1 - kKerb, axis2 + kKerb, axis3 + kKerb},
                         {p.x_end, axis3 - kKerb, axis2 + kKerb, axis3 + kKerb}};
  AddRoadMarks(V2(0, axis1), V2(1, 0), p.x_start, p.x2_left, &layout);
  AddRoadMarks(V2(axis2, 0), V2(0, 1), p.y1_left, p.y3_left, &layout);
  AddRoadMarks(V2(0, axis3), V2(-1, 0), -p.x2_left, -p.x_end, &layout);
  std::vector<Eigen::Vector2d> route;
  for (double s = 0.0; s <= DriveLength() + 5.0; s += 0.25) route.push_back(DriveRoute(s).xy);
  for (double side : {-1.0, 1.0}) {
    AddStreetObjects(V2(0, axis1), V2(1, 0), side, p.x_start + 3, p.x2_left - 2, route, &rng,
                     &layout);
    AddStreetObjects(V2(axis2, 0), V2(0, 1), side, p.y1_left + 2, p.y3_left - 2, route, &rng,
                     &layout);
    AddStreetObjects(V2(0, axis3), V2(-1, 0), side, -p.x2_left + 2, -p.x_end - 3, route, &rng,
                     &layout);
  }
  return layout;
}

// The texels of a road piece (u along x, v along y, ppm texels per metre) under a world
// rectangle, clipped to its texture.
cv::Rect RoadTexels(const SceneFace& face, const Rect& rect, double ppm, const cv::Size& size) {
  const int c0 = static_cast<int>(std::lround((rect.x0 - face.origin.x()) * ppm));
  const int c1 = static_cast<int>(std::lround((rect.x1 - face.origin.x()) * ppm));
  const int r0 = static_cast<int>(std::lround((rect.y0 - face.origin.y()) * ppm));
  const int r1 = static_cast<int>(std::lround((rect.y1 - face.origin.y()) * ppm));
  return cv::Rect(c0, r0, c1 - c0, r1 - r0) & cv::Rect(0, 0, size.width, size.height);
}

// Turns a road piece's texture into dark, low-contrast asphalt on the carriageways and lighter
// paving elsewhere, then paints the lane markings.
void PaintRoad(const SceneFace& face, const StreetLayout& layout, double ppm, cv::Mat* texture) {
  cv::Mat carriageway(texture->size(), CV_8U, cv::Scalar(0));
  for (const Rect& rect : layout.carriageways) {
    carriageway(RoadTexels(face, rect, ppm, texture->size())).setTo(255);
  }
  cv::Mat asphalt = texture->clone();
  Tone(85.0, 0.3, &asphalt);
  Tone(150.0, 0.6, texture);
  asphalt.copyTo(*texture, carriageway);
  for (const RoadMark& mark : layout.marks) {
    (*texture)(RoadTexels(face, mark.rect, ppm, texture->size())).setTo(mark.value);
  }
}

// A building's front: its texture toned to the building's own mean and, if it is `width` m wide
// and kFacadeHeight tall (texture rows run upwards), windows: a grid of framed panes on the upper
// floors, each with a curtain or reflection, some walled up, and shop windows on the ground
// floor.
void PaintFacade(double width, double ppm, cv::Mat* texture, Rng* rng) {
  Tone(rng->Uniform(95, 185), 0.55, texture);
  if (width < 2.5) return;
  auto fill = [&](double a0, double b0, double a1, double b1, float value) {
    const cv::Point p0(static_cast<int>(std::lround(a0 * ppm)),
                       static_cast<int>(std::lround(b0 * ppm)));
    const cv::Point p1(static_cast<int>(std::lround(a1 * ppm)) - 1,
                       static_cast<int>(std::lround(b1 * ppm)) - 1);
    cv::rectangle(*texture, p0, p1, cv::Scalar(value), cv::FILLED, cv::LINE_8);
  };
  const double storey = rng->Uniform(3.0, 3.6);
  const double ground = rng->Uniform(3.8, 4.6);
  const double pane_w = rng->Uniform(0.9, 1.6);
  const double pane_h = rng->Uniform(1.3, 1.9);
  const double pitch = pane_w + rng->Uniform(0.7, 2.0);
  const double frame = 0.08;
  const float frame_value = rng->Uniform() < 0.5 ? rng->Uniform(190, 235) : rng->Uniform(20, 60);
  const int columns = std::max(1, static_cast<int>((width - 0.6) / pitch));
  const double margin = 0.5 * (width - columns * pitch);
  for (double b0 = ground + 0.5 * (storey - pane_h); b0 + pane_h < kFacadeHeight - 0.4;
       b0 += storey) {
    for (int c = 0; c < columns; ++c) {
      if (rng->Uniform() < 0.08) continue;
      const double a0 = margin + c * pitch + 0.5 * (pitch - pane_w);
      fill(a0 - frame, b0 - frame, a0 + pane_w + frame, b0 + pane_h + frame, frame_value);
      const float glass = rng->Uniform(25, 130);
      fill(a0, b0, a0 + pane_w, b0 + pane_h, glass);
      if (rng->Uniform() < 0.6) {
        const double w = pane_w * rng->Uniform(0.2, 0.6);
        const double h = pane_h * rng->Uniform(0.3, 1.0);
        const double x = a0 + rng->Uniform(0.0, pane_w - w);
        fill(x, b0 + pane_h - h, x + w, b0 + pane_h, Contrasting(glass, rng));
      }
    }
  }
  for (double a0 = rng->Uniform(0.3, 1.5); a0 + 1.5 < width;) {
    const double w = std::min(rng->Uniform(1.5, 4.0), width - 0.3 - a0);
    const double top = rng->Uniform(2.4, 3.0);
    fill(a0 - frame, 0.4 - frame, a0 + w + frame, top + frame, frame_value);
    fill(a0, 0.4, a0 + w, top, rng->Uniform(30, 120));
    a0 += w + rng->Uniform(0.8, 2.5);
  }
}

struct Hit {
  double t = std::numeric_limits<double>::infinity();
  int face = -1;
};

// The room is convex and contains the camera: the ray leaves it through the nearest of the
// three planes it moves towards.
inline void CastRoom(const Eigen::Vector3d& c, const Eigen::Vector3d& d, Hit* hit) {
  static constexpr double kHi[3] = {SyntheticRoom::kSizeX, SyntheticRoom::kSizeY,
                                    SyntheticRoom::kSizeZ};
  for (int k = 0; k < 3; ++k) {
    double t;
    int face;
    if (d[k] > 0.0) {
      t = (kHi[k] - c[k]) / d[k];
      face = 2 * k + 1;
    } else if (d[k] < 0.0) {
      t = -c[k] / d[k];
      face = 2 * k;
    } else {
      continue;
    }
    if (t > 0.0 && t < hit->t) {
      hit->t = t;
      hit->face = face;
    }
  }
}

// Slab test in the box frame; only entering hits count (a camera inside the box sees through).
inline void CastBox(const Box& box, const Eigen::Vector3d& c, const Eigen::Vector3d& d, Hit* hit) {
  const double qx = c.x() - box.center.x();
  const double qy = c.y() - box.center.y();
  const double o[3] = {box.cos_yaw * qx + box.sin_yaw * qy, -box.sin_yaw * qx + box.cos_yaw * qy,
                       c.z()};
  const double v[3] = {box.cos_yaw * d.x() + box.sin_yaw * d.y(),
                       -box.sin_yaw * d.x() + box.cos_yaw * d.y(), d.z()};
  const double lo[3] = {-box.half_x, -box.half_y, 0.0};
  const double hi[3] = {box.half_x, box.half_y, box.height};
  // Local faces: 0 -x, 1 +x, 2 -y, 3 +y, 4 top; entering through the bottom (5) is impossible
  // from inside the room.
  double t_near = -std::numeric_limits<double>::infinity();
  double t_far = std::numeric_limits<double>::infinity();
  int near_face = -1;
  for (int k = 0; k < 3; ++k) {
    if (v[k] == 0.0) {
      if (o[k] < lo[k] || o[k] > hi[k]) return;
      continue;
    }
    const double inv = 1.0 / v[k];
    double t0 = (lo[k] - o[k]) * inv;
    double t1 = (hi[k] - o[k]) * inv;
    int face = k == 2 ? 5 : 2 * k;
    if (t0 > t1) {
      std::swap(t0, t1);
      face = k == 2 ? 4 : 2 * k + 1;
    }
    if (t0 > t_near) {
      t_near = t0;
      near_face = face;
    }
    t_far = std::min(t_far, t1);
  }
  if (t_near > t_far || t_near <= 0.0 || t_near >= hit->t || near_face > 4) return;
  hit->t = t_near;
  hit->face = box.first_face + near_face;
}

// A one-sided planar rectangle hit test: the ray c + t d meets the face from its front at
// t < hit->t.
inline void CastFace(const SceneFace& face, int index, const Eigen::Vector3d& c,
                     const Eigen::Vector3d& d, Hit* hit) {
  const double nd = face.normal.dot(d);
  if (!(nd < 0.0)) return;
  const double t = face.normal.dot(face.origin - c) / nd;
  if (!(t > 0.0) || t >= hit->t) return;
  const Eigen::Vector3d q = c + t * d - face.origin;
  const double a = q.dot(face.u_axis);
  if (a < 0.0 || a > face.u_size) return;
  const double b = q.dot(face.v_axis);
  if (b < 0.0 || b > face.v_size) return;
  hit->t = t;
  hit->face = index;
}

// ---------------------------------------------------------------------------------------------
// Per-pixel rays of an image size and camera.

// An axis-aligned rectangle of normalised image coordinates (x / z, y / z in the camera frame).
struct ImageBounds {
  double min_x = std::numeric_limits<double>::infinity();
  double min_y = std::numeric_limits<double>::infinity();
  double max_x = -std::numeric_limits<double>::infinity();
  double max_y = -std::numeric_limits<double>::infinity();

  bool Empty() const { return !(min_x <= max_x); }
  void Add(const Eigen::Vector2d& p) {
    min_x = std::min(min_x, p.x());
    min_y = std::min(min_y, p.y());
    max_x = std::max(max_x, p.x());
    max_y = std::max(max_y, p.y());
  }
  void Add(const ImageBounds& b) {
    if (b.Empty()) return;
    Add(Eigen::Vector2d(b.min_x, b.min_y));
    Add(Eigen::Vector2d(b.max_x, b.max_y));
  }
  void Grow(double margin) {
    min_x -= margin;
    min_y -= margin;
    max_x += margin;
    max_y += margin;
  }
  bool Overlaps(const ImageBounds& b) const {
    return min_x <= b.max_x && b.min_x <= max_x && min_y <= b.max_y && b.min_y <= max_y;
  }
};

// The bounds of the image of a face: of the part of its rectangle in front of the camera
// (z >= kNearZ in the camera frame; clipped there), grown by a margin for rounding. Empty if it
// is all behind.
ImageBounds FaceImageBounds(const SceneFace& face, const Rigid3d& T_camera_world) {
  constexpr double kNearZ = 1e-6;
  const Eigen::Vector3d u = face.u_axis * face.u_size;
  const Eigen::Vector3d v = face.v_axis * face.v_size;
  const std::array<Eigen::Vector3d, 4> corners = {
      T_camera_world * face.origin, T_camera_world * (face.origin + u),
      T_camera_world * (face.origin + u + v), T_camera_world * (face.origin + v)};
  ImageBounds bounds;
  for (int k = 0; k < 4; ++k) {
    const Eigen::Vector3d& p = corners[k];
    const Eigen::Vector3d& q = corners[(k + 1) % 4];
    if (p.z() >= kNearZ) bounds.Add(Eigen::Vector2d(p.x() / p.z(), p.y() / p.z()));
    if ((p.z() >= kNearZ) != (q.z() >= kNearZ)) {  // The edge crosses z = kNearZ.
      const Eigen::Vector3d r = p + (q - p) * ((kNearZ - p.z()) / (q.z() - p.z()));
      bounds.Add(Eigen::Vector2d(r.x() / kNearZ, r.y() / kNearZ));
    }
  }
  if (!bounds.Empty()) {
    bounds.Grow(1e-7 * (1.0 + std::max({std::abs(bounds.min_x), std::abs(bounds.max_x),
                                        std::abs(bounds.min_y), std::abs(bounds.max_y)})));
  }
  return bounds;
}

struct PixelRays {
  int width = 0;
  int height = 0;
  std::vector<double> params;
  std::vector<Eigen::Vector2d> xy;  // Normalised image point of each pixel centre.
  std::vector<uint8_t> valid;       // Whether Unproject succeeded.
  std::vector<float> angle;         // Angular size of the pixel, rad.
  std::vector<float> norm;          // |[x, y, 1]|.
  int tiles_x = 0;
  int tiles_y = 0;
  // Normalised image coordinates of every ray of the tile, supersampled ones included.
  std::vector<ImageBounds> tile_bounds;

  bool Matches(const RenderOptions& options) const {
    return width == options.width && height == options.height && params == options.camera.params;
  }
};

std::shared_ptr<const PixelRays> BuildRays(const RenderOptions& options) {
  auto rays = std::make_shared<PixelRays>();
  const int w = options.width;
  const int h = options.height;
  rays->width = w;
  rays->height = h;
  rays->params = options.camera.params;
  rays->xy.assign(static_cast<size_t>(w) * h, Eigen::Vector2d::Zero());
  rays->valid.assign(static_cast<size_t>(w) * h, 0);
  rays->angle.assign(static_cast<size_t>(w) * h, 0.0f);
  rays->norm.assign(static_cast<size_t>(w) * h, 1.0f);
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      Eigen::Vector2d xy;
      const size_t i = static_cast<size_t>(v) * w + u;
      if (options.camera.Unproject(Eigen::Vector2d(u, v), &xy)) {
        rays->xy[i] = xy;
        rays->valid[i] = 1;
      }
    }
  }
  int num_invalid = 0;
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const size_t i = static_cast<size_t>(v) * w + u;
      if (!rays->valid[i]) {
        ++num_invalid;
        continue;
      }
      // Central differences (one-sided at the border or beside an invalid pixel).
      auto diff = [&](int du, int dv) {
        const int u0 = std::max(0, u - du), u1 = std::min(w - 1, u + du);
        const int v0 = std::max(0, v - dv), v1 = std::min(h - 1, v + dv);
        const size_t i0 = static_cast<size_t>(v0) * w + u0;
        const size_t i1 = static_cast<size_t>(v1) * w + u1;
        const int steps = (u1 - u0) + (v1 - v0);
        if (steps == 0 || !rays->valid[i0] || !rays->valid[i1]) return 0.0;
        const Eigen::Vector3d n(rays->xy[i].x(), rays->xy[i].y(), 1.0);
        const Eigen::Vector2d delta2 = (rays->xy[i1] - rays->xy[i0]) / steps;
        const Eigen::Vector3d delta(delta2.x(), delta2.y(), 0.0);
        // The part of the ray's change orthogonal to the ray, as an angle.
        return (delta - n * (n.dot(delta) / n.squaredNorm())).norm() / n.norm();
      };
      const double au = diff(1, 0);
      const double av = diff(0, 1);
      rays->angle[i] = static_cast<float>(0.5 * (au + av));
      rays->norm[i] = static_cast<float>(std::sqrt(1.0 + rays->xy[i].squaredNorm()));
    }
  }
  LOG_IF(WARNING, num_invalid > 0) << num_invalid << " pixels of the " << w << "x" << h
                                   << " image do not unproject; they render black";
  rays->tiles_x = (w + kTileSize - 1) / kTileSize;
  rays->tiles_y = (h + kTileSize - 1) / kTileSize;
  for (int ty = 0; ty < rays->tiles_y; ++ty) {
    for (int tx = 0; tx < rays->tiles_x; ++tx) {
      const int u_end = std::min(w, (tx + 1) * kTileSize);
      const int v_end = std::min(h, (ty + 1) * kTileSize);
      ImageBounds bounds;
      double margin = 0.0;  // Supersampled rays reach less than one pixel step from the centre.
      for (int v = ty * kTileSize; v < v_end; ++v) {
        for (int u = tx * kTileSize; u < u_end; ++u) {
          const size_t i = static_cast<size_t>(v) * w + u;
          if (!rays->valid[i]) continue;
          bounds.Add(rays->xy[i]);
          constexpr int kNeighbours[4][2] = {{-1, 0}, {1, 0}, {0, -1}, {0, 1}};
          for (const auto& n : kNeighbours) {
            const int un = u + n[0];
            const int vn = v + n[1];
            if (un < 0 || un >= w || vn < 0 || vn >= h) continue;
            const size_t j = static_cast<size_t>(vn) * w + un;
            if (!rays->valid[j]) continue;
            margin = std::max(margin, (rays->xy[j] - rays->xy[i]).cwiseAbs().maxCoeff());
          }
        }
      }
      bounds.Grow(margin + 1e-9);
      rays->tile_bounds.push_back(bounds);
    }
  }
  return rays;
}

// What one tile's rays may hit besides the room: faces cast one by one, and boxes.
struct Candidates {
  const int* faces = nullptr;
  int num_faces = 0;
  const int* boxes = nullptr;
  int num_boxes = 0;
};

// Per tile of a view, the faces and boxes whose image bounds meet the tile's.
struct TileCandidates {
  std::vector<int> begin;  // Tile t: faces ids[begin[t], split[t]), boxes to begin[t + 1].
  std::vector<int> split;
  std::vector<int> ids;

  Candidates For(int tile) const {
    const int* base = ids.data();
    return {base + begin[tile], split[tile] - begin[tile], base + split[tile],
            begin[tile + 1] - split[tile]};
  }
};

// ---------------------------------------------------------------------------------------------
// Output helpers.

// The shortest decimal that reads back to the same double, with a decimal point: fixed
// notation where it is exact within 17 digits after the point, else exponent notation.
std::string FormatDouble(double value) {
  char buffer[64];
  bool found = false;
  if (std::abs(value) < 1e15) {
    for (int precision = 1; precision <= 17 && !found; ++precision) {
      std::snprintf(buffer, sizeof(buffer), "%.*f", precision, value);
      found = std::strtod(buffer, nullptr) == value;
    }
    if (found) {
      // Trailing zeros beyond the first decimal carry nothing.
      std::string text = buffer;
      while (text.size() >= 2 && text.back() == '0' && text[text.size() - 2] != '.') {
        text.pop_back();
      }
      return text;
    }
  }
  for (int precision = 1; precision <= 17; ++precision) {
    std::snprintf(buffer, sizeof(buffer), "%.*e", precision, value);
    if (std::strtod(buffer, nullptr) == value) break;
  }
  return buffer;
}

}  // namespace

// -----------------------------------------------------------------------------------------------

const char* RenderSceneName(RenderScene scene) {
  switch (scene) {
    case RenderScene::kRoom:
      return "room";
    case RenderScene::kStreet:
      return "street";
  }
  return "unknown";
}

bool RenderOptions::Check(std::string* error) const {
  if (width < 8 || height < 8 || width > 8192 || height > 8192) {
    *error = "image size must be in [8, 8192]^2, got " + std::to_string(width) + "x" +
             std::to_string(height);
  } else if (camera.model != CameraModel::kPinholeRadTan ||
             camera.params.size() != static_cast<size_t>(PinholeRadTanModel::kNumParams)) {
    *error = "the renderer needs a pinhole_radtan camera with 8 parameters";
  } else if (!(camera.params[0] > 0.0) || !(camera.params[1] > 0.0)) {
    *error = "focal lengths must be positive";
  } else if (!(noise_sigma >= 0.0) || noise_sigma > 100.0) {
    *error = "noise_sigma must be in [0, 100], got " + std::to_string(noise_sigma);
  } else if (supersample < 1 || supersample > 4) {
    *error = "supersample must be in [1, 4], got " + std::to_string(supersample);
  } else {
    return true;
  }
  return false;
}

RenderOptions DefaultRenderOptions(int width, int height) {
  RenderOptions options;
  const double scale = width / 640.0;
  options.width = width;
  options.height = height;
  options.camera = Camera::PinholeRadTan(450.0 * scale, 450.0 * scale, (width - 1) / 2.0,
                                         (height - 1) / 2.0, -0.05, 0.01, 0.0, 0.0);
  return options;
}

struct SyntheticRoom::Impl {
  RenderOptions options;
  RenderScene scene = RenderScene::kRoom;
  std::vector<SceneFace> faces;
  std::vector<Box> boxes;
  // Faces cast one by one (every non-box face of the street; none in the room, whose six are
  // cast by CastRoom), and all boxes: the candidates of a ray of unknown tile.
  std::vector<int> cast_faces;
  std::vector<int> all_boxes;
  std::vector<Rect> free_space;  // The street's legs.
  std::vector<MipTexture> textures;
  std::shared_ptr<const PixelRays> rays;
  mutable std::mutex other_rays_mutex;
  mutable std::shared_ptr<const PixelRays> other_rays;

  std::shared_ptr<const PixelRays> RaysFor(const RenderOptions& o) const {
    if (rays->Matches(o)) return rays;
    std::lock_guard<std::mutex> lock(other_rays_mutex);
    if (other_rays == nullptr || !other_rays->Matches(o)) other_rays = BuildRays(o);
    return other_rays;
  }

  Candidates All() const {
    return {cast_faces.data(), static_cast<int>(cast_faces.size()), all_boxes.data(),
            static_cast<int>(all_boxes.size())};
  }

  // Culling: the faces and boxes whose image bounds in this view meet each tile's.
  TileCandidates Cull(const PixelRays& r, const Rigid3d& T_world_camera) const {
    const Rigid3d T_camera_world = T_world_camera.Inverse();
    std::vector<std::pair<int, ImageBounds>> face_bounds;
    for (const int f : cast_faces) {
      const ImageBounds bounds = FaceImageBounds(faces[f], T_camera_world);
      if (!bounds.Empty()) face_bounds.emplace_back(f, bounds);
    }
    std::vector<std::pair<int, ImageBounds>> box_bounds;
    for (size_t b = 0; b < boxes.size(); ++b) {
      ImageBounds bounds;  // Its four sides and top hold every edge of the box.
      for (int k = 0; k < 5; ++k) {
        bounds.Add(FaceImageBounds(faces[boxes[b].first_face + k], T_camera_world));
      }
      if (!bounds.Empty()) box_bounds.emplace_back(static_cast<int>(b), bounds);
    }
    const int num_tiles = static_cast<int>(r.tile_bounds.size());
    TileCandidates candidates;
    candidates.begin.reserve(num_tiles + 1);
    candidates.split.reserve(num_tiles);
    for (int t = 0; t < num_tiles; ++t) {
      const ImageBounds& tile = r.tile_bounds[t];
      candidates.begin.push_back(static_cast<int>(candidates.ids.size()));
      for (const auto& [f, bounds] : face_bounds) {
        if (bounds.Overlaps(tile)) candidates.ids.push_back(f);
      }
      candidates.split.push_back(static_cast<int>(candidates.ids.size()));
      for (const auto& [b, bounds] : box_bounds) {
        if (bounds.Overlaps(tile)) candidates.ids.push_back(b);
      }
    }
    candidates.begin.push_back(static_cast<int>(candidates.ids.size()));
    return candidates;
  }

  // The nearest hit among the room (from inside it only), the candidate faces and boxes.
  Hit Cast(const Eigen::Vector3d& c, const Eigen::Vector3d& d, const Candidates& k) const {
    Hit hit;
    if (scene == RenderScene::kRoom) {
      if (!(c.x() > 0.0 && c.y() > 0.0 && c.z() > 0.0 && c.x() < kSizeX && c.y() < kSizeY &&
            c.z() < kSizeZ)) {
        return hit;
      }
      CastRoom(c, d, &hit);
    }
    for (int j = 0; j < k.num_faces; ++j) CastFace(faces[k.faces[j]], k.faces[j], c, d, &hit);
    for (int j = 0; j < k.num_boxes; ++j) CastBox(boxes[k.boxes[j]], c, d, &hit);
    return hit;
  }

  // What a ray sees: where to sample which texture, and how (k samples step apart along the
  // footprint's major axis, at mip level lod).
  struct Lookup {
    int face = -1;
    int k = 1;
    float a = 0.0f, b = 0.0f;  // Face coordinates of the hit, m.
    float lod = 0.0f;
    float step_a = 0.0f, step_b = 0.0f;
  };

  // The lookup of the ray c + t d (d = R [x, y, 1], |d| = norm_d) whose pixel subtends `angle`.
  Lookup Prepare(const Eigen::Vector3d& c, const Eigen::Vector3d& d, double norm_d, double angle,
                 const Candidates& candidates) const {
    Lookup lookup;
    const Hit hit = Cast(c, d, candidates);
    if (hit.face < 0) return lookup;
    lookup.face = hit.face;
    const SceneFace& face = faces[hit.face];
    const Eigen::Vector3d q = c + hit.t * d - face.origin;
    lookup.a = static_cast<float>(q.dot(face.u_axis));
    lookup.b = static_cast<float>(q.dot(face.v_axis));
    // The pixel's footprint on the surface: an ellipse of minor axis range * angle and major
    // axis minor / cos(incidence), along the ray's projection onto the face.
    const double minor = hit.t * norm_d * angle;
    const double major = minor * norm_d / std::max(std::abs(face.normal.dot(d)), 0.02 * norm_d);
    const double ppm = textures[hit.face].texels_per_metre;
    if (major < 1.6 * minor) {
      lookup.lod = FastLog2(major * ppm);
      return lookup;
    }
    // Anisotropic filtering: k samples along the major axis, each at the mip level of its share
    // of it (but no finer than the minor axis).
    lookup.k = std::min(kMaxAnisotropy, static_cast<int>(std::ceil(major / minor)));
    const double spacing = major / lookup.k;
    const double du = d.dot(face.u_axis);
    const double dv = d.dot(face.v_axis);
    const double scale = spacing / std::sqrt(du * du + dv * dv);
    lookup.step_a = static_cast<float>(du * scale);
    lookup.step_b = static_cast<float>(dv * scale);
    lookup.lod = FastLog2(std::max(spacing, minor) * ppm);
    return lookup;
  }

  float Sample(const Lookup& lookup) const {
    if (lookup.face < 0) return 0.0f;
    const MipTexture& texture = textures[lookup.face];
    if (lookup.k == 1) return texture.Sample(lookup.a, lookup.b, lookup.lod);
    float sum = 0.0f;
    for (int j = 0; j < lookup.k; ++j) {
      const float offset = j + 0.5f - 0.5f * lookup.k;
      sum += texture.Sample(lookup.a + offset * lookup.step_a, lookup.b + offset * lookup.step_b,
                            lookup.lod);
    }
    return sum / lookup.k;
  }

  cv::Mat Render(const Rigid3d& T_world_camera, const RenderOptions& o, int frame_index) const {
    const std::shared_ptr<const PixelRays> r = RaysFor(o);
    const int w = o.width;
    const int h = o.height;
    const TileCandidates tiles = Cull(*r, T_world_camera);
    const Eigen::Matrix3d& R = T_world_camera.R;
    const Eigen::Vector3d& c = T_world_camera.t;
    cv::Mat values(h, w, CV_32F);
    std::vector<int16_t> face_ids(static_cast<size_t>(w) * h, -1);
    std::vector<Lookup> lookups(w);
    for (int v = 0; v < h; ++v) {
      // A row in two passes, geometry then textures: each loop is simpler, and the second
      // overlaps the texture fetches of neighbouring pixels.
      const int tile_row = (v / kTileSize) * r->tiles_x;
      Candidates candidates;
      int tile = -1;
      for (int u = 0; u < w; ++u) {
        const size_t i = static_cast<size_t>(v) * w + u;
        if (!r->valid[i]) {
          lookups[u] = Lookup();
          continue;
        }
        const Eigen::Vector2d& xy = r->xy[i];
        const Eigen::Vector3d d = R.col(0) * xy.x() + R.col(1) * xy.y() + R.col(2);
        if (tile_row + u / kTileSize != tile) {
          tile = tile_row + u / kTileSize;
          candidates = tiles.For(tile);
        }
        lookups[u] = Prepare(c, d, r->norm[i], r->angle[i], candidates);
        face_ids[i] = static_cast<int16_t>(lookups[u].face);
      }
      float* row = values.ptr<float>(v);
      for (int u = 0; u < w; ++u) row[u] = Sample(lookups[u]);
    }

    const int s = o.supersample;
    if (s > 1) {
      // Pixels with a 4-neighbour on another face straddle an edge: average s x s rays,
      // interpolated from the neighbouring pixels' rays.
      std::vector<uint8_t> edge(static_cast<size_t>(w) * h, 0);
      for (int v = 0; v < h; ++v) {
        for (int u = 0; u < w; ++u) {
          const size_t i = static_cast<size_t>(v) * w + u;
          if (u + 1 < w && face_ids[i] != face_ids[i + 1]) edge[i] = edge[i + 1] = 1;
          if (v + 1 < h && face_ids[i] != face_ids[i + w]) edge[i] = edge[i + w] = 1;
        }
      }
      for (int v = 0; v < h; ++v) {
        for (int u = 0; u < w; ++u) {
          const size_t i = static_cast<size_t>(v) * w + u;
          if (!edge[i] || !r->valid[i]) continue;
          const int u0 = std::max(0, u - 1), u1 = std::min(w - 1, u + 1);
          const int v0 = std::max(0, v - 1), v1 = std::min(h - 1, v + 1);
          const size_t iu0 = static_cast<size_t>(v) * w + u0, iu1 = static_cast<size_t>(v) * w + u1;
          const size_t iv0 = static_cast<size_t>(v0) * w + u, iv1 = static_cast<size_t>(v1) * w + u;
          if (!r->valid[iu0] || !r->valid[iu1] || !r->valid[iv0] || !r->valid[iv1]) continue;
          const Eigen::Vector2d d_du = (r->xy[iu1] - r->xy[iu0]) / (u1 - u0);
          const Eigen::Vector2d d_dv = (r->xy[iv1] - r->xy[iv0]) / (v1 - v0);
          const Candidates candidates = tiles.For((v / kTileSize) * r->tiles_x + u / kTileSize);
          const double angle = r->angle[i] / s;
          double sum = 0.0;
          for (int sy = 0; sy < s; ++sy) {
            for (int sx = 0; sx < s; ++sx) {
              const double du = (sx + 0.5) / s - 0.5;
              const double dv = (sy + 0.5) / s - 0.5;
              const Eigen::Vector2d xy = r->xy[i] + du * d_du + dv * d_dv;
              const Eigen::Vector3d d = R.col(0) * xy.x() + R.col(1) * xy.y() + R.col(2);
              sum += Sample(Prepare(c, d, r->norm[i], angle, candidates));
            }
          }
          values.at<float>(v, u) = static_cast<float>(sum / (s * s));
        }
      }
    }

    if (o.noise_sigma > 0.0) {
      Rng rng(MixSeed(o.seed, 0x4E015Eull + static_cast<uint64_t>(frame_index)));
      const float sigma = static_cast<float>(o.noise_sigma);
      for (int v = 0; v < h; ++v) {
        float* row = values.ptr<float>(v);
        for (int u = 0; u < w; ++u) row[u] += sigma * rng.FastGaussian();
      }
    }
    cv::Mat image;
    values.convertTo(image, CV_8U);  // Rounds and saturates.
    return image;
  }
};

SyntheticRoom::SyntheticRoom(const RenderOptions& options) : impl_(std::make_unique<Impl>()) {
  std::string error;
  CHECK(options.Check(&error)) << error;
  impl_->options = options;
  impl_->scene = options.scene;
  std::vector<SceneFace>& faces = impl_->faces;
  std::vector<Surface> surfaces;
  StreetLayout street;
  if (options.scene == RenderScene::kRoom) {
    const Eigen::Vector3d ex = Eigen::Vector3d::UnitX();
    const Eigen::Vector3d ey = Eigen::Vector3d::UnitY();
    const Eigen::Vector3d ez = Eigen::Vector3d::UnitZ();
    // Room: x = 0, x = X, y = 0, y = Y, floor, ceiling, normals inwards.
    faces.push_back(VerticalFace(Eigen::Vector3d(0, kSizeY / 2, 0), ex, kSizeY, kSizeZ, -1));
    faces.push_back(VerticalFace(Eigen::Vector3d(kSizeX, kSizeY / 2, 0), -ex, kSizeY, kSizeZ, -1));
    faces.push_back(VerticalFace(Eigen::Vector3d(kSizeX / 2, 0, 0), ey, kSizeX, kSizeZ, -1));
    faces.push_back(VerticalFace(Eigen::Vector3d(kSizeX / 2, kSizeY, 0), -ey, kSizeX, kSizeZ, -1));
    faces.push_back(MakeFace(Eigen::Vector3d::Zero(), ex * kSizeX, ey * kSizeY, ez, -1));
    faces.push_back(MakeFace(Eigen::Vector3d(0, 0, kSizeZ), ex * kSizeX, ey * kSizeY, -ez, -1));
    CHECK_EQ(faces.size(), static_cast<size_t>(kNumRoomFaces));
    surfaces.assign(faces.size(), Surface::kRoomWall);
    for (const BoxSpec& spec : kBoxes) AddBox(spec, &faces, &impl_->boxes);
    surfaces.resize(faces.size(), Surface::kRoomBox);
  } else {
    street = MakeStreetLayout();
    faces = street.faces;
    surfaces = street.surfaces;
    impl_->free_space.assign(std::begin(street.plan.free), std::end(street.plan.free));
    for (size_t f = 0; f < faces.size(); ++f) impl_->cast_faces.push_back(static_cast<int>(f));
    for (const BoxSpec& spec : street.objects) AddBox(spec, &faces, &impl_->boxes);
    surfaces.resize(faces.size(), Surface::kStreetObject);
  }
  for (size_t b = 0; b < impl_->boxes.size(); ++b) impl_->all_boxes.push_back(static_cast<int>(b));
  impl_->textures.reserve(faces.size());
  for (size_t f = 0; f < faces.size(); ++f) {
    const SurfaceTexture spec = TextureOf(surfaces[f]);
    const double ppm = spec.texels_per_metre;
    const int width = PaddedTexels(faces[f].u_size, ppm);
    const int height = PaddedTexels(faces[f].v_size, ppm);
    const uint64_t seed = MixSeed(options.seed, f);
    TexturePainter painter;
    if (surfaces[f] == Surface::kFacade) {
      painter = [&](cv::Mat* texture, Rng* rng) {
        PaintFacade(faces[f].u_size, ppm, texture, rng);
      };
    } else if (surfaces[f] == Surface::kRoad) {
      // Softened: seen from 1.5 m above, the texels near the camera span several pixels.
      painter = [](cv::Mat* texture, Rng*) { cv::GaussianBlur(*texture, *texture, {}, 0.8); };
    } else if (surfaces[f] == Surface::kStreetObject) {
      // Each object has a colour of its own (a car's paint).
      Rng colour(MixSeed(options.seed, 0x0B1EC7ull + static_cast<uint64_t>(faces[f].box)));
      const double mean = colour.Uniform(40, 215);
      painter = [mean](cv::Mat* texture, Rng*) { Tone(mean, 0.6, texture); };
    }
    cv::Mat texture =
        surfaces[f] == Surface::kSky
            ? GenerateSkyTexture(width, height, ppm, seed)
            : GenerateTexture(width, height, ppm, spec.detail, seed, spec.scale, painter);
    if (surfaces[f] == Surface::kRoad) PaintRoad(faces[f], street, ppm, &texture);
    impl_->textures.emplace_back(texture, ppm);
  }
  impl_->rays = BuildRays(options);
}

SyntheticRoom::~SyntheticRoom() = default;
SyntheticRoom::SyntheticRoom(SyntheticRoom&&) noexcept = default;
SyntheticRoom& SyntheticRoom::operator=(SyntheticRoom&&) noexcept = default;

const RenderOptions& SyntheticRoom::options() const { return impl_->options; }
RenderScene SyntheticRoom::scene() const { return impl_->scene; }
const std::vector<SceneFace>& SyntheticRoom::faces() const { return impl_->faces; }
int SyntheticRoom::num_boxes() const { return static_cast<int>(impl_->boxes.size()); }

bool SyntheticRoom::IsFree(const Eigen::Vector3d& p, double margin) const {
  if (impl_->scene == RenderScene::kRoom) {
    if (p.x() < margin || p.y() < margin || p.z() < margin || p.x() > kSizeX - margin ||
        p.y() > kSizeY - margin || p.z() > kSizeZ - margin) {
      return false;
    }
  } else {
    const bool inside =
        p.z() > 0.0 && p.z() < kFacadeHeight &&
        std::any_of(impl_->free_space.begin(), impl_->free_space.end(), [&](const Rect& r) {
          return p.x() > r.x0 && p.x() < r.x1 && p.y() > r.y0 && p.y() < r.y1;
        });
    if (!inside) return false;
    for (const int f : impl_->cast_faces) {
      if (DistanceToFace(impl_->faces[f], p) <= margin) return false;
    }
  }
  for (const Box& box : impl_->boxes) {
    const double qx = p.x() - box.center.x();
    const double qy = p.y() - box.center.y();
    const double lx = box.cos_yaw * qx + box.sin_yaw * qy;
    const double ly = -box.sin_yaw * qx + box.cos_yaw * qy;
    const double dx = std::max(std::abs(lx) - box.half_x, 0.0);
    const double dy = std::max(std::abs(ly) - box.half_y, 0.0);
    const double dz = std::max({p.z() - box.height, -p.z(), 0.0});
    if (dx * dx + dy * dy + dz * dz <= margin * margin) return false;  // Also inside.
  }
  return true;
}

cv::Mat SyntheticRoom::Render(const Rigid3d& T_world_camera, int frame_index) const {
  return impl_->Render(T_world_camera, impl_->options, frame_index);
}

cv::Mat SyntheticRoom::Render(const Rigid3d& T_world_camera, const RenderOptions& options,
                              int frame_index) const {
  std::string error;
  CHECK(options.Check(&error)) << error;
  return impl_->Render(T_world_camera, options, frame_index);
}

cv::Mat SyntheticRoom::RenderDepth(const Rigid3d& T_world_camera) const {
  const PixelRays& r = *impl_->rays;
  const TileCandidates tiles = impl_->Cull(r, T_world_camera);
  const Eigen::Matrix3d& R = T_world_camera.R;
  cv::Mat depth(r.height, r.width, CV_64F, cv::Scalar(0.0));
  for (int v = 0; v < r.height; ++v) {
    double* row = depth.ptr<double>(v);
    for (int u = 0; u < r.width; ++u) {
      const size_t i = static_cast<size_t>(v) * r.width + u;
      if (!r.valid[i]) continue;
      const Eigen::Vector3d d = R.col(0) * r.xy[i].x() + R.col(1) * r.xy[i].y() + R.col(2);
      const Hit hit =
          impl_->Cast(T_world_camera.t, d, tiles.For((v / kTileSize) * r.tiles_x + u / kTileSize));
      if (hit.face >= 0) row[u] = hit.t;
    }
  }
  return depth;
}

bool SyntheticRoom::Depth(const Rigid3d& T_world_camera, const Eigen::Vector2d& pixel,
                          double* depth) const {
  Eigen::Vector2d xy;
  if (!impl_->options.camera.Unproject(pixel, &xy)) return false;
  const Eigen::Vector3d d = T_world_camera.R * Eigen::Vector3d(xy.x(), xy.y(), 1.0);
  int face;
  return CastRay(T_world_camera.t, d, depth, &face);
}

bool SyntheticRoom::CastRay(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
                            double* t, int* face) const {
  const Hit hit = impl_->Cast(origin, direction, impl_->All());
  if (hit.face < 0) return false;
  *t = hit.t;
  *face = hit.face;
  return true;
}

// -----------------------------------------------------------------------------------------------
// Trajectories.

const char* RenderScenarioName(RenderScenario scenario) {
  switch (scenario) {
    case RenderScenario::kExplore:
      return "explore";
    case RenderScenario::kLoops:
      return "loops";
    case RenderScenario::kTurn90:
      return "turn90";
    case RenderScenario::kLong:
      return "long";
    case RenderScenario::kDrive:
      return "drive";
    case RenderScenario::kKidnap:
      return "kidnap";
  }
  return "unknown";
}

bool ParseRenderScenario(const std::string& name, RenderScenario* out) {
  for (RenderScenario s :
       {RenderScenario::kExplore, RenderScenario::kLoops, RenderScenario::kTurn90,
        RenderScenario::kLong, RenderScenario::kDrive, RenderScenario::kKidnap}) {
    if (name == RenderScenarioName(s)) {
      *out = s;
      return true;
    }
  }
  return false;
}

namespace {

constexpr int kLoopLapFrames = 540;

int DefaultFrames(RenderScenario scenario) {
  switch (scenario) {
    case RenderScenario::kExplore:
      return 300;
    case RenderScenario::kLoops:
      return 3 * kLoopLapFrames;
    case RenderScenario::kTurn90:
      return 300;
    case RenderScenario::kLong:
      return 3000;
    case RenderScenario::kDrive:
      return kDriveFrames;
    case RenderScenario::kKidnap:
      return 480;
  }
  return 300;
}

// A frame of a trajectory before the heading is known: the camera looks `yaw_offset` to the
// left of the direction of travel.
struct PathFrame {
  Eigen::Vector3d position;
  double yaw_offset = 0.0;
  double pitch = 0.0;  // Up positive.
  double roll = 0.0;
};

// A closed planar curve u -> xy, possibly changing slowly with time t.
using Curve = std::function<Eigen::Vector2d(double u, double t)>;

// Walks along a curve by arc length.
class CurveWalker {
 public:
  CurveWalker(Curve curve, double u) : curve_(std::move(curve)), u_(u) {}
  void Advance(double distance, double t) {
    constexpr int kSubsteps = 8;
    constexpr double kH = 1e-5;
    for (int k = 0; k < kSubsteps; ++k) {
      const double speed = (curve_(u_ + kH, t) - curve_(u_ - kH, t)).norm() / (2 * kH);
      u_ += distance / kSubsteps / speed;
    }
  }
  Eigen::Vector2d Point(double t) const { return curve_(u_, t); }

 private:
  Curve curve_;
  double u_;
};

// The polar superellipse r(u) = (cos^4 u / a^4 + sin^4 u / b^4)^(-1/4): a rounded rectangle.
Eigen::Vector2d SuperEllipse(double u, double a, double b) {
  const double c = std::cos(u);
  const double s = std::sin(u);
  const double ca = c / a;
  const double sb = s / b;
  const double r = std::pow(ca * ca * ca * ca + sb * sb * sb * sb, -0.25);
  return Eigen::Vector2d(4.0 + r * c, 3.0 + r * s);
}

double WrapAngle(double angle) { return std::atan2(std::sin(angle), std::cos(angle)); }

double Wave(double t, double period, double phase = 0.0) {
  return std::sin(2.0 * kPi * t / period + phase);
}

std::vector<PathFrame> ExplorePath(int n) {
  std::vector<PathFrame> frames(n);
  CurveWalker walker([](double u, double) { return SuperEllipse(u, 2.6, 1.65); }, -kPi / 2);
  for (int i = 0; i < n; ++i) {
    const double t = i / kFrameRate;
    if (i > 0) walker.Advance(0.015 * (1.0 + 0.2 * Wave(t, 9.0)), t);
    const Eigen::Vector2d xy = walker.Point(t);
    frames[i].position = Eigen::Vector3d(xy.x(), xy.y(), 1.45 + 0.15 * Wave(t, 11.0));
    frames[i].yaw_offset = (90.0 + 50.0 * Wave(t, 13.0)) * kDeg;
    frames[i].pitch = (-8.0 + 4.0 * Wave(t, 7.0)) * kDeg;
    frames[i].roll = 1.5 * kDeg * Wave(t, 5.0);
  }
  return frames;
}

std::vector<PathFrame> LoopsPath(int n) {
  // Clockwise around the ellipse; the modulations divide the lap time (18 s), so that every lap
  // repeats the first.
  const auto ellipse = [](double u, double) {
    return Eigen::Vector2d(4.0 + 2.0 * std::cos(-u), 3.0 + 1.55 * std::sin(-u));
  };
  double perimeter = 0.0;
  constexpr int kSegments = 20000;
  for (int k = 0; k < kSegments; ++k) {
    perimeter +=
        (ellipse(2 * kPi * (k + 1) / kSegments, 0) - ellipse(2 * kPi * k / kSegments, 0)).norm();
  }
  const double step = perimeter / kLoopLapFrames;
  const double lap_seconds = kLoopLapFrames / kFrameRate;
  std::vector<PathFrame> frames(n);
  CurveWalker walker(ellipse, 0.0);
  for (int i = 0; i < n; ++i) {
    const double t = i / kFrameRate;
    if (i > 0) walker.Advance(step, t);
    const Eigen::Vector2d xy = walker.Point(t);
    frames[i].position = Eigen::Vector3d(xy.x(), xy.y(), 1.35 + 0.1 * Wave(t, lap_seconds / 3));
    frames[i].yaw_offset = (-90.0 + 12.0 * Wave(t, lap_seconds / 2)) * kDeg;
    frames[i].pitch = (-12.0 + 3.0 * Wave(t, lap_seconds / 4)) * kDeg;
    frames[i].roll = 1.0 * kDeg * Wave(t, lap_seconds / 5);
  }
  return frames;
}

std::vector<PathFrame> Turn90Path(int n) {
  constexpr double kLegY = 4.6;
  constexpr double kTurnX = 6.3;
  constexpr double kRadius = 0.3;
  constexpr double kArc = kRadius * kPi / 2;
  constexpr double kLeg1Max = kTurnX - 1.2;           // Leg 1 starts at x >= 1.2.
  constexpr double kLeg2Max = kLegY - kRadius - 1.3;  // Leg 2 ends at y >= 1.3.
  const int turn_frames = std::max(1, std::min(30, n / 3));
  const int before = (n - turn_frames) / 2;
  const int after = n - turn_frames - before;
  const double step = kArc / turn_frames;
  const double step1 = std::min(step, kLeg1Max / std::max(before, 1));
  const double step2 = std::min(step, kLeg2Max / std::max(after, 1));
  std::vector<PathFrame> frames(n);
  for (int i = 0; i < n; ++i) {
    double s;  // Arc length from the start of the turn.
    if (i <= before) {
      s = -(before - i) * step1;
    } else if (i <= before + turn_frames) {
      s = (i - before) * step;
    } else {
      s = kArc + (i - before - turn_frames) * step2;
    }
    Eigen::Vector2d xy;
    if (s < 0.0) {
      xy = Eigen::Vector2d(kTurnX + s, kLegY);
    } else if (s <= kArc) {
      const double angle = kPi / 2 - s / kRadius;
      xy = Eigen::Vector2d(kTurnX, kLegY - kRadius) +
           kRadius * Eigen::Vector2d(std::cos(angle), std::sin(angle));
    } else {
      xy = Eigen::Vector2d(kTurnX + kRadius, kLegY - kRadius - (s - kArc));
    }
    frames[i].position = Eigen::Vector3d(xy.x(), xy.y(), 1.4);
    frames[i].yaw_offset = -90.0 * kDeg;
    frames[i].pitch = -10.0 * kDeg;
  }
  return frames;
}

// Along the route at kDriveStep per frame, or slower when n frames would overrun it; level,
// looking where the route goes.
std::vector<PathFrame> DrivePath(int n) {
  const double step = n > 1 ? std::min(kDriveStep, DriveLength() / (n - 1)) : kDriveStep;
  std::vector<PathFrame> frames(n);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector2d xy = DriveRoute(i * step).xy;
    frames[i].position = Eigen::Vector3d(xy.x(), xy.y(), kDriveHeight);
  }
  return frames;
}

std::vector<PathFrame> LongPath(int n) {
  const Curve curve = [](double u, double t) {
    return SuperEllipse(-u, 2.5 + 0.2 * Wave(t, 47.0), 1.5 + 0.15 * Wave(t, 61.0));
  };
  std::vector<PathFrame> frames(n);
  CurveWalker walker(curve, 0.0);
  for (int i = 0; i < n; ++i) {
    const double t = i / kFrameRate;
    if (i > 0) walker.Advance(0.015 * (1.0 + 0.15 * Wave(t, 11.0)), t);
    const Eigen::Vector2d xy = walker.Point(t);
    frames[i].position = Eigen::Vector3d(xy.x(), xy.y(), 1.4 + 0.25 * Wave(t, 29.0));
    frames[i].yaw_offset = (90.0 + 65.0 * Wave(t, 17.0)) * kDeg;
    frames[i].pitch = (-5.0 + 6.0 * Wave(t, 13.0)) * kDeg;
    frames[i].roll = 2.0 * kDeg * Wave(t, 7.3);
  }
  return frames;
}

// Camera to world for a camera looking along yaw (from +x towards +y) and pitch (up), rolled
// about its optical axis. Camera axes: x right, y down, z forward.
Eigen::Matrix3d LookRotation(double yaw, double pitch, double roll) {
  const Eigen::Vector3d forward(std::cos(yaw) * std::cos(pitch), std::sin(yaw) * std::cos(pitch),
                                std::sin(pitch));
  const Eigen::Vector3d right0(std::sin(yaw), -std::cos(yaw), 0.0);
  const Eigen::Vector3d down0 = forward.cross(right0);
  Eigen::Matrix3d R;
  R.col(0) = std::cos(roll) * right0 + std::sin(roll) * down0;
  R.col(1) = -std::sin(roll) * right0 + std::cos(roll) * down0;
  R.col(2) = forward;
  return R;
}

// Small smooth shake: three sinusoids (0.7-3 Hz) per degree of freedom, the same every run.
class Jitter {
 public:
  explicit Jitter(uint64_t seed) {
    Rng rng(seed);
    for (Component& c : components_) {
      c.frequency = rng.Uniform(0.7, 3.0);
      c.phase = rng.Uniform(0.0, 2 * kPi);
      c.amplitude = rng.Uniform(0.5, 1.0);
    }
  }
  // Position (m) and rotation vector (rad, camera frame) offsets at time t.
  void At(double t, Eigen::Vector3d* position, Eigen::Vector3d* rotation) const {
    constexpr double kPositionScale = 0.6e-3;
    constexpr double kRotationScale = 0.05 * kDeg;
    for (int dof = 0; dof < 6; ++dof) {
      double sum = 0.0;
      for (int k = 0; k < 3; ++k) {
        const Component& c = components_[dof * 3 + k];
        sum += c.amplitude * std::sin(2 * kPi * c.frequency * t + c.phase);
      }
      if (dof < 3) {
        (*position)[dof] = kPositionScale * sum;
      } else {
        (*rotation)[dof - 3] = kRotationScale * sum;
      }
    }
  }

 private:
  struct Component {
    double frequency, phase, amplitude;
  };
  std::array<Component, 18> components_;
};

// The kidnapped camera (see the header): the exploration's start, a jump to the wall y = 0
// behind it (never seen), a sideways walk along that wall, a half turn back towards the boxes
// on a loop that ends at the exploration's first pose, and the exploration's start again.
Trajectory KidnapTrajectory(int n) {
  const int quarter = std::max(1, n / 4);
  const Trajectory explore = MakeTrajectory(RenderScenario::kExplore, std::max(1, n - 3 * quarter));
  const Jitter jitter(0x7A3E57ull + static_cast<uint64_t>(RenderScenario::kKidnap));
  Trajectory trajectory;
  auto add = [&](const Rigid3d& T) {
    const double t = trajectory.size() / kFrameRate;
    trajectory.push_back({t, T});
  };
  auto add_jittered = [&](const Eigen::Vector3d& position, double yaw, double pitch) {
    const double t = trajectory.size() / kFrameRate;
    Eigen::Vector3d dp = Eigen::Vector3d::Zero(), dr = Eigen::Vector3d::Zero();
    jitter.At(t, &dp, &dr);
    Rigid3d T;
    T.R = LookRotation(yaw, pitch, 0.0) * ExpSO3(dr);
    T.t = position + dp;
    add(T);
  };
  for (int i = 0; i < quarter && static_cast<int>(trajectory.size()) < n; ++i) {
    add(explore[i].T_world_camera);
  }
  constexpr double kHeight = 1.45, kPitch = -8.0 * kDeg;
  // The walk: 1.2 m from the wall y = 0, looking at it, from x = 2.2 to x = 4.0.
  for (int k = 0; k < quarter; ++k) {
    const double u = quarter > 1 ? static_cast<double>(k) / quarter : 0.0;
    add_jittered(Eigen::Vector3d(2.2 + 1.8 * u, 1.2, kHeight),
                 -90.0 * kDeg + 20.0 * kDeg * std::sin(2 * kPi * u), kPitch);
  }
  // The half turn: looking outwards from a loop (so that the camera moves across its view) from
  // (4.0, 1.2) looking at the wall y = 0 to (4.0, 1.35) looking at the boxes, the yaw following
  // the loop's angle.
  for (int k = 0; k < quarter; ++k) {
    const double theta = -0.5 * kPi + kPi * (k + 0.5) / quarter;
    const double c = std::cos(theta);
    add_jittered(
        Eigen::Vector3d(4.0 + 0.6 * c, 1.275 + 0.075 * std::sin(theta) + 0.4 * c * c, kHeight),
        theta, kPitch);
  }
  for (int i = 0; static_cast<int>(trajectory.size()) < n; ++i) add(explore[i].T_world_camera);
  trajectory.resize(n);
  return trajectory;
}

}  // namespace

int DefaultFrameCount(RenderScenario scenario) { return DefaultFrames(scenario); }

double ScenarioFrameRate(RenderScenario scenario) {
  return scenario == RenderScenario::kDrive ? kDriveFrameRate : kFrameRate;
}

RenderScene ScenarioScene(RenderScenario scenario) {
  return scenario == RenderScenario::kDrive ? RenderScene::kStreet : RenderScene::kRoom;
}

Trajectory MakeTrajectory(RenderScenario scenario, int num_frames) {
  const int n = num_frames > 0 ? num_frames : DefaultFrames(scenario);
  if (scenario == RenderScenario::kKidnap) return KidnapTrajectory(n);
  std::vector<PathFrame> path;
  switch (scenario) {
    case RenderScenario::kExplore:
      path = ExplorePath(n);
      break;
    case RenderScenario::kLoops:
      path = LoopsPath(n);
      break;
    case RenderScenario::kTurn90:
      path = Turn90Path(n);
      break;
    case RenderScenario::kLong:
      path = LongPath(n);
      break;
    case RenderScenario::kDrive:
      path = DrivePath(n);
      break;
    case RenderScenario::kKidnap:
      break;  // Above.
  }
  const double frame_rate = ScenarioFrameRate(scenario);
  const Jitter jitter(0x7A3E57ull + static_cast<uint64_t>(scenario));
  // The direction of travel: central differences, extrapolated linearly at the ends (so that
  // the first frame turns like the others), kept through a standstill.
  auto segment_heading = [&](int i, double fallback) {  // Of the segment from i to i + 1.
    const Eigen::Vector3d step = path[i + 1].position - path[i].position;
    return step.head<2>().norm() > 1e-9 ? std::atan2(step.y(), step.x()) : fallback;
  };
  std::vector<double> headings(n, 0.0);
  for (int i = 1; i + 1 < n; ++i) {
    const Eigen::Vector3d step = path[i + 1].position - path[i - 1].position;
    headings[i] = step.head<2>().norm() > 1e-9 ? std::atan2(step.y(), step.x()) : headings[i - 1];
  }
  if (n >= 3) {
    const double h0 = segment_heading(0, headings[1]);
    headings[0] = h0 - 0.5 * WrapAngle(segment_heading(1, headings[1]) - h0);
    const double h1 = segment_heading(n - 2, headings[n - 2]);
    headings[n - 1] = h1 + 0.5 * WrapAngle(h1 - segment_heading(n - 3, headings[n - 2]));
  } else if (n == 2) {
    headings[0] = headings[1] = segment_heading(0, 0.0);
  }
  Trajectory trajectory(n);
  for (int i = 0; i < n; ++i) {
    const double heading = headings[i];
    const double t = i / frame_rate;
    Eigen::Vector3d dp = Eigen::Vector3d::Zero();
    Eigen::Vector3d dr = Eigen::Vector3d::Zero();
    jitter.At(t, &dp, &dr);
    StampedPose& pose = trajectory[i];
    pose.timestamp = t;
    pose.T_world_camera.R =
        LookRotation(heading + path[i].yaw_offset, path[i].pitch, path[i].roll) * ExpSO3(dr);
    pose.T_world_camera.t = path[i].position + dp;
  }
  return trajectory;
}

// -----------------------------------------------------------------------------------------------
// Sequences.

bool WriteSequence(const SyntheticRoom& room, const Trajectory& trajectory,
                   const RenderOptions& options, const std::string& dir, std::string* error,
                   WriteSequenceStats* stats) {
  if (!options.Check(error)) return false;
  std::error_code ec;
  std::filesystem::create_directories(dir + "/rgb", ec);
  if (ec) {
    *error = "cannot create directory '" + dir + "/rgb': " + ec.message();
    return false;
  }
  const SequenceFileSink sink = [&dir](const std::string& name, const std::string& contents,
                                       std::string* sink_error) {
    return WriteFileAtomically(dir + "/" + name, contents, sink_error);
  };
  return WriteSequence(room, trajectory, options, sink, error, stats);
}

bool WriteSequence(const SyntheticRoom& room, const Trajectory& trajectory,
                   const RenderOptions& options, const SequenceFileSink& sink, std::string* error,
                   WriteSequenceStats* stats) {
  using Clock = std::chrono::steady_clock;
  if (!options.Check(error)) return false;
  WriteSequenceStats local_stats;
  std::string rgb_txt = "# timestamp filename\n";
  std::string groundtruth_txt = "# timestamp tx ty tz qx qy qz qw\n";
  std::vector<uchar> png;
  for (size_t i = 0; i < trajectory.size(); ++i) {
    const StampedPose& pose = trajectory[i];
    const Clock::time_point start = Clock::now();
    const cv::Mat image = room.Render(pose.T_world_camera, options, static_cast<int>(i));
    const Clock::time_point rendered = Clock::now();
    char name[32];
    std::snprintf(name, sizeof(name), "rgb/%06zu.png", i);
    if (!cv::imencode(".png", image, png)) {
      *error = std::string("cannot encode '") + name + "' as PNG";
      return false;
    }
    if (!sink(name, std::string(png.begin(), png.end()), error)) return false;
    local_stats.render_seconds += std::chrono::duration<double>(rendered - start).count();
    local_stats.write_seconds += std::chrono::duration<double>(Clock::now() - rendered).count();
    ++local_stats.frames;

    char line[256];
    std::snprintf(line, sizeof(line), "%.6f %s\n", pose.timestamp, name);
    rgb_txt += line;
    Eigen::Quaterniond q(pose.T_world_camera.R);
    q.normalize();
    if (q.w() < 0.0) q.coeffs() = -q.coeffs();
    const Eigen::Vector3d& t = pose.T_world_camera.t;
    std::snprintf(line, sizeof(line), "%.6f %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n", pose.timestamp,
                  t.x(), t.y(), t.z(), q.x(), q.y(), q.z(), q.w());
    groundtruth_txt += line;
  }
  const std::vector<double>& k = options.camera.params;
  std::string calibration = "%YAML:1.0\n";
  calibration += "width: " + std::to_string(options.width) + "\n";
  calibration += "height: " + std::to_string(options.height) + "\n";
  const char* kNames[] = {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"};
  for (int j = 0; j < PinholeRadTanModel::kNumParams; ++j) {
    calibration += std::string(kNames[j]) + ": " + FormatDouble(k[j]) + "\n";
  }
  if (!sink("rgb.txt", rgb_txt, error) || !sink("groundtruth.txt", groundtruth_txt, error) ||
      !sink("calibration.yaml", calibration, error)) {
    return false;
  }
  if (stats != nullptr) *stats = local_stats;
  return true;
}

}  // namespace rba
