#include "frontend/dataset.h"

#include <gtest/gtest.h>
#include <stdlib.h>

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <memory>
#include <opencv2/core/persistence.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <string>
#include <vector>

#include "rba/camera.h"
#include "rba/se3.h"
#include "test/support/data_dir.h"
#include "test/support/temp_dir_test.h"

namespace rba {
namespace {

namespace fs = std::filesystem;

constexpr char kEuroc[] = "euroc/V1_01_easy_95f";
constexpr char kVamr[] = "vamr/desk_checkerboard_736";
constexpr char kKitti[] = "kitti/odometry_06_first51";

DatasetOptions Options(const std::string& type, const std::string& path) {
  DatasetOptions options;
  options.type = type;
  options.path = path;
  return options;
}

// `expected` without k3 (8 values) means k3 = 0.
void ExpectParams(const Camera& camera, std::vector<double> expected) {
  EXPECT_EQ(camera.model, CameraModel::kPinholeRadTan);
  expected.resize(9, 0.0);
  ASSERT_EQ(camera.params.size(), 9u);
  for (size_t k = 0; k < 9; ++k) EXPECT_EQ(camera.params[k], expected[k]) << "parameter " << k;
}

void ExpectGray(Dataset* dataset, size_t i) {
  cv::Mat image;
  std::string error;
  ASSERT_TRUE(dataset->LoadImage(i, &image, &error)) << error;
  EXPECT_EQ(image.type(), CV_8UC1);
  EXPECT_EQ(image.cols, dataset->width());
  EXPECT_EQ(image.rows, dataset->height());
}

TEST(DatasetOnSharedData, Euroc) {
  const std::string root = test::DataPath(kEuroc);
  RBA_REQUIRE_DATA_FILE(root + "/mav0/cam0/data.csv");
  std::unique_ptr<Dataset> dataset;
  std::string error;
  ASSERT_TRUE(OpenDataset(Options("euroc", root), &dataset, &error)) << error;
  EXPECT_EQ(dataset->size(), 95u);
  EXPECT_EQ(dataset->width(), 752);
  EXPECT_EQ(dataset->height(), 480);
  ExpectParams(dataset->camera(), {458.654, 457.296, 367.215, 248.375, -0.28340811, 0.07395907,
                                   0.00019359, 1.76187114e-05});
  EXPECT_EQ(dataset->timestamp(0), 1403715273262142976 / 1e9);
  EXPECT_EQ(dataset->name(0), "1403715273262142976.png");
  EXPECT_EQ(dataset->name(94), "1403715277962142976.png");
  ExpectGray(dataset.get(), 0);
  EXPECT_NE(dataset->description().find("95 of 95 frames"), std::string::npos)
      << dataset->description();

  // Ground truth: the body poses of the csv moved to the camera by T_BS, computed by hand from
  // the first csv line and sensor.yaml.
  const Trajectory& gt = dataset->ground_truth();
  ASSERT_EQ(gt.size(), 115u);
  EXPECT_EQ(gt[0].timestamp, 1403715273262142976 / 1e9);
  Eigen::Matrix4d T_BS;
  T_BS << 0.0148655429818, -0.999880929698, 0.00414029679422, -0.0216401454975, 0.999557249008,
      0.0149672133247, 0.025715529948, -0.064676986768, -0.0257744366974, 0.00375618835797,
      0.999660727178, 0.00981073058949, 0.0, 0.0, 0.0, 1.0;
  Eigen::Matrix4d T_WB = Eigen::Matrix4d::Identity();
  T_WB.topLeftCorner<3, 3>() =
      Eigen::Quaterniond(0.069433, -0.824237, -0.106942, -0.551702).normalized().toRotationMatrix();
  T_WB.topRightCorner<3, 1>() = Eigen::Vector3d(0.878895, 2.1834, 0.948427);
  const Eigen::Matrix4d T_WC = T_WB * T_BS;
  EXPECT_LT((gt[0].T_world_camera.R - T_WC.topLeftCorner<3, 3>()).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((gt[0].T_world_camera.t - T_WC.topRightCorner<3, 1>()).cwiseAbs().maxCoeff(), 1e-12);
  // The camera centre is 7 cm from the body origin, not on it.
  EXPECT_GT((gt[0].T_world_camera.t - Eigen::Vector3d(0.878895, 2.1834, 0.948427)).norm(), 0.05);
}

TEST(DatasetOnSharedData, VamrTumStyle) {
  const std::string root = test::DataPath(kVamr);
  RBA_REQUIRE_DATA_FILE(root + "/rgb.txt");
  std::unique_ptr<Dataset> dataset;
  std::string error;
  ASSERT_TRUE(OpenDataset(Options("tum", root), &dataset, &error)) << error;
  EXPECT_EQ(dataset->size(), 736u);
  EXPECT_EQ(dataset->width(), 752);
  EXPECT_EQ(dataset->height(), 480);
  ExpectParams(dataset->camera(),
               {420.506712, 420.610940, 355.208298, 250.336787, -0.296681, 0.080857, 0, 0});
  EXPECT_EQ(dataset->timestamp(0), 1.0);
  EXPECT_EQ(dataset->timestamp(735), 736.0);
  EXPECT_EQ(dataset->name(0), "images/img_0001.jpg");
  ExpectGray(dataset.get(), 0);  // A colour JPEG, read as gray.
  EXPECT_EQ(dataset->ground_truth().size(), 736u);
}

TEST(DatasetOnSharedData, KittiPathRules) {
  const std::string root = test::DataPath(kKitti);
  RBA_REQUIRE_DATA_FILE(root + "/sequences/06/times.txt");
  for (const std::string& path :
       {root, root + "#06", root + "/sequences/06", root + "/sequences/06/"}) {
    std::unique_ptr<Dataset> dataset;
    std::string error;
    ASSERT_TRUE(OpenDataset(Options("kitti", path), &dataset, &error)) << path << ": " << error;
    EXPECT_EQ(dataset->size(), 51u) << path;
    EXPECT_EQ(dataset->width(), 1226);
    EXPECT_EQ(dataset->height(), 370);
    ExpectParams(dataset->camera(), {707.0912, 707.0912, 601.8873, 183.1104, 0, 0, 0, 0});
    EXPECT_EQ(dataset->name(50), "000050.png");
    EXPECT_EQ(dataset->timestamp(1), 0.1044989);
    ASSERT_EQ(dataset->ground_truth().size(), 51u) << path;
    EXPECT_EQ(dataset->ground_truth()[1].timestamp, 0.1044989);
    ExpectGray(dataset.get(), 50);
  }
  std::unique_ptr<Dataset> dataset;
  std::string error;
  EXPECT_FALSE(OpenDataset(Options("kitti", root + "#07"), &dataset, &error));
  EXPECT_EQ(error, root + "#07: no sequence folder " + root + "/sequences/07");
  EXPECT_EQ(dataset, nullptr);
}

TEST(DatasetOnSharedData, FrameRange) {
  const std::string root = test::DataPath(kVamr);
  RBA_REQUIRE_DATA_FILE(root + "/rgb.txt");
  DatasetOptions options = Options("tum", root);
  options.first_frame = 10;
  options.last_frame = 20;
  options.step = 5;
  std::unique_ptr<Dataset> dataset;
  std::string error;
  ASSERT_TRUE(OpenDataset(options, &dataset, &error)) << error;
  ASSERT_EQ(dataset->size(), 3u);
  EXPECT_EQ(dataset->timestamp(0), 11.0);
  EXPECT_EQ(dataset->timestamp(2), 21.0);
  EXPECT_EQ(dataset->name(1), "images/img_0016.jpg");
  EXPECT_EQ(dataset->ground_truth().size(), 736u);  // The whole ground truth.
  EXPECT_NE(dataset->description().find("3 of 736 frames"), std::string::npos);

  options.first_frame = 730;
  options.last_frame = 5000;  // Past the end: to the last frame.
  options.step = 1;
  ASSERT_TRUE(OpenDataset(options, &dataset, &error)) << error;
  EXPECT_EQ(dataset->size(), 6u);
  EXPECT_EQ(dataset->timestamp(5), 736.0);

  options.first_frame = 736;
  EXPECT_FALSE(OpenDataset(options, &dataset, &error));
  EXPECT_EQ(error, root + ": first_frame 736 is past the last frame (736 frames)");
  options.first_frame = 5;
  options.last_frame = 4;
  EXPECT_FALSE(OpenDataset(options, &dataset, &error));
  EXPECT_EQ(error, "last_frame must be -1 or >= first_frame (5), got 4");
  options.last_frame = -1;
  options.step = 0;
  EXPECT_FALSE(OpenDataset(options, &dataset, &error));
  EXPECT_EQ(error, "step must be >= 1, got 0");
  options.step = 1;
  options.type = "png";
  EXPECT_FALSE(OpenDataset(options, &dataset, &error));
  EXPECT_EQ(error, "dataset type 'png' is not one of tum, euroc, kitti, folder, video");
}

// Small datasets written into a temporary directory.
class DatasetFilesTest : public test::TempDirTest {
 protected:
  // A colour image of constant gray `value` (the readers must convert it).
  void WriteImage(const std::string& name, int width, int height, int value) const {
    const std::string path = TempPath(name);
    fs::create_directories(fs::path(path).parent_path());
    ASSERT_TRUE(cv::imwrite(path, cv::Mat(height, width, CV_8UC3, cv::Scalar::all(value))));
  }

  static std::string Calibration(const std::string& fx, int width = 64, int height = 48) {
    return "# test camera\nwidth: " + std::to_string(width) +
           "\nheight: " + std::to_string(height) + "\nfx: " + fx +
           "\nfy: 101\ncx: 31.5\ncy: 23.5\nk1: -0.1\nk2: 0.01\n";
  }

  // A TUM-style folder `name` with `n` images listed in rgb.txt and a calibration.yaml.
  std::string MakeTum(const std::string& name, int n, int width = 64, int height = 48) const {
    std::string list = "# timestamp filename\n";
    for (int k = 0; k < n; ++k) {
      const std::string image = "rgb/" + std::to_string(k) + ".png";
      WriteImage(name + "/" + image, width, height, 10 * k);
      list += std::to_string(100 + k) + ".5 " + image + "\n";
    }
    WriteText(name + "/rgb.txt", list);
    WriteText(name + "/calibration.yaml", Calibration("100"));
    return TempPath(name);
  }
};

TEST_F(DatasetFilesTest, TumReadsListCalibrationAndConvertsColour) {
  const std::string root = MakeTum("seq", 3);
  std::unique_ptr<Dataset> dataset;
  std::string error;
  ASSERT_TRUE(OpenDataset(Options("tum", root), &dataset, &error)) << error;
  ASSERT_EQ(dataset->size(), 3u);
  EXPECT_EQ(dataset->timestamp(2), 102.5);
  ExpectParams(dataset->camera(), {100, 101, 31.5, 23.5, -0.1, 0.01, 0, 0});
  EXPECT_TRUE(dataset->ground_truth().empty());
  cv::Mat image;
  ASSERT_TRUE(dataset->LoadImage(2, &image, &error)) << error;
  EXPECT_EQ(image.type(), CV_8UC1);
  EXPECT_EQ(image.at<uint8_t>(10, 10), 20);
}

TEST_F(DatasetFilesTest, MissingImageIsReportedByName) {
  const std::string root = MakeTum("seq", 3);
  fs::remove(root + "/rgb/1.png");
  std::unique_ptr<Dataset> dataset;
  std::string error;
  ASSERT_TRUE(OpenDataset(Options("tum", root), &dataset, &error)) << error;
  cv::Mat image;
  EXPECT_FALSE(dataset->LoadImage(1, &image, &error));
  EXPECT_EQ(error, "image " + root + "/rgb/1.png (frame 1) does not exist");
  EXPECT_TRUE(dataset->LoadImage(2, &image, &error)) << error;  // The caller may skip on.

  WriteText("seq/rgb/1.png", "not a png");
  EXPECT_FALSE(dataset->LoadImage(1, &image, &error));
  EXPECT_EQ(error, "image " + root + "/rgb/1.png (frame 1) cannot be decoded");

  // The first image is read when opening.
  fs::remove(root + "/rgb/0.png");
  EXPECT_FALSE(OpenDataset(Options("tum", root), &dataset, &error));
  EXPECT_EQ(error, "image " + root + "/rgb/0.png (frame 0) does not exist");
}

// A JPEG cut short decodes with only a libjpeg warning that names no file: it is refused by
// name instead, so that the caller skips it; a whole JPEG, with or without bytes after its end
// marker, is read.
TEST_F(DatasetFilesTest, TruncatedJpegIsRefusedByName) {
  const std::string root = MakeTum("seq", 3);
  cv::Mat textured(48, 64, CV_8UC1);
  cv::randu(textured, 0, 255);
  std::vector<uchar> jpeg;
  ASSERT_TRUE(cv::imencode(".jpg", textured, jpeg));
  auto write = [&](const std::string& name, size_t size, const std::string& tail) {
    std::string bytes(reinterpret_cast<const char*>(jpeg.data()), size);
    WriteText("seq/rgb/" + name, bytes + tail);
  };
  write("0.jpg", jpeg.size(), "");
  write("1.jpg", jpeg.size() / 2, "");
  write("2.jpg", jpeg.size(), "trailer bytes a camera appended");
  WriteText("seq/rgb.txt", "100.5 rgb/0.jpg\n101.5 rgb/1.jpg\n102.5 rgb/2.jpg\n");
  std::unique_ptr<Dataset> dataset;
  std::string error;
  ASSERT_TRUE(OpenDataset(Options("tum", root), &dataset, &error)) << error;
  cv::Mat image;
  EXPECT_FALSE(dataset->LoadImage(1, &image, &error));
  EXPECT_EQ(error, "image " + root +
                       "/rgb/1.jpg (frame 1) is a truncated JPEG (no end-of-image marker after "
                       "its last scan)");
  ASSERT_TRUE(dataset->LoadImage(2, &image, &error)) << error;
  EXPECT_EQ(image.cols, 64);
  ASSERT_TRUE(dataset->LoadImage(0, &image, &error)) << error;
  EXPECT_EQ(image.rows, 48);
}

TEST_F(DatasetFilesTest, TruncatedListLineHasItsLineNumber) {
  const std::string root = MakeTum("seq", 3);
  WriteText("seq/rgb.txt", "# header\n100.5 rgb/0.png\n\n101.5\n102.5 rgb/2.png\n");
  std::unique_ptr<Dataset> dataset;
  std::string error;
  EXPECT_FALSE(OpenDataset(Options("tum", root), &dataset, &error));
  EXPECT_EQ(error, root + "/rgb.txt:4: expected 'timestamp filename', found 1 field");
  WriteText("seq/rgb.txt", "100.5 rgb/0.png\n1O1.5 rgb/1.png\n");
  EXPECT_FALSE(OpenDataset(Options("tum", root), &dataset, &error));
  EXPECT_EQ(error, root + "/rgb.txt:2: timestamp '1O1.5' is not a number");
  fs::remove(root + "/rgb.txt");
  EXPECT_FALSE(OpenDataset(Options("tum", root), &dataset, &error));
  EXPECT_EQ(error, root + "/rgb.txt: cannot open: No such file or directory");
  EXPECT_EQ(dataset, nullptr);
}

TEST_F(DatasetFilesTest, BadCalibrationNamesFileAndKey) {
  const std::string root = MakeTum("seq", 2);
  const std::string yaml = root + "/calibration.yaml";
  std::unique_ptr<Dataset> dataset;
  std::string error;

  WriteText("seq/calibration.yaml", "width: 64\nheight: 48\nfy: 101\ncx: 31.5\ncy: 23.5\n");
  EXPECT_FALSE(OpenDataset(Options("tum", root), &dataset, &error));
  EXPECT_EQ(error, yaml + ": missing key 'fx'");

  WriteText("seq/calibration.yaml", Calibration("-100"));
  EXPECT_FALSE(OpenDataset(Options("tum", root), &dataset, &error));
  EXPECT_EQ(error, yaml + ":4: the focal length fx must be positive, got -100");

  WriteText("seq/calibration.yaml", Calibration("1OO"));
  EXPECT_FALSE(OpenDataset(Options("tum", root), &dataset, &error));
  EXPECT_EQ(error, yaml + ":4: key 'fx': '1OO' is not a finite number");

  WriteText("seq/calibration.yaml", "# nothing here\nfocal: 100\n");
  EXPECT_FALSE(OpenDataset(Options("tum", root), &dataset, &error));
  EXPECT_EQ(error, yaml +
                       ": not a calibration: expected rba's keys (width, height, fx, fy, cx, cy) "
                       "or OpenCV's / ROS's camera_matrix (with image_width, image_height)");

  // A distortion that stretches the image a hundredfold, and one that folds it, at line 8 (k1).
  std::string stretched = Calibration("100");
  stretched.replace(stretched.find("k1: -0.1"), 8, "k1: 1e6");
  WriteText("seq/calibration.yaml", stretched);
  EXPECT_FALSE(OpenDataset(Options("tum", root), &dataset, &error));
  EXPECT_EQ(error.rfind(yaml + ":8: the distortion (k1, k2, p1, p2, k3) stretches the image ", 0),
            0u)
      << error;
  std::string folded = Calibration("30");
  folded.replace(folded.find("k1: -0.1\nk2: 0.01"), 17, "k1: -0.5\nk2: 0.0");
  WriteText("seq/calibration.yaml", folded);
  EXPECT_FALSE(OpenDataset(Options("tum", root), &dataset, &error));
  EXPECT_EQ(error.rfind(yaml + ":8: the distortion (k1, k2, p1, p2, k3) folds the image", 0), 0u)
      << error;

  WriteText("seq/calibration.yaml", Calibration("100", 640, 480));
  EXPECT_FALSE(OpenDataset(Options("tum", root), &dataset, &error));
  EXPECT_EQ(error, "image " + root + "/rgb/0.png is 64x48, not 640x480 as the calibration (" +
                       yaml + ") says");

  // No calibration at all.
  fs::remove(yaml);
  EXPECT_FALSE(OpenDataset(Options("tum", root), &dataset, &error));
  EXPECT_EQ(error, root +
                       ": a calibration is needed: no calibration.yaml in the folder, the path "
                       "names no freiburg1/2/3 sequence, and no calibration file was given");

  // The override, with a "%YAML:1.0" header.
  DatasetOptions options = Options("tum", root);
  options.calibration_file = WriteText("other.yaml", "%YAML:1.0\n" + Calibration("90"));
  ASSERT_TRUE(OpenDataset(options, &dataset, &error)) << error;
  EXPECT_EQ(dataset->camera().params[0], 90.0);
}

TEST_F(DatasetFilesTest, CalibrationFormatsOfRbaOpenCvAndRos) {
  const std::string root = MakeTum("seq", 1, 640, 480);
  std::unique_ptr<Dataset> dataset;
  std::string error;
  DatasetOptions options = Options("tum", root);
  const std::vector<double> expected = {520.5, 519.25, 320.25, 240.75, -0.25,
                                        0.125, 0.001,  -0.002, 0.0625};

  // rba's own keys, with k3.
  options.calibration_file =
      WriteText("rba.yaml",
                "width: 640\nheight: 480\nfx: 520.5\nfy: 519.25\ncx: 320.25\ncy: 240.75\n"
                "k1: -0.25\nk2: 0.125\np1: 0.001\np2: -0.002\nk3: 0.0625\n");
  ASSERT_TRUE(OpenDataset(options, &dataset, &error)) << error;
  ExpectParams(dataset->camera(), expected);

  // OpenCV's calibration as cv::FileStorage writes it (the calibration sample's keys).
  const std::string opencv = TempPath("opencv.yml");
  {
    cv::FileStorage fs(opencv, cv::FileStorage::WRITE);
    ASSERT_TRUE(fs.isOpened());
    fs << "calibration_time"
       << "Fri Dec 18 10:00:00 2026";
    fs << "image_width" << 640 << "image_height" << 480;
    fs << "camera_matrix"
       << (cv::Mat_<double>(3, 3) << 520.5, 0, 320.25, 0, 519.25, 240.75, 0, 0, 1);
    fs << "distortion_coefficients"
       << (cv::Mat_<double>(5, 1) << -0.25, 0.125, 0.001, -0.002, 0.0625);
    fs << "avg_reprojection_error" << 0.31;
  }
  options.calibration_file = opencv;
  ASSERT_TRUE(OpenDataset(options, &dataset, &error)) << error;
  ExpectParams(dataset->camera(), expected);

  // ROS's camera_info YAML (camera_calibration's output), eight coefficients with zero k4-k6.
  const std::string ros_text =
      "image_width: 640\nimage_height: 480\ncamera_name: narrow_stereo\ncamera_matrix:\n"
      "  rows: 3\n  cols: 3\n  data: [520.5, 0, 320.25, 0, 519.25, 240.75, 0, 0, 1]\n"
      "distortion_model: rational_polynomial\ndistortion_coefficients:\n  rows: 1\n  cols: 8\n"
      "  data: [-0.25, 0.125, 0.001, -0.002, 0.0625, 0, 0, 0]\n"
      "rectification_matrix:\n  rows: 3\n  cols: 3\n  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n"
      "projection_matrix:\n  rows: 3\n  cols: 4\n"
      "  data: [520.5, 0, 320.25, 0, 0, 519.25, 240.75, 0, 0, 0, 1, 0]\n";
  options.calibration_file = WriteText("ros.yaml", ros_text);
  ASSERT_TRUE(OpenDataset(options, &dataset, &error)) << error;
  ExpectParams(dataset->camera(), expected);

  // What the model cannot hold is refused by line: a rational term, a fisheye model, a skew.
  std::string rational = ros_text;
  rational.replace(rational.find("0.0625, 0, 0, 0]"), 16, "0.0625, 0.5, 0, 0]");
  const std::string ros = WriteText("ros.yaml", rational);
  EXPECT_FALSE(OpenDataset(options, &dataset, &error));
  EXPECT_EQ(error, ros +
                       ":12: distortion coefficient 6 is 0.5, but the model has only k1, k2, p1, "
                       "p2, k3 (the first five)");
  std::string fisheye = ros_text;
  fisheye.replace(fisheye.find("rational_polynomial"), 19, "equidistant");
  WriteText("ros.yaml", fisheye);
  EXPECT_FALSE(OpenDataset(options, &dataset, &error));
  EXPECT_EQ(error, ros +
                       ":8: distortion_model 'equidistant' is not supported (plumb_bob or "
                       "rational_polynomial: OpenCV's radial-tangential model)");
  std::string skewed = ros_text;
  skewed.replace(skewed.find("[520.5, 0,"), 10, "[520.5, 2,");
  WriteText("ros.yaml", skewed);
  EXPECT_FALSE(OpenDataset(options, &dataset, &error));
  EXPECT_EQ(error, ros + ":7: camera_matrix has a skew of 2; the pinhole model has none");
}

// --groundtruth for a dataset without one: TUM times in seconds, frame numbers, KITTI poses.
TEST_F(DatasetFilesTest, GroundTruthFileInSecondsOrFrameNumbers) {
  const std::string root = MakeTum("seq", 4);  // Frames at 100.5, 101.5, 102.5, 103.5 s.
  std::unique_ptr<Dataset> dataset;
  std::string error;
  DatasetOptions options = Options("tum", root);
  options.first_frame = 1;
  options.ground_truth_file = WriteText(
      "gt_seconds.txt", "# t x y z qx qy qz qw\n100.5 1 0 0 0 0 0 1\n101.5 2 0 0 0 0 0 1\n");
  ASSERT_TRUE(OpenDataset(options, &dataset, &error)) << error;
  ASSERT_EQ(dataset->ground_truth().size(), 2u);
  EXPECT_EQ(dataset->ground_truth()[1].timestamp, 101.5);

  // Whole numbers against a clock that is not: frame numbers, counted before first_frame.
  options.ground_truth_file = WriteText("gt_frames.txt", "0 1 0 0 0 0 0 1\n3 4 0 0 0 0 0 1\n");
  ASSERT_TRUE(OpenDataset(options, &dataset, &error)) << error;
  ASSERT_EQ(dataset->ground_truth().size(), 2u);
  EXPECT_EQ(dataset->ground_truth()[0].timestamp, 100.5);
  EXPECT_EQ(dataset->ground_truth()[1].timestamp, 103.5);
  EXPECT_EQ(dataset->ground_truth()[1].T_world_camera.t.x(), 4.0);

  // KITTI poses: line n is frame n.
  options.ground_truth_file = WriteText(
      "poses.txt", "1 0 0 5 0 1 0 0 0 0 1 0\n1 0 0 6 0 1 0 0 0 0 1 0\n1 0 0 7 0 1 0 0 0 0 1 0\n");
  ASSERT_TRUE(OpenDataset(options, &dataset, &error)) << error;
  ASSERT_EQ(dataset->ground_truth().size(), 3u);
  EXPECT_EQ(dataset->ground_truth()[2].timestamp, 102.5);
  EXPECT_EQ(dataset->ground_truth()[2].T_world_camera.t.x(), 7.0);

  // A frame number past the sequence, and seconds asked for explicitly.
  options.ground_truth_file = WriteText("gt_frames.txt", "0 1 0 0 0 0 0 1\n4 4 0 0 0 0 0 1\n");
  EXPECT_FALSE(OpenDataset(options, &dataset, &error));
  EXPECT_EQ(error, TempPath("gt_frames.txt") +
                       ": ground truth at frame 4, but frames are numbered 0 to 3 (ground truth "
                       "times read as frame numbers)");
  options.ground_truth_time = "seconds";
  ASSERT_TRUE(OpenDataset(options, &dataset, &error)) << error;
  EXPECT_EQ(dataset->ground_truth()[1].timestamp, 4.0);
  options.ground_truth_time = "minutes";
  EXPECT_FALSE(OpenDataset(options, &dataset, &error));
  EXPECT_EQ(error, "ground_truth_time 'minutes' is not one of auto, seconds, frames");
}

TEST_F(DatasetFilesTest, FreiburgDefaultsByFolderName) {
  const std::string root = MakeTum("rgbd_dataset_freiburg2_desk", 1, 640, 480);
  fs::remove(root + "/calibration.yaml");
  WriteText("rgbd_dataset_freiburg2_desk/groundtruth.txt",
            "# ground truth\n100.49 1 2 3 0 0 0 1\n100.6 1 2 3 0 0 0 1\n");
  std::unique_ptr<Dataset> dataset;
  std::string error;
  ASSERT_TRUE(OpenDataset(Options("tum", root), &dataset, &error)) << error;
  ExpectParams(dataset->camera(), {520.9, 521.0, 325.1, 249.7, 0.2312, -0.7849, -0.0033, -0.0001});
  EXPECT_EQ(dataset->width(), 640);
  EXPECT_EQ(dataset->ground_truth().size(), 2u);

  WriteText("rgbd_dataset_freiburg2_desk/groundtruth.txt", "100.49 1 2 3 0 0 1\n");
  EXPECT_FALSE(OpenDataset(Options("tum", root), &dataset, &error));
  EXPECT_EQ(error, root +
                       "/groundtruth.txt:1: expected 8 fields 'timestamp tx ty tz qx qy qz qw', "
                       "found 7");
}

TEST_F(DatasetFilesTest, EurocBrokenSensorYamlAndList) {
  const std::string sensor = test::DataPath(std::string(kEuroc) + "/mav0/cam0/sensor.yaml");
  RBA_REQUIRE_DATA_FILE(sensor);
  std::ifstream in(sensor);
  const std::string original((std::istreambuf_iterator<char>(in)),
                             std::istreambuf_iterator<char>());
  ASSERT_NE(original.find("intrinsics: [458.654, 457.296, 367.215, 248.375]"), std::string::npos);
  WriteImage("seq/mav0/cam0/data/10.png", 752, 480, 7);
  WriteText("seq/mav0/cam0/data.csv", "#timestamp [ns],filename\n10,10.png\n20,20.png\n");
  const std::string root = TempPath("seq");
  const std::string yaml = WriteText("seq/mav0/cam0/sensor.yaml", original);
  std::unique_ptr<Dataset> dataset;
  std::string error;
  ASSERT_TRUE(OpenDataset(Options("euroc", root), &dataset, &error)) << error;
  EXPECT_EQ(dataset->size(), 2u);
  EXPECT_EQ(dataset->timestamp(1), 20e-9);
  EXPECT_TRUE(dataset->ground_truth().empty());
  cv::Mat image;
  EXPECT_FALSE(dataset->LoadImage(1, &image, &error));
  EXPECT_EQ(error, "image " + root + "/mav0/cam0/data/20.png (frame 1) does not exist");

  std::string broken = original;
  broken.replace(broken.find("458.654, "), 9, "");
  WriteText("seq/mav0/cam0/sensor.yaml", broken);
  EXPECT_FALSE(OpenDataset(Options("euroc", root), &dataset, &error));
  EXPECT_EQ(error, yaml + ":19: key 'intrinsics': expected a sequence of 4 numbers, found 3 items");

  broken = original;
  broken.replace(broken.find("data: ["), 7, "date: [");
  WriteText("seq/mav0/cam0/sensor.yaml", broken);
  EXPECT_FALSE(OpenDataset(Options("euroc", root), &dataset, &error));
  EXPECT_EQ(error, yaml + ": missing key 'T_BS.data'");

  WriteText("seq/mav0/cam0/sensor.yaml", original);
  WriteText("seq/mav0/cam0/data.csv", "#timestamp [ns],filename\n10,10.png\n20\n");
  EXPECT_FALSE(OpenDataset(Options("euroc", root), &dataset, &error));
  EXPECT_EQ(error, root + "/mav0/cam0/data.csv:3: expected 'timestamp_ns,filename', found 1 field");
}

TEST_F(DatasetFilesTest, FolderOfImagesInNameOrder) {
  WriteImage("images/b.PNG", 64, 48, 20);
  WriteImage("images/a.jpg", 64, 48, 10);
  WriteImage("images/c.bmp", 64, 48, 30);
  WriteText("images/notes.txt", "not an image");
  std::unique_ptr<Dataset> dataset;
  std::string error;
  DatasetOptions options = Options("folder", TempPath("images"));
  EXPECT_FALSE(OpenDataset(options, &dataset, &error));
  EXPECT_EQ(error, TempPath("images") +
                       ": a calibration is needed: give a calibration file or put "
                       "one at " +
                       TempPath("images") + "/calibration.yaml");
  options.calibration_file = WriteText("camera.yaml", Calibration("100"));
  options.fps = 20;
  ASSERT_TRUE(OpenDataset(options, &dataset, &error)) << error;
  ASSERT_EQ(dataset->size(), 3u);
  EXPECT_EQ(dataset->name(0), "a.jpg");
  EXPECT_EQ(dataset->name(1), "b.PNG");
  EXPECT_EQ(dataset->timestamp(2), 0.1);
  cv::Mat image;
  ASSERT_TRUE(dataset->LoadImage(2, &image, &error)) << error;
  EXPECT_EQ(image.at<uint8_t>(5, 5), 30);
}

TEST_F(DatasetFilesTest, VideoFramesInAnyOrder) {
  const std::string path = TempPath("clip.avi");
  {
    cv::VideoWriter writer(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 25.0,
                           cv::Size(64, 48), /*isColor=*/true);
    if (!writer.isOpened()) GTEST_SKIP() << "OpenCV cannot write an MJPG video here";
    for (int k = 0; k < 8; ++k)
      writer.write(cv::Mat(48, 64, CV_8UC3, cv::Scalar::all(20 + 25 * k)));
  }
  DatasetOptions options = Options("video", path);
  std::unique_ptr<Dataset> dataset;
  std::string error;
  EXPECT_FALSE(OpenDataset(options, &dataset, &error));
  EXPECT_EQ(error, path + ": a calibration is needed: give a calibration file");
  options.calibration_file = WriteText("camera.yaml", Calibration("100"));
  options.first_frame = 1;
  ASSERT_TRUE(OpenDataset(options, &dataset, &error)) << error;
  ASSERT_EQ(dataset->size(), 7u);
  EXPECT_EQ(dataset->name(0), "frame_000001");
  EXPECT_DOUBLE_EQ(dataset->timestamp(1), 2.0 / 25.0);
  cv::Mat image;
  for (size_t i : {4u, 6u, 0u, 1u}) {  // Forward, then back (the file is reopened).
    ASSERT_TRUE(dataset->LoadImage(i, &image, &error)) << error;
    EXPECT_EQ(image.type(), CV_8UC1);
    EXPECT_NEAR(image.at<uint8_t>(24, 32), 20 + 25 * (i + 1), 4) << i;
  }
  EXPECT_FALSE(OpenDataset(Options("video", TempPath("none.avi")), &dataset, &error));
  EXPECT_EQ(error, "video " + TempPath("none.avi") + " does not exist");
}

}  // namespace
}  // namespace rba
