// KeyframeInserter::TriangulateNewLandmarks on two rendered keyframes with exact (metric) poses.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>
#include <vector>

#include "frontend/geometry.h"
#include "frontend/keyframe_inserter.h"
#include "frontend/synthetic_renderer.h"

namespace rba {
namespace {

constexpr int kCell = 16;  // TriangulateNewLandmarks' cells, level-0 pixels.

int CellOf(const Eigen::Vector2d& p, int width, int height) {
  const int cells_x = (width + kCell - 1) / kCell;
  const int cells_y = (height + kCell - 1) / kCell;
  const int x = std::clamp(static_cast<int>(p.x()) / kCell, 0, cells_x - 1);
  const int y = std::clamp(static_cast<int>(p.y()) / kCell, 0, cells_y - 1);
  return x + cells_x * y;
}

// True if the depth 2 pixels away on either axis is within 3 percent of `depth`.
bool SmoothDepth(const SyntheticRoom& room, const Rigid3d& T_world_camera,
                 const Eigen::Vector2d& pixel, double depth) {
  for (const Eigen::Vector2d& step : {Eigen::Vector2d(2, 0), Eigen::Vector2d(-2, 0),
                                      Eigen::Vector2d(0, 2), Eigen::Vector2d(0, -2)}) {
    double neighbour = 0.0;
    if (!room.Depth(T_world_camera, pixel + step, &neighbour) ||
        std::abs(neighbour - depth) > 0.03 * depth) {
      return false;
    }
  }
  return true;
}

double Percentile(std::vector<double> values, double q) {
  std::sort(values.begin(), values.end());
  return values[static_cast<size_t>(q * (values.size() - 1))];
}

// Keyframe 0 at frame 0 of the rendered exploration (640 x 480, for a few hundred samples; 1
// grey level of noise), keyframe 1 at frame 15 (~22 cm on), their poses exact. 80 landmarks of
// keyframe 0's strongest corners at their rendered depths are measured in both (at their exact
// projections in keyframe 1), so that some of keyframe 1's cells are taken. The new landmarks lie
// at the rendered depth of their keyframe-1 pixel, their measurements in keyframe 0 are the true
// point's projection, and none is in a cell that already held a measurement of keyframe 1, nor
// two in one cell. Measured: 400 new landmarks (the cap), 387 off depth edges with a median
// relative depth error of 0.24 percent and 1.1 at the 90th percentile (all: 0.24 and 1.3), but
// 19 (4.8 percent) are false matches along the epipolar segment, off by 10 percent to 6 times
// the depth; keyframe-0 pixels 0.14 px from the true projection (median).
TEST(KeyframeTriangulationTest, NewLandmarksMatchTheRenderedDepthInFreeCells) {
  RenderOptions render = DefaultRenderOptions(640, 480);
  render.noise_sigma = 1.0;
  const SyntheticRoom room(render);
  const Trajectory truth = MakeTrajectory(RenderScenario::kExplore, 16);
  const Rigid3d T_world_0 = truth[0].T_world_camera;
  const Rigid3d T_world_1 = truth[15].T_world_camera;
  const Rigid3d T_0_1 = T_world_0.Inverse() * T_world_1;
  const SlamOptions options;
  FrontendMap map(render.camera, /*global_frame=*/false, options.orb);
  map.map().AddKeyframe(kInvalidKeyframe, Vector6d::Zero());
  map.map().AddKeyframe(0, LogSE3(T_0_1));
  map.AddKeyframeImage(room.Render(T_world_0, 0), options.detector);
  map.AddKeyframeImage(room.Render(T_world_1, 15), options.detector);
  const Camera& camera = render.camera;

  // The existing landmarks and the cells they take in keyframe 1.
  std::set<int> taken;
  std::vector<Corner> corners = map.image(0).corners;
  std::sort(corners.begin(), corners.end(),
            [](const Corner& a, const Corner& b) { return a.score > b.score; });
  for (const Corner& c : corners) {
    if (map.map().num_landmarks() >= 80) break;
    const Eigen::Vector2d pixel = c.Level0();
    double depth;
    Eigen::Vector2d normalized, uv1;
    if (!room.Depth(T_world_0, pixel, &depth) || !camera.Unproject(pixel, &normalized)) continue;
    const Eigen::Vector3d p_0 = depth * Eigen::Vector3d(normalized.x(), normalized.y(), 1.0);
    if (!camera.Project(T_0_1.Inverse() * p_0, &uv1) || uv1.x() < 0 || uv1.y() < 0 ||
        uv1.x() > render.width - 1 || uv1.y() > render.height - 1) {
      continue;
    }
    const LandmarkId id = map.AddLandmark(0, p_0, pixel, c.level);
    map.AddMeasurement(id, 0, pixel, c.level);
    map.AddMeasurement(id, 1, uv1, 0);
    taken.insert(CellOf(uv1, render.width, render.height));
  }
  ASSERT_EQ(map.map().num_landmarks(), 80u);
  const size_t existing = map.map().num_landmarks();
  const size_t existing_measurements = map.map().num_measurements();

  // The median depth of keyframe 1's view, as the tracker would measure it.
  const cv::Mat depth_1 = room.RenderDepth(T_world_1);
  std::vector<double> depths;
  for (int y = 0; y < depth_1.rows; y += 4) {
    for (int x = 0; x < depth_1.cols; x += 4) {
      if (depth_1.at<double>(y, x) > 0.0) depths.push_back(depth_1.at<double>(y, x));
    }
  }
  const double median_depth = Median(depths);

  KeyframeInserter inserter(options);
  const int added = inserter.TriangulateNewLandmarks(&map, 1, median_depth);
  ASSERT_EQ(map.map().num_landmarks(), existing + added);
  ASSERT_EQ(map.map().num_measurements(), existing_measurements + 2 * added);
  ASSERT_GE(added, 300);
  EXPECT_LE(added, options.new_landmarks_per_keyframe);

  std::vector<double> all_errors, smooth_errors, other_pixel_errors;
  std::set<int> new_cells;
  for (size_t i = existing_measurements; i < map.map().num_measurements(); ++i) {
    const Measurement& m = map.map().measurements()[i];
    ASSERT_GE(m.landmark, existing);
    const Landmark& lm = map.map().landmark(m.landmark);
    ASSERT_EQ(lm.reference, 1u);  // Made in keyframe 1, in its frame.
    if (m.keyframe == 1) {
      EXPECT_EQ(m.pixel, map.source(m.landmark).pixel);
      const int cell = CellOf(m.pixel, render.width, render.height);
      EXPECT_EQ(taken.count(cell), 0u)
          << "a new landmark in a taken cell at " << m.pixel.transpose();
      EXPECT_TRUE(new_cells.insert(cell).second)
          << "two new landmarks in the cell of " << m.pixel.transpose();
      double depth;
      ASSERT_TRUE(room.Depth(T_world_1, m.pixel, &depth));
      const double error = std::abs(lm.position.z() - depth) / depth;
      all_errors.push_back(error);
      if (SmoothDepth(room, T_world_1, m.pixel, depth)) smooth_errors.push_back(error);
    } else {
      ASSERT_EQ(m.keyframe, 0u);
      // The true point behind the keyframe-1 pixel, projected into keyframe 0.
      const Eigen::Vector2d& pixel_1 = map.source(m.landmark).pixel;
      double depth;
      Eigen::Vector2d normalized, uv0;
      ASSERT_TRUE(room.Depth(T_world_1, pixel_1, &depth));
      ASSERT_TRUE(camera.Unproject(pixel_1, &normalized));
      if (camera.Project(T_0_1 * (depth * Eigen::Vector3d(normalized.x(), normalized.y(), 1.0)),
                         &uv0)) {
        other_pixel_errors.push_back((uv0 - m.pixel).norm());
      }
    }
  }
  ASSERT_EQ(all_errors.size(), static_cast<size_t>(added));
  ASSERT_GE(smooth_errors.size(), all_errors.size() * 3 / 4);
  const double gross =
      std::count_if(all_errors.begin(), all_errors.end(), [](double e) { return e > 0.1; }) /
      double(all_errors.size());
  std::printf(
      "%d new landmarks (%zu off depth edges); relative depth error off edges: median %.2f%%, "
      "p90 %.2f%%, p98 %.2f%%; all: median %.2f%%, p90 %.2f%%; keyframe-0 pixel error median "
      "%.2f px; %.1f%% off by more than 10%%\n",
      added, smooth_errors.size(), 100 * Percentile(smooth_errors, 0.5),
      100 * Percentile(smooth_errors, 0.9), 100 * Percentile(smooth_errors, 0.98),
      100 * Percentile(all_errors, 0.5), 100 * Percentile(all_errors, 0.9),
      Percentile(other_pixel_errors, 0.5), 100 * gross);
  EXPECT_LT(Percentile(smooth_errors, 0.5), 0.01);
  EXPECT_LT(Percentile(smooth_errors, 0.9), 0.04);
  EXPECT_LT(Percentile(all_errors, 0.5), 0.01);
  EXPECT_LT(Percentile(all_errors, 0.9), 0.05);
  EXPECT_LT(gross, 0.08);
  EXPECT_LT(Percentile(other_pixel_errors, 0.5), 0.5);
}

// The phases a mapping thread runs around the lock: the plan holds its own copies, so that
// matching it after the map has changed (keyframe images added, which moves the map's image
// storage, and the keyframes moved by an adjustment) finds exactly what it found at once, and
// adding the result measures each new landmark in the two keyframes of the plan.
TEST(KeyframeTriangulationTest, APlanIsMatchedTheSameAfterTheMapChanges) {
  const RenderOptions render = DefaultRenderOptions(320, 240);
  const SyntheticRoom room(render);
  const Trajectory truth = MakeTrajectory(RenderScenario::kExplore, 16);
  const Rigid3d T_0_1 = truth[0].T_world_camera.Inverse() * truth[15].T_world_camera;
  const SlamOptions options;
  FrontendMap map(render.camera, /*global_frame=*/false, options.orb);
  map.map().AddKeyframe(kInvalidKeyframe, Vector6d::Zero());
  map.map().AddKeyframe(0, LogSE3(T_0_1));
  map.AddKeyframeImage(room.Render(truth[0].T_world_camera, 0), options.detector);
  map.AddKeyframeImage(room.Render(truth[15].T_world_camera, 15), options.detector);

  const KeyframeInserter inserter(options);
  const TriangulationPlan plan = inserter.PrepareTriangulation(map, 1, /*median_depth=*/2.0);
  ASSERT_EQ(plan.other, 0u);
  const std::vector<NewLandmark> at_once = inserter.MatchNewLandmarks(plan);
  ASSERT_GE(at_once.size(), 50u);

  const cv::Mat image = room.Render(truth[8].T_world_camera, 8);
  for (int k = 0; k < 40; ++k) {
    map.map().AddKeyframe(1, Vector6d::Zero());
    map.AddKeyframeImage(image, options.detector);
  }
  map.map().mutable_twist(1) = LogSE3(T_0_1 * ExpSE3(Vector6d(Vector6d::Constant(0.01))));
  const std::vector<NewLandmark> later = inserter.MatchNewLandmarks(plan);
  ASSERT_EQ(later.size(), at_once.size());
  for (size_t i = 0; i < later.size(); ++i) {
    EXPECT_EQ(later[i].X, at_once[i].X);
    EXPECT_EQ(later[i].pixel, at_once[i].pixel);
    EXPECT_EQ(later[i].other_pixel, at_once[i].other_pixel);
  }

  const size_t measurements = map.map().num_measurements();
  ASSERT_EQ(inserter.AddNewLandmarks(plan, later, &map), static_cast<int>(later.size()));
  ASSERT_EQ(map.map().num_landmarks(), later.size());
  ASSERT_EQ(map.map().num_measurements(), measurements + 2 * later.size());
  for (size_t i = measurements; i < map.map().num_measurements(); i += 2) {
    EXPECT_EQ(map.map().measurements()[i].keyframe, 1u);
    EXPECT_EQ(map.map().measurements()[i + 1].keyframe, 0u);
  }
}

// The epipolar scans in parts (SlamOptions::triangulation_threads) find the same new landmarks,
// in the same order, as one part: with the per-keyframe count far away and with it cutting the
// matches short (where each part's own matches beyond the merged count must be dropped).
TEST(KeyframeTriangulationTest, ScansInPartsFindWhatOnePartFinds) {
  const RenderOptions render = DefaultRenderOptions(320, 240);
  const SyntheticRoom room(render);
  const Trajectory truth = MakeTrajectory(RenderScenario::kExplore, 16);
  const Rigid3d T_0_1 = truth[0].T_world_camera.Inverse() * truth[15].T_world_camera;
  SlamOptions options;
  FrontendMap map(render.camera, /*global_frame=*/false, options.orb);
  map.map().AddKeyframe(kInvalidKeyframe, Vector6d::Zero());
  map.map().AddKeyframe(0, LogSE3(T_0_1));
  map.AddKeyframeImage(room.Render(truth[0].T_world_camera, 0), options.detector);
  map.AddKeyframeImage(room.Render(truth[15].T_world_camera, 15), options.detector);

  for (const int most : {400, 37}) {
    options.new_landmarks_per_keyframe = most;
    options.triangulation_threads = 1;
    const KeyframeInserter one(options);
    const TriangulationPlan plan = one.PrepareTriangulation(map, 1, /*median_depth=*/2.0);
    const std::vector<NewLandmark> reference = one.MatchNewLandmarks(plan);
    ASSERT_GE(reference.size(), 37u);
    if (most == 400) {
      ASSERT_LT(reference.size(), 400u);
    }
    for (const int threads : {2, 3}) {
      SCOPED_TRACE(testing::Message() << most << " at most, " << threads << " threads");
      options.triangulation_threads = threads;
      const std::vector<NewLandmark> parts = KeyframeInserter(options).MatchNewLandmarks(plan);
      ASSERT_EQ(parts.size(), reference.size());
      for (size_t i = 0; i < parts.size(); ++i) {
        EXPECT_EQ(parts[i].X, reference[i].X);
        EXPECT_EQ(parts[i].pixel, reference[i].pixel);
        EXPECT_EQ(parts[i].other_pixel, reference[i].other_pixel);
        EXPECT_EQ(parts[i].level, reference[i].level);
      }
    }
  }
}

}  // namespace
}  // namespace rba
