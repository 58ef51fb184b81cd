// What README's "Your own video, calibration and ground truth" promises, end to end: a video
// whose frames carry no timestamps, a calibration as OpenCV's calibration sample writes it, and
// ground truth numbered by frame give a trajectory and a correct ATE with no other flag, and
// rba_eval agrees once told the video's clock. The sequence is rendered (exact ground truth).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <opencv2/core/persistence.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "test/support/run_program.h"
#include "test/support/temp_dir_test.h"

namespace rba {
namespace {

using test::ReadFile;
using test::RunProgram;

// The number after "key": in a JSON text (NaN when absent).
double JsonNumber(const std::string& json, const std::string& key) {
  const size_t at = json.find("\"" + key + "\":");
  if (at == std::string::npos) return std::nan("");
  return std::stod(json.substr(at + key.size() + 3));
}

class OwnVideoTest : public test::TempDirTest {};

TEST_F(OwnVideoTest, VideoOpenCvCalibrationAndFrameNumberedGroundTruth) {
  const std::string render = TempPath("render");
  const test::ProgramResult rendered =
      RunProgram(RBA_RENDER_PATH, "--scenario=explore --frames=120 --out=" + render);
  ASSERT_EQ(rendered.exit_status, 0) << rendered.output;

  // The frames as a video, 30 Hz.
  const std::string video = TempPath("my.avi");
  {
    cv::VideoWriter writer(video, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 30.0,
                           cv::Size(640, 480), /*isColor=*/true);
    if (!writer.isOpened()) GTEST_SKIP() << "OpenCV cannot write an MJPG video here";
    for (int k = 0; k < 120; ++k) {
      char name[32];
      std::snprintf(name, sizeof(name), "/rgb/%06d.png", k);
      const cv::Mat gray = cv::imread(render + name, cv::IMREAD_GRAYSCALE);
      ASSERT_FALSE(gray.empty()) << name;
      cv::Mat colour;
      cv::cvtColor(gray, colour, cv::COLOR_GRAY2BGR);
      writer.write(colour);
    }
  }
  // The render's calibration, as OpenCV's calibration sample would have written it.
  const std::string calibration = TempPath("camera.yml");
  {
    cv::FileStorage in(render + "/calibration.yaml", cv::FileStorage::READ);
    ASSERT_TRUE(in.isOpened());
    auto k = [&in](const char* key) { return static_cast<double>(in[key]); };
    cv::FileStorage out(calibration, cv::FileStorage::WRITE);
    out << "image_width" << static_cast<int>(in["width"]) << "image_height"
        << static_cast<int>(in["height"]);
    out << "camera_matrix"
        << (cv::Mat_<double>(3, 3) << k("fx"), 0, k("cx"), 0, k("fy"), k("cy"), 0, 0, 1);
    out << "distortion_coefficients"
        << (cv::Mat_<double>(1, 5) << k("k1"), k("k2"), k("p1"), k("p2"), k("k3"));
  }
  // Ground truth numbered by frame: the render's poses, one a frame, timestamps 0, 1, 2, ...
  const std::string groundtruth = TempPath("poses_by_frame.txt");
  {
    std::istringstream in(ReadFile(render + "/groundtruth.txt"));
    std::ofstream out(groundtruth);
    std::string line;
    int frame = 0;
    while (std::getline(in, line)) {
      if (line.empty() || line[0] == '#') continue;
      out << frame++ << line.substr(line.find(' ')) << "\n";
    }
    ASSERT_EQ(frame, 120);
  }

  const std::string out = TempPath("out");
  const test::ProgramResult run = RunProgram(
      RBA_RECONSTRUCT_PATH, "--dataset=video --path=" + video + " --calibration=" + calibration +
                                " --groundtruth=" + groundtruth + " --out=" + out);
  ASSERT_EQ(run.exit_status, 0) << run.output;
  const std::string report = ReadFile(out + "/report.json");
  // Every frame placed: tracked, or (before the initialisation) placed in the map afterwards.
  const double tracked = JsonNumber(report, "frames_tracked");
  EXPECT_GE(tracked, 100) << report;
  const double placed = tracked + JsonNumber(report, "frames_placed_afterwards");
  EXPECT_EQ(placed, 120) << report;
  EXPECT_EQ(JsonNumber(report, "ate_matched"), placed) << report;
  EXPECT_LT(JsonNumber(report, "ate_rmse_m"), 0.03) << report;
  // The frames' decoding and tracking alone took part of the run, which also mapped.
  const double frames_s = JsonNumber(report, "decode_and_tracking_seconds");
  EXPECT_GT(frames_s, 0.0) << report;
  EXPECT_LT(frames_s, JsonNumber(report, "wall_seconds")) << report;
  EXPECT_NEAR(JsonNumber(report, "wall_over_decode_and_tracking"),
              JsonNumber(report, "wall_seconds") / frames_s, 1e-3)
      << report;
  // With the tracking's CPU time in place of its wall time: no more than it, and a ratio no less.
  const double cpu_s = JsonNumber(report, "decode_and_tracking_cpu_seconds");
  EXPECT_GT(cpu_s, 0.0) << report;
  EXPECT_LE(cpu_s, frames_s * 1.05) << report;
  EXPECT_NEAR(JsonNumber(report, "wall_over_decode_and_tracking_cpu"),
              JsonNumber(report, "wall_seconds") / cpu_s, 1e-3)
      << report;

  // map.ply: the landmarks coloured from their keyframes' frames (grey levels of the render,
  // r = g = b, not the white of a map without images), the keyframe centres red.
  std::istringstream ply(ReadFile(out + "/map.ply"));
  std::string line;
  while (std::getline(ply, line) && line != "end_header") {
  }
  int landmarks = 0, grey = 0, white = 0, red = 0;
  while (std::getline(ply, line)) {
    double x, y, z;
    int r, g, b;
    std::istringstream(line) >> x >> y >> z >> r >> g >> b;
    if (r == 255 && g == 0 && b == 0) {
      ++red;
      continue;
    }
    ++landmarks;
    white += r == 255 && g == 255 && b == 255;
    grey += r == g && g == b && r < 250;
  }
  EXPECT_EQ(red, static_cast<int>(JsonNumber(report, "keyframes")));
  EXPECT_EQ(landmarks, static_cast<int>(JsonNumber(report, "landmarks")));
  EXPECT_GT(grey, 0.9 * landmarks) << grey << " grey, " << white << " white";

  // rba_eval on the same files: refused as they are, right with the video's clock.
  const std::string eval_args =
      "--estimate=" + out + "/trajectory.txt --groundtruth=" + groundtruth;
  EXPECT_EQ(RunProgram(RBA_EVAL_PATH, eval_args).exit_status, 1);
  const test::ProgramResult eval = RunProgram(RBA_EVAL_PATH, eval_args + " --time_scale=30");
  ASSERT_EQ(eval.exit_status, 0) << eval.output;
  EXPECT_NE(eval.output.find("matched: " + std::to_string(static_cast<int>(placed)) + "\n"),
            std::string::npos)
      << eval.output;
  const size_t at = eval.output.find("ate_rmse_m: ");
  ASSERT_NE(at, std::string::npos);
  EXPECT_NEAR(std::stod(eval.output.substr(at + 12)), JsonNumber(report, "ate_rmse_m"), 1e-6);
}

}  // namespace
}  // namespace rba
