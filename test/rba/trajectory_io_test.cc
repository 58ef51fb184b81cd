#include "rba/trajectory_io.h"

#include <gtest/gtest.h>
#include <stdlib.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "rba/se3.h"
#include "rba/stamped_pose.h"
#include "test/support/data_dir.h"
#include "test/support/temp_dir_test.h"

namespace rba {
namespace {

// A smooth trajectory with rotations of all sizes (up to near pi), timestamps 0.1 s apart.
Trajectory MakeTrajectory(int n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Trajectory trajectory;
  for (int i = 0; i < n; ++i) {
    StampedPose pose;
    pose.timestamp = 1403715273.262142976 + 0.1 * i;
    const double s = 0.3 * i;
    pose.T_world_camera.t =
        Eigen::Vector3d(std::cos(s) * 2 + 0.1 * u(rng), std::sin(1.3 * s) + 0.1 * u(rng), 0.2 * s);
    Eigen::Vector3d phi(u(rng), u(rng), u(rng));
    phi *= (i == 0 ? 3.1 : 0.1 * i) / phi.norm();
    pose.T_world_camera.R = ExpSO3(phi);
    trajectory.push_back(pose);
  }
  return trajectory;
}

Similarity3 MakeSimilarity(double scale) {
  Similarity3 s;
  s.scale = scale;
  s.R = ExpSO3(Eigen::Vector3d(0.4, -1.1, 2.3));
  s.t = Eigen::Vector3d(3.0, -2.0, 0.5);
  return s;
}

class TrajectoryIoTest : public test::TempDirTest {
 protected:
};

void ExpectSamePoses(const Trajectory& a, const Trajectory& b, double rotation_tolerance) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].timestamp, b[i].timestamp) << i;
    EXPECT_EQ(a[i].T_world_camera.t, b[i].T_world_camera.t) << i;
    EXPECT_LT((a[i].T_world_camera.R - b[i].T_world_camera.R).cwiseAbs().maxCoeff(),
              rotation_tolerance)
        << i;
  }
}

TEST_F(TrajectoryIoTest, TumRoundTripIsExactInTimeAndPosition) {
  const Trajectory trajectory = MakeTrajectory(40, 1);
  const std::string path = TempPath("trajectory.txt");
  std::string error;
  ASSERT_TRUE(WriteTumTrajectory(path, trajectory, &error)) << error;
  // Only the target is in the directory: the temporary was renamed.
  for (const auto& entry : std::filesystem::directory_iterator(dir_)) {
    EXPECT_EQ(entry.path().string(), path);
  }
  Trajectory read;
  ASSERT_TRUE(ReadTumTrajectory(path, &read, &error)) << error;
  ExpectSamePoses(trajectory, read, 1e-15);

  std::ifstream in(path);
  std::string header;
  std::getline(in, header);
  EXPECT_EQ(header, "# timestamp tx ty tz qx qy qz qw");
}

TEST_F(TrajectoryIoTest, TumReadsCommentsBlankLinesCommasAndCrlf) {
  const std::string path = WriteText("t.txt",
                                     "# header\r\n"
                                     "\r\n"
                                     "1.5 1 2 3 0 0 0 1\r\n"
                                     "  2.5,4,5,6,0,0,1,0  # a comment\n"
                                     "3.5\t7 8 9 0 0 0 1.001\n");  // Normalised to identity.
  Trajectory t;
  std::string error;
  ASSERT_TRUE(ReadTumTrajectory(path, &t, &error)) << error;
  ASSERT_EQ(t.size(), 3u);
  EXPECT_EQ(t[0].timestamp, 1.5);
  EXPECT_EQ(t[1].T_world_camera.t, Eigen::Vector3d(4, 5, 6));
  // qz = 1: 180 degrees about z.
  EXPECT_LT(
      (t[1].T_world_camera.R - Eigen::Vector3d(-1, -1, 1).asDiagonal().toDenseMatrix()).norm(),
      1e-15);
  EXPECT_EQ(t[2].T_world_camera.R, Eigen::Matrix3d::Identity());
}

TEST_F(TrajectoryIoTest, TumErrorsNameFileAndLine) {
  Trajectory t;
  std::string error;
  const std::string missing = TempPath("missing.txt");
  EXPECT_FALSE(ReadTumTrajectory(missing, &t, &error));
  EXPECT_EQ(error, missing + ": cannot open: No such file or directory");

  const std::string short_line = WriteText("short.txt", "# c\n1 0 0 0 0 0 0 1\n\n2 0 0 0 0 0 1\n");
  EXPECT_FALSE(ReadTumTrajectory(short_line, &t, &error));
  EXPECT_EQ(error, short_line + ":4: expected 8 fields 'timestamp tx ty tz qx qy qz qw', found 7");

  const std::string bad_number = WriteText("nan.txt", "1 0 0 0 0 0 0 1\n2 0 x1 0 0 0 0 1\n");
  EXPECT_FALSE(ReadTumTrajectory(bad_number, &t, &error));
  EXPECT_EQ(error, bad_number + ":2: field 3 'x1' is not a finite number");

  const std::string bad_quaternion = WriteText("q.txt", "1 0 0 0 0 0 0 0.5\n");
  EXPECT_FALSE(ReadTumTrajectory(bad_quaternion, &t, &error));
  EXPECT_EQ(error, bad_quaternion + ":1: quaternion norm 0.5 is not 1");
  EXPECT_TRUE(t.empty());  // Never written on failure.
}

TEST_F(TrajectoryIoTest, KittiRoundTripWithTimes) {
  const Trajectory trajectory = MakeTrajectory(25, 2);
  const std::string path = TempPath("poses.txt");
  std::string error;
  ASSERT_TRUE(WriteKittiPoses(path, trajectory, &error)) << error;
  std::string times_text;
  for (const StampedPose& pose : trajectory) {
    char buffer[64];
    std::snprintf(buffer, sizeof(buffer), "%.17g\n", pose.timestamp);
    times_text += buffer;
  }
  const std::string times = WriteText("times.txt", times_text);
  Trajectory read;
  ASSERT_TRUE(ReadKittiTrajectory(path, times, &read, &error)) << error;
  ExpectSamePoses(trajectory, read, 1e-15);

  // Without times: frame numbers.
  ASSERT_TRUE(ReadKittiTrajectory(path, "", &read, &error)) << error;
  ASSERT_EQ(read.size(), 25u);
  EXPECT_EQ(read[0].timestamp, 0.0);
  EXPECT_EQ(read[24].timestamp, 24.0);
}

TEST_F(TrajectoryIoTest, KittiErrorsNameFileAndLine) {
  const std::string identity = "1 0 0 0 0 1 0 0 0 0 1 0\n";
  Trajectory t;
  std::string error;
  const std::string short_line =
      WriteText("a.txt", identity + identity + "1 0 0 0 0 1 0 0 0 0 1\n");
  EXPECT_FALSE(ReadKittiTrajectory(short_line, "", &t, &error));
  EXPECT_EQ(error, short_line + ":3: expected 12 numbers (3x4 row-major pose), found 11");

  const std::string not_rotation = WriteText("b.txt", identity + "2 0 0 0 0 1 0 0 0 0 1 0\n");
  EXPECT_FALSE(ReadKittiTrajectory(not_rotation, "", &t, &error));
  EXPECT_EQ(error.rfind(not_rotation + ":2: the 3x3 block is not a rotation", 0), 0u) << error;

  const std::string good = WriteText("c.txt", identity + identity);
  const std::string times = WriteText("times.txt", "0\n0.1\n0.2\n");
  EXPECT_FALSE(ReadKittiTrajectory(good, times, &t, &error));
  EXPECT_EQ(error, times + ": 3 times for 2 poses in " + good);

  const std::string bad_time = WriteText("times2.txt", "0\n0.1 0.2\n");
  EXPECT_FALSE(ReadKittiTrajectory(good, bad_time, &t, &error));
  EXPECT_EQ(error, bad_time + ":2: expected one time per line, found 2 fields");
}

TEST_F(TrajectoryIoTest, EurocErrorsNameFileAndLine) {
  Trajectory t;
  std::string error;
  const std::string header = "#timestamp,px,py,pz,qw,qx,qy,qz\n";
  const std::string short_line = WriteText("a.csv", header + "100,1,2,3,1,0,0\n");
  EXPECT_FALSE(ReadEurocGroundTruth(short_line, &t, &error));
  EXPECT_EQ(error, short_line +
                       ":2: expected at least 8 comma-separated fields 'timestamp_ns, px, py, pz, "
                       "qw, qx, qy, qz', found 7");
  const std::string bad_stamp =
      WriteText("b.csv", header + "100,1,2,3,1,0,0,0\n1.5e9,1,2,3,1,0,0,0\n");
  EXPECT_FALSE(ReadEurocGroundTruth(bad_stamp, &t, &error));
  EXPECT_EQ(error, bad_stamp + ":3: timestamp '1.5e9' is not an integer number of nanoseconds");

  const std::string good = WriteText("c.csv", header + "1500000000, 1, 2, 3, 0, 0, 0, 1, 9, 9\n");
  ASSERT_TRUE(ReadEurocGroundTruth(good, &t, &error)) << error;
  ASSERT_EQ(t.size(), 1u);
  EXPECT_EQ(t[0].timestamp, 1.5);
  EXPECT_EQ(t[0].T_world_camera.t, Eigen::Vector3d(1, 2, 3));
  EXPECT_LT(
      (t[0].T_world_camera.R - Eigen::Vector3d(-1, -1, 1).asDiagonal().toDenseMatrix()).norm(),
      1e-15);
}

TEST(BodyToCamera, ComposesOnTheRight) {
  Trajectory body = MakeTrajectory(3, 3);
  Rigid3d T_body_camera;
  T_body_camera.R = ExpSO3(Eigen::Vector3d(0.1, 0.2, -1.5));
  T_body_camera.t = Eigen::Vector3d(0.05, -0.02, 0.01);
  const Trajectory camera = BodyToCameraTrajectory(body, T_body_camera);
  ASSERT_EQ(camera.size(), 3u);
  for (size_t i = 0; i < 3; ++i) {
    // The camera centre is the body pose applied to the camera's position in the body.
    const Eigen::Vector3d centre = body[i].T_world_camera * T_body_camera.t;
    EXPECT_LT((camera[i].T_world_camera.t - centre).norm(), 1e-15);
    EXPECT_LT((camera[i].T_world_camera.R - body[i].T_world_camera.R * T_body_camera.R).norm(),
              1e-15);
    EXPECT_EQ(camera[i].timestamp, body[i].timestamp);
  }
}

TEST(Associate, NearestOneToOneWithJitterAndMissingStamps) {
  // Ground truth at 100 Hz with a gap in [0.95, 1.55); the estimate at 10 Hz, +-3 ms jitter.
  Trajectory groundtruth;
  for (int k = 0; k < 300; ++k) {
    if (k >= 95 && k < 155) continue;
    StampedPose pose;
    pose.timestamp = 0.01 * k;
    groundtruth.push_back(pose);
  }
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> jitter(-0.003, 0.003);
  Trajectory estimate;
  for (int k = 29; k >= 0; --k) {  // Unsorted input.
    StampedPose pose;
    pose.timestamp = 0.1 * k + jitter(rng);
    estimate.push_back(pose);
  }
  const std::vector<TimestampMatch> matches = Associate(estimate, groundtruth, 0.02);
  // Estimates at 1.0 .. 1.5 have no ground truth within 20 ms.
  EXPECT_EQ(matches.size(), 24u);
  std::vector<bool> used(groundtruth.size(), false);
  for (size_t m = 0; m < matches.size(); ++m) {
    const double t = estimate[matches[m].estimate_index].timestamp;
    const double g = groundtruth[matches[m].groundtruth_index].timestamp;
    EXPECT_LE(std::abs(t - g), 0.005) << t;  // The nearest ground truth is within 5 ms.
    EXPECT_FALSE(used[matches[m].groundtruth_index]);
    used[matches[m].groundtruth_index] = true;
    if (m > 0) {
      EXPECT_LT(estimate[matches[m - 1].estimate_index].timestamp, t);  // Sorted.
    }
    EXPECT_FALSE(t > 0.95 && t < 1.55) << t;
  }
}

TEST(Associate, ClosestPairWinsAGroundTruthPose) {
  Trajectory estimate(2), groundtruth(2);
  estimate[0].timestamp = 0.0;
  estimate[1].timestamp = 0.011;
  groundtruth[0].timestamp = 0.01;
  groundtruth[1].timestamp = 0.5;
  const std::vector<TimestampMatch> matches = Associate(estimate, groundtruth, 0.02);
  ASSERT_EQ(matches.size(), 1u);  // One-to-one: estimate 0 loses ground truth 0 to estimate 1.
  EXPECT_EQ(matches[0].estimate_index, 1u);
  EXPECT_EQ(matches[0].groundtruth_index, 0u);
  EXPECT_EQ(Associate(estimate, groundtruth, 0.0005).size(), 0u);
  EXPECT_EQ(Associate(estimate, groundtruth, 0.001).size(), 1u);  // Inclusive bound.
}

TEST(Umeyama, RecoversAKnownSimilarityAndRigidTransform) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-5.0, 5.0);
  std::vector<Eigen::Vector3d> source;
  for (int i = 0; i < 50; ++i) source.emplace_back(u(rng), u(rng), u(rng));
  for (bool with_scale : {true, false}) {
    const Similarity3 truth = MakeSimilarity(with_scale ? 0.37 : 1.0);
    std::vector<Eigen::Vector3d> target;
    for (const auto& p : source) target.push_back(truth * p);
    Similarity3 found;
    std::string error;
    ASSERT_TRUE(UmeyamaAlignment(source, target, with_scale, &found, &error)) << error;
    EXPECT_NEAR(found.scale, truth.scale, 1e-9);
    EXPECT_LT((found.R - truth.R).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_LT((found.t - truth.t).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_NEAR(found.R.determinant(), 1.0, 1e-12);
  }
}

TEST(Umeyama, AgreesWithEigenOnNoisyAndMirroredPoints) {
  std::mt19937 rng(12);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Eigen::Vector3d> source, target;
  const Similarity3 truth = MakeSimilarity(2.0);
  for (int i = 0; i < 30; ++i) {
    source.emplace_back(u(rng), u(rng), u(rng));
    Eigen::Vector3d noisy = truth * source.back() + 0.3 * Eigen::Vector3d(u(rng), u(rng), u(rng));
    if (i % 2 == 0) noisy.z() = -noisy.z();  // Pull towards a reflection.
    target.push_back(noisy);
  }
  Eigen::Matrix3Xd src(3, source.size()), dst(3, target.size());
  for (size_t i = 0; i < source.size(); ++i) {
    src.col(i) = source[i];
    dst.col(i) = target[i];
  }
  for (bool with_scale : {true, false}) {
    const Eigen::Matrix4d eigen = Eigen::umeyama(src, dst, with_scale);
    Similarity3 found;
    std::string error;
    ASSERT_TRUE(UmeyamaAlignment(source, target, with_scale, &found, &error)) << error;
    const Eigen::Matrix3d sR = found.scale * found.R;
    EXPECT_LT((sR - eigen.topLeftCorner<3, 3>()).cwiseAbs().maxCoeff(), 1e-10);
    EXPECT_LT((found.t - eigen.topRightCorner<3, 1>()).cwiseAbs().maxCoeff(), 1e-10);
    EXPECT_NEAR(found.R.determinant(), 1.0, 1e-12);
  }
}

TEST(Umeyama, RejectsDegenerateInput) {
  Similarity3 s;
  std::string error;
  const std::vector<Eigen::Vector3d> one = {Eigen::Vector3d(1, 2, 3)};
  EXPECT_FALSE(UmeyamaAlignment(one, one, true, &s, &error));
  EXPECT_EQ(error, "alignment: needs at least 2 point pairs, got 1");
  const std::vector<Eigen::Vector3d> same(3, Eigen::Vector3d(1, 2, 3));
  EXPECT_FALSE(UmeyamaAlignment(same, same, true, &s, &error));
  EXPECT_EQ(error, "alignment: the source points coincide, so the scale is undetermined");
  EXPECT_TRUE(UmeyamaAlignment(same, same, false, &s, &error)) << error;
}

TEST(Ate, ZeroAfterAligningASimilarityTransformedCopy) {
  const Trajectory groundtruth = MakeTrajectory(60, 4);
  const Similarity3 S = MakeSimilarity(3.0);
  const Trajectory estimate = TransformTrajectory(S, groundtruth);
  AteResult sim3;
  std::string error;
  ASSERT_TRUE(ComputeAte(estimate, groundtruth, AteOptions{}, &sim3, &error)) << error;
  EXPECT_EQ(sim3.matched, 60u);
  EXPECT_LT(sim3.rmse, 1e-9);
  EXPECT_LT(sim3.max, 1e-9);
  EXPECT_NEAR(sim3.scale, 1.0 / 3.0, 1e-12);
  // The aligned estimate has zero relative error too.
  RpeResult rpe;
  ASSERT_TRUE(ComputeRpe(TransformTrajectory(sim3.alignment, estimate), groundtruth, sim3.matches,
                         RpeOptions{}, &rpe, &error))
      << error;
  EXPECT_EQ(rpe.pairs, 59u);
  EXPECT_LT(rpe.translation_rmse, 1e-9);
  EXPECT_LT(rpe.rotation_rmse_deg, 1e-6);

  // A rigid alignment cannot undo the scale.
  AteOptions rigid;
  rigid.with_scale = false;
  AteResult se3;
  ASSERT_TRUE(ComputeAte(estimate, groundtruth, rigid, &se3, &error)) << error;
  EXPECT_EQ(se3.scale, 1.0);
  EXPECT_GT(se3.rmse, 0.5);
}

TEST(Ate, StatisticsOfKnownErrors) {
  // Ground truth on the corners of a square in z = 0 and the estimate moved along +-z by
  // alternating amounts, uncorrelated with x and y: the best alignment is the identity.
  Trajectory groundtruth(4), estimate(4);
  const double corners[4][2] = {{1, 1}, {-1, 1}, {-1, -1}, {1, -1}};
  const double dz[4] = {0.1, -0.1, 0.1, -0.1};
  for (int i = 0; i < 4; ++i) {
    groundtruth[i].timestamp = estimate[i].timestamp = i;
    groundtruth[i].T_world_camera.t = Eigen::Vector3d(corners[i][0], corners[i][1], 0);
    estimate[i].T_world_camera.t = Eigen::Vector3d(corners[i][0], corners[i][1], dz[i]);
  }
  AteOptions options;
  options.with_scale = false;
  AteResult ate;
  std::string error;
  ASSERT_TRUE(ComputeAte(estimate, groundtruth, options, &ate, &error)) << error;
  EXPECT_LT((ate.alignment.R - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  EXPECT_NEAR(ate.rmse, 0.1, 1e-12);
  EXPECT_NEAR(ate.max, 0.1, 1e-12);
  // Recompute the statistics from the per-match errors by hand.
  ASSERT_EQ(ate.errors.size(), 4u);
  double sum = 0, sum2 = 0, max = 0;
  std::vector<double> sorted = ate.errors;
  std::sort(sorted.begin(), sorted.end());
  for (double e : ate.errors) {
    sum += e;
    sum2 += e * e;
    max = std::max(max, e);
  }
  EXPECT_NEAR(ate.mean, sum / 4, 1e-15);
  EXPECT_NEAR(ate.rmse, std::sqrt(sum2 / 4), 1e-15);
  EXPECT_NEAR(ate.median, 0.5 * (sorted[1] + sorted[2]), 1e-15);
  EXPECT_EQ(ate.max, max);

  // Too few matches.
  EXPECT_FALSE(ComputeAte(Trajectory(1), groundtruth, options, &ate, &error));
  EXPECT_EQ(error,
            "ATE: only 1 of 1 estimated poses have a ground truth pose within 0.02 s (ground "
            "truth: 4 poses; times: estimate 0 to 0 s, ground truth 0 to 3 s)");
}

// A video run stamps frame k at k / 30 s; ground truth numbered by frame. By timestamp only the
// first few frames pair up (a small, meaningless ATE); min_matched_fraction refuses that, and
// pairing by index measures the real error.
TEST(Ate, ClocksThatDisagreeAreRefusedAndIndexPairingMeasures) {
  Trajectory estimate, groundtruth;
  for (int k = 0; k < 60; ++k) {
    StampedPose g;
    g.timestamp = k;
    g.T_world_camera.t = Eigen::Vector3d(0.1 * k, std::sin(0.2 * k), 0.0);
    groundtruth.push_back(g);
    StampedPose e = g;
    e.timestamp = k / 30.0;
    e.T_world_camera.t = 2.0 * g.T_world_camera.t + Eigen::Vector3d(0.0, 0.0, k % 2 ? 0.02 : -0.02);
    estimate.push_back(e);
  }
  AteOptions options;
  options.max_dt = 0.02;
  AteResult ate;
  std::string error;
  ASSERT_TRUE(ComputeAte(estimate, groundtruth, options, &ate, &error)) << error;
  EXPECT_EQ(ate.matched, 2u);  // Frames 0 and 30 (at 0 and 1 s) against ground truth 0 and 1.

  options.min_matched_fraction = 0.5;
  EXPECT_FALSE(ComputeAte(estimate, groundtruth, options, &ate, &error));
  EXPECT_EQ(error,
            "ATE: only 2 of 60 estimated poses have a ground truth pose within 0.02 s (ground "
            "truth: 60 poses; times: estimate 0 to 1.96667 s, ground truth 0 to 59 s)");

  options.by_index = true;
  ASSERT_TRUE(ComputeAte(estimate, groundtruth, options, &ate, &error)) << error;
  EXPECT_EQ(ate.matched, 60u);
  EXPECT_NEAR(ate.scale, 0.5, 1e-3);
  EXPECT_NEAR(ate.rmse, 0.01, 1e-3);  // The +-2 cm in z, halved by the scale.
}

TEST(Rpe, ConstantScaleDriftByFramesAndByDistance) {
  // The ground truth steps 1 m along x, the estimate 1.1 m: each step is 0.1 m wrong.
  Trajectory groundtruth, estimate;
  for (int i = 0; i < 10; ++i) {
    StampedPose g, e;
    g.timestamp = e.timestamp = i;
    g.T_world_camera.t = Eigen::Vector3d(i, 0, 0);
    e.T_world_camera.t = Eigen::Vector3d(1.1 * i, 0, 0);
    groundtruth.push_back(g);
    estimate.push_back(e);
  }
  const std::vector<TimestampMatch> matches = Associate(estimate, groundtruth, 0.01);
  ASSERT_EQ(matches.size(), 10u);
  RpeResult rpe;
  std::string error;
  ASSERT_TRUE(ComputeRpe(estimate, groundtruth, matches, RpeOptions{}, &rpe, &error)) << error;
  EXPECT_EQ(rpe.pairs, 9u);
  EXPECT_NEAR(rpe.translation_rmse, 0.1, 1e-12);
  EXPECT_NEAR(rpe.translation_max, 0.1, 1e-12);
  EXPECT_EQ(rpe.rotation_rmse_deg, 0.0);

  RpeOptions three;
  three.delta_frames = 3;
  ASSERT_TRUE(ComputeRpe(estimate, groundtruth, matches, three, &rpe, &error)) << error;
  EXPECT_EQ(rpe.pairs, 7u);
  EXPECT_NEAR(rpe.translation_rmse, 0.3, 1e-12);

  RpeOptions distance;
  distance.delta_metres = 2.0;  // Pairs (i, i + 2).
  ASSERT_TRUE(ComputeRpe(estimate, groundtruth, matches, distance, &rpe, &error)) << error;
  EXPECT_EQ(rpe.pairs, 8u);
  EXPECT_NEAR(rpe.translation_rmse, 0.2, 1e-12);

  distance.delta_metres = 20.0;
  EXPECT_FALSE(ComputeRpe(estimate, groundtruth, matches, distance, &rpe, &error));
  EXPECT_EQ(error, "RPE: no pair of the 10 matched poses is 20 m of ground truth travel apart");
  RpeOptions bad;
  bad.delta_frames = 0;
  EXPECT_FALSE(ComputeRpe(estimate, groundtruth, matches, bad, &rpe, &error));
  EXPECT_EQ(error, "RPE: delta_frames must be >= 1 (or delta_metres > 0)");
}

TEST(ScaleProfile, ScaleThatChangesAtATurn) {
  // Twenty poses 1 m apart along x, then twenty along y; the estimate keeps the first leg's
  // scale and doubles its steps along the second (scale drift at the turn), in a frame rotated
  // and shifted from the ground truth's.
  Trajectory groundtruth, estimate;
  Eigen::Vector3d g(0, 0, 0), e(0, 0, 0);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.3, Eigen::Vector3d(0, 0, 1)).toRotationMatrix();
  for (int i = 0; i < 40; ++i) {
    const Eigen::Vector3d step = i < 20 ? Eigen::Vector3d(1, 0, 0) : Eigen::Vector3d(0, 1, 0);
    if (i > 0) {
      g += step;
      e += (i <= 20 ? 0.5 : 1.0) * step;
    }
    StampedPose gp, ep;
    gp.timestamp = ep.timestamp = i;
    gp.T_world_camera.t = g;
    ep.T_world_camera.t = R * e + Eigen::Vector3d(3, -1, 2);
    groundtruth.push_back(gp);
    estimate.push_back(ep);
  }
  const std::vector<TimestampMatch> matches = Associate(estimate, groundtruth, 0.01);
  std::vector<ScaleWindow> profile;
  std::string error;
  ASSERT_TRUE(ComputeScaleProfile(estimate, groundtruth, matches, 20, &profile, &error)) << error;
  ASSERT_EQ(profile.size(), 2u);
  EXPECT_EQ(profile[0].first, 0u);
  EXPECT_EQ(profile[1].count, 20u);
  EXPECT_NEAR(profile[0].scale, 2.0, 1e-9);
  EXPECT_NEAR(profile[1].scale, 1.0, 1e-9);
  EXPECT_NEAR(profile[0].spacing_ratio, 0.5, 1e-12);
  EXPECT_NEAR(profile[1].spacing_ratio, 1.0, 1e-12);
  EXPECT_EQ(profile[1].groundtruth_time, 20.0);

  ASSERT_TRUE(ComputeScaleProfile(estimate, groundtruth, matches, 30, &profile, &error));
  ASSERT_EQ(profile.size(), 2u);
  EXPECT_EQ(profile[1].count, 10u);
  EXPECT_FALSE(ComputeScaleProfile(estimate, groundtruth, matches, 1, &profile, &error));
  EXPECT_EQ(error, "scale profile: window must be >= 2 poses, got 1");
}

TEST(RealData, KittiSequence06Poses) {
  const std::string poses = test::DataPath("kitti/odometry_06_first51/poses/06.txt");
  const std::string times = test::DataPath("kitti/odometry_06_first51/sequences/06/times.txt");
  RBA_REQUIRE_DATA_FILE(poses);
  RBA_REQUIRE_DATA_FILE(times);
  Trajectory t;
  std::string error;
  ASSERT_TRUE(ReadKittiTrajectory(poses, times, &t, &error)) << error;
  ASSERT_EQ(t.size(), 51u);
  EXPECT_EQ(t[0].timestamp, 0.0);
  EXPECT_EQ(t[1].timestamp, 0.1044989);
  EXPECT_LT((t[0].T_world_camera.R - Eigen::Matrix3d::Identity()).norm(), 1e-9);
  // Line 2: "... -1.401751e-02 ... -2.820321e-02 ... 1.198998e+00".
  EXPECT_EQ(t[1].T_world_camera.t, Eigen::Vector3d(-1.401751e-02, -2.820321e-02, 1.198998e+00));
  for (const StampedPose& pose : t) {
    EXPECT_LT(
        (pose.T_world_camera.R.transpose() * pose.T_world_camera.R - Eigen::Matrix3d::Identity())
            .norm(),
        1e-14);
  }
}

TEST(RealData, VamrGroundTruth) {
  const std::string path = test::DataPath("vamr/desk_checkerboard_736/groundtruth.txt");
  RBA_REQUIRE_DATA_FILE(path);
  Trajectory t;
  std::string error;
  ASSERT_TRUE(ReadTumTrajectory(path, &t, &error)) << error;
  ASSERT_EQ(t.size(), 736u);
  EXPECT_EQ(t[0].timestamp, 1.0);
  EXPECT_EQ(t[735].timestamp, 736.0);
  EXPECT_EQ(t[0].T_world_camera.t, Eigen::Vector3d(0.135203435, 0.273481503, -0.314364393));
  // The camera looks at the board (z = 0) from about 0.46 m.
  for (const StampedPose& pose : t) {
    EXPECT_GT(pose.T_world_camera.t.norm(), 0.2);
    EXPECT_LT(pose.T_world_camera.t.norm(), 1.0);
  }
}

TEST(RealData, EurocGroundTruthAgreesWithTheOfficialTumCopy) {
  const std::string csv =
      test::DataPath("euroc/V1_01_easy_95f/mav0/state_groundtruth_estimate0/data.csv");
  const std::string official = test::DataPath("euroc/V1_01_easy_95f/groundtruth_official_tum.txt");
  RBA_REQUIRE_DATA_FILE(csv);
  RBA_REQUIRE_DATA_FILE(official);
  Trajectory body, tum;
  std::string error;
  ASSERT_TRUE(ReadEurocGroundTruth(csv, &body, &error)) << error;
  ASSERT_EQ(body.size(), 115u);
  EXPECT_EQ(body[0].timestamp, 1403715273262142976 / 1e9);
  EXPECT_EQ(body[0].T_world_camera.t, Eigen::Vector3d(0.878895, 2.1834, 0.948427));
  const Eigen::Quaterniond q0(body[0].T_world_camera.R);
  const Eigen::Quaterniond expected =
      Eigen::Quaterniond(0.069433, -0.824237, -0.106942, -0.551702).normalized();
  EXPECT_NEAR(std::abs(q0.dot(expected)), 1.0, 1e-12);

  // Two distributions of the same Vicon ground truth, in ns csv and in seconds TUM: the
  // association across the formats and the positions must agree to millimetres.
  ASSERT_TRUE(ReadTumTrajectory(official, &tum, &error)) << error;
  AteOptions options;
  options.max_dt = 0.003;
  options.with_scale = false;
  AteResult ate;
  ASSERT_TRUE(ComputeAte(body, tum, options, &ate, &error)) << error;
  EXPECT_GE(ate.matched, 70u);
  EXPECT_LT(ate.rmse, 0.01);
}

}  // namespace
}  // namespace rba
