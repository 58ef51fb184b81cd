#include "frontend/map_join.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <vector>

#include "frontend/synthetic_renderer.h"
#include "rba/bundle_adjuster.h"

namespace rba {
namespace {

constexpr int kWidth = 320, kHeight = 240;
constexpr int kKeyframes = 10;  // Along a line, x from 0 to 1.8 m, looking at +z.
constexpr int kOlderLast = 5;   // The older map holds keyframes 0-5,
constexpr int kNewerFirst = 4;  // the newer one 4-9 (4 and 5 see the same place in both).
constexpr int kFrame = 5;       // The frame placed in both maps: keyframe 5's view.

// Two maps of one scene with a known similarity between them: the older in the world frame
// (its root, keyframe 0, at the origin), the newer in its own frame and scale (its root is the
// scene's keyframe 4; world points p map to G * p in its world). Each map has its own landmark
// for every point two of its keyframes see; the measurements are exact.
class MapJoinTest : public ::testing::TestWithParam<double> {
 protected:
  MapJoinTest() {
    camera_ = DefaultRenderOptions(kWidth, kHeight).camera;
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> x(-2.0, 4.0), y(-1.5, 1.5), z(3.0, 7.0);
    for (int i = 0; i < 600; ++i) points_.emplace_back(x(rng), y(rng), z(rng));
    for (int k = 0; k < kKeyframes; ++k) {
      Rigid3d T;
      T.R = Eigen::AngleAxisd(0.03 * k, Eigen::Vector3d::UnitY()).toRotationMatrix() *
            Eigen::AngleAxisd(0.02 * std::sin(k), Eigen::Vector3d::UnitX()).toRotationMatrix();
      T.t = Eigen::Vector3d(0.2 * k, 0.05 * std::cos(k), 0.1 * std::sin(0.5 * k));
      T_world_keyframe_.push_back(T);
    }
    // The world is keyframe 0's frame, the older map's root.
    const Rigid3d T_0_world = T_world_keyframe_[0].Inverse();
    for (Rigid3d& T : T_world_keyframe_) T = T_0_world * T;
    // The newer map's world: rotated by the test's angle about a tilted axis, scaled, moved.
    G_.scale = 2.5;
    G_.R = Eigen::AngleAxisd(GetParam(), Eigen::Vector3d(1.0, 2.0, -0.5).normalized())
               .toRotationMatrix();
    G_.t = Eigen::Vector3d(3.0, -1.0, 0.5);
    older_ = Build(0, kOlderLast, Similarity3(), &older_landmarks_);
    newer_ = Build(kNewerFirst, kKeyframes - 1, G_, &newer_landmarks_);
  }

  // Keyframes first..last of the scene (a chain), in the world moved by `world_to_map`.
  std::unique_ptr<FrontendMap> Build(int first, int last, const Similarity3& world_to_map,
                                     std::vector<LandmarkId>* landmark_of_point) {
    auto frontend = std::make_unique<FrontendMap>(camera_, false, OrbDescriptorOptions());
    Map& map = frontend->map();
    const cv::Mat blank = cv::Mat::zeros(kHeight, kWidth, CV_8UC1);
    std::vector<Rigid3d> T_map_keyframe;
    for (int k = first; k <= last; ++k) {
      T_map_keyframe.push_back(MovePose(world_to_map, T_world_keyframe_[k]));
      const Rigid3d T_root_k = T_map_keyframe.front().Inverse() * T_map_keyframe.back();
      const Rigid3d T_parent_k =
          k == first ? Rigid3d() : map.T_root_keyframe(k - first - 1).Inverse() * T_root_k;
      map.AddKeyframe(k == first ? kInvalidKeyframe : KeyframeId(k - first - 1),
                      LogSE3(T_parent_k));
      map.mutable_timestamp(k - first) = k;
      frontend->AddKeyframeImage(blank, FeatureDetectorOptions());
    }
    landmark_of_point->assign(points_.size(), kInvalidLandmark);
    for (size_t i = 0; i < points_.size(); ++i) {
      std::vector<std::pair<KeyframeId, Eigen::Vector2d>> seen;
      for (int k = first; k <= last; ++k) {
        Eigen::Vector2d pixel;
        if (Project(T_world_keyframe_[k], points_[i], &pixel)) seen.emplace_back(k - first, pixel);
      }
      if (seen.size() < 2) continue;
      const KeyframeId reference = seen.front().first;
      const Eigen::Vector3d p = T_map_keyframe[reference].Inverse() * (world_to_map * points_[i]);
      const LandmarkId l = frontend->AddLandmark(reference, p, seen.front().second, 0);
      for (const auto& [k, pixel] : seen) frontend->AddMeasurement(l, k, pixel, 0);
      (*landmark_of_point)[i] = l;
    }
    return frontend;
  }

  bool Project(const Rigid3d& T_world_camera, const Eigen::Vector3d& p_world,
               Eigen::Vector2d* pixel) const {
    const Eigen::Vector3d p = T_world_camera.Inverse() * p_world;
    return p.z() > 0.1 && camera_.Project(p, pixel) && pixel->x() >= 0 && pixel->y() >= 0 &&
           pixel->x() < kWidth && pixel->y() < kHeight;
  }

  // The frame (a keyframe's view, kFrame unless given) placed in a map: every point it sees
  // that the map has, as a corner of the point's index.
  Relocalisation Place(const FrontendMap& map, const std::vector<LandmarkId>& landmark_of_point,
                       KeyframeId keyframe, int frame = kFrame) const {
    Relocalisation r;
    r.success = true;
    r.keyframe = keyframe;
    r.T_root_camera = map.map().T_root_keyframe(keyframe);
    for (size_t i = 0; i < points_.size(); ++i) {
      Eigen::Vector2d pixel;
      if (landmark_of_point[i] == kInvalidLandmark ||
          !Project(T_world_keyframe_[frame], points_[i], &pixel)) {
        continue;
      }
      r.inlier_matches.push_back({landmark_of_point[i], static_cast<int>(i),
                                  map.map().PositionInRoot(landmark_of_point[i])});
    }
    r.inliers = static_cast<int>(r.inlier_matches.size());
    return r;
  }
  Relocalisation InOlder() const { return Place(*older_, older_landmarks_, kFrame); }
  Relocalisation InNewer() const { return Place(*newer_, newer_landmarks_, kFrame - kNewerFirst); }

  Camera camera_;
  std::vector<Eigen::Vector3d> points_;
  std::vector<Rigid3d> T_world_keyframe_;
  Similarity3 G_;
  std::unique_ptr<FrontendMap> older_, newer_;
  std::vector<LandmarkId> older_landmarks_, newer_landmarks_;  // Per point.
};

double AngleDeg(const Eigen::Matrix3d& R) { return Eigen::AngleAxisd(R).angle() * 180.0 / M_PI; }

TEST_P(MapJoinTest, EstimateJoinRecoversTheSimilarity) {
  MapJoin join;
  std::string why;
  ASSERT_TRUE(EstimateJoin(InOlder(), InNewer(), MapJoinOptions(), &join, &why)) << why;
  // The newer root is the scene's keyframe 4: S maps newer-root points into the world.
  const Similarity3& S = join.older_from_newer;
  EXPECT_NEAR(S.scale, 1.0 / G_.scale, 1e-9);
  EXPECT_LT(AngleDeg(S.R.transpose() * T_world_keyframe_[kNewerFirst].R), 1e-6);
  EXPECT_LT((S.t - T_world_keyframe_[kNewerFirst].t).norm(), 1e-9);
  EXPECT_EQ(join.attach, KeyframeId(kFrame));
  EXPECT_GE(join.pairs, 100);
  EXPECT_EQ(static_cast<int>(join.fused.size()), join.pairs);
  for (const auto& [newer, older] : join.fused) {
    EXPECT_LT(
        (S * newer_->map().PositionInRoot(newer) - older_->map().PositionInRoot(older)).norm(),
        1e-9);
  }
  EXPECT_LT(join.rotation_deg, 1e-6);
  EXPECT_LT(join.position_share, 1e-9);
}

TEST_P(MapJoinTest, EstimateJoinRefusesWhatDoesNotFit) {
  MapJoin join;
  std::string why;
  Relocalisation failed = InNewer();
  failed.success = false;
  EXPECT_FALSE(EstimateJoin(InOlder(), failed, MapJoinOptions(), &join, &why));
  EXPECT_EQ(why, "the frame is not placed in both maps");

  // Too few corners in common.
  Relocalisation few = InNewer();
  few.inlier_matches.resize(20);
  EXPECT_FALSE(EstimateJoin(InOlder(), few, MapJoinOptions(), &join, &why));
  EXPECT_EQ(why, "20 landmark pairs, fewer than 30");

  // Half the newer landmarks matched to the wrong corners: the consensus is too small a share.
  Relocalisation shuffled = InNewer();
  const size_t n = shuffled.inlier_matches.size();
  for (size_t i = 0; i < n / 4; ++i) {
    std::swap(shuffled.inlier_matches[i].corner, shuffled.inlier_matches[n / 2 - 1 - i].corner);
  }
  EXPECT_FALSE(EstimateJoin(InOlder(), shuffled, MapJoinOptions(), &join, &why));
  EXPECT_EQ(why.rfind("refused: ", 0), 0u) << why;

  // The landmarks agree but the newer map placed the camera 10 degrees off.
  Relocalisation turned = InNewer();
  turned.T_root_camera.R =
      turned.T_root_camera.R *
      Eigen::AngleAxisd(10.0 * M_PI / 180.0, Eigen::Vector3d::UnitY()).toRotationMatrix();
  EXPECT_FALSE(EstimateJoin(InOlder(), turned, MapJoinOptions(), &join, &why));
  EXPECT_EQ(why.rfind("refused: ", 0), 0u) << why;
  EXPECT_NEAR(join.rotation_deg, 10.0, 1e-6);

  // 5% of the size apart at the camera's depth: moved along its axis.
  Relocalisation moved = InNewer();
  moved.T_root_camera.t += moved.T_root_camera.R * Eigen::Vector3d(0.0, 0.0, 0.3 * G_.scale);
  EXPECT_FALSE(EstimateJoin(InOlder(), moved, MapJoinOptions(), &join, &why));
  EXPECT_GT(join.position_share, 0.05);
}

// Joins at two frames (keyframes 4 and 5, both in both maps) agree; one whose scale, rotation
// or translation is off does not.
TEST_P(MapJoinTest, JoinsAtTwoFramesAgree) {
  MapJoin first, second;
  std::string why;
  ASSERT_TRUE(EstimateJoin(Place(*older_, older_landmarks_, kNewerFirst, kNewerFirst),
                           Place(*newer_, newer_landmarks_, 0, kNewerFirst), MapJoinOptions(),
                           &first, &why))
      << why;
  ASSERT_TRUE(EstimateJoin(InOlder(), InNewer(), MapJoinOptions(), &second, &why)) << why;
  EXPECT_TRUE(JoinsAgree(first, second, MapJoinOptions(), &why)) << why;
  EXPECT_EQ(why.rfind("the camera 0.00 deg and 0.000 of the depth apart", 0), 0u) << why;
  MapJoin scaled = second;
  scaled.older_from_newer.scale *= 1.08;
  EXPECT_FALSE(JoinsAgree(first, scaled, MapJoinOptions(), &why)) << why;
  MapJoin turned = second;
  turned.older_from_newer.R = Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
                              turned.older_from_newer.R;
  EXPECT_FALSE(JoinsAgree(first, turned, MapJoinOptions(), &why)) << why;
  MapJoin moved = second;
  moved.older_from_newer.t += Eigen::Vector3d(0.0, 0.0, 0.1 * second.depth);
  EXPECT_FALSE(JoinsAgree(first, moved, MapJoinOptions(), &why)) << why;
}

TEST_P(MapJoinTest, AppendedMapHoldsTheSceneInTheOlderFrame) {
  MapJoin join;
  std::string why;
  ASSERT_TRUE(EstimateJoin(InOlder(), InNewer(), MapJoinOptions(), &join, &why)) << why;
  const size_t older_keyframes = older_->map().num_keyframes();
  const size_t older_landmarks = older_->map().num_landmarks();
  const size_t measurements = older_->map().num_measurements() + newer_->map().num_measurements();
  const JoinedIds ids = AppendJoinedMap(*newer_, join, older_.get());
  const Map& joined = older_->map();
  ASSERT_EQ(joined.num_keyframes(), older_keyframes + kKeyframes - kNewerFirst);
  EXPECT_EQ(joined.keyframe(ids.keyframes[0]).parent, KeyframeId(kFrame));
  EXPECT_EQ(joined.num_measurements(), measurements);
  EXPECT_EQ(joined.num_landmarks(),
            older_landmarks + newer_->map().num_landmarks() - join.fused.size());
  // Every keyframe and landmark where the scene has it (the older root is the world).
  for (int k = kNewerFirst; k < kKeyframes; ++k) {
    const Rigid3d T = joined.T_root_keyframe(ids.keyframes[k - kNewerFirst]);
    EXPECT_LT(AngleDeg(T.R.transpose() * T_world_keyframe_[k].R), 1e-6) << "keyframe " << k;
    EXPECT_LT((T.t - T_world_keyframe_[k].t).norm(), 1e-9) << "keyframe " << k;
    EXPECT_EQ(joined.keyframe(ids.keyframes[k - kNewerFirst]).timestamp, k);
  }
  for (size_t i = 0; i < points_.size(); ++i) {
    if (newer_landmarks_[i] == kInvalidLandmark) continue;
    const LandmarkId l = ids.landmarks[newer_landmarks_[i]];
    EXPECT_LT((joined.PositionInRoot(l) - points_[i]).norm(), 1e-9) << "point " << i;
    // A point both maps had (and the frame saw) is one landmark, measured in both.
    if (older_landmarks_[i] != kInvalidLandmark) {
      Eigen::Vector2d pixel;
      if (Project(T_world_keyframe_[kFrame], points_[i], &pixel)) {
        EXPECT_EQ(l, older_landmarks_[i]);
        EXPECT_GE(older_->observers(l).size(), 4u);
      }
    }
  }
  const ReprojectionStats stats = ComputeReprojectionStats(joined);
  EXPECT_EQ(stats.count, measurements);
  EXPECT_LT(stats.rms_px, 1e-6);
}

// The joined map adjusted: from the truth nothing moves; from a newer map with noise (its
// points, poses and scale off, as a second monocular map is) the adjustment brings the newer
// keyframes back to the truth, in the older map's frame and scale.
TEST_P(MapJoinTest, JoinedMapIsAdjustedToTheTruth) {
  MapJoin join;
  std::string why;
  ASSERT_TRUE(EstimateJoin(InOlder(), InNewer(), MapJoinOptions(), &join, &why)) << why;
  {
    // Every residual path (both Jacobians, each loss, the relative map and its global-frame
    // twin) is at its minimum on the joined truth.
    FrontendMap copy = *older_;
    AppendJoinedMap(*newer_, join, &copy);
    for (const bool global : {false, true}) {
      for (const JacobianType jacobian : {JacobianType::kAnalytic, JacobianType::kAutomatic}) {
        for (const LossType loss : {LossType::kNone, LossType::kHuber, LossType::kCauchy}) {
          Map map = global ? ToGlobalFrame(copy.map()) : copy.map();
          BundleAdjusterOptions options;
          options.jacobian = jacobian;
          options.loss = loss;
          AdjustmentSummary summary;
          std::string error;
          ASSERT_TRUE(Adjust(options, ProblemSelection(), &map, &summary, &error)) << error;
          EXPECT_LT(summary.initial_cost, 1e-12) << "global " << global;
          EXPECT_LT(summary.final_cost, 1e-12) << "global " << global;
        }
      }
    }
  }
  std::mt19937_64 rng(3);
  std::normal_distribution<double> noise(0.0, 1.0);
  Map& newer = newer_->map();
  for (KeyframeId k = 1; k < newer.num_keyframes(); ++k) {
    for (int j = 0; j < 6; ++j) newer.mutable_twist(k)[j] += 0.005 * noise(rng);
  }
  for (LandmarkId l = 0; l < newer.num_landmarks(); ++l) {
    for (int j = 0; j < 3; ++j) newer.mutable_position(l)[j] += 0.02 * noise(rng);
  }
  ASSERT_TRUE(EstimateJoin(InOlder(), InNewer(), MapJoinOptions(), &join, &why)) << why;
  const JoinedIds ids = AppendJoinedMap(*newer_, join, older_.get());
  const double before = ComputeReprojectionStats(older_->map()).rms_px;
  EXPECT_GT(before, 1.0);
  AdjustmentSummary summary;
  std::string error;
  BundleAdjusterOptions options;
  options.solver.max_num_iterations = 50;
  ASSERT_TRUE(Adjust(options, ProblemSelection(), &older_->map(), &summary, &error)) << error;
  EXPECT_LT(summary.rms_reprojection_px, 1e-3);
  for (int k = kNewerFirst; k < kKeyframes; ++k) {
    const Rigid3d T = older_->map().T_root_keyframe(ids.keyframes[k - kNewerFirst]);
    EXPECT_LT((T.t - T_world_keyframe_[k].t).norm(), 1e-4) << "keyframe " << k;
  }
}

// Rotations between the maps' worlds near identity, a quarter turn and near a half turn.
INSTANTIATE_TEST_SUITE_P(Rotations, MapJoinTest, ::testing::Values(1e-4, M_PI / 2, M_PI - 1e-4));

}  // namespace
}  // namespace rba
