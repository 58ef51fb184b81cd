#include "rba/bal_io.h"

#include <ceres/rotation.h>
#include <gtest/gtest.h>
#include <stdlib.h>

#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "rba/camera.h"
#include "rba/keyframe_tree.h"
#include "rba/map.h"
#include "rba/se3.h"
#include "test/support/data_dir.h"
#include "test/support/map_compare.h"
#include "test/support/temp_dir_test.h"

namespace rba {
namespace {

constexpr char kLadybug[] = "bal/ladybug/problem-49-7776-pre.txt";
constexpr char kShrunk[] = "bal/shrunk/bal-ladybug-problem-49-7776-pre-shrink-1800.txt";
constexpr char kDubrovnik11[] = "bal/dubrovnik_subsets/dubrovnik-1-1-pre.txt";
constexpr char kDubrovnik3718[] = "bal/dubrovnik_subsets/dubrovnik-3-7-18-pre.txt";
constexpr char kDubrovnik37[] = "bal/dubrovnik_subsets/dubrovnik-3-7-pre.txt";

// The numbers of a BAL file read with iostreams, independently of ReadBal.
struct RawBal {
  int num_cameras = 0;
  int num_points = 0;
  int num_observations = 0;
  std::vector<std::array<int, 2>> indices;  // camera, point
  std::vector<std::array<double, 2>> pixels;
  std::vector<std::array<double, 9>> cameras;
  std::vector<std::array<double, 3>> points;
};

bool ReadRaw(const std::string& path, RawBal* raw) {
  std::ifstream in(path);
  if (!(in >> raw->num_cameras >> raw->num_points >> raw->num_observations)) return false;
  raw->indices.resize(raw->num_observations);
  raw->pixels.resize(raw->num_observations);
  for (int j = 0; j < raw->num_observations; ++j) {
    in >> raw->indices[j][0] >> raw->indices[j][1] >> raw->pixels[j][0] >> raw->pixels[j][1];
  }
  raw->cameras.resize(raw->num_cameras);
  for (auto& camera : raw->cameras) {
    for (double& v : camera) in >> v;
  }
  raw->points.resize(raw->num_points);
  for (auto& point : raw->points) {
    for (double& v : point) in >> v;
  }
  std::string rest;
  return static_cast<bool>(in) && !(in >> rest);
}

// The BAL projection straight from the file's numbers, with Ceres' rotation.
Eigen::Vector2d RawProject(const std::array<double, 9>& c, const std::array<double, 3>& X) {
  double P[3];
  ceres::AngleAxisRotatePoint(c.data(), X.data(), P);
  for (int i = 0; i < 3; ++i) P[i] += c[3 + i];
  const double x = -P[0] / P[2];
  const double y = -P[1] / P[2];
  const double r2 = x * x + y * y;
  const double d = 1.0 + c[7] * r2 + c[8] * r2 * r2;
  return Eigen::Vector2d(c[6] * d * x, c[6] * d * y);
}

Eigen::Matrix3d RawRotation(const std::array<double, 9>& c) {
  Eigen::Matrix3d R;
  ceres::AngleAxisToRotationMatrix(c.data(), R.data());  // Column-major, as Eigen.
  return R;
}

double RelativeError(double a, double b) { return std::abs(a - b) / std::max(1.0, std::abs(b)); }

// Every number of two raw files agrees to 1e-9 (relative above 1); rotations are compared as
// matrices, since an angle-axis above pi is written back as its equivalent below pi.
void ExpectSameRaw(const RawBal& a, const RawBal& b, double tolerance = 1e-9) {
  ASSERT_EQ(a.num_cameras, b.num_cameras);
  ASSERT_EQ(a.num_points, b.num_points);
  ASSERT_EQ(a.num_observations, b.num_observations);
  for (int j = 0; j < a.num_observations; ++j) {
    ASSERT_EQ(a.indices[j], b.indices[j]) << "observation " << j;
    for (int i = 0; i < 2; ++i) {
      ASSERT_LE(RelativeError(a.pixels[j][i], b.pixels[j][i]), tolerance) << "observation " << j;
    }
  }
  for (int k = 0; k < a.num_cameras; ++k) {
    const Eigen::Matrix3d Ra = RawRotation(a.cameras[k]);
    const Eigen::Matrix3d Rb = RawRotation(b.cameras[k]);
    ASSERT_LE((Ra - Rb).cwiseAbs().maxCoeff(), tolerance) << "camera " << k;
    const double angle =
        std::sqrt(b.cameras[k][0] * b.cameras[k][0] + b.cameras[k][1] * b.cameras[k][1] +
                  b.cameras[k][2] * b.cameras[k][2]);
    const int first = angle < 3.0 ? 0 : 3;  // Far from pi the angle-axis itself must agree.
    for (int i = first; i < 9; ++i) {
      ASSERT_LE(RelativeError(a.cameras[k][i], b.cameras[k][i]), tolerance)
          << "camera " << k << " parameter " << i;
    }
  }
  for (int p = 0; p < a.num_points; ++p) {
    for (int i = 0; i < 3; ++i) {
      ASSERT_LE(RelativeError(a.points[p][i], b.points[p][i]), tolerance) << "point " << p;
    }
  }
}

std::vector<std::string> ReadLines(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

// A temporary directory per test, removed afterwards.
class BalIoTest : public test::TempDirTest {
 protected:
  // Writes lines, each ended by a newline.
  std::string WriteLines(const std::string& name, const std::vector<std::string>& lines) const {
    std::string text;
    for (const std::string& line : lines) text += line + "\n";
    return WriteText(name, text);
  }

  // Reads a broken file and expects failure with "<path>:<line>:" and `keyword` in the error.
  void ExpectError(const std::string& path, int line, const std::string& keyword) const {
    BalScene scene;
    std::string error;
    EXPECT_FALSE(ReadBal(path, &scene, &error)) << path;
    EXPECT_NE(error.find(path + ":" + std::to_string(line) + ":"), std::string::npos)
        << "expected line " << line << " in: " << error;
    EXPECT_NE(error.find(keyword), std::string::npos)
        << "expected '" << keyword << "' in: " << error;
  }
};

void ExpectCounts(const std::string& relative, size_t cameras, size_t points, size_t observations) {
  const std::string path = test::DataPath(relative);
  RBA_REQUIRE_DATA_FILE(path);
  BalScene scene;
  std::string error;
  ASSERT_TRUE(ReadBal(path, &scene, &error)) << error;
  const Map& map = scene.map;
  EXPECT_EQ(map.num_keyframes(), cameras);
  EXPECT_EQ(map.cameras().size(), cameras);
  EXPECT_EQ(map.num_landmarks(), points);
  EXPECT_EQ(map.num_measurements(), observations);
  // The global frame: a star tree at keyframe 0 (camera 0), landmarks in keyframe 0.
  ASSERT_GT(map.num_keyframes(), 0u);
  EXPECT_EQ(map.keyframe(0).parent, kInvalidKeyframe);
  for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
    if (k > 0) {
      EXPECT_EQ(map.keyframe(k).parent, 0u);
    }
    EXPECT_EQ(map.keyframe(k).camera, CameraId(k));  // One camera per BAL keyframe.
    EXPECT_EQ(map.camera(CameraId(k)).model, CameraModel::kBal);
  }
  for (const Landmark& landmark : map.landmarks()) EXPECT_EQ(landmark.reference, 0u);
  for (const Measurement& m : map.measurements()) EXPECT_EQ(m.sigma, 1.0);
}

TEST(ReadBalTest, ReadsLadybug) {
  // Load time is measured in BENCHMARKS.md, not asserted here.
  ExpectCounts(kLadybug, 49, 7776, 31843);
}

TEST(ReadBalTest, ReadsShrunkLadybug) { ExpectCounts(kShrunk, 49, 1800, 10863); }

TEST(ReadBalTest, ReadsDubrovnikSubsets) {
  ExpectCounts(kDubrovnik11, 1, 1, 1);
  ExpectCounts(kDubrovnik3718, 3, 7, 18);
  ExpectCounts(kDubrovnik37, 3, 7, 19);
}

// The parsed scene holds exactly the file's numbers, and projecting through the map gives the
// BAL projection of the raw numbers.
void ExpectSameAsRaw(const std::string& relative) {
  const std::string path = test::DataPath(relative);
  RBA_REQUIRE_DATA_FILE(path);
  BalScene scene;
  std::string error;
  ASSERT_TRUE(ReadBal(path, &scene, &error)) << error;
  RawBal raw;
  ASSERT_TRUE(ReadRaw(path, &raw)) << path;
  const Map& map = scene.map;
  ASSERT_EQ(map.num_measurements(), static_cast<size_t>(raw.num_observations));

  // The root is camera 0.
  const Rigid3d T_camera0_world = scene.T_world_root.Inverse();
  EXPECT_LE((T_camera0_world.R - RawRotation(raw.cameras[0])).cwiseAbs().maxCoeff(), 1e-12);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(T_camera0_world.t[i], raw.cameras[0][3 + i], 1e-12);

  for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
    const auto& c = raw.cameras[k];
    EXPECT_EQ(map.camera(map.keyframe(k).camera).params, std::vector<double>({c[6], c[7], c[8]}));
  }
  int compared = 0;
  for (size_t j = 0; j < map.num_measurements(); ++j) {
    const Measurement& m = map.measurements()[j];
    ASSERT_EQ(m.keyframe, static_cast<KeyframeId>(raw.indices[j][0])) << "observation " << j;
    ASSERT_EQ(m.landmark, static_cast<LandmarkId>(raw.indices[j][1])) << "observation " << j;
    ASSERT_EQ(m.pixel.x(), raw.pixels[j][0]);
    ASSERT_EQ(m.pixel.y(), raw.pixels[j][1]);

    const Eigen::Vector2d expected = RawProject(raw.cameras[m.keyframe], raw.points[m.landmark]);
    const Eigen::Vector3d p_camera =
        map.T_root_keyframe(m.keyframe).Inverse() * map.PositionInRoot(m.landmark);
    Eigen::Vector2d projected;
    map.camera(map.keyframe(m.keyframe).camera).Project(p_camera, &projected);
    for (int i = 0; i < 2; ++i) {
      ASSERT_LE(std::abs(projected[i] - expected[i]), 1e-9 * std::max(1.0, expected.norm()))
          << "observation " << j << ": map " << projected.transpose() << " raw "
          << expected.transpose();
    }
    ++compared;
  }
  EXPECT_EQ(compared, raw.num_observations);
}

TEST(ReadBalTest, ReprojectionAgreesWithRawFormulaShrunk) { ExpectSameAsRaw(kShrunk); }
TEST(ReadBalTest, ReprojectionAgreesWithRawFormulaLadybug) { ExpectSameAsRaw(kLadybug); }
TEST(ReadBalTest, ReprojectionAgreesWithRawFormulaDubrovnik) {
  ExpectSameAsRaw(kDubrovnik11);
  ExpectSameAsRaw(kDubrovnik3718);
  ExpectSameAsRaw(kDubrovnik37);
}

TEST_F(BalIoTest, RoundTripGlobalAndRelativeFrame) {
  for (const char* relative : {kShrunk, kDubrovnik37, kDubrovnik3718, kDubrovnik11}) {
    SCOPED_TRACE(relative);
    const std::string path = test::DataPath(relative);
    RBA_REQUIRE_DATA_FILE(path);
    RawBal original;
    ASSERT_TRUE(ReadRaw(path, &original));
    BalScene scene;
    std::string error;
    ASSERT_TRUE(ReadBal(path, &scene, &error)) << error;

    // Global frame, as read.
    const std::string global_path = TempPath("global.txt");
    ASSERT_TRUE(WriteBal(global_path, scene.map, scene.T_world_root, &error)) << error;
    RawBal written;
    ASSERT_TRUE(ReadRaw(global_path, &written)) << global_path;
    ExpectSameRaw(written, original);
    BalScene again;
    ASSERT_TRUE(ReadBal(global_path, &again, &error)) << error;
    EXPECT_EQ(again.map.num_keyframes(), scene.map.num_keyframes());
    EXPECT_EQ(again.map.num_landmarks(), scene.map.num_landmarks());
    EXPECT_EQ(again.map.num_measurements(), scene.map.num_measurements());
    for (LandmarkId i = 0; i < scene.map.num_landmarks(); ++i) {
      ASSERT_LE((again.map.PositionInRoot(i) - scene.map.PositionInRoot(i)).norm(),
                1e-9 * std::max(1.0, scene.map.PositionInRoot(i).norm()));
    }

    // Relative frame: the covisibility tree, landmarks in their first observers.
    const Map relative_map = ToRelativeFrame(scene.map);
    ASSERT_EQ(relative_map.num_keyframes(), scene.map.num_keyframes());
    if (std::string(relative) == kShrunk) {
      // The test means something only if the tree is not the star any more.
      int non_star = 0;
      for (const Keyframe& kf : relative_map.keyframes()) non_star += kf.parent > 0 ? 1 : 0;
      for (const Landmark& l : relative_map.landmarks()) non_star += l.reference > 0 ? 1 : 0;
      EXPECT_GT(non_star, 100);
    }
    const std::string relative_path = TempPath("relative.txt");
    ASSERT_TRUE(WriteBal(relative_path, relative_map, scene.T_world_root, &error)) << error;
    RawBal written_relative;
    ASSERT_TRUE(ReadRaw(relative_path, &written_relative)) << relative_path;
    ExpectSameRaw(written_relative, original);
  }
}

// Rotations near and beyond pi, which need LogSO3's near-pi branch and come back as the
// equivalent rotation. Needs no data.
TEST_F(BalIoTest, RoundTripRotationsNearPi) {
  constexpr double pi = 3.14159265358979323846;
  const std::vector<std::array<double, 3>> rotations = {
      {0.1, -0.2, 0.3},          {pi, 0, 0}, {0, pi - 1e-7, 0}, {1e-9, 0, 0}, {0, 0, 0},
      {2.5, 2.5, 0.0},  // |aa| > pi: comes back as 2 pi - |aa|.
      {0.6 * pi, -0.8 * pi, 0.0}};
  std::ostringstream text;
  text.precision(17);
  const int n = static_cast<int>(rotations.size());
  text << n << " 2 " << 2 * n << "\n";
  for (int k = 0; k < n; ++k) {
    text << k << " 0 " << 10.5 * k << " -3.25\n" << k << " 1 1e-3 " << 7.0 * k << "\n";
  }
  for (int k = 0; k < n; ++k) {
    for (double v : rotations[k]) text << v << "\n";
    text << 0.5 * k << "\n" << -1.0 << "\n" << 2.0 + k << "\n" << 500 + k << "\n-1e-7\n1e-13\n";
  }
  text << "1\n2\n-30\n-4.5\n0.25\n-12\n";
  const std::string path = WriteText("near_pi.txt", text.str());
  RawBal original;
  ASSERT_TRUE(ReadRaw(path, &original));
  BalScene scene;
  std::string error;
  ASSERT_TRUE(ReadBal(path, &scene, &error)) << error;
  const std::string out = TempPath("near_pi_out.txt");
  ASSERT_TRUE(WriteBal(out, scene.map, scene.T_world_root, &error)) << error;
  RawBal written;
  ASSERT_TRUE(ReadRaw(out, &written));
  ExpectSameRaw(written, original);
  // Below pi the angle-axis comes back as it was; above, as the equivalent one.
  EXPECT_NEAR(std::abs(written.cameras[1][0]), pi, 1e-9);  // -pi is the same rotation.
  const double angle5 = std::hypot(written.cameras[5][0], written.cameras[5][1]);
  EXPECT_NEAR(angle5, 2 * pi - std::hypot(2.5, 2.5), 1e-9);
  // The relative frame too.
  const std::string relative_out = TempPath("near_pi_relative.txt");
  ASSERT_TRUE(WriteBal(relative_out, ToRelativeFrame(scene.map), scene.T_world_root, &error))
      << error;
  ASSERT_TRUE(ReadRaw(relative_out, &written));
  ExpectSameRaw(written, original);
}

TEST_F(BalIoTest, BrokenCopiesOfShrunkLadybug) {
  const std::string source = test::DataPath(kShrunk);
  RBA_REQUIRE_DATA_FILE(source);
  const std::vector<std::string> lines = ReadLines(source);
  // Line 1 header; observations on lines 2-10864; 441 camera numbers on lines 10865-11305;
  // 5400 point coordinates on lines 11306-16705.
  ASSERT_EQ(lines.size(), 16705u);
  ASSERT_EQ(lines[0], "49 1800 10863");
  auto with = [&lines](int line, const std::string& text) {
    std::vector<std::string> copy = lines;
    copy[line - 1] = text;
    return copy;
  };
  auto first = [&lines](int count) {
    return std::vector<std::string>(lines.begin(), lines.begin() + count);
  };
  // The intact copy reads (so that failures below come from the edits).
  {
    BalScene scene;
    std::string error;
    EXPECT_TRUE(ReadBal(WriteLines("intact.txt", lines), &scene, &error)) << error;
  }

  // Truncated in the middle of the observations, at a line end and inside a line.
  ExpectError(WriteLines("trunc_obs.txt", first(5000)), 5001, "observation 5000 of 10863");
  ExpectError(WriteLines("trunc_obs.txt", first(5000)), 5001, "end of file");
  {
    std::vector<std::string> copy = first(5000);
    copy.back() = "3 17";
    std::string text;
    for (const std::string& l : copy) text += l + "\n";
    text.pop_back();  // No newline: the file ends inside observation 4999.
    ExpectError(WriteText("trunc_obs_line.txt", text), 5000, "missing the x coordinate");
    ExpectError(WriteText("trunc_obs_line.txt", text), 5000, "truncated");
  }
  // Truncated in the camera parameters: line 11001 is camera (11001 - 10865) / 9 = 15.
  ExpectError(WriteLines("trunc_cam.txt", first(11000)), 11001, "camera 15 (of 49)");
  ExpectError(WriteLines("trunc_cam.txt", first(11000)), 11001, "truncated");
  // Truncated in the points: line 16001 is coordinate (16001 - 11306) = 4695 = 3 * 1565.
  ExpectError(WriteLines("trunc_pts.txt", first(16000)), 16001, "point 1565 (of 1800)");

  // Indices out of range, negative, not integers.
  ExpectError(WriteLines("cam_range.txt", with(100, "57 3 1.0 2.0")), 100,
              "camera index 57 out of range [0, 49)");
  ExpectError(WriteLines("pt_range.txt", with(200, "3 1800 1.0 2.0")), 200,
              "point index 1800 out of range [0, 1800)");
  ExpectError(WriteLines("neg_cam.txt", with(300, "-1 3 1.0 2.0")), 300,
              "negative camera index -1");
  ExpectError(WriteLines("neg_pt.txt", with(301, "1 -3 1.0 2.0")), 301, "negative point index");
  ExpectError(WriteLines("frac_cam.txt", with(302, "1.5 3 1.0 2.0")), 302, "not an integer");

  // NaN, inf and non-numeric tokens in each section.
  ExpectError(WriteLines("nan_obs.txt", with(400, "1 3 nan 2.0")), 400, "not a finite number");
  ExpectError(WriteLines("nan_cam.txt", with(10870, "NaN")), 10870, "not a finite number");
  ExpectError(WriteLines("inf_cam.txt", with(10871, "-inf")), 10871, "not a finite number");
  ExpectError(WriteLines("nan_pt.txt", with(16705, "nan")), 16705, "not a finite number");
  ExpectError(WriteLines("overflow_pt.txt", with(12000, "1e999")), 12000, "not a finite number");
  ExpectError(WriteLines("word_obs.txt", with(500, "1 3 abc 2.0")), 500, "'abc' is not a number");
  ExpectError(WriteLines("word_cam.txt", with(11305, "1.5e-3x")), 11305,
              "'1.5e-3x' is not a number");
  ExpectError(WriteLines("word_pt.txt", with(12001, "--1")), 12001, "is not a number");

  // Malformed observation lines.
  ExpectError(WriteLines("short_obs.txt", with(600, "1 3 2.0")), 600, "expected 4 fields");
  ExpectError(WriteLines("long_obs.txt", with(601, "1 3 2.0 4.0 5.0")), 601,
              "unexpected extra field '5.0'");

  // Headers with wrong counts. More observations than present: the first camera number, on
  // line 10865, is read as observation 10864.
  ExpectError(WriteLines("more_obs.txt", with(1, "49 1800 10864")), 10865,
              "observation 10864 of 10864: expected 4 fields");
  // Fewer observations: the last observation's four numbers are read as camera 0's first
  // four, so its focal length is its rotation[2], negative, on line 10867.
  ExpectError(WriteLines("fewer_obs.txt", with(1, "49 1800 10862")), 10867,
              "camera 0 (of 49) parameter f: the focal length must be positive");
  // More cameras than present: camera 49 is read from the points, its focal length from the
  // seventh coordinate (line 11312), negative.
  ExpectError(WriteLines("more_cams.txt", with(1, "50 1800 10863")), 11312,
              "camera 49 (of 50) parameter f: the focal length must be positive");
  ExpectError(WriteLines("more_pts.txt", with(1, "49 1801 10863")), 16706, "point 1800");
  ExpectError(WriteLines("two_counts.txt", with(1, "49 1800")), 1, "header has 2 field(s)");
  ExpectError(WriteLines("four_counts.txt", with(1, "49 1800 10863 7")), 1, "extra field '7'");
  ExpectError(WriteLines("neg_count.txt", with(1, "49 -1800 10863")), 1, "num_points");
  ExpectError(WriteLines("word_count.txt", with(1, "49 points 10863")), 1,
              "'points' is not a non-negative integer");
  ExpectError(WriteLines("huge_count.txt", with(1, "49 1800 99999999999999999999999")), 1,
              "num_observations");
  ExpectError(WriteLines("big_count.txt", with(1, "49 1800 4000000000")), 1, "too large");
  // A count the file cannot hold is an error, not an attempt to allocate it.
  ExpectError(WriteLines("large_count.txt", with(1, "49 1800 2000000000")), 10865,
              "expected 4 fields");
  ExpectError(WriteLines("zero_cams.txt", with(1, "0 1800 10863")), 1, "at least one camera");

  // Trailing garbage.
  {
    std::vector<std::string> copy = lines;
    copy.push_back("");
    copy.push_back("garbage");
    ExpectError(WriteLines("trailing.txt", copy), 16707, "unexpected content 'garbage'");
  }
  {
    std::vector<std::string> copy = lines;
    copy.back() += " 0.5";
    ExpectError(WriteLines("trailing_number.txt", copy), 16705, "after the last point");
  }
}

// Smaller broken files that need no data.
TEST_F(BalIoTest, BrokenSmallFiles) {
  {
    std::string text = "2 1 2\n0 0 1 2\n1 0 3 4\n";
    for (int i = 0; i < 18; ++i) text += "0.5\n";
    text += "1\n2\n-3\n";
    BalScene scene;
    std::string error;
    ASSERT_TRUE(ReadBal(WriteText("valid.txt", text), &scene, &error)) << error;
    EXPECT_EQ(scene.map.num_keyframes(), 2u);
    // Any whitespace layout of the numbers, blank lines and CRLF line ends are accepted.
    std::string laid_out = "\r\n2 1 2\r\n\r\n0 0 1 2\r\n1 0 3 4\r\n\r\n";
    for (int i = 0; i < 18; ++i) laid_out += i % 9 == 8 ? "0.5\r\n" : "0.5\t";
    laid_out += "1 2 -3";
    ASSERT_TRUE(ReadBal(WriteText("laid_out.txt", laid_out), &scene, &error)) << error;
    EXPECT_EQ(scene.map.num_measurements(), 2u);
  }
  ExpectError(WriteText("empty.txt", ""), 1, "empty file");
  ExpectError(WriteText("blank.txt", "\n  \n\t\n"), 4, "empty file");
  ExpectError(WriteText("header_only.txt", "2 1 2\n"), 2, "unexpected end of file");
  // A point with no observation is allowed.
  {
    std::string text = "1 2 1\n0 1 5 6\n";
    for (int i = 0; i < 9; ++i) text += "0.25\n";
    text += "1\n2\n-3\n4\n5\n-6\n";
    BalScene scene;
    std::string error;
    ASSERT_TRUE(ReadBal(WriteText("unobserved.txt", text), &scene, &error)) << error;
    EXPECT_EQ(scene.map.num_landmarks(), 2u);
    EXPECT_EQ(scene.map.num_measurements(), 1u);
    EXPECT_EQ(scene.map.measurements()[0].landmark, 1u);
  }
  // A NUL byte is not a number.
  {
    std::string text = "1 1 1\n0 0 5 6\n0.1\n0.1\n0.1\n1";
    text += '\0';
    text += "\n1\n1\n500\n0\n0\n1\n2\n-3\n";
    ExpectError(WriteText("nul.txt", text), 6, "is not a number");
  }
  // A camera with f <= 0 (parameter 6 of 9, here on line 9) is refused.
  {
    std::string text = "1 1 1\n0 0 5 6\n";
    for (int i = 0; i < 9; ++i) text += i == 6 ? "-500\n" : "0.1\n";
    text += "1\n2\n-3\n";
    ExpectError(WriteText("negative_focal.txt", text), 9,
                "camera 0 (of 1) parameter f: the focal length must be positive, got -500");
  }
  // A file longer than its header's counts can take is refused once past the bound, whatever
  // follows (here 3 MB of numbers after a header that announces one camera and one point).
  {
    std::string text = "1 1 1\n0 0 5 6\n";
    text.reserve(3 << 20);
    while (text.size() < (3u << 20)) text += "0.125\n";
    BalScene scene;
    std::string error;
    EXPECT_FALSE(ReadBal(WriteText("long.txt", text), &scene, &error));
    EXPECT_NE(error.find("more than the counts of its header (line 1) can take"), std::string::npos)
        << error;
  }
  // A device that never ends: the header is looked for in its first 4 KiB only.
  {
    BalScene scene;
    std::string error;
    EXPECT_FALSE(ReadBal("/dev/zero", &scene, &error));
    EXPECT_EQ(error.rfind("/dev/zero:1: header: num_cameras", 0), 0u) << error;
  }
  // A failed read leaves the scene as it was.
  {
    BalScene scene;
    scene.map.AddCamera(Camera::Bal(1, 0, 0));
    std::string error;
    EXPECT_FALSE(ReadBal(WriteText("bad.txt", "1 1 1\n0 5 1 2\n"), &scene, &error));
    EXPECT_EQ(scene.map.cameras().size(), 1u);
  }
}

TEST_F(BalIoTest, MissingFileAndDirectory) {
  const std::string missing = TempPath("does_not_exist.txt");
  BalScene scene;
  std::string error;
  EXPECT_FALSE(ReadBal(missing, &scene, &error));
  EXPECT_NE(error.find(missing), std::string::npos) << error;
  EXPECT_NE(error.find("cannot open"), std::string::npos) << error;
  error.clear();
  EXPECT_FALSE(ReadBal(dir_, &scene, &error));  // A directory is not a BAL file.
  EXPECT_NE(error.find(dir_), std::string::npos) << error;
}

Map SmallBalMap() {
  Map map;
  map.AddCamera(Camera::Bal(500, -1e-7, 1e-13));
  map.AddCamera(Camera::Bal(510, 0, 0));
  map.AddKeyframe(kInvalidKeyframe, Vector6d::Zero(), 0);
  Vector6d twist;
  twist << 0.1, -0.2, 0.3, 0.01, 0.02, -0.03;
  map.AddKeyframe(0, twist, 1);
  map.AddLandmark(1, Eigen::Vector3d(0.5, -0.25, -4.0));
  map.AddMeasurement(0, 0, Eigen::Vector2d(1.5, -2.5));
  map.AddMeasurement(0, 1, Eigen::Vector2d(3.5, 4.5));
  return map;
}

TEST_F(BalIoTest, WriterErrors) {
  std::string error;
  const Map map = SmallBalMap();
  EXPECT_FALSE(WriteBal("/nonexistent_dir/x.txt", map, Rigid3d::Identity(), &error));
  EXPECT_NE(error.find("/nonexistent_dir/x.txt"), std::string::npos) << error;

  // A camera that is not a BAL camera cannot be written; nothing is left behind.
  Map pinhole;
  pinhole.AddCamera(Camera::PinholeRadTan(400, 400, 300, 200));
  pinhole.AddKeyframe(kInvalidKeyframe, Vector6d::Zero(), 0);
  const std::string path = TempPath("pinhole.txt");
  error.clear();
  EXPECT_FALSE(WriteBal(path, pinhole, Rigid3d::Identity(), &error));
  EXPECT_NE(error.find(path), std::string::npos) << error;
  EXPECT_NE(error.find("pinhole_radtan"), std::string::npos) << error;
  EXPECT_TRUE(std::filesystem::is_empty(dir_));

  // Non-finite values cannot be read back, so they are not written.
  Map bad = SmallBalMap();
  bad.mutable_position(0).x() = std::nan("");
  error.clear();
  EXPECT_FALSE(WriteBal(path, bad, Rigid3d::Identity(), &error));
  EXPECT_NE(error.find("landmark 0"), std::string::npos) << error;
  EXPECT_TRUE(std::filesystem::is_empty(dir_));

  error.clear();
  EXPECT_FALSE(WriteBal(path, Map(), Rigid3d::Identity(), &error));
  EXPECT_NE(error.find(path), std::string::npos) << error;
}

TEST_F(BalIoTest, WriterReplacesAtomically) {
  const std::string path = WriteText("out.txt", "old content\n");
  std::string error;
  Rigid3d T_world_root;
  T_world_root.R = ExpSO3(Eigen::Vector3d(0.3, 0.2, -0.1));
  T_world_root.t = Eigen::Vector3d(1, 2, 3);
  const Map map = SmallBalMap();
  ASSERT_TRUE(WriteBal(path, map, T_world_root, &error)) << error;
  // Only the target is in the directory: the temporary file was renamed.
  int files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir_)) {
    EXPECT_EQ(entry.path().filename(), "out.txt");
    ++files;
  }
  EXPECT_EQ(files, 1);
  BalScene scene;
  ASSERT_TRUE(ReadBal(path, &scene, &error)) << error;
  ASSERT_EQ(scene.map.num_keyframes(), 2u);
  // The root of the read scene is keyframe 0 of the written map, with the same world pose.
  EXPECT_LE((scene.T_world_root.R - T_world_root.R).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LE((scene.T_world_root.t - T_world_root.t).cwiseAbs().maxCoeff(), 1e-12);
  const Rigid3d T01 = map.T_root_keyframe(1);
  const Rigid3d T01_read = scene.map.T_root_keyframe(1);
  EXPECT_LE((T01.R - T01_read.R).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LE((T01.t - T01_read.t).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LE((scene.map.PositionInRoot(0) - map.PositionInRoot(0)).norm(), 1e-12);
  EXPECT_EQ(scene.map.camera(0).params, map.camera(0).params);
  EXPECT_EQ(scene.map.camera(1).params, map.camera(1).params);
  EXPECT_EQ(scene.map.measurements()[1].pixel, map.measurements()[1].pixel);
  EXPECT_EQ(scene.map.measurements()[1].keyframe, 1u);
}

// The same numbers as arrays give the scene that ReadBal makes of the file, bit for bit.
TEST_F(BalIoTest, MakeBalSceneMatchesReadBal) {
  const std::vector<double> cameras = {0.01,  -0.02, 0.03, 0.1, -0.2, -3.0, 400.0, 0.01,  -0.001,
                                       -0.02, 0.04,  0.01, 0.5, 0.1,  -3.2, 420.0, -0.02, 0.002};
  const std::vector<double> points = {0.1, 0.2, 0.3, -0.4, 0.5, 0.6};
  const std::vector<BalObservation> observations = {{0, 0, Eigen::Vector2d(12.5, -3.25)},
                                                    {1, 0, Eigen::Vector2d(-4.0, 8.0)},
                                                    {0, 1, Eigen::Vector2d(30.0, 2.0)},
                                                    {1, 1, Eigen::Vector2d(7.75, -1.5)}};
  std::ostringstream text;
  text.precision(17);
  text << "2 2 4\n";
  for (const BalObservation& obs : observations) {
    text << obs.camera << " " << obs.point << " " << obs.pixel.x() << " " << obs.pixel.y() << "\n";
  }
  for (double v : cameras) text << v << "\n";
  for (double v : points) text << v << "\n";
  BalScene from_file, from_arrays;
  std::string error;
  ASSERT_TRUE(ReadBal(WriteText("arrays.txt", text.str()), &from_file, &error)) << error;
  ASSERT_TRUE(MakeBalScene(cameras, points, observations, &from_arrays, &error)) << error;
  EXPECT_TRUE(test::BitwiseEqual(from_file.map, from_arrays.map));
  ASSERT_EQ(from_arrays.map.num_measurements(), observations.size());
  for (size_t m = 0; m < observations.size(); ++m) {
    EXPECT_EQ(from_arrays.map.measurements()[m].pixel, from_file.map.measurements()[m].pixel);
    EXPECT_EQ(from_arrays.map.measurements()[m].keyframe, observations[m].camera);
  }
  for (CameraId c = 0; c < 2; ++c) {
    EXPECT_EQ(from_arrays.map.camera(c).params, from_file.map.camera(c).params);
  }
  EXPECT_EQ(from_file.T_world_root.R, from_arrays.T_world_root.R);
  EXPECT_EQ(from_file.T_world_root.t, from_arrays.T_world_root.t);
}

TEST(MakeBalSceneTest, RefusesBadArraysNamingTheValue) {
  const std::vector<double> camera = {0, 0, 0, 0, 0, -3, 400, 0, 0};
  const std::vector<double> point = {0.1, 0.2, 0.3};
  const std::vector<BalObservation> seen = {{0, 0, Eigen::Vector2d(1, 2)}};
  auto expect_error = [](const std::vector<double>& cameras, const std::vector<double>& points,
                         const std::vector<BalObservation>& observations, const std::string& what) {
    BalScene scene;
    std::string error;
    EXPECT_FALSE(MakeBalScene(cameras, points, observations, &scene, &error)) << what;
    EXPECT_EQ(error, what);
    EXPECT_EQ(scene.map.num_keyframes(), 0u);
  };
  expect_error({}, point, {}, "cameras: 0 numbers; expected 9 per camera and at least one camera");
  expect_error({1, 2, 3}, point, {},
               "cameras: 3 numbers; expected 9 per camera and at least one camera");
  expect_error(camera, {1, 2}, {}, "points: 2 numbers; expected 3 per point");
  std::vector<double> bad_point = point;
  bad_point[2] = std::nan("");
  expect_error(camera, bad_point, seen, "points row 0 column 2: nan is not finite");
  expect_error(camera, point, {{1, 0, Eigen::Vector2d(1, 2)}},
               "observations row 0: camera index 1 out of range (1 cameras)");
  expect_error(camera, point, {seen[0], {0, 5, Eigen::Vector2d(1, 2)}},
               "observations row 1: point index 5 out of range (1 points)");
  expect_error(camera, point, {{0, 0, Eigen::Vector2d(1, INFINITY)}},
               "observations row 0: the pixel is not finite");
}

}  // namespace
}  // namespace rba
