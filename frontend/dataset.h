// Image sequences from disk, each read in its dataset's official layout: TUM RGB-D, EuRoC ASL,
// KITTI odometry, a folder of images, or a video file. A Dataset gives the frames (timestamp,
// name, 8-bit gray image), the pinhole radial-tangential camera, the image size and, where the
// dataset has one, the ground truth as camera poses T_world_camera.
//
// Layouts (`DatasetOptions::path` points at):
//  - "tum": the sequence folder with rgb.txt ("timestamp path" lines, '#' comments) and an
//    optional groundtruth.txt (TUM trajectory, camera to world). Calibration, first found:
//    DatasetOptions::calibration_file; calibration.yaml in the folder; the Freiburg 1/2/3
//    defaults (640x480) when the folder's name (else its absolute path) contains "freiburg1",
//    "freiburg2" or "freiburg3"; otherwise OpenDataset fails and says that a calibration is
//    needed.
//  - "euroc": the sequence folder holding mav0/ (or mav0/ itself): mav0/cam0/data.csv
//    ("timestamp_ns,filename"), mav0/cam0/data/<filename>, mav0/cam0/sensor.yaml (intrinsics,
//    distortion_coefficients, resolution, T_BS), and the optional ground truth
//    mav0/state_groundtruth_estimate0/data.csv, converted to camera poses
//    T_world_camera = T_world_body * T_BS. Timestamps in seconds (ns / 1e9).
//  - "kitti": either a sequence folder (the folder holding image_0/, e.g. .../sequences/06,
//    whose name is the sequence number), or the dataset root holding sequences/ and poses/,
//    with the sequence given by a "#NN" suffix ("/data/kitti#06"; a "#" with no "/" after it),
//    which may be left out when sequences/ holds exactly one sequence. Images
//    sequences/NN/image_0/%06d.png, one per line of times.txt; calibration P0 of calib.txt (fx =
//    P[0], cx = P[2], fy = P[5], cy = P[6], no distortion); ground truth poses/NN.txt beside
//    sequences/ when it exists.
//  - "folder": a folder of images (png, jpg, jpeg, pgm, bmp, any case) in name order; frame k
//    has timestamp k / fps. Calibration: calibration_file, else calibration.yaml in the folder.
//  - "video": a video file read with cv::VideoCapture; frame k has timestamp k / fps, with the
//    fps of the file when it reports one, else DatasetOptions::fps. Calibration_file required.
//    Reading is sequential: LoadImage(i) is fast for increasing i; a smaller i reopens the file
//    and decodes from its start.
//
// Calibration YAML (calibration_file, calibration.yaml), one of three formats told apart by
// their keys ('#' comments, with or without a "%YAML:1.0" header):
//  - rba's: width, height, fx, fy, cx, cy (required), k1, k2, p1, p2, k3 (optional, default 0).
//  - OpenCV's cv::FileStorage calibration, as OpenCV's calibration sample writes it:
//    image_width, image_height, camera_matrix and distortion_coefficients as !!opencv-matrix.
//  - ROS's camera_info YAML: the same keys as plain maps, with distortion_model plumb_bob (or
//    rational_polynomial with its k4-k6 zero).
// All are OpenCV's pinhole radial-tangential model (rba::Camera::PinholeRadTan); a skewed
// camera matrix, another distortion model or non-zero terms beyond k3 are refused by line.
//
// The frames are those of the dataset with indices first_frame, first_frame + step, ... up to
// last_frame (inclusive; -1 or past the end: to the last frame); timestamp(i) and name(i) are
// those of the selected frame i. ground_truth() is the whole ground truth of the sequence,
// whatever the selection (associate it by timestamp).
//
// Errors: OpenDataset fails with a message naming the file and its line, or the file and the key,
// for a missing or malformed list, calibration or ground truth file; it also reads the first
// selected image and fails if its size differs from the calibration's. LoadImage fails with the
// image's path when the image is missing, cannot be decoded, or has another size; the caller
// decides whether to skip the frame or stop.
#ifndef FRONTEND_DATASET_H_
#define FRONTEND_DATASET_H_

#include <cstddef>
#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "rba/camera.h"
#include "rba/se3.h"
#include "rba/stamped_pose.h"

namespace rba {

struct DatasetOptions {
  std::string type;              // "tum", "euroc", "kitti", "folder" or "video".
  std::string path;              // See the layouts above.
  std::string calibration_file;  // Optional YAML that overrides the dataset's calibration.
  int first_frame = 0;
  int last_frame = -1;  // Inclusive; -1: to the end.
  int step = 1;
  double fps = 30.0;  // Folder and video (when the file has no rate): timestamp = index / fps.
  // Optional ground truth that replaces the dataset's own (any type): a TUM trajectory, or KITTI
  // poses (12 numbers a line, one line per frame). Its times are seconds of the dataset's clock
  // or frame numbers (0 is the dataset's first frame, before first_frame/step), as
  // ground_truth_time says: "seconds", "frames", or "auto": frame numbers when every time in
  // the file is a whole number and the dataset's own clock is not (a video or folder stamped
  // k / fps against a ground truth counted in frames). Frame-numbered poses are restamped with
  // their frame's timestamp, so ground_truth() is always in the dataset's clock.
  std::string ground_truth_file;
  std::string ground_truth_time = "auto";

  bool Check(std::string* error) const;
};

class Dataset {
 public:
  virtual ~Dataset() = default;

  size_t size() const { return frames_.size(); }
  double timestamp(size_t i) const { return frames_.at(i).timestamp; }
  // The image's name within the dataset (e.g. "rgb/1305031102.175304.png", "000012.png",
  // "frame_000012" for a video).
  const std::string& name(size_t i) const { return frames_.at(i).name; }
  // Frame i as an 8-bit, single-channel image of width() x height() (colour is converted).
  virtual bool LoadImage(size_t i, cv::Mat* gray8, std::string* error) = 0;
  // Frame i as 8-bit BGR (a grey image's three channels equal), for colouring the map.
  virtual bool LoadColourImage(size_t i, cv::Mat* bgr8, std::string* error) = 0;

  const Camera& camera() const { return camera_; }
  int width() const { return width_; }
  int height() const { return height_; }
  // Camera poses T_world_camera, possibly empty.
  const Trajectory& ground_truth() const { return ground_truth_; }
  // One line: type, path, frames, image size, intrinsics, ground truth count.
  std::string description() const;

  // A frame as the readers in dataset.cc list it.
  struct Frame {
    double timestamp = 0.0;
    std::string name;
    std::string path;   // Image file (image datasets).
    int64_t index = 0;  // Frame number in the whole sequence (video).
  };

 protected:
  // Filled by OpenDataset (the readers in dataset.cc derive from this class).

  std::string type_;
  std::string path_;
  std::vector<Frame> frames_;
  size_t total_frames_ = 0;        // Before the frame range selection.
  std::string calibration_from_;   // Where the calibration came from (a file or "defaults").
  std::string ground_truth_from_;  // DatasetOptions::ground_truth_file and its clock, if given.
  Camera camera_;
  int width_ = 0;
  int height_ = 0;
  Trajectory ground_truth_;
};

// Opens a dataset; on failure returns false, sets *error and leaves *dataset unchanged.
bool OpenDataset(const DatasetOptions& options, std::unique_ptr<Dataset>* dataset,
                 std::string* error);

// A calibration YAML (the format above) as a camera and an image size.
bool ReadCalibrationYaml(const std::string& path, Camera* camera, int* width, int* height,
                         std::string* error);

// What the readers take from a EuRoC sensor.yaml of a camera.
struct EurocCameraSensor {
  Camera camera;  // intrinsics [fu, fv, cu, cv] and distortion_coefficients [k1, k2, p1, p2].
  int width = 0;  // resolution [width, height].
  int height = 0;
  Rigid3d T_BS;  // T_body_camera: camera (sensor) coordinates into the body frame.
};

// Reads a EuRoC camera sensor.yaml (camera_model pinhole, distortion_model radial-tangential);
// T_BS is projected onto a rotation and rejected if far from one. With `need_camera` false
// only T_BS is required (for a sensor.yaml used to convert ground truth).
bool ReadEurocSensorYaml(const std::string& path, bool need_camera, EurocCameraSensor* sensor,
                         std::string* error);

}  // namespace rba

#endif  // FRONTEND_DATASET_H_
