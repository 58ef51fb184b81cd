#include "frontend/two_view_initializer.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include "rba/bundle_adjuster.h"

namespace rba {
namespace {

constexpr double kDegToRad = M_PI / 180.0;
constexpr double kRadToDeg = 180.0 / M_PI;
constexpr double kWidth = 752, kHeight = 480;

// EuRoC cam0's calibration.
Camera EurocCamera() {
  return Camera::PinholeRadTan(458.654, 457.296, 367.215, 248.375, -0.28340811, 0.07395907,
                               0.00019359, 1.76187114e-05);
}

bool InImage(const Eigen::Vector2d& uv) {
  return uv.x() >= 0 && uv.y() >= 0 && uv.x() < kWidth && uv.y() < kHeight;
}

Rigid3d Pose(const Eigen::Vector3d& rotation_deg, const Eigen::Vector3d& t) {
  return {ExpSO3(Eigen::Vector3d(rotation_deg * kDegToRad)), t};
}

double RotationErrorDeg(const Rigid3d& estimate, const Rigid3d& truth) {
  return LogSO3(Eigen::Matrix3d(estimate.R.transpose() * truth.R)).norm() * kRadToDeg;
}

double DirectionErrorDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const double c = a.normalized().dot(b.normalized());
  return std::acos(std::clamp(c, -1.0, 1.0)) * kRadToDeg;
}

struct Scene {
  Rigid3d T_first_second;
  std::vector<Eigen::Vector3d> points_first;
  std::vector<Eigen::Vector2d> pixels_first, pixels_second;
  std::vector<bool> outlier;
};

// num_points points seen by both cameras: a pixel of the first image, uniformly, at the depth
// that depth_of_ray gives its normalised ray [x, y, 1]; noisy pixels in both images and a
// fraction of the second image's replaced by uniform random pixels.
Scene MakeScene(const Rigid3d& T_first_second,
                const std::function<double(const Eigen::Vector3d&, std::mt19937*)>& depth_of_ray,
                double noise_px, double outlier_fraction, uint32_t seed, int num_points = 300) {
  const Camera camera = EurocCamera();
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(10, kWidth - 10), v(10, kHeight - 10);
  std::uniform_real_distribution<double> uniform(0, 1);
  std::normal_distribution<double> noise(0, noise_px);
  Scene scene;
  scene.T_first_second = T_first_second;
  const Rigid3d T_second_first = T_first_second.Inverse();
  while (static_cast<int>(scene.points_first.size()) < num_points) {
    Eigen::Vector2d x;
    const Eigen::Vector2d pixel(u(rng), v(rng));
    if (!camera.Unproject(pixel, &x)) continue;
    const Eigen::Vector3d ray(x.x(), x.y(), 1.0);
    const Eigen::Vector3d p = depth_of_ray(ray, &rng) * ray;
    Eigen::Vector2d uv1, uv2;
    if (!camera.Project(p, &uv1) || !camera.Project(T_second_first * p, &uv2) || !InImage(uv2)) {
      continue;
    }
    scene.points_first.push_back(p);
    scene.pixels_first.push_back(uv1 + Eigen::Vector2d(noise(rng), noise(rng)));
    const bool outlier = uniform(rng) < outlier_fraction;
    scene.outlier.push_back(outlier);
    scene.pixels_second.push_back(
        outlier ? Eigen::Vector2d(u(rng), v(rng))
                : Eigen::Vector2d(uv2 + Eigen::Vector2d(noise(rng), noise(rng))));
  }
  return scene;
}

double GeneralDepth(const Eigen::Vector3d&, std::mt19937* rng) {
  return std::uniform_real_distribution<double>(2.0, 6.0)(*rng);
}

// The general scene of the tests: 0.35 m mostly sideways, 4.4 deg of rotation.
Scene GeneralScene(uint32_t seed) {
  return MakeScene(Pose({1.0, -4.0, 1.5}, {0.35, 0.05, -0.08}), GeneralDepth,
                   /*noise_px=*/0.5, /*outlier_fraction=*/0.1, seed);
}

// A fronto-parallel-ish plane 3 m ahead (a wall, or a desk seen from above), tilted 20 deg
// about x and 10 deg about y.
double PlaneDepth(const Eigen::Vector3d& ray, std::mt19937*) {
  const Eigen::Vector3d normal =
      ExpSO3(Eigen::Vector3d(20 * kDegToRad, 10 * kDegToRad, 0)) * Eigen::Vector3d::UnitZ();
  return 3.0 * normal.z() / normal.dot(ray);  // normal . p = 3 normal_z.
}

// The checks shared by the scenes that must initialise.
void ExpectRecovered(const Scene& scene, const TwoViewResult& result, double max_rotation_deg,
                     double max_direction_deg) {
  ASSERT_TRUE(result.success) << result.reason;
  const double rotation_error = RotationErrorDeg(result.T_first_second, scene.T_first_second);
  const double direction_error = DirectionErrorDeg(result.T_first_second.t, scene.T_first_second.t);
  EXPECT_LT(rotation_error, max_rotation_deg);
  EXPECT_LT(direction_error, max_direction_deg);
  EXPECT_NEAR(result.T_first_second.t.norm(), 1.0, 1e-9);

  int valid_inliers = 0, valid_outliers = 0, num_good = 0;
  std::vector<double> depth_errors;
  const double scale = scene.T_first_second.t.norm();
  for (size_t i = 0; i < scene.outlier.size(); ++i) {
    if (scene.outlier[i]) {
      valid_outliers += result.valid[i];
      continue;
    }
    ++num_good;
    if (!result.valid[i]) continue;
    ++valid_inliers;
    depth_errors.push_back(
        std::abs(result.points_first[i].z() * scale - scene.points_first[i].z()) /
        scene.points_first[i].z());
  }
  ASSERT_FALSE(depth_errors.empty());
  std::nth_element(depth_errors.begin(), depth_errors.begin() + depth_errors.size() / 2,
                   depth_errors.end());
  const double median_depth_error = depth_errors[depth_errors.size() / 2];
  EXPECT_GT(valid_inliers, 0.85 * num_good);
  EXPECT_LE(valid_outliers, 3);
  EXPECT_LT(median_depth_error, 0.03);  // Scaled by the true baseline.
  EXPECT_EQ(result.num_valid, valid_inliers + valid_outliers);
  std::cout << result.model << ": rotation error " << rotation_error << " deg, direction error "
            << direction_error << " deg, " << valid_inliers << "/" << num_good
            << " good matches valid, " << valid_outliers << " outliers valid, median depth error "
            << median_depth_error << ", median parallax " << result.median_parallax_deg
            << " deg, scores H " << result.score_homography << " E " << result.score_essential
            << "\n";
}

TEST(TwoViewInitializerTest, GeneralSceneChoosesEssentialAndRecoversPose) {
  const Scene scene = GeneralScene(/*seed=*/7);
  const TwoViewResult result =
      InitializeTwoView(EurocCamera(), scene.pixels_first, scene.pixels_second, TwoViewOptions());
  EXPECT_EQ(result.model, "essential");
  ExpectRecovered(scene, result, 0.5, 2.0);
}

TEST(TwoViewInitializerTest, PlanarSceneChoosesHomographyAndRecoversPose) {
  const Scene scene = MakeScene(Pose({-1.5, 3.0, 0.5}, {-0.3, 0.08, 0.05}), PlaneDepth,
                                /*noise_px=*/0.5, /*outlier_fraction=*/0.1, /*seed=*/11);
  const TwoViewResult result =
      InitializeTwoView(EurocCamera(), scene.pixels_first, scene.pixels_second, TwoViewOptions());
  EXPECT_EQ(result.model, "homography");
  ExpectRecovered(scene, result, 0.5, 2.0);
}

TEST(TwoViewInitializerTest, CameraStandingStillDoesNotInitialise) {
  const struct {
    const char* name;
    Rigid3d T_first_second;
  } cases[] = {
      {"still", Rigid3d::Identity()},
      {"pure rotation", Pose({2.0, -5.0, 1.0}, Eigen::Vector3d::Zero())},
      {"tiny translation", Pose({0.0, 0.0, 0.0}, {0.003, 0.001, 0.0})},
  };
  for (const auto& c : cases) {
    for (auto* depth : {&GeneralDepth, &PlaneDepth}) {
      const Scene scene = MakeScene(c.T_first_second, depth, /*noise_px=*/0.3,
                                    /*outlier_fraction=*/0.1, /*seed=*/3);
      const TwoViewResult result = InitializeTwoView(EurocCamera(), scene.pixels_first,
                                                     scene.pixels_second, TwoViewOptions());
      EXPECT_FALSE(result.success) << c.name;
      EXPECT_NE(result.reason.find("parallax"), std::string::npos)
          << c.name << ": " << result.reason;
      EXPECT_LT(result.median_parallax_deg, 0.3) << c.name;
      std::cout << c.name << " (" << result.model << "): " << result.reason << "\n";
    }
  }
}

// Reprojection RMS of a result over its valid matches, in pixels (as the map before adjustment).
double ResultRms(const Camera& camera, const Scene& scene, const TwoViewResult& result) {
  const Rigid3d T_second_first = result.T_first_second.Inverse();
  double sum = 0.0;
  int count = 0;
  for (size_t i = 0; i < result.valid.size(); ++i) {
    if (!result.valid[i]) continue;
    Eigen::Vector2d uv1, uv2;
    EXPECT_TRUE(camera.Project(result.points_first[i], &uv1));
    EXPECT_TRUE(camera.Project(T_second_first * result.points_first[i], &uv2));
    sum +=
        (uv1 - scene.pixels_first[i]).squaredNorm() + (uv2 - scene.pixels_second[i]).squaredNorm();
    count += 2;
  }
  return std::sqrt(sum / count);
}

struct Adjusted {
  Map map;
  double rotation_error_before = 0, rotation_error_after = 0;
  double direction_error_before = 0, direction_error_after = 0;
};

Adjusted BuildAndCompare(const Scene& scene, const TwoViewResult& result) {
  Adjusted out;
  std::vector<int> landmark_of_match;
  std::string error;
  EXPECT_TRUE(BuildInitialMap(EurocCamera(), scene.pixels_first, scene.pixels_second, result,
                              &out.map, &landmark_of_match, &error))
      << error;
  EXPECT_EQ(out.map.num_keyframes(), 2u);
  if (out.map.num_keyframes() != 2u) return out;
  EXPECT_EQ(out.map.keyframe(1).parent, 0u);
  EXPECT_EQ(out.map.num_landmarks(), static_cast<size_t>(result.num_valid));
  EXPECT_EQ(out.map.num_measurements(), 2u * result.num_valid);
  EXPECT_EQ(landmark_of_match.size(), scene.pixels_first.size());
  for (size_t i = 0; i < landmark_of_match.size(); ++i) {
    EXPECT_EQ(landmark_of_match[i] >= 0, result.valid[i]) << i;
  }
  // The scale anchor holds |rho|.
  EXPECT_NEAR(out.map.keyframe(1).twist_parent_keyframe.head<3>().norm(),
              LogSE3(result.T_first_second).head<3>().norm(), 1e-9);
  const Rigid3d adjusted = out.map.T_a_b(0, 1);
  out.rotation_error_before = RotationErrorDeg(result.T_first_second, scene.T_first_second);
  out.rotation_error_after = RotationErrorDeg(adjusted, scene.T_first_second);
  out.direction_error_before = DirectionErrorDeg(result.T_first_second.t, scene.T_first_second.t);
  out.direction_error_after = DirectionErrorDeg(adjusted.t, scene.T_first_second.t);
  return out;
}

TEST(TwoViewInitializerTest, BundleAdjustedInitialMapFitsTheNoise) {
  const Scene scene = GeneralScene(/*seed=*/7);
  const TwoViewResult result =
      InitializeTwoView(EurocCamera(), scene.pixels_first, scene.pixels_second, TwoViewOptions());
  ASSERT_TRUE(result.success) << result.reason;
  const double rms_before = ResultRms(EurocCamera(), scene, result);
  const Adjusted adjusted = BuildAndCompare(scene, result);
  // 0.5 px per axis; each point's four coordinates fit three unknowns, which leaves about
  // 0.5^2 per point over its two measurements: rms ~ 0.5 / sqrt(2) = 0.35 px.
  const ReprojectionStats stats = ComputeReprojectionStats(adjusted.map);
  EXPECT_LT(stats.rms_px, 0.45);
  EXPECT_GT(stats.rms_px, 0.25);
  EXPECT_LT(stats.rms_px, rms_before);
  EXPECT_EQ(stats.behind_camera, 0u);
  // The initialiser's pose (Sampson-refined) is already near the maximum-likelihood one: the
  // adjustment keeps it at that level rather than necessarily improving it.
  EXPECT_LT(adjusted.rotation_error_after, 0.2);
  EXPECT_LT(adjusted.direction_error_after, 1.0);
  std::cout << "BA: rms " << rms_before << " -> " << stats.rms_px << " px; rotation error "
            << adjusted.rotation_error_before << " -> " << adjusted.rotation_error_after
            << " deg; direction error " << adjusted.direction_error_before << " -> "
            << adjusted.direction_error_after << " deg\n";
}

TEST(TwoViewInitializerTest, BundleAdjustmentPullsARoughPoseToTruth) {
  const Scene scene = GeneralScene(/*seed=*/7);
  TwoViewResult result =
      InitializeTwoView(EurocCamera(), scene.pixels_first, scene.pixels_second, TwoViewOptions());
  ASSERT_TRUE(result.success) << result.reason;
  // Rougher than an unrefined minimal-sample pose: 1 deg of rotation, 5 deg of direction.
  result.T_first_second.R =
      ExpSO3(Eigen::Vector3d(1.0 * kDegToRad, 0, 0)) * result.T_first_second.R;
  result.T_first_second.t =
      ExpSO3(Eigen::Vector3d(0, 0, 5.0 * kDegToRad)) * result.T_first_second.t;
  const Adjusted adjusted = BuildAndCompare(scene, result);
  EXPECT_GT(adjusted.rotation_error_before, 0.9);
  EXPECT_GT(adjusted.direction_error_before, 4.0);
  EXPECT_LT(adjusted.rotation_error_after, 0.2);
  EXPECT_LT(adjusted.direction_error_after, 1.0);
  const ReprojectionStats stats = ComputeReprojectionStats(adjusted.map);
  EXPECT_LT(stats.rms_px, 0.45);
  std::cout << "BA from a rough pose: rms " << stats.rms_px << " px; rotation error "
            << adjusted.rotation_error_before << " -> " << adjusted.rotation_error_after
            << " deg; direction error " << adjusted.direction_error_before << " -> "
            << adjusted.direction_error_after << " deg\n";
}

TEST(TwoViewInitializerTest, BuildInitialMapRefusesAFailedResult) {
  TwoViewResult result;
  result.reason = "median parallax 0.1 deg < 1 deg";
  Map map;
  std::vector<int> landmark_of_match;
  std::string error;
  EXPECT_FALSE(BuildInitialMap(EurocCamera(), {}, {}, result, &map, &landmark_of_match, &error));
  EXPECT_EQ(error, "the two-view initialisation did not succeed: median parallax 0.1 deg < 1 deg");
}

TEST(TwoViewInitializerTest, TooFewMatchesFail) {
  const Scene scene = MakeScene(Pose({1.0, -4.0, 1.5}, {0.35, 0.05, -0.08}), GeneralDepth, 0.5, 0.0,
                                /*seed=*/5, /*num_points=*/30);
  const TwoViewResult result =
      InitializeTwoView(EurocCamera(), scene.pixels_first, scene.pixels_second, TwoViewOptions());
  EXPECT_FALSE(result.success);
  EXPECT_EQ(result.reason, "too few matches: 30 usable of 30 < min_inliers 50");
}

TEST(TwoViewInitializerTest, MostlyOutliersFail) {
  const Scene scene = MakeScene(Pose({1.0, -4.0, 1.5}, {0.35, 0.05, -0.08}), GeneralDepth, 0.5,
                                /*outlier_fraction=*/0.5, /*seed=*/5, /*num_points=*/90);
  const TwoViewResult result =
      InitializeTwoView(EurocCamera(), scene.pixels_first, scene.pixels_second, TwoViewOptions());
  EXPECT_FALSE(result.success);
  EXPECT_EQ(result.reason.rfind("too few inliers: ", 0), 0u) << result.reason;
  EXPECT_LT(result.num_inliers, 50);
  std::cout << result.reason << "\n";
}

TEST(TwoViewInitializerTest, OptionsCheck) {
  std::string error;
  EXPECT_TRUE(TwoViewOptions().Check(&error)) << error;
  const struct {
    std::function<void(TwoViewOptions*)> change;
    const char* message;
  } cases[] = {
      {[](TwoViewOptions* o) { o->ransac_threshold_px = 0; },
       "ransac_threshold_px must be > 0, got 0"},
      {[](TwoViewOptions* o) { o->ransac_threshold_px = NAN; },
       "ransac_threshold_px must be > 0, got nan"},
      {[](TwoViewOptions* o) { o->min_parallax_deg = -1; },
       "min_parallax_deg must be in (0, 90), got -1"},
      {[](TwoViewOptions* o) { o->min_inliers = 7; }, "min_inliers must be >= 8, got 7"},
      {[](TwoViewOptions* o) { o->min_triangulated = 60; },
       "min_triangulated must be in [1, min_inliers = 50], got 60"},
      {[](TwoViewOptions* o) { o->min_triangulated = 0; },
       "min_triangulated must be in [1, min_inliers = 50], got 0"},
      {[](TwoViewOptions* o) { o->homography_ratio = 1.0; },
       "homography_ratio must be in (0, 1), got 1"},
  };
  for (const auto& c : cases) {
    TwoViewOptions options;
    c.change(&options);
    EXPECT_FALSE(options.Check(&error));
    EXPECT_EQ(error, c.message);
    // InitializeTwoView refuses them with the same message.
    const TwoViewResult result = InitializeTwoView(EurocCamera(), {}, {}, options);
    EXPECT_FALSE(result.success);
    EXPECT_EQ(result.reason, c.message);
  }
}

}  // namespace
}  // namespace rba
