// End-to-end checks of the rba_reconstruct command line: the program is run as a user runs it
// (its path comes from the build, RBA_RECONSTRUCT_PATH) and its exit status, messages and
// report are read back.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <Eigen/Core>
#include <algorithm>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "rba/bal_io.h"
#include "rba/map_file.h"
#include "rba/trajectory_io.h"
#include "test/support/data_dir.h"
#include "test/support/run_program.h"
#include "test/support/temp_dir_test.h"

namespace rba {
namespace {

using Result = test::ProgramResult;
using test::ReadFile;

Result RunReconstruct(const std::string& arguments) {
  return test::RunProgram(RBA_RECONSTRUCT_PATH, arguments);
}

// The program in a child process, its stderr (unbuffered: the --verbose frame lines and the
// messages) into a pipe that the test reads line by line and its stdout into a file, so that a
// test can signal it at a known point.
class ReconstructProcess {
 public:
  ReconstructProcess(const std::string& arguments, const std::string& stdout_path) {
    int fds[2];
    if (pipe(fds) != 0) return;
    const std::string command = "exec " + std::string(RBA_RECONSTRUCT_PATH) + " " + arguments;
    pid_ = fork();
    if (pid_ == 0) {
      dup2(fds[1], STDERR_FILENO);
      close(fds[0]);
      close(fds[1]);
      const int out = open(stdout_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      dup2(out, STDOUT_FILENO);
      execl("/bin/sh", "sh", "-c", command.c_str(), static_cast<char*>(nullptr));
      _exit(127);
    }
    close(fds[1]);
    out_ = fdopen(fds[0], "r");
  }
  ~ReconstructProcess() {
    if (out_ != nullptr) std::fclose(out_);
    if (pid_ > 0 && !waited_) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
  }

  // Reads stderr up to a line that starts with `prefix`; false at its end.
  bool WaitForLine(const std::string& prefix) {
    char line[4096];
    while (out_ != nullptr && std::fgets(line, sizeof(line), out_) != nullptr) {
      text_ += line;
      if (std::string(line).rfind(prefix, 0) == 0) return true;
    }
    return false;
  }
  // Everything read from stderr so far.
  const std::string& text() const { return text_; }
  void Signal(int signal) const { kill(pid_, signal); }
  // Reads the rest of stderr and returns the exit status (-1 if killed by a signal).
  int Wait() {
    while (WaitForLine("\n")) {
    }
    int status = 0;
    waitpid(pid_, &status, 0);
    waited_ = true;
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }

 private:
  pid_t pid_ = -1;
  FILE* out_ = nullptr;
  bool waited_ = false;
  std::string text_;
};

// The value of a key in a report.json ("" if absent).
std::string ReportValue(const std::string& report, const std::string& key) {
  const std::string quoted = "\"" + key + "\": ";
  const size_t start = report.find(quoted);
  if (start == std::string::npos) return "";
  const size_t begin = start + quoted.size();
  const size_t end = report.find_first_of(",\n", begin);
  return report.substr(begin, end - begin);
}

int CountLines(const std::string& text) {
  return static_cast<int>(std::count(text.begin(), text.end(), '\n'));
}

class RbaReconstructTest : public test::TempDirTest {
 protected:
  std::string DeskArguments() const {
    return "--dataset=tum --path=" + test::DataPath("vamr/desk_checkerboard_736") +
           " --last_frame=99 --progress=false --out=" + TempPath("out");
  }
  // All 736 desk frames, with a line on stderr for each.
  std::string WholeDeskArguments() const {
    return "--dataset=tum --path=" + test::DataPath("vamr/desk_checkerboard_736") +
           " --verbose --out=" + TempPath("out");
  }
  // Every file in out/, sorted.
  std::vector<std::string> OutputFiles() const {
    std::vector<std::string> names;
    for (const auto& entry : std::filesystem::directory_iterator(TempPath("out"))) {
      names.push_back(entry.path().filename().string());
    }
    std::sort(names.begin(), names.end());
    return names;
  }

  // The first signal after frame 101: the run stops reading frames, writes every output for
  // the frames it processed, says so on stderr and exits 128 + signal.
  void ExpectInterruptKeepsTheWork(int signal, const char* name, int exit_status) {
    RBA_REQUIRE_DATA_FILE(test::DataPath("vamr/desk_checkerboard_736/rgb.txt"));
    ReconstructProcess run(WholeDeskArguments(), TempPath("stdout.txt"));
    ASSERT_TRUE(run.WaitForLine("frame 101/736 ")) << run.text();
    run.Signal(signal);
    EXPECT_EQ(run.Wait(), exit_status);
    const std::string messages = run.text();
    EXPECT_NE(messages.find(std::string("rba_reconstruct: ") + name + ": stopping after "),
              std::string::npos)
        << messages;
    EXPECT_NE(messages.find(std::string("rba_reconstruct: interrupted by ") + name +
                            ": wrote the outputs for "),
              std::string::npos)
        << messages;
    const std::string report = ReadFile(TempPath("out/report.json"));
    EXPECT_EQ(ReportValue(report, "interrupted"), "true") << report;
    EXPECT_EQ(ReportValue(report, "complete"), "true") << report;
    EXPECT_EQ(ReportValue(report, "initialised"), "true") << report;
    const int processed = std::stoi("0" + ReportValue(report, "frames_processed"));
    EXPECT_GE(processed, 101);
    EXPECT_LT(processed, 736);
    // The trajectory has every frame of the largest map (and its header line).
    EXPECT_EQ(CountLines(ReadFile(TempPath("out/trajectory.txt"))),
              std::stoi("0" + ReportValue(report, "largest_map_frames")) + 1);
    EXPECT_EQ(OutputFiles(),
              (std::vector<std::string>{"adjustments.csv", "colmap", "insertions.csv",
                                        "keyframes.txt", "map.ply", "map.rbamap", "report.html",
                                        "report.json", "trajectory.txt"}));
  }
};

// The rendered exploration (90 frames at 320 x 240), 45 black frames (1.5 s at 30 Hz), then 75
// frames of the long walk looking outwards at the walls (which the exploration never saw): a new
// segment starts after the black frames. trajectory.txt holds the larger segment's frames,
// trajectory_segment_1.txt the other's, and report.json lists both with their own ATE.
TEST_F(RbaReconstructTest, BlankFramesStartASegmentOfItsOwn) {
  for (const auto& [scenario, frames] :
       {std::pair<const char*, int>{"explore", 90}, std::pair<const char*, int>{"long", 75}}) {
    const Result render = test::RunProgram(
        RBA_RENDER_PATH,
        std::string("--scenario=") + scenario + " --frames=" + std::to_string(frames) +
            " --width=320 --height=240 --out=" + TempPath(std::string("seq/") + scenario));
    ASSERT_EQ(render.exit_status, 0) << render.output;
  }
  WriteText("seq/blank.pgm", "P5\n320 240\n255\n" + std::string(320 * 240, '\0'));
  WriteText("seq/calibration.yaml", ReadFile(TempPath("seq/explore/calibration.yaml")));
  // The ground truth of each part, its timestamps moved to the sequence's.
  std::vector<std::string> truth[2];
  for (int part = 0; part < 2; ++part) {
    std::istringstream lines(
        ReadFile(TempPath(part == 0 ? "seq/explore/groundtruth.txt" : "seq/long/groundtruth.txt")));
    std::string line;
    while (std::getline(lines, line)) {
      if (!line.empty() && line[0] != '#') truth[part].push_back(line.substr(line.find(' ')));
    }
  }
  ASSERT_EQ(truth[0].size(), 90u);
  ASSERT_EQ(truth[1].size(), 75u);
  std::string rgb = "# timestamp filename\n", groundtruth = "# timestamp tx ty tz qx qy qz qw\n";
  for (int i = 0; i < 90 + 45 + 75; ++i) {
    char stamp[32];
    std::snprintf(stamp, sizeof(stamp), "%.6f", i / 30.0);
    char image[64];
    if (i < 90) {
      std::snprintf(image, sizeof(image), "explore/rgb/%06d.png", i);
      groundtruth += stamp + truth[0][i] + "\n";
    } else if (i < 135) {
      std::snprintf(image, sizeof(image), "blank.pgm");
    } else {
      std::snprintf(image, sizeof(image), "long/rgb/%06d.png", i - 135);
      groundtruth += stamp + truth[1][i - 135] + "\n";
    }
    rgb += std::string(stamp) + " " + image + "\n";
  }
  WriteText("seq/rgb.txt", rgb);
  WriteText("seq/groundtruth.txt", groundtruth);

  const Result result = RunReconstruct("--dataset=tum --path=" + TempPath("seq") +
                                       " --progress=false --out=" + TempPath("out"));
  ASSERT_EQ(result.exit_status, 0) << result.output;
  const std::string report = ReadFile(TempPath("out/report.json"));
  EXPECT_EQ(ReportValue(report, "segment_count"), "2") << report;
  EXPECT_EQ(ReportValue(report, "largest_segment"), "0") << report;
  // One line per segment: its frames, keyframes, join (none) and ATE.
  int first_frame[2], last_frame[2], frames[2], keyframes[2];
  double ate[2];
  size_t at = report.find("\"segments\": [");
  ASSERT_NE(at, std::string::npos) << report;
  for (int s = 0; s < 2; ++s) {
    at = report.find("{\"first_frame\"", at + 1);
    ASSERT_NE(at, std::string::npos) << report;
    ASSERT_EQ(std::sscanf(report.c_str() + at,
                          "{\"first_frame\": %d, \"last_frame\": %d, \"frames\": %d, "
                          "\"keyframes\": %d, \"joined_to\": null, \"joined_at_frame\": null, "
                          "\"ate_rmse_m\": %lf}",
                          &first_frame[s], &last_frame[s], &frames[s], &keyframes[s], &ate[s]),
              5)
        << report;
    EXPECT_GE(keyframes[s], 2);
    EXPECT_LT(ate[s], 0.05);
  }
  EXPECT_LT(first_frame[0], 30);
  EXPECT_EQ(last_frame[0], 89);
  EXPECT_GE(first_frame[1], 135);
  EXPECT_EQ(last_frame[1], 209);
  EXPECT_EQ(ReportValue(report, "frames_tracked"), std::to_string(frames[0] + frames[1]));
  // The frames before the first initialisation are placed in the largest map afterwards; the
  // blank ones cannot be, and the second segment's frames stay in their own.
  const int afterwards = std::stoi("0" + ReportValue(report, "frames_placed_afterwards"));
  EXPECT_GE(afterwards, 1) << report;
  EXPECT_LE(afterwards, first_frame[0]) << report;
  EXPECT_EQ(ReportValue(report, "largest_map_frames"), std::to_string(frames[0] + afterwards));
  EXPECT_EQ(CountLines(ReadFile(TempPath("out/trajectory.txt"))), frames[0] + afterwards + 1);
  EXPECT_EQ(CountLines(ReadFile(TempPath("out/trajectory_segment_1.txt"))), frames[1] + 1);
  EXPECT_FALSE(std::filesystem::exists(TempPath("out/trajectory_segment_0.txt")));
}

// The rendered exploration (320 x 240) cut and played out of order: its second half (frames
// 150-299), 45 black frames, then all of it from the start. The second segment starts on the
// first half, which the first never saw, and is joined into the first once its camera reaches
// the second half: report.json says so, trajectory.txt holds every frame placed, in one world,
// no trajectory_segment_1.txt is written, and the joined trajectory's ATE is within twice that
// of the exploration played straight.
TEST_F(RbaReconstructTest, SegmentsThatMeetAreJoined) {
  const Result render = test::RunProgram(
      RBA_RENDER_PATH, "--scenario=explore --width=320 --height=240 --out=" + TempPath("explore"));
  ASSERT_EQ(render.exit_status, 0) << render.output;
  WriteText("seq/blank.pgm", "P5\n320 240\n255\n" + std::string(320 * 240, '\0'));
  WriteText("seq/calibration.yaml", ReadFile(TempPath("explore/calibration.yaml")));
  std::vector<std::string> truth;
  std::istringstream lines(ReadFile(TempPath("explore/groundtruth.txt")));
  std::string line;
  while (std::getline(lines, line)) {
    if (!line.empty() && line[0] != '#') truth.push_back(line.substr(line.find(' ')));
  }
  ASSERT_EQ(truth.size(), 300u);
  std::vector<int> frames;
  for (int i = 150; i < 300; ++i) frames.push_back(i);
  frames.insert(frames.end(), 45, -1);
  for (int i = 0; i < 300; ++i) frames.push_back(i);
  std::string rgb = "# timestamp filename\n", groundtruth = "# timestamp tx ty tz qx qy qz qw\n";
  for (size_t k = 0; k < frames.size(); ++k) {
    char stamp[32];
    std::snprintf(stamp, sizeof(stamp), "%.6f", k / 30.0);
    char image[64];
    if (frames[k] < 0) {
      std::snprintf(image, sizeof(image), "blank.pgm");
    } else {
      std::snprintf(image, sizeof(image), "../explore/rgb/%06d.png", frames[k]);
      groundtruth += stamp + truth[frames[k]] + "\n";
    }
    rgb += std::string(stamp) + " " + image + "\n";
  }
  WriteText("seq/rgb.txt", rgb);
  WriteText("seq/groundtruth.txt", groundtruth);

  const Result result = RunReconstruct("--dataset=tum --path=" + TempPath("seq") +
                                       " --progress=false --out=" + TempPath("out"));
  ASSERT_EQ(result.exit_status, 0) << result.output;
  const std::string report = ReadFile(TempPath("out/report.json"));
  EXPECT_EQ(ReportValue(report, "segment_count"), "2") << report;
  EXPECT_EQ(ReportValue(report, "largest_segment"), "0") << report;
  size_t at = report.find("\"segments\": [");
  ASSERT_NE(at, std::string::npos) << report;
  at = report.find("{\"first_frame\"", at + 1);
  ASSERT_NE(at, std::string::npos) << report;
  at = report.find("{\"first_frame\"", at + 1);
  ASSERT_NE(at, std::string::npos) << report;
  int first_frame, last_frame, frames_placed, keyframes, joined_to, joined_at_frame;
  ASSERT_EQ(std::sscanf(report.c_str() + at,
                        "{\"first_frame\": %d, \"last_frame\": %d, \"frames\": %d, "
                        "\"keyframes\": %d, \"joined_to\": %d, \"joined_at_frame\": %d",
                        &first_frame, &last_frame, &frames_placed, &keyframes, &joined_to,
                        &joined_at_frame),
            6)
      << report;
  EXPECT_EQ(joined_to, 0);
  EXPECT_GE(first_frame, 150 + 45);
  EXPECT_EQ(joined_at_frame, last_frame);
  EXPECT_GT(joined_at_frame, first_frame);
  const int tracked = std::stoi("0" + ReportValue(report, "frames_tracked"));
  EXPECT_GE(tracked, 400);
  // Every frame placed is in the joined map, and so are those placed afterwards.
  const int afterwards = std::stoi("0" + ReportValue(report, "frames_placed_afterwards"));
  EXPECT_EQ(ReportValue(report, "largest_map_frames"), std::to_string(tracked + afterwards));
  EXPECT_EQ(CountLines(ReadFile(TempPath("out/trajectory.txt"))), tracked + afterwards + 1);
  EXPECT_FALSE(std::filesystem::exists(TempPath("out/trajectory_segment_1.txt")));
  const double joined_ate = std::stod("0" + ReportValue(report, "ate_rmse_m"));

  const Result straight = RunReconstruct("--dataset=tum --path=" + TempPath("explore") +
                                         " --progress=false --out=" + TempPath("straight"));
  ASSERT_EQ(straight.exit_status, 0) << straight.output;
  const double straight_ate =
      std::stod("0" + ReportValue(ReadFile(TempPath("straight/report.json")), "ate_rmse_m"));
  EXPECT_GT(joined_ate, 0.0);
  EXPECT_LT(joined_ate, 2.0 * straight_ate)
      << "joined " << joined_ate << ", straight " << straight_ate;
}

// A saved map and a new segment joined: the rendered exploration's second half (frames
// 150-299, 320 x 240) mapped and saved, then the whole exploration run against it
// (--load_map). Its first frames are of places the saved map lacks, so after a second a new
// segment starts there; once the camera reaches the saved map's places the new segment is
// joined into it, and the saved map's world holds the whole run.
TEST_F(RbaReconstructTest, ASegmentIsJoinedIntoALoadedMap) {
  const Result render = test::RunProgram(
      RBA_RENDER_PATH, "--scenario=explore --width=320 --height=240 --out=" + TempPath("explore"));
  ASSERT_EQ(render.exit_status, 0) << render.output;
  // The second half as a sequence of its own.
  for (const char* list : {"rgb.txt", "groundtruth.txt"}) {
    std::istringstream lines(ReadFile(TempPath(std::string("explore/") + list)));
    std::string line, half;
    for (int i = -1; std::getline(lines, line); ++i) {  // i: the frame (-1: the header).
      if (i < 0 || i >= 150) half += line + "\n";
    }
    WriteText(std::string("half/") + list, half);
  }
  std::filesystem::create_symlink(TempPath("explore/rgb"), TempPath("half/rgb"));
  WriteText("half/calibration.yaml", ReadFile(TempPath("explore/calibration.yaml")));
  const Result first = RunReconstruct("--dataset=tum --path=" + TempPath("half") +
                                      " --progress=false --out=" + TempPath("saved"));
  ASSERT_EQ(first.exit_status, 0) << first.output;

  const Result result = RunReconstruct("--dataset=tum --path=" + TempPath("explore") +
                                       " --load_map=" + TempPath("saved/map.rbamap") +
                                       " --progress=false --out=" + TempPath("out"));
  ASSERT_EQ(result.exit_status, 0) << result.output;
  const std::string report = ReadFile(TempPath("out/report.json"));
  EXPECT_EQ(ReportValue(report, "segment_count"), "2") << report;
  EXPECT_EQ(ReportValue(report, "largest_segment"), "0") << report;
  size_t at = report.find("\"segments\": [");
  ASSERT_NE(at, std::string::npos) << report;
  at = report.find("{\"first_frame\"", report.find("{\"first_frame\"", at + 1) + 1);
  ASSERT_NE(at, std::string::npos) << report;
  int first_frame, last_frame, frames, keyframes, joined_to, joined_at_frame;
  ASSERT_EQ(
      std::sscanf(report.c_str() + at,
                  "{\"first_frame\": %d, \"last_frame\": %d, \"frames\": %d, "
                  "\"keyframes\": %d, \"joined_to\": %d, \"joined_at_frame\": %d",
                  &first_frame, &last_frame, &frames, &keyframes, &joined_to, &joined_at_frame),
      6)
      << report;
  EXPECT_EQ(joined_to, 0);
  EXPECT_GE(first_frame, 30);  // A second without a frame placed in the saved map.
  EXPECT_GT(joined_at_frame, first_frame);
  EXPECT_GE(std::stoi("0" + ReportValue(report, "largest_map_frames")), 280) << report;
  EXPECT_LT(std::stod("0" + ReportValue(report, "ate_rmse_m")), 0.02) << report;
}

// No wrong join on a shared driving clip: with the pose forgotten at 20 frames (a new segment
// each time relocalisation fails for a second), every join the run makes (none is expected: the
// car does not come back) leaves the largest map's ATE within 5 % of the path length.
TEST_F(RbaReconstructTest, NoWrongJoinOnKitti06WithForgetting) {
  const std::string path = test::DataPath("kitti/odometry_06_first51");
  RBA_REQUIRE_DATA_FILE(path + "/poses/06.txt");
  std::istringstream poses(ReadFile(path + "/poses/06.txt"));
  double length = 0.0;
  Eigen::Vector3d previous = Eigen::Vector3d::Zero();
  std::string line;
  for (int i = 0; i < 51 && std::getline(poses, line); ++i) {
    std::istringstream fields(line);
    double m[12];
    for (double& v : m) fields >> v;
    const Eigen::Vector3d position(m[3], m[7], m[11]);
    if (i > 0) length += (position - previous).norm();
    previous = position;
  }
  ASSERT_GT(length, 10.0);
  const Result result =
      RunReconstruct("--dataset=kitti --path=" + path +
                     " --forget_pose_frames=20 --progress=false --out=" + TempPath("out"));
  ASSERT_EQ(result.exit_status, 0) << result.output;
  const std::string report = ReadFile(TempPath("out/report.json"));
  EXPECT_GE(std::stoi("0" + ReportValue(report, "segment_count")), 2) << report;
  auto count = [&report](const std::string& text) {
    int n = 0;
    for (size_t at = report.find(text); at != std::string::npos; at = report.find(text, at + 1)) {
      ++n;
    }
    return n;
  };
  const int joins = count("\"joined_to\": ") - count("\"joined_to\": null");
  if (joins > 0) {
    EXPECT_LT(std::stod("0" + ReportValue(report, "ate_rmse_m")), 0.05 * length) << report;
  }
  std::printf("%d joins, path %.1f m\n", joins, length);
}

// A map saved by one run is the start of the next (--load_map): the rendered room explored
// (300 frames at 320 x 240), saved, then a second sequence of the same room along another path
// (the ellipse of the loops, 300 frames) localised against it. The second run does not
// initialise: it relocalises into the saved map and tracks in its world frame and scale, so the
// two trajectories together fit their ground truths with one similarity.
TEST_F(RbaReconstructTest, LoadMapLocalisesASecondSequenceInTheSavedMapsFrame) {
  for (const char* scenario : {"explore", "loops"}) {
    const Result render =
        test::RunProgram(RBA_RENDER_PATH, std::string("--scenario=") + scenario +
                                              " --frames=300 --width=320 --height=240 --out=" +
                                              TempPath(std::string("seq/") + scenario));
    ASSERT_EQ(render.exit_status, 0) << render.output;
  }
  const Result first = RunReconstruct("--dataset=tum --path=" + TempPath("seq/explore") +
                                      " --progress=false --out=" + TempPath("out1"));
  ASSERT_EQ(first.exit_status, 0) << first.output;
  const std::string first_report = ReadFile(TempPath("out1/report.json"));
  const Result second = RunReconstruct("--dataset=tum --path=" + TempPath("seq/loops") +
                                       " --load_map=" + TempPath("out1/map.rbamap") +
                                       " --progress=false --out=" + TempPath("out2"));
  ASSERT_EQ(second.exit_status, 0) << second.output;
  const std::string report = ReadFile(TempPath("out2/report.json"));
  const std::string loaded = ReportValue(first_report, "keyframes");
  EXPECT_EQ(ReportValue(report, "loaded_keyframes"), loaded) << report;
  EXPECT_EQ(
      ReportValue(report, "init_message").rfind("\"loaded a map of " + loaded + " keyframes", 0),
      0u)
      << report;
  EXPECT_EQ(ReportValue(report, "segment_count"), "1") << report;
  EXPECT_GE(std::stoi("0" + ReportValue(report, "frames_relocalised")), 1) << report;
  EXPECT_GE(std::stoi("0" + ReportValue(report, "frames_tracked")), 250) << report;
  EXPECT_GT(std::stoi("0" + ReportValue(report, "keyframes")), std::stoi(loaded)) << report;

  // Both runs' frames (the second's a thousand seconds later) against both ground truths.
  Trajectory estimate, truth;
  for (int run = 0; run < 2; ++run) {
    Trajectory part, part_truth;
    std::string error;
    ASSERT_TRUE(ReadTumTrajectory(
        TempPath(run == 0 ? "out1/trajectory.txt" : "out2/trajectory.txt"), &part, &error))
        << error;
    ASSERT_TRUE(ReadTumTrajectory(
        TempPath(run == 0 ? "seq/explore/groundtruth.txt" : "seq/loops/groundtruth.txt"),
        &part_truth, &error))
        << error;
    for (StampedPose& pose : part)
      estimate.push_back({pose.timestamp + 1000.0 * run, pose.T_world_camera});
    for (StampedPose& pose : part_truth)
      truth.push_back({pose.timestamp + 1000.0 * run, pose.T_world_camera});
  }
  AteResult ate;
  std::string error;
  ASSERT_TRUE(ComputeAte(estimate, truth, AteOptions(), &ate, &error)) << error;
  EXPECT_EQ(ate.matched, static_cast<int>(estimate.size()));
  EXPECT_LT(ate.rmse, 0.02);  // Metres; each run alone is under 1 cm.

  // The saved map grows: the second map file holds the loaded keyframes first, names kept.
  MapFileContents saved_first, saved_second;
  ASSERT_TRUE(ReadMapFile(TempPath("out1/map.rbamap"), &saved_first, &error)) << error;
  ASSERT_TRUE(ReadMapFile(TempPath("out2/map.rbamap"), &saved_second, &error)) << error;
  ASSERT_GT(saved_second.map.num_keyframes(), saved_first.map.num_keyframes());
  ASSERT_EQ(saved_second.keyframe_images.size(), saved_second.map.num_keyframes());
  for (KeyframeId k = 0; k < saved_first.map.num_keyframes(); ++k) {
    EXPECT_EQ(saved_second.keyframe_names[k], saved_first.keyframe_names[k]);
    EXPECT_EQ(saved_second.keyframe_images[k], saved_first.keyframe_images[k]);
  }
}

// A map that cannot be localised against is refused before anything is written, by name: a
// missing file, one of another image size, one whose camera is not the sequence's.
TEST_F(RbaReconstructTest, LoadMapRefusesAMapThatDoesNotFitTheSequence) {
  for (const auto& [name, size] :
       {std::pair<const char*, const char*>{"small", "160 --height=120"},
        std::pair<const char*, const char*>{"big", "320 --height=240"}}) {
    const Result render = test::RunProgram(
        RBA_RENDER_PATH, std::string("--scenario=explore --frames=60 --width=") + size +
                             " --out=" + TempPath(std::string("seq/") + name));
    ASSERT_EQ(render.exit_status, 0) << render.output;
  }
  ASSERT_EQ(RunReconstruct("--dataset=tum --path=" + TempPath("seq/big") +
                           " --progress=false --out=" + TempPath("saved"))
                .exit_status,
            0);
  const std::string map = TempPath("saved/map.rbamap");
  Result result = RunReconstruct("--dataset=tum --path=" + TempPath("seq/big") + " --load_map=" +
                                 TempPath("none.rbamap") + " --out=" + TempPath("out"));
  EXPECT_EQ(result.exit_status, 1);
  EXPECT_EQ(result.output, "rba_reconstruct: --load_map: " + TempPath("none.rbamap") +
                               ": not a map file (missing, or not a regular file)\n");
  result = RunReconstruct("--dataset=tum --path=" + TempPath("seq/small") + " --load_map=" + map +
                          " --out=" + TempPath("out"));
  EXPECT_EQ(result.exit_status, 1);
  EXPECT_EQ(result.output, "rba_reconstruct: --load_map: " + map +
                               " holds 320x240 keyframe images, the sequence's frames are "
                               "160x120\n");
  std::string calibration = ReadFile(TempPath("seq/big/calibration.yaml"));
  calibration.replace(calibration.find("fx: 225.0"), 9, "fx: 230.0");
  WriteText("other_camera.yaml", calibration);
  result = RunReconstruct("--dataset=tum --path=" + TempPath("seq/big") +
                          " --calibration=" + TempPath("other_camera.yaml") + " --load_map=" + map +
                          " --progress=false --out=" + TempPath("out"));
  EXPECT_EQ(result.exit_status, 1);
  EXPECT_EQ(result.output, "rba_reconstruct: --load_map: " + map +
                               ": the map's camera is not this sequence's: fx is 225 in the map, "
                               "230 here\n");
  EXPECT_FALSE(std::filesystem::exists(TempPath("out/report.json")));
}

// An --out that cannot be made is refused at the start, by name, before a frame is read (the
// run used to process every frame first and fail at the end).
TEST_F(RbaReconstructTest, UnwritableOutIsRefusedAtTheStart) {
  RBA_REQUIRE_DATA_FILE(test::DataPath("vamr/desk_checkerboard_736/rgb.txt"));
  const std::string dataset =
      "--dataset=tum --path=" + test::DataPath("vamr/desk_checkerboard_736") + " --last_frame=20";
  Result result = RunReconstruct(dataset + " --out=/proc/rba_reconstruct_test");
  EXPECT_EQ(result.exit_status, 1);
  EXPECT_EQ(result.output,
            "rba_reconstruct: --out: output directory /proc/rba_reconstruct_test cannot be used: "
            "cannot create directory /proc/rba_reconstruct_test/: No such file or directory\n");
  result = RunReconstruct(dataset + " --out=/proc");
  EXPECT_EQ(result.exit_status, 1);
  EXPECT_EQ(
      result.output.rfind("rba_reconstruct: --out: output directory /proc is not writable", 0), 0u)
      << result.output;
  EXPECT_EQ(result.output.find("frame "), std::string::npos) << result.output;
}

// A run into the folder of an earlier run leaves only its own outputs: the earlier map,
// keyframes and checkpoints go when this run (not initialised: 3 frames) writes none, the
// user's other files stay, and the report says "complete": true.
TEST_F(RbaReconstructTest, RerunRemovesTheEarlierRunsOtherOutputs) {
  RBA_REQUIRE_DATA_FILE(test::DataPath("vamr/desk_checkerboard_736/rgb.txt"));
  for (const char* name :
       {"map.ply", "keyframes.txt", "checkpoints.csv", "trajectory.txt", "report.json"}) {
    WriteText(std::string("out/") + name, "earlier\n");
  }
  WriteText("out/notes.txt", "the user's\n");
  const Result result =
      RunReconstruct("--dataset=tum --path=" + test::DataPath("vamr/desk_checkerboard_736") +
                     " --last_frame=2 --progress=false --out=" + TempPath("out"));
  ASSERT_EQ(result.exit_status, 0) << result.output;
  EXPECT_EQ(OutputFiles(),
            (std::vector<std::string>{"adjustments.csv", "insertions.csv", "notes.txt",
                                      "report.html", "report.json", "trajectory.txt"}));
  const std::string report = ReadFile(TempPath("out/report.json"));
  EXPECT_EQ(ReportValue(report, "initialised"), "false") << report;
  EXPECT_EQ(ReportValue(report, "interrupted"), "false") << report;
  EXPECT_EQ(ReportValue(report, "complete"), "true") << report;
  EXPECT_EQ(ReadFile(TempPath("out/notes.txt")), "the user's\n");
}

// When one output cannot be written (map.ply is a folder), the run exits 1 naming it and the
// folder keeps the earlier set as it was: no new trajectory beside the old report.
TEST_F(RbaReconstructTest, AnOutputThatCannotBeWrittenLeavesTheEarlierSet) {
  RBA_REQUIRE_DATA_FILE(test::DataPath("vamr/desk_checkerboard_736/rgb.txt"));
  WriteText("out/report.json", "earlier\n");
  WriteText("out/trajectory.txt", "earlier\n");
  std::filesystem::create_directories(TempPath("out/map.ply"));
  const Result result = RunReconstruct(DeskArguments());
  EXPECT_EQ(result.exit_status, 1);
  EXPECT_NE(result.output.find("rba_reconstruct: cannot write " + TempPath("out/map.ply") +
                               ": Is a directory\n"),
            std::string::npos)
      << result.output;
  EXPECT_EQ(ReadFile(TempPath("out/report.json")), "earlier\n");
  EXPECT_EQ(ReadFile(TempPath("out/trajectory.txt")), "earlier\n");
  EXPECT_EQ(OutputFiles(), (std::vector<std::string>{"map.ply", "report.json", "trajectory.txt"}));
}

TEST_F(RbaReconstructTest, SigintWritesTheOutputsOfTheFramesProcessed) {
  ExpectInterruptKeepsTheWork(SIGINT, "SIGINT", 130);
}

TEST_F(RbaReconstructTest, SigtermWritesTheOutputsOfTheFramesProcessed) {
  ExpectInterruptKeepsTheWork(SIGTERM, "SIGTERM", 143);
}

// A second signal exits at once (128 + that signal), saying so, and the folder keeps the earlier
// run's complete set: the same report and trajectory, nothing of the interrupted run but, at most,
// temporaries.
TEST_F(RbaReconstructTest, ASecondSignalExitsAtOnceAndLeavesTheEarlierSet) {
  RBA_REQUIRE_DATA_FILE(test::DataPath("vamr/desk_checkerboard_736/rgb.txt"));
  ASSERT_EQ(RunReconstruct("--dataset=tum --path=" + test::DataPath("vamr/desk_checkerboard_736") +
                           " --last_frame=2 --progress=false --out=" + TempPath("out"))
                .exit_status,
            0);
  const std::vector<std::string> earlier_files = OutputFiles();
  const std::string earlier_report = ReadFile(TempPath("out/report.json"));
  const std::string earlier_trajectory = ReadFile(TempPath("out/trajectory.txt"));
  ReconstructProcess run(WholeDeskArguments(), TempPath("stdout.txt"));
  ASSERT_TRUE(run.WaitForLine("frame 101/736 ")) << run.text();
  // Two different signals, so that both are delivered (a second SIGINT sent before the first
  // is delivered would merge with it); the exit status is the second one's.
  run.Signal(SIGTERM);
  run.Signal(SIGINT);
  const int status = run.Wait();
  EXPECT_TRUE(status == 130 || status == 143) << status;
  const std::string messages = run.text();
  EXPECT_NE(messages.find("rba_reconstruct: second signal, exiting at once"), std::string::npos)
      << messages;
  EXPECT_EQ(ReadFile(TempPath("out/report.json")), earlier_report);
  EXPECT_EQ(ReadFile(TempPath("out/trajectory.txt")), earlier_trajectory);
  for (const std::string& name : OutputFiles()) {
    if (std::find(earlier_files.begin(), earlier_files.end(), name) == earlier_files.end()) {
      EXPECT_NE(name.find(".tmp."), std::string::npos) << name;
    }
  }
}

// SCISM on the first 100 desk frames, sequential (small local maps and a deep tree, so that
// bulk adjustments run): the report names the strategy and has its statistics beside the cost
// before and after the final complete adjustment.
TEST_F(RbaReconstructTest, ScismRunReportsTheMappingStatistics) {
  RBA_REQUIRE_DATA_FILE(test::DataPath("vamr/desk_checkerboard_736/rgb.txt"));
  const Result result = RunReconstruct(
      DeskArguments() +
      " --mapping=scism --local_min_keyframes=4 --local_max_keyframes=8 --max_children=2");
  ASSERT_EQ(result.exit_status, 0) << result.output;
  const std::string report = ReadFile(TempPath("out/report.json"));
  EXPECT_NE(report.find("\"mapping\": \"scism\""), std::string::npos) << report;
  for (const char* key :
       {"local_ba_ms_median", "local_ba_ms_p95", "local_ba_ms_max", "bulk_ba_count", "limbo_count",
        "excluded_measurements", "total_reprojection_error", "full_ba_reprojection_error"}) {
    EXPECT_NE(report.find("\"" + std::string(key) + "\": "), std::string::npos)
        << key << " missing from\n"
        << report;
  }
  EXPECT_EQ(report.find("\"bulk_ba_count\": 0,"), std::string::npos) << "no bulk adjustment ran:\n"
                                                                     << report;
}

// The map comes out as a COLMAP model, a map file that loads with as many keyframes as
// keyframes.txt lists, and with --export_bal a BAL problem that the BAL reader takes.
TEST_F(RbaReconstructTest, MapIsWrittenForColmapAsAMapFileAndAsBal) {
  RBA_REQUIRE_DATA_FILE(test::DataPath("vamr/desk_checkerboard_736/rgb.txt"));
  const Result result = RunReconstruct(DeskArguments() + " --export_bal --colmap_all_frames");
  ASSERT_EQ(result.exit_status, 0) << result.output;
  MapFileContents contents;
  std::string error;
  ASSERT_TRUE(ReadMapFile(TempPath("out/map.rbamap"), &contents, &error)) << error;
  std::ifstream keyframes(TempPath("out/keyframes.txt"));
  size_t listed = 0;
  for (std::string line; std::getline(keyframes, line);) listed += !line.empty() && line[0] != '#';
  EXPECT_EQ(contents.map.num_keyframes(), listed);
  ASSERT_EQ(contents.keyframe_names.size(), listed);
  EXPECT_EQ(contents.keyframe_names[0].rfind("images/", 0), 0u) << contents.keyframe_names[0];
  EXPECT_EQ(contents.descriptors.size(), contents.map.num_landmarks());
  BalScene bal;
  ASSERT_TRUE(ReadBal(TempPath("out/map_bal.txt"), &bal, &error)) << error;
  EXPECT_EQ(bal.map.num_keyframes(), listed);
  const std::string images = ReadFile(TempPath("out/colmap/images.txt"));
  // Every tracked frame is an image: 100 frames, the first few before initialisation.
  const size_t at = images.find("# Number of images: ");
  ASSERT_NE(at, std::string::npos);
  EXPECT_GT(std::stoi(images.substr(at + 20)), 90);
  EXPECT_NE(ReadFile(TempPath("out/colmap/cameras.txt")).find("1 OPENCV 752 480 "),
            std::string::npos);
  EXPECT_FALSE(ReadFile(TempPath("out/colmap/points3D.txt")).empty());
}

// A complete adjustment after every keyframe: "full", and no bulk adjustments. Without
// --print_report and --progress, the only line is the one naming the outputs.
TEST_F(RbaReconstructTest, FullRunReportsTheMapping) {
  RBA_REQUIRE_DATA_FILE(test::DataPath("vamr/desk_checkerboard_736/rgb.txt"));
  const Result result = RunReconstruct(DeskArguments() + " --mapping=full");
  ASSERT_EQ(result.exit_status, 0) << result.output;
  const std::string report = ReadFile(TempPath("out/report.json"));
  EXPECT_NE(report.find("\"mapping\": \"full\""), std::string::npos) << report;
  EXPECT_NE(report.find("\"bulk_ba_count\": 0,"), std::string::npos) << report;
  EXPECT_EQ(result.output, "rba_reconstruct: wrote to " + TempPath("out") +
                               ": trajectory.txt keyframes.txt map.ply colmap/cameras.txt "
                               "colmap/images.txt colmap/points3D.txt map.rbamap adjustments.csv "
                               "insertions.csv report.html report.json\n");
}

// With --progress on a log (not a terminal): the dataset, progress lines, the summary table and
// the outputs' line; --print_report adds the report on stdout; the report's message is the
// run's outcome, not the tracker's last status.
TEST_F(RbaReconstructTest, ProgressSummaryAndPrintedReport) {
  RBA_REQUIRE_DATA_FILE(test::DataPath("vamr/desk_checkerboard_736/rgb.txt"));
  // In a subshell, so that its stderr goes to a file of its own, not with stdout.
  const test::ProgramResult result =
      test::RunProgram(std::string("( ") + RBA_RECONSTRUCT_PATH,
                       "--dataset=tum --path=" + test::DataPath("vamr/desk_checkerboard_736") +
                           " --last_frame=99 --print_report --out=" + TempPath("out") + " 2> " +
                           TempPath("stderr.txt") + " )");
  ASSERT_EQ(result.exit_status, 0) << result.output;
  const std::string progress = ReadFile(TempPath("stderr.txt"));
  EXPECT_EQ(progress.find('\r'), std::string::npos) << progress;  // Not a terminal.
  EXPECT_NE(progress.find("\nframe 100/100, "), std::string::npos) << progress;
  EXPECT_NE(progress.find(" keyframes\nrba_reconstruct: summary\n  frames tracked  "),
            std::string::npos)
      << progress;
  for (const char* row :
       {"\n  keyframes  ", "\n  landmarks  ", "\n  ATE  ", "\n  time  ", "\n  outcome  "}) {
    EXPECT_NE(progress.find(row), std::string::npos) << row << " in\n" << progress;
  }
  const size_t outcome = progress.find("\n  outcome  ");
  EXPECT_EQ(progress.find_first_not_of(' ', outcome + 10), progress.find("tracked ", outcome));
  const std::string report = ReadFile(TempPath("out/report.json"));
  // stdout: the report as written (less "complete", added as it is committed), then the line.
  const std::string printed = report.substr(0, report.rfind(",\n  \"complete\"")) + "\n}\n";
  EXPECT_EQ(result.output.rfind(printed, 0), 0u) << result.output;
  EXPECT_NE(result.output.find("\nrba_reconstruct: wrote to " + TempPath("out") + ": "),
            std::string::npos);
  const std::string message = ReportValue(report, "message");
  EXPECT_EQ(message.rfind("\"tracked ", 0), 0u) << message;
  EXPECT_EQ(message.find("lost:"), std::string::npos) << message;
}

// Bad mapping flags are refused with a message naming the value and exit status 1, before the
// dataset is opened or anything is written.
TEST_F(RbaReconstructTest, BadMappingFlagsFailBeforeAnythingIsWritten) {
  const std::string arguments =
      "--path=" + TempPath("no_such_dataset") + " --progress=false --out=" + TempPath("out");
  Result result = RunReconstruct(arguments + " --mapping=bogus");
  EXPECT_EQ(result.exit_status, 1);
  EXPECT_EQ(result.output,
            "rba_reconstruct: --mapping must be ptam, full, scism or submap, got 'bogus'\n");
  result = RunReconstruct(arguments + " --mapping=scism --local_max_keyframes=3");
  EXPECT_EQ(result.exit_status, 1);
  EXPECT_EQ(result.output,
            "rba_reconstruct: --local_max_keyframes must be >= --local_min_keyframes (14), got "
            "3\n");
  EXPECT_FALSE(std::filesystem::exists(TempPath("out")));
}

// Each flag that issue 12 found accepted without a check is refused before the dataset is
// opened, with exit status 1, a message naming the value, and no output folder.
TEST_F(RbaReconstructTest, OutOfRangeFlagValuesAreRefused) {
  const std::string arguments =
      "--path=" + TempPath("no_such_dataset") + " --progress=false --out=" + TempPath("out");
  const std::pair<const char*, const char*> cases[] = {
      {"--fine_radius=-5 --coarse_radius=-5",
       "coarse_radius_px and fine_radius_px must be >= 0 (0: adaptive) and finite"},
      {"--keyframe_search_budget=-5",
       "keyframe_search_budget must be >= 0 (0: only the landmarks tracked), got -5"},
      {"--keyframe_translation=inf", "keyframe_translation_ratio must be finite and > 0"},
      {"--max_dt=-1", "--max_dt must be finite and >= 0, got -1.000000"},
      {"--loss_scale=inf", "loss_scale must be finite and > 0, got inf"},
      {"--lost_fraction=nan", "need 0 <= lost_fraction < good_fraction <= 1"},
      {"--outlier_sigma=-1",
       "--outlier_sigma: outlier_sigma must be finite and >= 0 (0: off), got -1.000000"},
      {"--triangulation_threads=0", "triangulation_threads must be >= 1, got 0"},
      {"--final_ba_threads=0", "final_ba_threads must be >= 1, got 0"},
  };
  for (const auto& [flags, message] : cases) {
    const Result result = RunReconstruct(arguments + " " + flags);
    EXPECT_EQ(result.exit_status, 1) << flags;
    EXPECT_EQ(result.output, std::string("rba_reconstruct: ") + message + "\n") << flags;
  }
  EXPECT_FALSE(std::filesystem::exists(TempPath("out")));
}

}  // namespace
}  // namespace rba
