#include "frontend/synthetic_renderer.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "rba/camera.h"
#include "rba/se3.h"
#include "rba/stamped_pose.h"

namespace rba {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180;
constexpr RenderScenario kRoomScenarios[] = {RenderScenario::kExplore, RenderScenario::kLoops,
                                             RenderScenario::kTurn90, RenderScenario::kLong};
constexpr RenderScenario kAllScenarios[] = {RenderScenario::kExplore, RenderScenario::kLoops,
                                            RenderScenario::kTurn90,  RenderScenario::kLong,
                                            RenderScenario::kDrive,   RenderScenario::kKidnap};

RenderOptions SmallOptions(uint64_t seed = 1, RenderScene scene = RenderScene::kRoom) {
  RenderOptions options = DefaultRenderOptions(320, 240);
  options.seed = seed;
  options.scene = scene;
  return options;
}

// The street at 320 x 240, built once per test process (~1.5 s).
const SyntheticRoom& SmallStreet() {
  static const SyntheticRoom street(SmallOptions(1, RenderScene::kStreet));
  return street;
}

int CountDifferentPixels(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat diff;
  cv::compare(a, b, diff, cv::CMP_NE);
  return cv::countNonZero(diff);
}

double MeanAbsDifference(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat diff;
  cv::absdiff(a, b, diff);
  return cv::mean(diff)[0];
}

// Yaw of the optical axis (from +x towards +y), rad.
double Yaw(const Rigid3d& T_world_camera) {
  const Eigen::Vector3d forward = T_world_camera.R.col(2);
  return std::atan2(forward.y(), forward.x());
}

double WrapAngle(double a) { return std::atan2(std::sin(a), std::cos(a)); }

double RotationAngle(const Eigen::Matrix3d& R) { return LogSO3(R).norm(); }

// The nearest face along a ray by brute force over every face's plane and rectangle: a route
// independent of the renderer's slab tests and culling.
bool BruteForceCast(const SyntheticRoom& room, const Eigen::Vector3d& c, const Eigen::Vector3d& d,
                    double* t_best, int* face_best) {
  *t_best = std::numeric_limits<double>::infinity();
  *face_best = -1;
  const std::vector<SceneFace>& faces = room.faces();
  for (size_t f = 0; f < faces.size(); ++f) {
    const SceneFace& face = faces[f];
    const double nd = face.normal.dot(d);
    if (nd >= 0.0) continue;  // Seen from behind or edge-on.
    const double t = face.normal.dot(face.origin - c) / nd;
    if (t <= 0.0 || t >= *t_best) continue;
    const Eigen::Vector3d q = c + t * d - face.origin;
    const double a = q.dot(face.u_axis);
    const double b = q.dot(face.v_axis);
    if (a < 0.0 || a > face.u_size || b < 0.0 || b > face.v_size) continue;
    *t_best = t;
    *face_best = static_cast<int>(f);
  }
  return *face_best >= 0;
}

TEST(RenderOptionsTest, CheckRejectsBadValues) {
  std::string error;
  EXPECT_TRUE(RenderOptions().Check(&error)) << error;
  RenderOptions options;
  options.supersample = 0;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_EQ(error, "supersample must be in [1, 4], got 0");
  options = RenderOptions();
  options.camera = Camera::Bal(500, 0, 0);
  EXPECT_FALSE(options.Check(&error));
  EXPECT_EQ(error, "the renderer needs a pinhole_radtan camera with 8 parameters");
  options = RenderOptions();
  options.noise_sigma = -1;
  EXPECT_FALSE(options.Check(&error));
}

TEST(RenderOptionsTest, DefaultOptionsScaleTheCamera) {
  const RenderOptions full = DefaultRenderOptions(640, 480);
  EXPECT_EQ(full.camera.params, RenderOptions().camera.params);
  const RenderOptions small = DefaultRenderOptions(320, 240);
  EXPECT_EQ(small.width, 320);
  EXPECT_DOUBLE_EQ(small.camera.params[0], 225.0);
  EXPECT_DOUBLE_EQ(small.camera.params[2], 159.5);
  EXPECT_DOUBLE_EQ(small.camera.params[3], 119.5);
}

TEST(RenderScenarioTest, ParsesEveryName) {
  for (RenderScenario scenario : kAllScenarios) {
    RenderScenario parsed = RenderScenario::kLong;
    if (scenario == RenderScenario::kLong) parsed = RenderScenario::kExplore;
    ASSERT_TRUE(ParseRenderScenario(RenderScenarioName(scenario), &parsed));
    EXPECT_EQ(parsed, scenario);
  }
  RenderScenario untouched = RenderScenario::kTurn90;
  EXPECT_FALSE(ParseRenderScenario("loop", &untouched));
  EXPECT_FALSE(ParseRenderScenario("", &untouched));
  EXPECT_FALSE(ParseRenderScenario("street", &untouched));
  EXPECT_EQ(untouched, RenderScenario::kTurn90);
}

TEST(RenderScenarioTest, SceneAndFrameRateFollowTheScenario) {
  for (RenderScenario scenario : kRoomScenarios) {
    EXPECT_EQ(ScenarioScene(scenario), RenderScene::kRoom) << RenderScenarioName(scenario);
    EXPECT_EQ(ScenarioFrameRate(scenario), 30.0) << RenderScenarioName(scenario);
  }
  EXPECT_EQ(ScenarioScene(RenderScenario::kDrive), RenderScene::kStreet);
  EXPECT_EQ(ScenarioFrameRate(RenderScenario::kDrive), 10.0);
  EXPECT_EQ(DefaultFrameCount(RenderScenario::kDrive), 300);
  EXPECT_STREQ(RenderScenarioName(RenderScenario::kDrive), "drive");
  EXPECT_STREQ(RenderSceneName(RenderScene::kStreet), "street");
  EXPECT_EQ(RenderOptions().scene, RenderScene::kRoom);
}

TEST(SyntheticRoomTest, SameSeedSameBytesOtherSeedOtherImage) {
  RenderOptions options = SmallOptions(7);
  options.noise_sigma = 1.0;
  const SyntheticRoom a(options);
  const SyntheticRoom b(options);
  const Trajectory trajectory = MakeTrajectory(RenderScenario::kExplore, 40);
  for (int i : {0, 39}) {
    const cv::Mat image_a = a.Render(trajectory[i].T_world_camera, i);
    const cv::Mat image_b = b.Render(trajectory[i].T_world_camera, i);
    ASSERT_EQ(image_a.type(), CV_8UC1);
    ASSERT_EQ(image_a.size(), cv::Size(320, 240));
    EXPECT_EQ(CountDifferentPixels(image_a, image_b), 0) << "frame " << i;
  }
  // The noise stream follows the frame index.
  const Rigid3d& pose = trajectory[0].T_world_camera;
  const double noise_only = MeanAbsDifference(a.Render(pose, 0), a.Render(pose, 1));
  EXPECT_GT(noise_only, 0.3);
  EXPECT_LT(noise_only, 2.0);

  options.seed = 8;
  const SyntheticRoom c(options);
  EXPECT_GT(MeanAbsDifference(a.Render(pose, 0), c.Render(pose, 0)), 15.0);
}

TEST(SyntheticRoomTest, OtherOptionsRenderLikeARoomBuiltWithThem) {
  const SyntheticRoom room(SmallOptions(3));
  RenderOptions other = DefaultRenderOptions(200, 150);
  other.seed = 3;
  other.supersample = 3;
  const SyntheticRoom direct(other);
  const Rigid3d pose = MakeTrajectory(RenderScenario::kLoops, 50)[49].T_world_camera;
  EXPECT_EQ(CountDifferentPixels(room.Render(pose, other, 0), direct.Render(pose, 0)), 0);
}

TEST(SyntheticRoomTest, SupersamplingChangesOnlyEdgePixels) {
  RenderOptions options = SmallOptions(1);
  options.supersample = 1;
  const SyntheticRoom room(options);
  RenderOptions supersampled = options;
  supersampled.supersample = 2;
  const Rigid3d pose = MakeTrajectory(RenderScenario::kExplore, 1)[0].T_world_camera;
  const int changed =
      CountDifferentPixels(room.Render(pose, 0), room.Render(pose, supersampled, 0));
  EXPECT_GT(changed, 100);  // Box silhouettes and room corners are in view.
  EXPECT_LT(changed, 320 * 240 / 10);
}

TEST(SyntheticRoomTest, DepthAgreesWithGeometry) {
  const SyntheticRoom small_room(SmallOptions());
  std::mt19937 rng(42);
  std::uniform_int_distribution<int> column(0, 319), row(0, 239);
  std::uniform_real_distribution<double> sub(-0.5, 0.5);
  int box_hits = 0;
  int street_box_hits = 0;
  for (RenderScenario scenario : kAllScenarios) {
    const bool street = ScenarioScene(scenario) == RenderScene::kStreet;
    const SyntheticRoom& room = street ? SmallStreet() : small_room;
    const Camera& camera = room.options().camera;
    const Trajectory trajectory = MakeTrajectory(scenario);
    for (size_t index : {size_t{0}, trajectory.size() / 3, trajectory.size() - 1}) {
      const Rigid3d& T_world_camera = trajectory[index].T_world_camera;
      const cv::Mat depth = room.RenderDepth(T_world_camera);
      ASSERT_EQ(depth.type(), CV_64FC1);
      for (int k = 0; k < 200; ++k) {
        const Eigen::Vector2d pixel(column(rng), row(rng));
        const double z = depth.at<double>(static_cast<int>(pixel.y()), static_cast<int>(pixel.x()));
        ASSERT_GT(z, 0.0);
        Eigen::Vector2d xy;
        ASSERT_TRUE(camera.Unproject(pixel, &xy));
        const Eigen::Vector3d p_camera = z * Eigen::Vector3d(xy.x(), xy.y(), 1.0);
        Eigen::Vector2d reprojected;
        ASSERT_TRUE(camera.Project(p_camera, &reprojected));
        EXPECT_LT((reprojected - pixel).norm(), 1e-6);
        // The point is the nearest surface point along the ray, by brute force.
        const Eigen::Vector3d d = T_world_camera.R * Eigen::Vector3d(xy.x(), xy.y(), 1.0);
        double t;
        int face;
        ASSERT_TRUE(BruteForceCast(room, T_world_camera.t, d, &t, &face));
        EXPECT_NEAR(z, t, 1e-9 * t) << RenderScenarioName(scenario) << " frame " << index;
        const Eigen::Vector3d p_world = T_world_camera * p_camera;
        const SceneFace& f = room.faces()[face];
        EXPECT_NEAR(f.normal.dot(p_world - f.origin), 0.0, 1e-9);
        if (f.box >= 0) ++(street ? street_box_hits : box_hits);

        // Sub-pixel depth through Depth().
        const Eigen::Vector2d subpixel = pixel + Eigen::Vector2d(sub(rng), sub(rng));
        double z_sub;
        ASSERT_TRUE(room.Depth(T_world_camera, subpixel, &z_sub));
        ASSERT_TRUE(camera.Unproject(subpixel, &xy));
        ASSERT_TRUE(camera.Project(z_sub * Eigen::Vector3d(xy.x(), xy.y(), 1.0), &reprojected));
        EXPECT_LT((reprojected - subpixel).norm(), 1e-6);
      }
    }
  }
  EXPECT_GT(box_hits, 200);
  EXPECT_GT(street_box_hits, 30);
}

TEST(SyntheticRoomTest, PhotometricConsistencyAcrossViews) {
  const SyntheticRoom room(SmallOptions());
  const Camera& camera = room.options().camera;
  const Trajectory trajectory = MakeTrajectory(RenderScenario::kExplore, 40);
  const Rigid3d& T_w_a = trajectory[0].T_world_camera;
  const Rigid3d& T_w_b = trajectory[15].T_world_camera;  // ~20 cm and ~several degrees away.
  const cv::Mat image_a = room.Render(T_w_a, 0);
  const cv::Mat image_b = room.Render(T_w_b, 15);
  const cv::Mat depth_a = room.RenderDepth(T_w_a);
  const Rigid3d T_b_a = T_w_b.Inverse() * T_w_a;
  auto bilinear = [](const cv::Mat& image, const Eigen::Vector2d& p) {
    const int x0 = static_cast<int>(p.x()), y0 = static_cast<int>(p.y());
    const double fx = p.x() - x0, fy = p.y() - y0;
    auto at = [&](int x, int y) { return static_cast<double>(image.at<uint8_t>(y, x)); };
    return (1 - fy) * ((1 - fx) * at(x0, y0) + fx * at(x0 + 1, y0)) +
           fy * ((1 - fx) * at(x0, y0 + 1) + fx * at(x0 + 1, y0 + 1));
  };
  std::vector<double> right, wrong;
  for (int v = 4; v < 236; v += 3) {
    for (int u = 4; u < 316; u += 3) {
      // Away from depth discontinuities.
      const double z = depth_a.at<double>(v, u);
      bool smooth = true;
      for (int dv = -2; dv <= 2 && smooth; ++dv) {
        for (int du = -2; du <= 2 && smooth; ++du) {
          smooth = std::abs(depth_a.at<double>(v + dv, u + du) - z) < 0.02 * z;
        }
      }
      if (!smooth) continue;
      Eigen::Vector2d xy;
      ASSERT_TRUE(camera.Unproject(Eigen::Vector2d(u, v), &xy));
      const Eigen::Vector3d p_b = T_b_a * (z * Eigen::Vector3d(xy.x(), xy.y(), 1.0));
      Eigen::Vector2d pixel_b;
      if (!camera.Project(p_b, &pixel_b) || pixel_b.x() < 3 || pixel_b.y() < 3 ||
          pixel_b.x() > 316 || pixel_b.y() > 236) {
        continue;
      }
      double z_b;  // Visible in b: nothing in front of the point.
      if (!room.Depth(T_w_b, pixel_b, &z_b) || std::abs(z_b - p_b.z()) > 1e-3 * z_b) continue;
      const double a_value = image_a.at<uint8_t>(v, u);
      right.push_back(std::abs(a_value - bilinear(image_b, pixel_b)));
      wrong.push_back(std::abs(a_value - bilinear(image_b, pixel_b + Eigen::Vector2d(2.0, 1.0))));
    }
  }
  ASSERT_GT(right.size(), 3000u);
  auto percentile = [](std::vector<double> values, double q) {
    std::sort(values.begin(), values.end());
    return values[static_cast<size_t>(q * (values.size() - 1))];
  };
  const double median = percentile(right, 0.5);
  EXPECT_LT(median, 3.0);
  EXPECT_LT(percentile(right, 0.9), 12.0);
  // A two-pixel error in the correspondence is clearly worse.
  EXPECT_GT(percentile(wrong, 0.5), 2.0 * median);
}

TEST(SyntheticRoomTest, EveryScenarioHasRichTexture) {
  const SyntheticRoom room{RenderOptions()};
  for (RenderScenario scenario : kRoomScenarios) {
    const Trajectory trajectory = MakeTrajectory(scenario);
    for (size_t index : {size_t{0}, trajectory.size() / 2}) {
      const cv::Mat image = room.Render(trajectory[index].T_world_camera, 0);
      std::vector<cv::KeyPoint> corners;
      cv::FAST(image, corners, 20, true);
      EXPECT_GE(corners.size(), 300u) << RenderScenarioName(scenario) << " frame " << index;
    }
  }
}

TEST(SyntheticRoomTest, IsFree) {
  const SyntheticRoom room(SmallOptions());
  EXPECT_TRUE(room.IsFree(Eigen::Vector3d(2.0, 1.5, 1.5), 0.3));
  EXPECT_FALSE(room.IsFree(Eigen::Vector3d(2.0, 1.5, 1.5), 1.6));    // Near the floor.
  EXPECT_FALSE(room.IsFree(Eigen::Vector3d(-0.1, 1.5, 1.5), 0.0));   // Outside the room.
  EXPECT_FALSE(room.IsFree(Eigen::Vector3d(3.55, 2.65, 0.5), 0.0));  // Inside the first box.
  EXPECT_FALSE(room.IsFree(Eigen::Vector3d(3.55, 2.65, 1.1), 0.2));  // Just above it.
  EXPECT_TRUE(room.IsFree(Eigen::Vector3d(3.55, 2.65, 1.3), 0.2));
  EXPECT_EQ(room.num_boxes(), 8);
  EXPECT_EQ(room.faces().size(), 6u + 5u * 8u);
}

TEST(TrajectoryTest, TimestampsSmoothAndFree) {
  const SyntheticRoom room(SmallOptions());
  for (RenderScenario scenario : kRoomScenarios) {
    SCOPED_TRACE(RenderScenarioName(scenario));
    const Trajectory trajectory = MakeTrajectory(scenario);
    ASSERT_EQ(static_cast<int>(trajectory.size()), DefaultFrameCount(scenario));
    for (size_t i = 0; i < trajectory.size(); ++i) {
      const Rigid3d& T = trajectory[i].T_world_camera;
      EXPECT_DOUBLE_EQ(trajectory[i].timestamp, i / 30.0);
      EXPECT_LT((T.R.transpose() * T.R - Eigen::Matrix3d::Identity()).norm(), 1e-12);
      EXPECT_NEAR(T.R.determinant(), 1.0, 1e-12);
      EXPECT_TRUE(room.IsFree(T.t, 0.3)) << "frame " << i << " at " << T.t.transpose();
      if (i == 0) continue;
      const Rigid3d& previous = trajectory[i - 1].T_world_camera;
      const double step = (T.t - previous.t).norm();
      EXPECT_GT(step, 0.004) << "frame " << i;
      EXPECT_LT(step, 0.03) << "frame " << i;
      EXPECT_LT(RotationAngle(previous.R.transpose() * T.R), 3.5 * kPi / 180) << "frame " << i;
    }
    // A sideways start: over the first 20 frames the camera moves mostly along its own x axis.
    const Rigid3d& T0 = trajectory[0].T_world_camera;
    const Eigen::Vector3d move = T0.R.transpose() * (trajectory[20].T_world_camera.t - T0.t);
    EXPECT_GT(move.norm(), 0.2);
    EXPECT_GT(std::abs(move.x()), 0.7 * move.norm());
  }
}

TEST(TrajectoryTest, ViewsKeepTheirDistance) {
  const SyntheticRoom small_room(SmallOptions());
  for (RenderScenario scenario : kAllScenarios) {
    SCOPED_TRACE(RenderScenarioName(scenario));
    const SyntheticRoom& room =
        ScenarioScene(scenario) == RenderScene::kStreet ? SmallStreet() : small_room;
    const Trajectory trajectory = MakeTrajectory(scenario);
    for (size_t i = 0; i < trajectory.size(); i += 10) {
      const Rigid3d& T = trajectory[i].T_world_camera;
      std::vector<double> ranges;
      for (int v = 0; v < 240; v += 30) {
        for (int u = 0; u < 320; u += 32) {
          double z;
          ASSERT_TRUE(room.Depth(T, Eigen::Vector2d(u, v), &z));
          ranges.push_back(z);
        }
      }
      std::sort(ranges.begin(), ranges.end());
      EXPECT_GT(ranges.front(), 0.5) << "frame " << i;
      EXPECT_GT(ranges[ranges.size() / 2], 1.0) << "frame " << i;
    }
  }
}

// The kidnap: smooth and free but for one jump, after the first quarter, to views the first
// quarter never had (every view direction over 80 degrees from each of its, beyond the
// 71-degree horizontal field of view), and back: the last
// quarter repeats the first's poses, and the half turn before it ends where they start.
TEST(TrajectoryTest, KidnapJumpsOnceToAnUnseenPlaceAndComesBack) {
  const SyntheticRoom room(SmallOptions());
  const Trajectory trajectory = MakeTrajectory(RenderScenario::kKidnap);
  ASSERT_EQ(trajectory.size(), 480u);
  EXPECT_EQ(DefaultFrameCount(RenderScenario::kKidnap), 480);
  EXPECT_EQ(ScenarioScene(RenderScenario::kKidnap), RenderScene::kRoom);
  EXPECT_EQ(ScenarioFrameRate(RenderScenario::kKidnap), 30.0);
  std::vector<int> jumps;
  for (size_t i = 0; i < trajectory.size(); ++i) {
    const Rigid3d& T = trajectory[i].T_world_camera;
    EXPECT_DOUBLE_EQ(trajectory[i].timestamp, i / 30.0);
    EXPECT_TRUE(room.IsFree(T.t, 0.3)) << "frame " << i << " at " << T.t.transpose();
    if (i == 0) continue;
    const Rigid3d& previous = trajectory[i - 1].T_world_camera;
    const double step = (T.t - previous.t).norm();
    if (step > 0.03) {
      jumps.push_back(static_cast<int>(i));
      EXPECT_GT(step, 1.0);
      continue;
    }
    EXPECT_GT(step, 0.001) << "frame " << i;
    EXPECT_LT(RotationAngle(previous.R.transpose() * T.R), 3.5 * kPi / 180) << "frame " << i;
  }
  EXPECT_EQ(jumps, std::vector<int>{120});
  for (int i = 120; i < 240; ++i) {  // The walk along the unseen wall.
    const Eigen::Vector3d forward = trajectory[i].T_world_camera.R.col(2);
    for (int j = 0; j < 120; ++j) {
      EXPECT_LT(forward.dot(trajectory[j].T_world_camera.R.col(2)), std::cos(80 * kPi / 180))
          << i << " " << j;
    }
  }
  for (int i = 0; i < 120; ++i) {
    const Rigid3d& start = trajectory[i].T_world_camera;
    const Rigid3d& back = trajectory[360 + i].T_world_camera;
    EXPECT_LT((back.t - start.t).norm(), 1e-12) << i;
    EXPECT_LT(RotationAngle(start.R.transpose() * back.R), 1e-9) << i;
  }
}

TEST(TrajectoryTest, Turn90TurnsNinetyDegreesInOneSecond) {
  const Trajectory trajectory = MakeTrajectory(RenderScenario::kTurn90);
  const double yaw0 = Yaw(trajectory.front().T_world_camera);
  const double total = WrapAngle(Yaw(trajectory.back().T_world_camera) - yaw0);
  EXPECT_NEAR(std::abs(total) * 180 / kPi, 90.0, 3.0);
  int first = -1, last = -1;  // Frames where the turn passes 5 and 85 degrees.
  for (size_t i = 0; i < trajectory.size(); ++i) {
    const double turned = std::abs(WrapAngle(Yaw(trajectory[i].T_world_camera) - yaw0));
    if (first < 0 && turned > 5 * kPi / 180) first = static_cast<int>(i);
    if (last < 0 && turned > 85 * kPi / 180) last = static_cast<int>(i);
  }
  ASSERT_GE(first, 0);
  ASSERT_GE(last, 0);
  EXPECT_LE(last - first, 32);
  // Straight before and after: the heading is constant to the jitter.
  EXPECT_LT(std::abs(WrapAngle(Yaw(trajectory[first - 20].T_world_camera) - yaw0)), 0.01);
}

TEST(TrajectoryTest, LoopsRevisitTheStart) {
  const Trajectory trajectory = MakeTrajectory(RenderScenario::kLoops);
  ASSERT_EQ(trajectory.size(), 3u * 540u);  // Three laps of 540 frames.
  const Rigid3d& start = trajectory[0].T_world_camera;
  double farthest = 0.0;
  for (const StampedPose& pose : trajectory) {
    farthest = std::max(farthest, (pose.T_world_camera.t - start.t).norm());
  }
  EXPECT_GT(farthest, 2.5);
  // Each lap starts where the first did, up to the jitter.
  for (int lap : {1, 2}) {
    const Rigid3d& T = trajectory[lap * 540].T_world_camera;
    EXPECT_LT((T.t - start.t).norm(), 0.01) << "lap " << lap;
    EXPECT_LT(RotationAngle(start.R.transpose() * T.R), 0.5 * kPi / 180) << "lap " << lap;
  }
}

TEST(TrajectoryTest, LongIsLongAndStaysInside) {
  const SyntheticRoom room(SmallOptions());
  const Trajectory trajectory = MakeTrajectory(RenderScenario::kLong);
  ASSERT_GE(trajectory.size(), 3000u);
  double length = 0.0;
  for (size_t i = 0; i < trajectory.size(); ++i) {
    EXPECT_TRUE(room.IsFree(trajectory[i].T_world_camera.t, 0.5)) << "frame " << i;
    if (i > 0) {
      length += (trajectory[i].T_world_camera.t - trajectory[i - 1].T_world_camera.t).norm();
    }
  }
  EXPECT_GT(length, 40.0);
  EXPECT_EQ(MakeTrajectory(RenderScenario::kLong, 100).size(), 100u);
}

// The direction of travel at frame i (central differences of the positions), yaw in rad.
double TravelYaw(const Trajectory& trajectory, size_t i) {
  const size_t a = i == 0 ? 0 : i - 1;
  const size_t b = std::min(i + 1, trajectory.size() - 1);
  const Eigen::Vector3d step = trajectory[b].T_world_camera.t - trajectory[a].T_world_camera.t;
  return std::atan2(step.y(), step.x());
}

TEST(TrajectoryTest, DriveIsALevelForwardCameraAtTenHertzAndOneMetrePerFrame) {
  const Trajectory trajectory = MakeTrajectory(RenderScenario::kDrive);
  ASSERT_EQ(trajectory.size(), 300u);
  for (size_t i = 0; i < trajectory.size(); ++i) {
    const Rigid3d& T = trajectory[i].T_world_camera;
    EXPECT_DOUBLE_EQ(trajectory[i].timestamp, i / 10.0);
    EXPECT_NEAR(T.R.determinant(), 1.0, 1e-12);
    EXPECT_NEAR(T.t.z(), 1.5, 0.01) << "frame " << i;
    // Level: the optical axis and the image rows are horizontal.
    EXPECT_LT(std::abs(T.R.col(2).z()), std::sin(0.5 * kDeg)) << "frame " << i;
    EXPECT_LT(std::abs(T.R.col(0).z()), std::sin(0.5 * kDeg)) << "frame " << i;
    // Looking where it goes.
    EXPECT_LT(std::abs(WrapAngle(Yaw(T) - TravelYaw(trajectory, i))), 0.5 * kDeg) << "frame " << i;
    if (i == 0) continue;
    const double step = (T.t - trajectory[i - 1].T_world_camera.t).norm();
    EXPECT_NEAR(step, 1.0, 0.01) << "frame " << i;
    // In the camera frame, the motion is forward.
    const Eigen::Vector3d move = T.R.transpose() * (T.t - trajectory[i - 1].T_world_camera.t);
    EXPECT_GT(move.z(), 0.99 * step) << "frame " << i;
  }
  // Shorter drives are the start of the default one; longer ones drive the same route slower.
  const Trajectory start = MakeTrajectory(RenderScenario::kDrive, 50);
  ASSERT_EQ(start.size(), 50u);
  for (size_t i = 0; i < start.size(); ++i) {
    EXPECT_LT((start[i].T_world_camera.t - trajectory[i].T_world_camera.t).norm(), 1e-12);
  }
  const Trajectory slow = MakeTrajectory(RenderScenario::kDrive, 600);
  ASSERT_EQ(slow.size(), 600u);
  EXPECT_NEAR((slow[1].T_world_camera.t - slow[0].T_world_camera.t).norm(), 299.0 / 599, 0.01);
  EXPECT_LT((slow.back().T_world_camera.t - trajectory.back().T_world_camera.t).norm(), 0.01);
  EXPECT_DOUBLE_EQ(slow.back().timestamp, 59.9);
}

TEST(TrajectoryTest, DriveTurnsLeftTwiceByNinetyDegreesInThreeSeconds) {
  const Trajectory trajectory = MakeTrajectory(RenderScenario::kDrive);
  // Runs of frames in which the direction of travel turns by more than 0.2 deg per frame.
  struct Turn {
    size_t first, last;
    double angle;
  };
  std::vector<Turn> turns;
  std::vector<double> turn_rates(trajectory.size(), 0.0);
  double total = 0.0;
  for (size_t i = 1; i < trajectory.size(); ++i) {
    const double turn = WrapAngle(TravelYaw(trajectory, i) - TravelYaw(trajectory, i - 1));
    turn_rates[i] = turn;
    total += turn;
    if (std::abs(turn) < 0.2 * kDeg) continue;
    if (turns.empty() || turns.back().last + 1 != i) turns.push_back({i, i, 0.0});
    turns.back().last = i;
    turns.back().angle += turn;
  }
  // Straight elsewhere (beyond the turns' first and last slow frames), to the jitter.
  for (size_t i = 1; i < trajectory.size(); ++i) {
    const bool near_a_turn = std::any_of(turns.begin(), turns.end(), [&](const Turn& turn) {
      return i + 2 >= turn.first && i <= turn.last + 2;
    });
    if (!near_a_turn) {
      EXPECT_LT(std::abs(turn_rates[i]), 0.15 * kDeg) << "frame " << i;
    }
  }
  EXPECT_NEAR(total / kDeg, 180.0, 0.5);
  ASSERT_EQ(turns.size(), 2u);
  for (const Turn& turn : turns) {
    SCOPED_TRACE("turn from frame " + std::to_string(turn.first));
    EXPECT_NEAR(turn.angle / kDeg, 90.0, 1.0);  // Left: counter-clockwise seen from above.
    const size_t frames = turn.last - turn.first + 1;
    EXPECT_GE(frames, 24u);  // ~3 s at 10 Hz; the yaw rate is small at either end.
    EXPECT_LE(frames, 31u);
  }
  EXPECT_GT(turns[1].first - turns[0].last, 60u);  // A straight between them.
  // The camera's yaw follows: 180 deg from the first frame to the last.
  const double yaw_change =
      WrapAngle(Yaw(trajectory.back().T_world_camera) - Yaw(trajectory.front().T_world_camera));
  EXPECT_NEAR(std::abs(yaw_change) / kDeg, 180.0, 0.5);
}

TEST(TrajectoryTest, DriveStaysInTheStreet) {
  const SyntheticRoom& street = SmallStreet();
  for (int n : {300, 1000}) {
    const Trajectory trajectory = MakeTrajectory(RenderScenario::kDrive, n);
    for (size_t i = 0; i < trajectory.size(); ++i) {
      // 1.5 m above the road, at least 1.2 m from every facade and object.
      EXPECT_TRUE(street.IsFree(trajectory[i].T_world_camera.t, 1.2))
          << "frame " << i << " of " << n << " at " << trajectory[i].T_world_camera.t.transpose();
    }
  }
}

TEST(SyntheticStreetTest, IsFreeAndLayout) {
  const SyntheticRoom& street = SmallStreet();
  EXPECT_EQ(street.scene(), RenderScene::kStreet);
  EXPECT_TRUE(street.IsFree(Eigen::Vector3d(20.0, 0.0, 1.5), 1.0));
  EXPECT_FALSE(street.IsFree(Eigen::Vector3d(20.0, 0.0, 1.5), 1.6));   // Near the road.
  EXPECT_FALSE(street.IsFree(Eigen::Vector3d(40.0, 40.0, 1.5), 0.0));  // In the block.
  EXPECT_FALSE(street.IsFree(Eigen::Vector3d(20.0, 0.0, 12.5), 0.0));  // Above the roofs.
  EXPECT_FALSE(street.IsFree(Eigen::Vector3d(20.0, 9.0, 1.5), 0.6));   // By the left facade.
  ASSERT_GT(street.num_boxes(), 60);
  const size_t num_scene_faces = street.faces().size() - 5u * street.num_boxes();
  EXPECT_GT(num_scene_faces, 40u);
  for (size_t f = 0; f < street.faces().size(); ++f) {
    EXPECT_EQ(street.faces()[f].box >= 0, f >= num_scene_faces) << "face " << f;
  }
  // Inside an object: the centre of the first box's top.
  const SceneFace& top = street.faces()[num_scene_faces + 4];
  const Eigen::Vector3d centre =
      top.origin + 0.5 * top.u_size * top.u_axis + 0.5 * top.v_size * top.v_axis;
  EXPECT_FALSE(street.IsFree(centre - Eigen::Vector3d(0, 0, 0.1), 0.0));
  EXPECT_TRUE(street.IsFree(centre + Eigen::Vector3d(0, 0, 0.5), 0.3));
}

// Every 10th frame of the drive at 320 x 240: corners everywhere, every ray hits the street
// (no gap to see through), nothing closer than the road ahead, and surfaces at several depths:
// facades and objects near the camera and facades far down the street.
TEST(SyntheticStreetTest, EveryTenthFrameIsTexturedAndDeep) {
  const SyntheticRoom& street = SmallStreet();
  const Camera& camera = street.options().camera;
  const Trajectory trajectory = MakeTrajectory(RenderScenario::kDrive);
  int frames_with_near_objects = 0;
  int frames_with_far_facades = 0;
  int num_frames = 0;
  for (size_t i = 0; i < trajectory.size(); i += 10) {
    SCOPED_TRACE("frame " + std::to_string(i));
    ++num_frames;
    const Rigid3d& T = trajectory[i].T_world_camera;
    const cv::Mat image = street.Render(T, static_cast<int>(i));
    std::vector<cv::KeyPoint> corners;
    cv::FAST(image, corners, 20, true);
    EXPECT_GE(corners.size(), 250u);
    cv::Scalar mean, deviation;
    cv::meanStdDev(image, mean, deviation);
    EXPECT_GT(deviation[0], 30.0);

    const cv::Mat depth = street.RenderDepth(T);
    EXPECT_EQ(cv::countNonZero(depth <= 0.0), 0);
    double min_depth;
    cv::minMaxLoc(depth, &min_depth);
    EXPECT_GT(min_depth, 2.0);

    // What the rays of every 4th pixel hit: facades, end walls and objects (not the road or
    // the sky), near and far.
    int near = 0, far = 0, very_far = 0, near_objects = 0, samples = 0;
    for (int v = 0; v < 240; v += 4) {
      for (int u = 0; u < 320; u += 4) {
        Eigen::Vector2d xy;
        ASSERT_TRUE(camera.Unproject(Eigen::Vector2d(u, v), &xy));
        double t;
        int face;
        ASSERT_TRUE(street.CastRay(T.t, T.R * Eigen::Vector3d(xy.x(), xy.y(), 1.0), &t, &face));
        ++samples;
        const SceneFace& f = street.faces()[face];
        if (f.box < 0 && std::abs(f.normal.z()) > 0.5) continue;
        ++(t < 15.0 ? near : far);
        if (t > 30.0) ++very_far;
        if (f.box >= 0 && t < 10.0) ++near_objects;
      }
    }
    EXPECT_GT(near, samples / 20);
    EXPECT_GT(far, samples / 20);
    if (near_objects > samples / 100) ++frames_with_near_objects;
    if (very_far > samples / 100) ++frames_with_far_facades;
  }
  EXPECT_EQ(num_frames, 30);
  // Not in every frame: in the turns the view is of the facades across the junction.
  EXPECT_GE(frames_with_near_objects, num_frames / 2);
  EXPECT_GE(frames_with_far_facades, num_frames * 2 / 3);
}

class WriteSequenceTest : public testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::TempDir() + "/synthetic_renderer_test_" + std::to_string(::getpid());
    std::filesystem::remove_all(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string dir_;
};

std::vector<std::string> DataLines(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::string> lines;
  std::string line;
  while (std::getline(in, line)) {
    if (!line.empty() && line[0] != '#') lines.push_back(line);
  }
  return lines;
}

TEST_F(WriteSequenceTest, WritesTumLayout) {
  const RenderOptions options = SmallOptions(5);
  const SyntheticRoom room(options);
  const Trajectory trajectory = MakeTrajectory(RenderScenario::kTurn90, 5);
  std::string error;
  WriteSequenceStats stats;
  ASSERT_TRUE(WriteSequence(room, trajectory, options, dir_, &error, &stats)) << error;
  EXPECT_EQ(stats.frames, 5);
  EXPECT_GT(stats.render_seconds, 0.0);

  int num_files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir_ + "/rgb")) {
    EXPECT_EQ(entry.path().extension(), ".png");
    ++num_files;
  }
  EXPECT_EQ(num_files, 5);

  const std::vector<std::string> rgb = DataLines(dir_ + "/rgb.txt");
  const std::vector<std::string> groundtruth = DataLines(dir_ + "/groundtruth.txt");
  ASSERT_EQ(rgb.size(), 5u);
  ASSERT_EQ(groundtruth.size(), 5u);
  EXPECT_EQ(rgb[0], "0.000000 rgb/000000.png");
  EXPECT_EQ(rgb[4], "0.133333 rgb/000004.png");
  for (int i = 0; i < 5; ++i) {
    std::istringstream line(groundtruth[i]);
    double timestamp, tx, ty, tz, qx, qy, qz, qw;
    ASSERT_TRUE(line >> timestamp >> tx >> ty >> tz >> qx >> qy >> qz >> qw);
    const Rigid3d& T = trajectory[i].T_world_camera;
    EXPECT_NEAR(timestamp, i / 30.0, 1e-6);
    EXPECT_LT((Eigen::Vector3d(tx, ty, tz) - T.t).norm(), 1e-8);
    const Eigen::Quaterniond q(qw, qx, qy, qz);
    EXPECT_NEAR(q.norm(), 1.0, 1e-8);
    EXPECT_LT((q.toRotationMatrix() - T.R).norm(), 1e-8);
    EXPECT_GE(qw, 0.0);
    // The PNG is the rendered frame, noise stream i.
    char name[64];
    std::snprintf(name, sizeof(name), "/rgb/%06d.png", i);
    const cv::Mat png = cv::imread(dir_ + name, cv::IMREAD_UNCHANGED);
    ASSERT_FALSE(png.empty()) << name;
    EXPECT_EQ(CountDifferentPixels(png, room.Render(T, i)), 0) << name;
  }

  cv::FileStorage calibration(dir_ + "/calibration.yaml", cv::FileStorage::READ);
  ASSERT_TRUE(calibration.isOpened());
  EXPECT_EQ(static_cast<int>(calibration["width"]), 320);
  EXPECT_EQ(static_cast<int>(calibration["height"]), 240);
  const char* names[] = {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"};
  for (int k = 0; k < 9; ++k) {
    EXPECT_EQ(static_cast<double>(calibration[names[k]]), options.camera.params[k]) << names[k];
  }
  // No temporary files remain.
  for (const auto& entry : std::filesystem::recursive_directory_iterator(dir_)) {
    EXPECT_EQ(entry.path().string().find(".tmp"), std::string::npos) << entry.path();
  }
}

TEST_F(WriteSequenceTest, ReportsAnUnwritableDirectory) {
  const RenderOptions options = SmallOptions();
  const SyntheticRoom room(options);
  std::filesystem::create_directories(dir_);
  std::ofstream(dir_ + "/file") << "x";  // A file where the directory should be.
  std::string error;
  EXPECT_FALSE(WriteSequence(room, MakeTrajectory(RenderScenario::kExplore, 2), options,
                             dir_ + "/file", &error));
  EXPECT_NE(error.find(dir_ + "/file/rgb"), std::string::npos) << error;
}

}  // namespace
}  // namespace rba
