#include "rba/synthetic_scene.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "rba/keyframe_tree.h"
#include "rba/map.h"
#include "rba/se3.h"

namespace rba {
namespace {

constexpr double kPi = 3.14159265358979323846;

SyntheticSceneOptions Options(SyntheticTrajectory trajectory, int num_keyframes) {
  SyntheticSceneOptions options;
  options.trajectory = trajectory;
  options.num_keyframes = num_keyframes;
  return options;
}

testing::AssertionResult Generate(const SyntheticSceneOptions& options, SyntheticScene* scene) {
  std::string error;
  if (GenerateSyntheticScene(options, scene, &error)) return testing::AssertionSuccess();
  return testing::AssertionFailure() << error;
}

// Distinct keyframes per landmark and distinct landmarks per keyframe.
std::vector<std::set<KeyframeId>> ObserversOf(const Map& map) {
  std::vector<std::set<KeyframeId>> observers(map.num_landmarks());
  for (const Measurement& m : map.measurements()) observers[m.landmark].insert(m.keyframe);
  return observers;
}

std::vector<std::set<LandmarkId>> LandmarksOf(const Map& map) {
  std::vector<std::set<LandmarkId>> landmarks(map.num_keyframes());
  for (const Measurement& m : map.measurements()) landmarks[m.keyframe].insert(m.landmark);
  return landmarks;
}

int MaxDepth(const Map& map) {
  int depth = 0;
  for (const Keyframe& kf : map.keyframes()) depth = std::max(depth, kf.depth);
  return depth;
}

// The exact projection of a measurement's landmark through the chain of the relative map.
Eigen::Vector2d Reproject(const Map& map, const Measurement& m) {
  const Landmark& landmark = map.landmark(m.landmark);
  const Eigen::Vector3d p = map.T_a_b(m.keyframe, landmark.reference) * landmark.position;
  Eigen::Vector2d pixel;
  EXPECT_TRUE(map.camera(map.keyframe(m.keyframe).camera).Project(p, &pixel));
  return pixel;
}

double RotationAngle(const Eigen::Matrix3d& R) { return LogSO3(R).norm(); }

TEST(SyntheticTrajectoryTest, ParsesNames) {
  for (const SyntheticTrajectory t :
       {SyntheticTrajectory::kExplore, SyntheticTrajectory::kLoop, SyntheticTrajectory::kTurn90}) {
    SyntheticTrajectory parsed = SyntheticTrajectory::kExplore;
    if (t == SyntheticTrajectory::kExplore) parsed = SyntheticTrajectory::kLoop;
    ASSERT_TRUE(ParseSyntheticTrajectory(SyntheticTrajectoryName(t), &parsed));
    EXPECT_EQ(parsed, t);
  }
  SyntheticTrajectory parsed = SyntheticTrajectory::kLoop;
  EXPECT_TRUE(ParseSyntheticTrajectory("turn90", &parsed));
  EXPECT_EQ(parsed, SyntheticTrajectory::kTurn90);
  for (const char* bad : {"", "Explore", "loops", "turn", "turn 90", " loop"}) {
    EXPECT_FALSE(ParseSyntheticTrajectory(bad, &parsed)) << bad;
    EXPECT_EQ(parsed, SyntheticTrajectory::kTurn90) << "untouched on failure";
  }
}

TEST(SyntheticSceneOptionsTest, DefaultsAreValid) {
  std::string error;
  EXPECT_TRUE(SyntheticSceneOptions().Check(&error)) << error;
  EXPECT_TRUE(error.empty());
}

TEST(SyntheticSceneOptionsTest, RejectsInvalidFieldsNamingThem) {
  struct Case {
    const char* field;
    const char* value;
    void (*edit)(SyntheticSceneOptions*);
  };
  const Case cases[] = {
      {"num_keyframes", "1", [](SyntheticSceneOptions* o) { o->num_keyframes = 1; }},
      {"num_keyframes", "-5", [](SyntheticSceneOptions* o) { o->num_keyframes = -5; }},
      {"keyframe_spacing", "0", [](SyntheticSceneOptions* o) { o->keyframe_spacing = 0; }},
      {"keyframe_spacing", "nan",
       [](SyntheticSceneOptions* o) { o->keyframe_spacing = std::nan(""); }},
      {"landmark_density", "-1", [](SyntheticSceneOptions* o) { o->landmark_density = -1; }},
      {"image_width", "0", [](SyntheticSceneOptions* o) { o->image_width = 0; }},
      {"image_height", "-480", [](SyntheticSceneOptions* o) { o->image_height = -480; }},
      {"camera.model", "bal", [](SyntheticSceneOptions* o) { o->camera = Camera::Bal(500, 0, 0); }},
      {"camera.params", "3", [](SyntheticSceneOptions* o) { o->camera.params.resize(3); }},
      {"focal", "-500", [](SyntheticSceneOptions* o) { o->camera.params[0] = -500; }},
      {"pixel_noise", "-0.5", [](SyntheticSceneOptions* o) { o->pixel_noise = -0.5; }},
      {"outlier_fraction", "1", [](SyntheticSceneOptions* o) { o->outlier_fraction = 1.0; }},
      {"outlier_fraction", "-0.1", [](SyntheticSceneOptions* o) { o->outlier_fraction = -0.1; }},
      {"min_observations", "0", [](SyntheticSceneOptions* o) { o->min_observations = 0; }},
      {"max_range", "0.05", [](SyntheticSceneOptions* o) { o->max_range = 0.05; }},
      {"tree.min_shared_landmarks", "-1",
       [](SyntheticSceneOptions* o) { o->tree.min_shared_landmarks = -1; }},
  };
  for (const Case& c : cases) {
    SyntheticSceneOptions options;
    c.edit(&options);
    std::string error;
    EXPECT_FALSE(options.Check(&error)) << c.field;
    EXPECT_NE(error.find(c.field), std::string::npos) << error;
    EXPECT_NE(error.find(c.value), std::string::npos) << error;
    // Generation refuses the same options with the same message and leaves the scene empty.
    SyntheticScene scene;
    scene.outlier.push_back(true);
    std::string generate_error;
    EXPECT_FALSE(GenerateSyntheticScene(options, &scene, &generate_error));
    EXPECT_EQ(generate_error, error);
    EXPECT_EQ(scene.map.num_keyframes(), 0u);
    EXPECT_TRUE(scene.outlier.empty());
  }
  SyntheticSceneOptions options;
  options.num_keyframes = 1;
  EXPECT_FALSE(options.Check(nullptr));  // A null error is allowed.
}

TEST(SyntheticSceneTest, TooSparseSceneNamesTheKeyframe) {
  SyntheticSceneOptions options;
  options.landmark_density = 0.05;
  SyntheticScene scene;
  std::string error;
  EXPECT_FALSE(GenerateSyntheticScene(options, &scene, &error));
  EXPECT_NE(error.find("keyframe "), std::string::npos) << error;
  EXPECT_NE(error.find(" sees "), std::string::npos) << error;
  EXPECT_NE(error.find("fewer than 30"), std::string::npos) << error;
  EXPECT_EQ(scene.map.num_keyframes(), 0u);

  // Too short a visibility range: nothing in view.
  options = SyntheticSceneOptions();
  options.max_range = 1.0;
  EXPECT_FALSE(GenerateSyntheticScene(options, &scene, &error));
  EXPECT_NE(error.find("keyframe 0 sees 0 landmarks"), std::string::npos) << error;

  // Absurd density: refused before allocating.
  options = SyntheticSceneOptions();
  options.landmark_density = 1e7;
  EXPECT_FALSE(GenerateSyntheticScene(options, &scene, &error));
  EXPECT_NE(error.find("landmark_density"), std::string::npos) << error;
}

TEST(SyntheticSceneTest, SameSeedSameSceneOtherSeedOtherScene) {
  for (const SyntheticTrajectory t :
       {SyntheticTrajectory::kExplore, SyntheticTrajectory::kLoop, SyntheticTrajectory::kTurn90}) {
    SyntheticSceneOptions options = Options(t, 40);
    options.outlier_fraction = 0.1;
    options.seed = 7;
    SyntheticScene a;
    ASSERT_TRUE(Generate(options, &a));
    SyntheticScene b;
    ASSERT_TRUE(Generate(options, &b));
    ASSERT_EQ(a.map.num_measurements(), b.map.num_measurements());
    ASSERT_EQ(a.map.num_landmarks(), b.map.num_landmarks());
    for (size_t i = 0; i < a.map.num_measurements(); ++i) {
      const Measurement& ma = a.map.measurements()[i];
      const Measurement& mb = b.map.measurements()[i];
      ASSERT_EQ(ma.landmark, mb.landmark);
      ASSERT_EQ(ma.keyframe, mb.keyframe);
      // Bitwise equal, not merely close.
      ASSERT_EQ(ma.pixel.x(), mb.pixel.x());
      ASSERT_EQ(ma.pixel.y(), mb.pixel.y());
    }
    EXPECT_EQ(a.outlier, b.outlier);
    for (size_t k = 0; k < a.map.num_keyframes(); ++k) {
      EXPECT_EQ(a.map.keyframe(k).parent, b.map.keyframe(k).parent);
      EXPECT_EQ(a.map.keyframe(k).twist_parent_keyframe, b.map.keyframe(k).twist_parent_keyframe);
    }
    for (size_t i = 0; i < a.map.num_landmarks(); ++i) {
      EXPECT_EQ(a.map.landmark(i).position, b.map.landmark(i).position);
    }

    options.seed = 8;
    SyntheticScene c;
    ASSERT_TRUE(Generate(options, &c));
    bool differs = c.map.num_measurements() != a.map.num_measurements() ||
                   c.map.num_landmarks() != a.map.num_landmarks();
    for (size_t i = 0; !differs && i < a.map.num_measurements(); ++i) {
      differs = a.map.measurements()[i].pixel != c.map.measurements()[i].pixel;
    }
    EXPECT_TRUE(differs) << SyntheticTrajectoryName(t);
    EXPECT_GT((c.T_world_keyframe[5].t - a.T_world_keyframe[5].t).norm(), 1e-6);
  }
}

class SyntheticTrajectoryParamTest : public testing::TestWithParam<SyntheticTrajectory> {};

TEST_P(SyntheticTrajectoryParamTest, CountsAreSane) {
  for (const int num_keyframes : {2, 30, 60}) {
    for (const int min_observations : {2, 5}) {
      SyntheticSceneOptions options = Options(GetParam(), num_keyframes);
      options.min_observations = min_observations;
      // Two keyframes: a 90-degree turn in one step leaves nothing in common.
      if (num_keyframes == 2 &&
          (min_observations > 2 || GetParam() == SyntheticTrajectory::kTurn90)) {
        continue;
      }
      SyntheticScene scene;
      ASSERT_TRUE(Generate(options, &scene));
      const Map& map = scene.map;
      ASSERT_EQ(map.num_keyframes(), static_cast<size_t>(num_keyframes));
      ASSERT_EQ(scene.T_world_keyframe.size(), map.num_keyframes());
      ASSERT_EQ(scene.landmarks_world.size(), map.num_landmarks());
      ASSERT_EQ(scene.outlier.size(), map.num_measurements());
      ASSERT_EQ(map.cameras().size(), 1u);
      EXPECT_EQ(map.camera(0).params, options.camera.params);
      EXPECT_GT(map.num_landmarks(), 30u);

      // One measurement per (landmark, keyframe), in keyframe order, then landmark order.
      for (size_t i = 1; i < map.num_measurements(); ++i) {
        const Measurement& a = map.measurements()[i - 1];
        const Measurement& b = map.measurements()[i];
        ASSERT_TRUE(a.keyframe < b.keyframe ||
                    (a.keyframe == b.keyframe && a.landmark < b.landmark))
            << i;
      }
      for (const std::set<KeyframeId>& observers : ObserversOf(map)) {
        EXPECT_GE(observers.size(), static_cast<size_t>(min_observations));
      }
      const std::vector<std::set<LandmarkId>> seen = LandmarksOf(map);
      for (size_t k = 0; k < seen.size(); ++k) EXPECT_GE(seen[k].size(), 30u) << "keyframe " << k;
      for (const Measurement& m : map.measurements()) {
        EXPECT_EQ(m.sigma, options.pixel_noise);
        EXPECT_FALSE(m.outlier);
      }
      for (size_t k = 0; k < map.num_keyframes(); ++k)
        EXPECT_EQ(map.keyframe(k).timestamp, static_cast<double>(k));
    }
  }
}

TEST_P(SyntheticTrajectoryParamTest, GroundTruthIsTheRelativeMap) {
  const SyntheticSceneOptions options = Options(GetParam(), 60);
  SyntheticScene scene;
  ASSERT_TRUE(Generate(options, &scene));
  const Map& map = scene.map;
  EXPECT_EQ(scene.T_world_keyframe[0].R, Eigen::Matrix3d::Identity());
  EXPECT_EQ(scene.T_world_keyframe[0].t, Eigen::Vector3d::Zero());
  for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
    const Rigid3d T = map.T_root_keyframe(k);
    EXPECT_LT((T.R - scene.T_world_keyframe[k].R).norm(), 1e-9) << k;
    EXPECT_LT((T.t - scene.T_world_keyframe[k].t).norm(), 1e-9) << k;
    // Consecutive keyframes are about keyframe_spacing apart (jitter: 0.02 m per axis).
    if (k > 0) {
      const double step = (scene.T_world_keyframe[k].t - scene.T_world_keyframe[k - 1].t).norm();
      EXPECT_NEAR(step, options.keyframe_spacing, 0.12) << k;
    }
  }
  for (LandmarkId i = 0; i < map.num_landmarks(); ++i) {
    EXPECT_LT((map.PositionInRoot(i) - scene.landmarks_world[i]).norm(), 1e-9) << i;
  }
  // The relative frame: the parent rule's tree, landmarks in their first observers.
  EXPECT_EQ(Parents(map), CovisibilityTreeParents(map, options.tree));
  EXPECT_EQ(References(map), FirstObservers(map));
}

TEST_P(SyntheticTrajectoryParamTest, NoiseFreeMeasurementsReprojectExactly) {
  SyntheticSceneOptions options = Options(GetParam(), 60);
  options.pixel_noise = 0.0;
  SyntheticScene scene;
  ASSERT_TRUE(Generate(options, &scene));
  const Map& map = scene.map;
  double max_error = 0.0;
  for (const Measurement& m : map.measurements()) {
    max_error = std::max(max_error, (Reproject(map, m) - m.pixel).norm());
    EXPECT_GE(m.pixel.x(), 0.0);
    EXPECT_LT(m.pixel.x(), options.image_width);
    EXPECT_GE(m.pixel.y(), 0.0);
    EXPECT_LT(m.pixel.y(), options.image_height);
    EXPECT_EQ(m.sigma, 1.0);  // pixel_noise 0: unit sigma.
  }
  EXPECT_LT(max_error, 1e-9);
  for (const bool o : scene.outlier) EXPECT_FALSE(o);
  // Points in front, within range, of the camera measuring them (ground truth, world frame).
  for (const Measurement& m : map.measurements()) {
    const Eigen::Vector3d p =
        scene.T_world_keyframe[m.keyframe].Inverse() * scene.landmarks_world[m.landmark];
    EXPECT_GT(p.z(), 0.1);
    EXPECT_LE(p.norm(), options.max_range + 1e-9);
  }
}

TEST_P(SyntheticTrajectoryParamTest, NoiseAndOutliersHaveTheRequestedStatistics) {
  SyntheticSceneOptions options = Options(GetParam(), 60);
  options.pixel_noise = 0.8;
  options.outlier_fraction = 0.1;
  SyntheticScene scene;
  ASSERT_TRUE(Generate(options, &scene));
  const Map& map = scene.map;
  double sum = 0.0, sum2 = 0.0;
  int n = 0, outliers = 0, far_outliers = 0;
  for (size_t i = 0; i < map.num_measurements(); ++i) {
    const Measurement& m = map.measurements()[i];
    const Eigen::Vector2d residual = m.pixel - Reproject(map, m);
    if (scene.outlier[i]) {
      ++outliers;
      far_outliers += residual.norm() > 10.0;
      EXPECT_GE(m.pixel.x(), 0.0);
      EXPECT_LT(m.pixel.x(), options.image_width);
      EXPECT_GE(m.pixel.y(), 0.0);
      EXPECT_LT(m.pixel.y(), options.image_height);
      continue;
    }
    for (int j = 0; j < 2; ++j) {
      sum += residual(j);
      sum2 += residual(j) * residual(j);
      ++n;
    }
  }
  ASSERT_GT(n, 10000);
  const double mean = sum / n;
  const double std_dev = std::sqrt(sum2 / n - mean * mean);
  EXPECT_NEAR(std_dev, options.pixel_noise, 0.1 * options.pixel_noise);
  EXPECT_NEAR(mean, 0.0, 0.05);
  const double share = static_cast<double>(outliers) / map.num_measurements();
  // Binomial: the standard deviation of the share is ~0.004 here.
  EXPECT_NEAR(share, options.outlier_fraction, 0.02);
  EXPECT_GT(far_outliers, 0.9 * outliers);  // Uniform in the image: far from the truth.
  for (const Measurement& m : map.measurements()) EXPECT_EQ(m.sigma, options.pixel_noise);

  // The geometry does not depend on the noise, and the outlier choice not on pixel_noise.
  options.pixel_noise = 0.0;
  SyntheticScene exact;
  ASSERT_TRUE(Generate(options, &exact));
  ASSERT_EQ(exact.map.num_measurements(), map.num_measurements());
  EXPECT_EQ(exact.outlier, scene.outlier);
  for (size_t k = 0; k < map.num_keyframes(); ++k) {
    EXPECT_EQ(exact.T_world_keyframe[k].t, scene.T_world_keyframe[k].t);
  }
  EXPECT_EQ(exact.landmarks_world, scene.landmarks_world);
}

TEST_P(SyntheticTrajectoryParamTest, TreeIsShallow) {
  for (const int num_keyframes : {30, 200}) {
    SyntheticScene scene;
    ASSERT_TRUE(Generate(Options(GetParam(), num_keyframes), &scene));
    const int depth = MaxDepth(scene.map);
    std::printf("%s, %d keyframes: %zu landmarks, %zu measurements, tree depth %d\n",
                SyntheticTrajectoryName(GetParam()), num_keyframes, scene.map.num_landmarks(),
                scene.map.num_measurements(), depth);
    EXPECT_LT(depth, num_keyframes / 2);
    EXPECT_GE(depth, 1);
  }
}

TEST_P(SyntheticTrajectoryParamTest, FiveHundredKeyframesScaleLinearly) {
  const SyntheticSceneOptions small = Options(GetParam(), 100);
  const SyntheticSceneOptions large = Options(GetParam(), 500);
  SyntheticScene a;
  ASSERT_TRUE(Generate(small, &a));
  SyntheticScene b;  // Generation time is measured in BENCHMARKS.md, not asserted here.
  ASSERT_TRUE(Generate(large, &b));
  const std::vector<std::set<LandmarkId>> seen = LandmarksOf(b.map);
  size_t min_seen = b.map.num_landmarks();
  for (const auto& s : seen) min_seen = std::min(min_seen, s.size());
  std::printf(
      "%s, 500 keyframes: %zu landmarks, %zu measurements (%.0f per keyframe, min %zu), "
      "tree depth %d\n",
      SyntheticTrajectoryName(GetParam()), b.map.num_landmarks(), b.map.num_measurements(),
      static_cast<double>(b.map.num_measurements()) / 500, min_seen, MaxDepth(b.map));
  EXPECT_GE(min_seen, 30u);
  const double ratio =
      static_cast<double>(b.map.num_measurements()) / static_cast<double>(a.map.num_measurements());
  EXPECT_GT(ratio, 3.5);
  EXPECT_LT(ratio, 6.5);
  EXPECT_LE(b.map.num_landmarks(), 6 * a.map.num_landmarks());
  EXPECT_LT(MaxDepth(b.map), 250);
}

INSTANTIATE_TEST_SUITE_P(AllTrajectories, SyntheticTrajectoryParamTest,
                         testing::Values(SyntheticTrajectory::kExplore, SyntheticTrajectory::kLoop,
                                         SyntheticTrajectory::kTurn90),
                         [](const testing::TestParamInfo<SyntheticTrajectory>& info) {
                           return std::string(SyntheticTrajectoryName(info.param));
                         });

TEST(SyntheticSceneTest, ExploreKeepsSeeingNewStructure) {
  SyntheticScene scene;
  ASSERT_TRUE(Generate(Options(SyntheticTrajectory::kExplore, 200), &scene));
  const std::vector<std::set<LandmarkId>> seen = LandmarksOf(scene.map);
  // Keyframes 40 m apart share nothing; the landmark count grows with the path.
  for (const LandmarkId i : seen[0]) EXPECT_EQ(seen[199].count(i), 0u);
  SyntheticScene half;
  ASSERT_TRUE(Generate(Options(SyntheticTrajectory::kExplore, 100), &half));
  EXPECT_GT(scene.map.num_landmarks(), 1.4 * half.map.num_landmarks());
  // No landmark is tracked for the whole path.
  for (const std::set<KeyframeId>& observers : ObserversOf(scene.map)) {
    EXPECT_LT(*observers.rbegin() - *observers.begin(), 120u);
  }
}

TEST(SyntheticSceneTest, Turn90TurnsNinetyDegreesWithinAFewKeyframes) {
  for (const int num_keyframes : {30, 61, 200}) {
    SyntheticScene scene;
    ASSERT_TRUE(Generate(Options(SyntheticTrajectory::kTurn90, num_keyframes), &scene));
    const std::vector<Rigid3d>& T = scene.T_world_keyframe;
    const Eigen::Matrix3d R_first_last = T.front().R.transpose() * T.back().R;
    const double total = RotationAngle(R_first_last) * 180.0 / kPi;
    EXPECT_NEAR(total, 90.0, 5.0) << num_keyframes;
    // About the vertical, which is the camera's y axis (a left turn: -y is up).
    const Eigen::Vector3d axis = LogSO3(R_first_last).normalized();
    EXPECT_GT(-axis.y(), 0.99) << axis.transpose();
    // The legs are straight (jitter only) and the turn takes at most 8 keyframes.
    int turning = 0;
    for (size_t k = 1; k < T.size(); ++k) {
      const double step = RotationAngle(T[k - 1].R.transpose() * T[k].R) * 180.0 / kPi;
      EXPECT_LT(step, 20.0) << k;
      turning += step > 5.0;
    }
    EXPECT_GE(turning, 4);
    EXPECT_LE(turning, 8);
    // The turn sits in the middle.
    const double first_half =
        RotationAngle(T.front().R.transpose() * T[num_keyframes / 2].R) * 180.0 / kPi;
    EXPECT_GT(first_half, 20.0);
    EXPECT_LT(first_half, 70.0);
  }
}

// Whether the segment a-b crosses the segment c-d at least `margin` from a, b, c and d.
bool Crosses(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c,
             const Eigen::Vector2d& d, double margin) {
  const Eigen::Vector2d r = b - a, s = d - c, ac = c - a;
  const double denominator = r.x() * s.y() - r.y() * s.x();
  if (std::abs(denominator) < 1e-12) return false;
  const double t = (ac.x() * s.y() - ac.y() * s.x()) / denominator;
  const double u = (ac.x() * r.y() - ac.y() * r.x()) / denominator;
  return t * r.norm() > margin && (1 - t) * r.norm() > margin && u * s.norm() > margin &&
         (1 - u) * s.norm() > margin;
}

TEST(SyntheticSceneTest, Turn90InnerCornerOccludes) {
  // The documented layout in plan coordinates (x along the first leg, y along the second,
  // origin at keyframe 0), recovered from the trajectory to cancel keyframe 0's jitter: the
  // corridor is 10 m wide, so the inner walls are y = 5 for x < corner - 5 and x = corner - 5 for
  // y > 5, where `corner` is the x of the second leg's centreline. No line of sight crosses
  // them.
  SyntheticSceneOptions options = Options(SyntheticTrajectory::kTurn90, 500);
  options.max_range = 30.0;
  SyntheticScene scene;
  ASSERT_TRUE(Generate(options, &scene));
  const std::vector<Rigid3d>& T = scene.T_world_keyframe;
  const Eigen::Vector3d origin = T[0].t;
  const Eigen::Vector3d along_first = (T[200].t - origin).normalized();
  const Eigen::Vector3d along_second = (T[499].t - T[300].t).normalized();
  ASSERT_LT(std::abs(along_first.dot(along_second)), 0.01);
  auto plan = [&](const Eigen::Vector3d& p) {
    return Eigen::Vector2d((p - origin).dot(along_first), (p - origin).dot(along_second));
  };
  double corner = 0.0;
  for (int k = 450; k < 500; ++k) corner += plan(T[k].t).x() / 50;
  const Eigen::Vector2d vertex(corner - 5.0, 5.0);
  const Eigen::Vector2d wall_start(-10.0, 5.0), wall_end(corner - 5.0, 200.0);
  int crossing = 0, into_second_leg = 0;
  for (const Measurement& m : scene.map.measurements()) {
    const Eigen::Vector2d c = plan(T[m.keyframe].t);
    const Eigen::Vector2d p = plan(scene.landmarks_world[m.landmark]);
    crossing += Crosses(c, p, wall_start, vertex, 0.3) || Crosses(c, p, vertex, wall_end, 0.3);
    into_second_leg += c.x() < corner - 8.0 && p.y() > 5.5;
  }
  EXPECT_EQ(crossing, 0);
  // Keyframes of the first leg do see into the second, through the opening.
  EXPECT_GT(into_second_leg, 0);
}

TEST(SyntheticSceneTest, LoopReobservesLandmarksOnLaterLaps) {
  // At least two laps from 40 keyframes on: the accumulated rotation is >= 720 degrees.
  for (const int num_keyframes : {40, 60, 300}) {
    SyntheticScene scene;
    ASSERT_TRUE(Generate(Options(SyntheticTrajectory::kLoop, num_keyframes), &scene));
    const std::vector<Rigid3d>& T = scene.T_world_keyframe;
    // Signed rotation about the vertical (-y of keyframe 0), jitter aside.
    const Eigen::Vector3d up = -Eigen::Vector3d::UnitY();
    double turned = 0.0;
    for (size_t k = 1; k < T.size(); ++k) {
      const Eigen::Vector3d phi = LogSO3(Eigen::Matrix3d(T[k].R * T[k - 1].R.transpose()));
      turned += phi.dot(up);
    }
    EXPECT_GT(std::abs(turned) * 180.0 / kPi, 2.0 * 360.0 - 15.0) << num_keyframes;

    // Some landmark is seen, lost for at least a third of the keyframes, and seen again.
    const double keyframes_per_lap = std::min(100.0, std::max(16.0, (num_keyframes - 1) / 2.0));
    size_t reobserved = 0;
    for (const std::set<KeyframeId>& observers : ObserversOf(scene.map)) {
      KeyframeId previous = *observers.begin();
      for (const KeyframeId k : observers) {
        if (k - previous >= keyframes_per_lap / 2) {
          ++reobserved;
          break;
        }
        previous = k;
      }
    }
    EXPECT_GT(reobserved, scene.map.num_landmarks() / 2) << num_keyframes;
  }
  // Even 30 keyframes (~1.8 laps) close the loop.
  SyntheticScene scene;
  ASSERT_TRUE(Generate(Options(SyntheticTrajectory::kLoop, 30), &scene));
  const std::vector<std::set<LandmarkId>> seen = LandmarksOf(scene.map);
  size_t shared = 0;
  for (const LandmarkId i : seen[0]) shared += seen[16].count(i);
  EXPECT_GT(shared, 30u);
}

// Perturbation --------------------------------------------------------------------------------

struct Differences {
  std::vector<double> rho, phi, position;
};

Differences Diff(const Map& before, const Map& after) {
  Differences d;
  for (KeyframeId k = 1; k < before.num_keyframes(); ++k) {
    const Vector6d& a = before.keyframe(k).twist_parent_keyframe;
    const Vector6d& b = after.keyframe(k).twist_parent_keyframe;
    const Eigen::Vector3d rotation = LogSO3(Eigen::Matrix3d(
        ExpSO3(Eigen::Vector3d(b.tail<3>())) * ExpSO3(Eigen::Vector3d(a.tail<3>())).transpose()));
    for (int j = 0; j < 3; ++j) {
      d.rho.push_back(b(j) - a(j));
      d.phi.push_back(rotation(j));
    }
  }
  for (LandmarkId i = 0; i < before.num_landmarks(); ++i) {
    for (int j = 0; j < 3; ++j) {
      d.position.push_back(after.landmark(i).position(j) - before.landmark(i).position(j));
    }
  }
  return d;
}

double Rms(const std::vector<double>& v) {
  double sum2 = 0.0;
  for (const double x : v) sum2 += x * x;
  return std::sqrt(sum2 / v.size());
}

TEST(PerturbMapTest, KeepsTheGaugeAndPerturbsTheRestBySigma) {
  SyntheticScene scene;
  ASSERT_TRUE(Generate(Options(SyntheticTrajectory::kExplore, 200), &scene));
  const Map& truth = scene.map;
  Map map = truth;
  PerturbMap(0.01, 0.05, 0.1, 3, &map);

  // Structure unchanged, root untouched.
  ASSERT_EQ(map.num_keyframes(), truth.num_keyframes());
  ASSERT_EQ(map.num_landmarks(), truth.num_landmarks());
  EXPECT_EQ(Parents(map), Parents(truth));
  EXPECT_EQ(References(map), References(truth));
  EXPECT_EQ(map.keyframe(0).twist_parent_keyframe, truth.keyframe(0).twist_parent_keyframe);
  for (size_t i = 0; i < map.num_measurements(); ++i) {
    EXPECT_EQ(map.measurements()[i].pixel, truth.measurements()[i].pixel);
  }

  // The scale anchor keeps |rho|, not its direction.
  const std::vector<KeyframeId>& children = truth.keyframe(0).children;
  const KeyframeId anchor = *std::min_element(children.begin(), children.end());
  const Eigen::Vector3d rho_truth = truth.keyframe(anchor).twist_parent_keyframe.head<3>();
  const Eigen::Vector3d rho = map.keyframe(anchor).twist_parent_keyframe.head<3>();
  EXPECT_NEAR(rho.norm(), rho_truth.norm(), 1e-12);
  EXPECT_GT((rho - rho_truth).norm(), 1e-4);

  const Differences d = Diff(truth, map);
  EXPECT_NEAR(Rms(d.rho), 0.05, 0.15 * 0.05);
  EXPECT_NEAR(Rms(d.phi), 0.01, 0.15 * 0.01);
  EXPECT_NEAR(Rms(d.position), 0.1, 0.1 * 0.1);

  // Deterministic for a seed, different for another.
  Map again = truth;
  PerturbMap(0.01, 0.05, 0.1, 3, &again);
  for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
    EXPECT_EQ(again.keyframe(k).twist_parent_keyframe, map.keyframe(k).twist_parent_keyframe);
  }
  for (LandmarkId i = 0; i < map.num_landmarks(); ++i) {
    EXPECT_EQ(again.landmark(i).position, map.landmark(i).position);
  }
  Map other = truth;
  PerturbMap(0.01, 0.05, 0.1, 4, &other);
  EXPECT_NE(other.landmark(0).position, map.landmark(0).position);
  EXPECT_NE(other.keyframe(5).twist_parent_keyframe, map.keyframe(5).twist_parent_keyframe);
}

TEST(PerturbMapTest, SigmasAreIndependentAndZeroChangesNothing) {
  SyntheticScene scene;
  ASSERT_TRUE(Generate(Options(SyntheticTrajectory::kLoop, 60), &scene));
  const Map& truth = scene.map;
  Map map = truth;
  PerturbMap(0.0, 0.0, 0.0, 1, &map);
  const Differences zero = Diff(truth, map);
  EXPECT_LT(Rms(zero.rho), 1e-12);
  EXPECT_LT(Rms(zero.phi), 1e-12);
  EXPECT_EQ(Rms(zero.position), 0.0);

  map = truth;
  PerturbMap(0.02, 0.0, 0.0, 1, &map);
  const Differences rotation_only = Diff(truth, map);
  EXPECT_LT(Rms(rotation_only.rho), 1e-12);
  EXPECT_NEAR(Rms(rotation_only.phi), 0.02, 0.25 * 0.02);
  EXPECT_EQ(Rms(rotation_only.position), 0.0);

  map = truth;
  PerturbMap(0.0, 0.0, 0.3, 1, &map);
  const Differences points_only = Diff(truth, map);
  EXPECT_LT(Rms(points_only.rho), 1e-12);
  EXPECT_LT(Rms(points_only.phi), 1e-12);
  EXPECT_NEAR(Rms(points_only.position), 0.3, 0.1 * 0.3);
}

}  // namespace
}  // namespace rba
