#include "fuzz/parsers.h"

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "frontend/dataset.h"
#include "rba/bal_io.h"
#include "rba/map_file.h"

namespace rba {
namespace fuzz {
namespace {

namespace fs = std::filesystem;

void WriteFile(const std::string& path, const void* data, size_t size) {
  fs::create_directories(fs::path(path).parent_path());
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(static_cast<const char*>(data), static_cast<std::streamsize>(size));
}

void WriteText(const std::string& path, const std::string& text) {
  WriteFile(path, text.data(), text.size());
}

void WriteImage(const std::string& path) {
  fs::create_directories(fs::path(path).parent_path());
  cv::Mat image(48, 64, CV_8UC1);
  cv::randu(image, 0, 255);
  cv::imwrite(path, image);
}

// Every dataset reader is reached through OpenDataset, as rba_reconstruct reaches it.
bool OpenLayout(const char* type, const std::string& folder) {
  DatasetOptions options;
  options.type = type;
  options.path = folder;
  std::unique_ptr<Dataset> dataset;
  std::string error;
  return OpenDataset(options, &dataset, &error);
}

// The layout's folder: the part of `path` up to and including "/<layout>".
std::string Folder(const std::string& path, const std::string& layout) {
  return path.substr(0, path.find("/" + layout + "/") + 1 + layout.size());
}

bool ReadBalFile(const std::string& path) {
  BalScene scene;
  std::string error;
  return ReadBal(path, &scene, &error);
}
// A map file whose body is the input: the header and the checksum are made to fit (the
// format in rba/map_file.h), so that the fuzzer reaches the sections, not only the checksum.
bool ReadMapFileBody(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  const std::string body((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::string bytes = "RBAMAP\r\n";
  auto append = [&bytes](uint64_t v, int n) {
    for (int i = 0; i < n; ++i) bytes.push_back(static_cast<char>(v >> (8 * i)));
  };
  append(kMapFileVersion, 4);
  append(body.size(), 8);
  bytes += body;
  uint64_t hash = 14695981039346656037ull;  // FNV-1a 64 of everything before it.
  for (char c : bytes) {
    hash ^= static_cast<uint8_t>(c);
    hash *= 1099511628211ull;
  }
  append(hash, 8);
  MapFileContents contents;
  std::string error;
  return DecodeMapFile(bytes, path, &contents, &error);
}

bool ReadMapFileRaw(const std::string& path) {
  MapFileContents contents;
  std::string error;
  return ReadMapFile(path, &contents, &error);
}

bool OpenTum(const std::string& path) { return OpenLayout("tum", Folder(path, "tum")); }
bool OpenEuroc(const std::string& path) { return OpenLayout("euroc", Folder(path, "euroc")); }
bool OpenKitti(const std::string& path) {
  return OpenLayout("kitti", Folder(path, "kitti") + "#00");
}

const Parser kParsers[] = {
    {"bal", ReadBalFile, "bal/problem.txt"},
    {"calibration_yaml", OpenTum, "tum/calibration.yaml"},
    {"tum_list", OpenTum, "tum/rgb.txt"},
    {"tum_trajectory", OpenTum, "tum/groundtruth.txt"},
    {"euroc_csv", OpenEuroc, "euroc/mav0/cam0/data.csv"},
    {"euroc_sensor_yaml", OpenEuroc, "euroc/mav0/cam0/sensor.yaml"},
    {"euroc_groundtruth", OpenEuroc, "euroc/mav0/state_groundtruth_estimate0/data.csv"},
    {"kitti_calib", OpenKitti, "kitti/sequences/00/calib.txt"},
    {"kitti_times", OpenKitti, "kitti/sequences/00/times.txt"},
    {"kitti_poses", OpenKitti, "kitti/poses/00.txt"},
    {"map_file", ReadMapFileRaw, "map/map.rbamap"},
    {"map_file_body", ReadMapFileBody, "map/body.bin"},
};

}  // namespace

const Parser* FindParser(const std::string& name) {
  for (const Parser& parser : kParsers) {
    if (name == parser.name) return &parser;
  }
  return nullptr;
}

std::string Prepare() {
  char pattern[] = "/tmp/rba_fuzz.XXXXXX";
  const char* made = mkdtemp(pattern);
  if (made == nullptr) {
    std::perror("rba fuzz: mkdtemp");
    std::abort();
  }
  const std::string root = made;
  // TUM: a list of two frames, a calibration, a ground truth.
  WriteImage(root + "/tum/rgb/0.png");
  WriteImage(root + "/tum/rgb/1.png");
  WriteText(root + "/tum/rgb.txt", "# timestamp filename\n0.0 rgb/0.png\n0.1 rgb/1.png\n");
  WriteText(root + "/tum/calibration.yaml",
            "width: 64\nheight: 48\nfx: 50\nfy: 50\ncx: 31.5\ncy: 23.5\nk1: -0.1\nk2: 0.01\n");
  WriteText(root + "/tum/groundtruth.txt", "0.0 0 0 0 0 0 0 1\n0.1 0.1 0 0 0 0 0 1\n");
  // EuRoC: one frame, a sensor.yaml, a ground truth.
  WriteImage(root + "/euroc/mav0/cam0/data/1000000000.png");
  WriteText(root + "/euroc/mav0/cam0/data.csv",
            "#timestamp [ns],filename\n1000000000,1000000000.png\n");
  WriteText(root + "/euroc/mav0/cam0/sensor.yaml",
            "%YAML:1.0\nsensor_type: camera\nT_BS:\n  cols: 4\n  rows: 4\n"
            "  data: [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0,\n"
            "         0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]\n"
            "resolution: [64, 48]\ncamera_model: pinhole\nintrinsics: [50, 50, 31.5, 23.5]\n"
            "distortion_model: radial-tangential\n"
            "distortion_coefficients: [-0.1, 0.01, 0.0, 0.0]\n");
  WriteText(root + "/euroc/mav0/state_groundtruth_estimate0/data.csv",
            "#time(ns),px,py,pz,qw,qx,qy,qz\n1000000000,0,0,0,1,0,0,0\n");
  // KITTI: one frame, its time, a calibration, a pose.
  WriteImage(root + "/kitti/sequences/00/image_0/000000.png");
  WriteText(root + "/kitti/sequences/00/times.txt", "0.0\n");
  WriteText(root + "/kitti/sequences/00/calib.txt", "P0: 50 0 31.5 0 0 50 23.5 0 0 0 1 0\n");
  WriteText(root + "/kitti/poses/00.txt", "1 0 0 0 0 1 0 0 0 0 1 0\n");
  return root;
}

bool Run(const Parser& parser, const std::string& root, const uint8_t* data, size_t size) {
  const std::string path = root + "/" + parser.file;
  WriteFile(path, data, size);
  return parser.read(path);
}

}  // namespace fuzz
}  // namespace rba
