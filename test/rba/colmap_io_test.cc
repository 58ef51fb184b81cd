#include "rba/colmap_io.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <map>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "rba/bal_io.h"
#include "rba/synthetic_scene.h"
#include "test/support/data_dir.h"

namespace rba {
namespace {

// The model as read back from its three texts, with projections written from COLMAP's
// documentation of its camera models (not from rba's camera code).
struct ParsedModel {
  struct CameraModelParams {
    std::string model;
    int width = 0, height = 0;
    std::vector<double> params;
  };
  struct Image {
    Eigen::Quaterniond q;
    Eigen::Vector3d t;
    int camera = 0;
    std::string name;
    std::vector<Eigen::Vector2d> xy;
    std::vector<long long> point_ids;
  };
  struct Point {
    Eigen::Vector3d X;
    double error = 0.0;
    std::vector<std::pair<int, int>> track;
  };
  std::map<int, CameraModelParams> cameras;
  std::map<int, Image> images;
  std::map<long long, Point> points;

  // COLMAP's OPENCV (fx fy cx cy k1 k2 p1 p2), FULL_OPENCV (then k3 k4 k5 k6, the rational
  // model) and RADIAL (f cx cy k1 k2) models.
  Eigen::Vector2d Project(const Image& image, const Eigen::Vector3d& X) const {
    const CameraModelParams& c = cameras.at(image.camera);
    const Eigen::Vector3d p = image.q.toRotationMatrix() * X + image.t;
    const double u = p.x() / p.z(), v = p.y() / p.z();
    const std::vector<double>& k = c.params;
    if (c.model == "RADIAL") {
      const double r2 = u * u + v * v;
      const double radial = 1 + k[3] * r2 + k[4] * r2 * r2;
      return {k[0] * u * radial + k[1], k[0] * v * radial + k[2]};
    }
    const double r2 = u * u + v * v;
    double radial = 1 + k[4] * r2 + k[5] * r2 * r2;
    if (c.model == "FULL_OPENCV") {
      radial =
          (radial + k[8] * r2 * r2 * r2) / (1 + k[9] * r2 + k[10] * r2 * r2 + k[11] * r2 * r2 * r2);
    }
    const double du = u * radial + 2 * k[6] * u * v + k[7] * (r2 + 2 * u * u);
    const double dv = v * radial + k[6] * (r2 + 2 * v * v) + 2 * k[7] * u * v;
    return {k[0] * du + k[2], k[1] * dv + k[3]};
  }
};

std::vector<std::string> DataLines(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] != '#') lines.push_back(line);
  }
  return lines;
}

ParsedModel Parse(const ColmapModelText& text) {
  ParsedModel model;
  for (const std::string& line : DataLines(text.cameras)) {
    std::istringstream in(line);
    int id;
    ParsedModel::CameraModelParams c;
    in >> id >> c.model >> c.width >> c.height;
    double value;
    while (in >> value) c.params.push_back(value);
    model.cameras[id] = c;
  }
  // Two lines an image; a frame without points has an empty second line (kept by getline).
  std::istringstream in_images(text.images);
  std::string line;
  std::vector<std::string> lines;
  while (std::getline(in_images, line)) {
    if (!line.empty() && line[0] == '#') continue;
    lines.push_back(line);
  }
  for (size_t j = 0; j + 1 < lines.size(); j += 2) {
    std::istringstream head(lines[j]);
    int id;
    ParsedModel::Image image;
    double qw, qx, qy, qz;
    head >> id >> qw >> qx >> qy >> qz >> image.t.x() >> image.t.y() >> image.t.z() >>
        image.camera >> image.name;
    image.q = Eigen::Quaterniond(qw, qx, qy, qz);
    std::istringstream points(lines[j + 1]);
    double x, y;
    long long point;
    while (points >> x >> y >> point) {
      image.xy.emplace_back(x, y);
      image.point_ids.push_back(point);
    }
    model.images[id] = image;
  }
  for (const std::string& point_line : DataLines(text.points3D)) {
    std::istringstream in(point_line);
    long long id;
    ParsedModel::Point p;
    int r, g, b;
    in >> id >> p.X.x() >> p.X.y() >> p.X.z() >> r >> g >> b >> p.error;
    int image, index;
    while (in >> image >> index) p.track.emplace_back(image, index);
    model.points[id] = p;
  }
  return model;
}

// Every track entry names a 2D point that names the track's point back, and COLMAP's own
// projection of the point through the image's pose reproduces the exported pixels within
// the point's ERROR (exactly for exact measurements).
void ExpectConsistent(const ParsedModel& model, double max_mean_gap_px) {
  ASSERT_FALSE(model.points.empty());
  for (const auto& [id, point] : model.points) {
    ASSERT_GE(point.track.size(), 2u);
    double gap_sum = 0.0;
    for (const auto& [image_id, index] : point.track) {
      const ParsedModel::Image& image = model.images.at(image_id);
      ASSERT_LT(static_cast<size_t>(index), image.xy.size());
      EXPECT_EQ(image.point_ids[index], id);
      gap_sum += (model.Project(image, point.X) - image.xy[index]).norm();
    }
    // The mean gap is what rba computed as ERROR with its own camera code.
    EXPECT_NEAR(gap_sum / point.track.size(), point.error, 1e-6) << "point " << id;
    EXPECT_LE(point.error, max_mean_gap_px) << "point " << id;
  }
}

TEST(ColmapIoTest, PinholeMapIsAnOpencvModelThatReprojects) {
  SyntheticSceneOptions options;
  options.num_keyframes = 8;
  options.pixel_noise = 0.0;
  SyntheticScene scene;
  std::string error;
  ASSERT_TRUE(GenerateSyntheticScene(options, &scene, &error)) << error;
  Map& map = scene.map;
  map.mutable_measurement(3).outlier = true;  // Left out of images.txt and the tracks.
  std::vector<ColmapImageInfo> images;
  for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
    images.push_back({"frame_" + std::to_string(k) + ".png"});
  }
  ColmapFrame frame{"between.png", map.T_root_keyframe(2), 0};
  ColmapModelText text;
  ASSERT_TRUE(MapToColmapText(map, images, {{640, 480}}, {frame}, &text, &error)) << error;
  const ParsedModel model = Parse(text);
  ASSERT_EQ(model.cameras.size(), 1u);
  EXPECT_EQ(model.cameras.at(1).model, "OPENCV");
  EXPECT_EQ(model.cameras.at(1).params[2], 320.5);  // cx, with COLMAP's half-pixel origin.
  ASSERT_EQ(model.images.size(), map.num_keyframes() + 1);
  EXPECT_EQ(model.images.at(1).name, "frame_0.png");
  EXPECT_TRUE(model.images.at(9).xy.empty());
  EXPECT_EQ(model.images.at(9).q.coeffs(), model.images.at(3).q.coeffs());
  EXPECT_EQ(static_cast<int>(model.points.size()), text.num_points);
  ExpectConsistent(model, 1e-6);
  // The outlier measurement is not among its keyframe's 2D points.
  const Measurement& outlier = map.measurements()[3];
  size_t inliers_of_keyframe = 0;
  for (const Measurement& z : map.measurements()) {
    inliers_of_keyframe += !z.outlier && z.keyframe == outlier.keyframe;
  }
  EXPECT_EQ(model.images.at(outlier.keyframe + 1).xy.size(), inliers_of_keyframe);
}

// A camera with k3 is COLMAP's FULL_OPENCV, its rational terms zero.
TEST(ColmapIoTest, PinholeWithK3IsAFullOpencvModel) {
  SyntheticSceneOptions options;
  options.num_keyframes = 4;
  options.pixel_noise = 0.0;
  SyntheticScene scene;
  std::string error;
  ASSERT_TRUE(GenerateSyntheticScene(options, &scene, &error)) << error;
  scene.map.mutable_camera(0).params[8] = 0.02;
  std::vector<ColmapImageInfo> images;
  for (KeyframeId k = 0; k < scene.map.num_keyframes(); ++k) images.push_back({"f.png"});
  ColmapModelText text;
  ASSERT_TRUE(MapToColmapText(scene.map, images, {{640, 480}}, {}, &text, &error)) << error;
  const ParsedModel model = Parse(text);
  EXPECT_EQ(model.cameras.at(1).model, "FULL_OPENCV");
  ASSERT_EQ(model.cameras.at(1).params.size(), 12u);
  EXPECT_EQ(model.cameras.at(1).params[8], 0.02);
  EXPECT_EQ(model.cameras.at(1).params[11], 0.0);
  // The measurements were made without k3, so they miss by what k3 moves: the same gaps that
  // rba computed, through COLMAP's formula.
  ExpectConsistent(model, 20.0);
}

TEST(ColmapIoTest, BalProblemIsARadialModelThatReprojects) {
  const std::string path =
      test::DataPath("bal/shrunk/bal-ladybug-problem-49-7776-pre-shrink-1800.txt");
  RBA_REQUIRE_DATA_FILE(path);
  BalScene scene;
  std::string error;
  ASSERT_TRUE(ReadBal(path, &scene, &error)) << error;
  std::vector<ColmapImageInfo> images;
  for (KeyframeId k = 0; k < scene.map.num_keyframes(); ++k) {
    images.push_back({"camera_" + std::to_string(k)});
  }
  const std::vector<ColmapCameraSize> sizes(scene.map.num_cameras());
  ColmapModelText text;
  ASSERT_TRUE(MapToColmapText(scene.map, images, sizes, {}, &text, &error)) << error;
  const ParsedModel model = Parse(text);
  EXPECT_EQ(model.cameras.size(), 49u);
  EXPECT_EQ(model.cameras.at(1).model, "RADIAL");
  // The BAL problem before adjustment: pixels a few tens of pixels from their projections.
  ExpectConsistent(model, 1e3);
}

TEST(ColmapIoTest, MissingSizesOrNamesAreRefused) {
  SyntheticSceneOptions options;
  options.num_keyframes = 3;
  SyntheticScene scene;
  std::string error;
  ASSERT_TRUE(GenerateSyntheticScene(options, &scene, &error)) << error;
  ColmapModelText text;
  EXPECT_FALSE(MapToColmapText(scene.map, {{"a"}, {"b"}}, {{640, 480}}, {}, &text, &error));
  EXPECT_EQ(error, "COLMAP export: 2 image names for 3 keyframes");
  EXPECT_FALSE(MapToColmapText(scene.map, {{"a"}, {"b"}, {"c"}}, {{0, 0}}, {}, &text, &error));
  EXPECT_EQ(error, "COLMAP export: camera 0 has no image size");
  EXPECT_FALSE(
      MapToColmapText(scene.map, {{"a"}, {"b c"}, {"d"}}, {{640, 480}}, {}, &text, &error));
  EXPECT_EQ(error, "COLMAP export: keyframe 1's image name 'b c' is empty or holds whitespace");
}

// COLMAP itself (Debian's colmap 3.8, installed by .ci/run) reads the model, converts it to its
// binary format and reports the counts and the mean reprojection error we wrote.
TEST(ColmapIoTest, ColmapReadsTheModel) {
  if (std::system("command -v colmap > /dev/null 2>&1") != 0) {
    GTEST_SKIP() << "colmap is not installed (apt-get install colmap); the model is not checked "
                    "with COLMAP itself";
  }
  SyntheticSceneOptions options;
  options.num_keyframes = 6;
  options.pixel_noise = 0.5;
  SyntheticScene scene;
  std::string error;
  ASSERT_TRUE(GenerateSyntheticScene(options, &scene, &error)) << error;
  std::vector<ColmapImageInfo> images;
  for (KeyframeId k = 0; k < scene.map.num_keyframes(); ++k) {
    images.push_back({std::to_string(k) + ".png"});
  }
  ColmapModelText text;
  ASSERT_TRUE(MapToColmapText(scene.map, images, {{640, 480}}, {}, &text, &error)) << error;
  char pattern[] = "/tmp/rba_colmap_test.XXXXXX";
  ASSERT_NE(mkdtemp(pattern), nullptr);
  const std::string dir = pattern;
  for (const auto& [name, contents] :
       {std::pair<std::string, const std::string&>{"cameras.txt", text.cameras},
        {"images.txt", text.images},
        {"points3D.txt", text.points3D}}) {
    std::ofstream(dir + "/" + name) << contents;
  }
  const std::string binary = dir + "/binary";
  ASSERT_EQ(std::system(("mkdir -p " + binary + " && colmap model_converter --input_path " + dir +
                         " --output_path " + binary + " --output_type BIN > " + dir +
                         "/converter.log 2>&1")
                            .c_str()),
            0);
  ASSERT_EQ(
      std::system(
          ("colmap model_analyzer --path " + binary + " > " + dir + "/analyzer.log 2>&1").c_str()),
      0);
  std::ifstream log(dir + "/analyzer.log");
  const std::string analysis((std::istreambuf_iterator<char>(log)),
                             std::istreambuf_iterator<char>());
  EXPECT_NE(analysis.find("Cameras: 1"), std::string::npos) << analysis;
  EXPECT_NE(analysis.find("Images: 6"), std::string::npos) << analysis;
  EXPECT_NE(analysis.find("Points: " + std::to_string(text.num_points)), std::string::npos)
      << analysis;
  // COLMAP's mean reprojection error against ours (0.5 px noise: about 0.6 px).
  const size_t at = analysis.find("Mean reprojection error: ");
  ASSERT_NE(at, std::string::npos) << analysis;
  const double colmap_error = std::atof(analysis.c_str() + at + 25);
  const ParsedModel model = Parse(text);
  double sum = 0.0;
  size_t count = 0;
  for (const auto& [id, point] : model.points) {
    sum += point.error * point.track.size();
    count += point.track.size();
  }
  EXPECT_NEAR(colmap_error, sum / count, 0.02) << analysis;
  std::system(("rm -rf " + dir).c_str());
}

}  // namespace
}  // namespace rba
