#include "frontend/dataset.h"

#include <glog/logging.h>

#include <Eigen/LU>
#include <Eigen/SVD>
#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <sstream>
#include <utility>
#include <vector>

#include "rba/text_io.h"
#include "rba/trajectory_io.h"

namespace rba {
namespace {

namespace fs = std::filesystem;

void SetError(std::string* error, const std::string& message) {
  if (error != nullptr) *error = message;
}

std::string At(const std::string& path, int line) { return path + ":" + std::to_string(line); }

std::string Trim(const std::string& s) {
  const size_t b = s.find_first_not_of(" \t\r\v\f");
  if (b == std::string::npos) return "";
  const size_t e = s.find_last_not_of(" \t\r\v\f");
  return s.substr(b, e - b + 1);
}

// The line without a comment: '#' at its start or after a blank.
std::string StripComment(const std::string& line) {
  for (size_t i = 0; i < line.size(); ++i) {
    if (line[i] == '#' && (i == 0 || line[i - 1] == ' ' || line[i - 1] == '\t')) {
      return line.substr(0, i);
    }
  }
  return line;
}

std::vector<std::string> SplitBlanks(const std::string& line) {
  std::vector<std::string> fields;
  std::istringstream in(line);
  std::string field;
  while (in >> field) fields.push_back(field);
  return fields;
}

// The fields of a csv line, trimmed; empty for a blank or '#' line.
std::vector<std::string> SplitCsv(const std::string& line) {
  std::vector<std::string> fields;
  const std::string trimmed = Trim(line);
  if (trimmed.empty() || trimmed[0] == '#') return fields;
  size_t start = 0;
  while (true) {
    const size_t comma = trimmed.find(',', start);
    fields.push_back(Trim(trimmed.substr(start, comma - start)));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return fields;
}

// ---------------------------------------------------------------------------------------------
// The YAML subset of calibration files and EuRoC sensor.yaml: "key: value" maps nested by
// indentation, scalar values, flow sequences "[a, b, ...]" that may span lines, block
// sequences of scalars ("- a" lines), '#' comments, "%YAML" and "---" lines. Keys are addressed
// by their dotted path ("T_BS.data"). cv::FileStorage is not used: EuRoC's files are not all
// valid for it, and it reports no line numbers.
class YamlSubset {
 public:
  struct Entry {
    std::string scalar;
    std::vector<std::string> items;
    bool is_sequence = false;
    int line = 0;
  };

  bool Parse(const std::string& path, std::string* error) {
    path_ = path;
    std::vector<std::string> lines;
    if (!ReadTextLines(path, &lines, error)) return false;
    std::vector<std::pair<int, std::string>> stack;  // Indentation and key of open maps.
    Entry* open_block = nullptr;                     // A key whose "- item" lines follow.
    for (size_t i = 0; i < lines.size(); ++i) {
      const int line_number = static_cast<int>(i + 1);
      const std::string line = StripComment(lines[i]);
      const std::string content = Trim(line);
      if (content.empty() || content[0] == '%' || content == "---" || content == "...") continue;
      const int indent = static_cast<int>(line.find_first_not_of(" \t"));
      if (content[0] == '-') {
        if (open_block == nullptr) continue;  // A sequence no key needs.
        open_block->is_sequence = true;
        open_block->items.push_back(Unquote(Trim(content.substr(1))));
        continue;
      }
      open_block = nullptr;
      const size_t colon = FindKeyColon(content);
      if (colon == std::string::npos) {
        SetError(error,
                 At(path, line_number) + ": expected 'key: value', found " + QuoteToken(content));
        return false;
      }
      while (!stack.empty() && stack.back().first >= indent) stack.pop_back();
      std::string key = Unquote(Trim(content.substr(0, colon)));
      std::string full_key;
      for (const auto& [unused, parent] : stack) full_key += parent + ".";
      full_key += key;
      std::string value = Trim(content.substr(colon + 1));
      if (value.rfind("!!", 0) == 0) {  // A type tag (e.g. !!opencv-matrix): ignored.
        const size_t space = value.find(' ');
        value = space == std::string::npos ? "" : Trim(value.substr(space));
      }
      Entry entry;
      entry.line = line_number;
      if (!value.empty() && value[0] == '[') {
        // A flow sequence, closed on this line or a later one.
        std::string text = value;
        while (text.find(']') == std::string::npos && i + 1 < lines.size()) {
          text += " " + Trim(StripComment(lines[++i]));
        }
        const size_t close = text.find(']');
        if (close == std::string::npos) {
          SetError(error,
                   At(path, line_number) + ": key '" + full_key + "': '[' is not closed by ']'");
          return false;
        }
        entry.is_sequence = true;
        std::string inner = text.substr(1, close - 1);
        std::replace(inner.begin(), inner.end(), ',', ' ');
        for (const std::string& item : SplitBlanks(inner)) entry.items.push_back(Unquote(item));
      } else {
        entry.scalar = Unquote(value);
      }
      auto [it, inserted] = entries_.emplace(full_key, entry);
      if (!inserted) {
        SetError(error, At(path, line_number) + ": key '" + full_key +
                            "' repeats the one of line " + std::to_string(it->second.line));
        return false;
      }
      if (value.empty()) {
        stack.emplace_back(indent, key);
        open_block = &it->second;
      }
    }
    return true;
  }

  const std::string& path() const { return path_; }
  bool Has(const std::string& key) const { return entries_.count(key) > 0; }

  // A number; a missing key is an error when `required`, else leaves *value.
  bool GetDouble(const std::string& key, bool required, double* value, std::string* error) const {
    const Entry* entry = Find(key, required, error);
    if (entry == nullptr) return !required;
    if (entry->is_sequence || !ParseDouble(entry->scalar, value)) {
      SetError(error, At(path_, entry->line) + ": key '" + key +
                          "': " + QuoteToken(entry->is_sequence ? "[...]" : entry->scalar) +
                          " is not a finite number");
      return false;
    }
    return true;
  }

  bool GetInt(const std::string& key, bool required, int* value, std::string* error) const {
    const Entry* entry = Find(key, required, error);
    if (entry == nullptr) return !required;
    int64_t v = 0;
    if (entry->is_sequence || !ParseInt64(entry->scalar, &v) || v < 0 || v > (1 << 20)) {
      SetError(error, At(path_, entry->line) + ": key '" + key +
                          "': " + QuoteToken(entry->is_sequence ? "[...]" : entry->scalar) +
                          " is not an integer in [0, 2^20]");
      return false;
    }
    *value = static_cast<int>(v);
    return true;
  }

  bool GetString(const std::string& key, bool required, std::string* value,
                 std::string* error) const {
    const Entry* entry = Find(key, required, error);
    if (entry == nullptr) return !required;
    if (entry->is_sequence) {
      SetError(error, At(path_, entry->line) + ": key '" + key + "' is a sequence, not a value");
      return false;
    }
    *value = entry->scalar;
    return true;
  }

  // A sequence of exactly `count` numbers (always required).
  bool GetDoubles(const std::string& key, size_t count, std::vector<double>* values,
                  std::string* error) const {
    const Entry* entry = Find(key, /*required=*/true, error);
    if (entry == nullptr) return false;
    if (!entry->is_sequence || entry->items.size() != count) {
      SetError(error, At(path_, entry->line) + ": key '" + key + "': expected a sequence of " +
                          std::to_string(count) + " numbers, found " +
                          (entry->is_sequence ? std::to_string(entry->items.size()) + " items"
                                              : "a single value"));
      return false;
    }
    values->resize(count);
    for (size_t k = 0; k < count; ++k) {
      if (!ParseDouble(entry->items[k], &(*values)[k])) {
        SetError(error, At(path_, entry->line) + ": key '" + key + "': item " +
                            std::to_string(k + 1) + " " + QuoteToken(entry->items[k]) +
                            " is not a finite number");
        return false;
      }
    }
    return true;
  }

  // A sequence of numbers of any length.
  bool GetDoubleList(const std::string& key, std::vector<double>* values,
                     std::string* error) const {
    const Entry* entry = Find(key, /*required=*/true, error);
    if (entry == nullptr) return false;
    if (!entry->is_sequence) {
      SetError(error, At(path_, entry->line) + ": key '" + key +
                          "': expected a sequence of numbers, found a single value");
      return false;
    }
    return GetDoubles(key, entry->items.size(), values, error);
  }

  int LineOf(const std::string& key) const {
    auto it = entries_.find(key);
    return it == entries_.end() ? 0 : it->second.line;
  }

 private:
  const Entry* Find(const std::string& key, bool required, std::string* error) const {
    auto it = entries_.find(key);
    if (it != entries_.end()) return &it->second;
    if (required) SetError(error, path_ + ": missing key '" + key + "'");
    return nullptr;
  }

  // The colon that ends a key: the first ':' followed by a blank or the end of the line.
  static size_t FindKeyColon(const std::string& content) {
    for (size_t i = 0; i < content.size(); ++i) {
      if (content[i] == ':' &&
          (i + 1 == content.size() || content[i + 1] == ' ' || content[i + 1] == '\t')) {
        return i;
      }
    }
    return std::string::npos;
  }

  static std::string Unquote(const std::string& s) {
    if (s.size() >= 2 && (s[0] == '"' || s[0] == '\'') && s.back() == s[0]) {
      return s.substr(1, s.size() - 2);
    }
    return s;
  }

  std::string path_;
  std::map<std::string, Entry> entries_;
};

std::string FormatNumber(double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.17g", value);
  return buffer;
}

bool CheckIntrinsics(const std::string& where_fx, const std::string& where_fy, double fx, double fy,
                     std::string* error) {
  if (!(fx > 0.0)) {
    SetError(error, where_fx + ": the focal length fx must be positive, got " + FormatNumber(fx));
    return false;
  }
  if (!(fy > 0.0)) {
    SetError(error, where_fy + ": the focal length fy must be positive, got " + FormatNumber(fy));
    return false;
  }
  return true;
}

bool IsDirectory(const std::string& path) {
  std::error_code ec;
  return fs::is_directory(path, ec);
}

bool IsFile(const std::string& path) {
  std::error_code ec;
  return fs::is_regular_file(path, ec);
}

std::string Lowercase(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// The whole file; false with errno set if it cannot be read.
bool ReadBytes(const std::string& path, std::vector<uchar>* bytes) {
  std::FILE* file = std::fopen(path.c_str(), "rb");
  if (file == nullptr) return false;
  bytes->clear();
  uchar buffer[1 << 16];
  size_t n = 0;
  while ((n = std::fread(buffer, 1, sizeof(buffer), file)) > 0) {
    bytes->insert(bytes->end(), buffer, buffer + n);
  }
  const bool failed = std::ferror(file) != 0;
  const int read_errno = errno;
  std::fclose(file);
  errno = read_errno;
  return !failed;
}

// A JPEG (it starts with the SOI marker FF D8) whose last start-of-scan marker (FF DA) is not
// followed by the end-of-image marker (FF D9). Entropy-coded data stuffs every FF byte, so
// neither marker can occur inside a scan; an EXIF thumbnail's own markers come before the
// main image's scans, so its end marker does not hide a truncated main image.
bool IsTruncatedJpeg(const std::vector<uchar>& bytes) {
  if (bytes.size() < 4 || bytes[0] != 0xFF || bytes[1] != 0xD8) return false;
  size_t last_scan = std::string::npos;
  for (size_t k = bytes.size() - 1; k-- > 0;) {
    if (bytes[k] == 0xFF && bytes[k + 1] == 0xDA) {
      last_scan = k;
      break;
    }
  }
  if (last_scan == std::string::npos) return true;  // No scan at all: nothing but headers.
  for (size_t k = last_scan + 2; k + 1 < bytes.size(); ++k) {
    if (bytes[k] == 0xFF && bytes[k + 1] == 0xD9) return false;
  }
  return true;
}

// Converts a decoded image to 8-bit gray.
cv::Mat ToGray8(const cv::Mat& image) {
  cv::Mat gray = image;
  if (gray.channels() == 3) {
    cv::cvtColor(gray, gray, cv::COLOR_BGR2GRAY);
  } else if (gray.channels() == 4) {
    cv::cvtColor(gray, gray, cv::COLOR_BGRA2GRAY);
  }
  if (gray.depth() == CV_16U) {
    gray.convertTo(gray, CV_8U, 1.0 / 257.0);
  } else if (gray.depth() != CV_8U) {
    gray.convertTo(gray, CV_8U);
  }
  return gray;
}

// Converts a decoded image to 8-bit BGR.
cv::Mat ToBgr8(const cv::Mat& image) {
  cv::Mat bgr = image;
  if (bgr.depth() == CV_16U) {
    bgr.convertTo(bgr, CV_8U, 1.0 / 257.0);
  } else if (bgr.depth() != CV_8U) {
    bgr.convertTo(bgr, CV_8U);
  }
  if (bgr.channels() == 1) {
    cv::cvtColor(bgr, bgr, cv::COLOR_GRAY2BGR);
  } else if (bgr.channels() == 4) {
    cv::cvtColor(bgr, bgr, cv::COLOR_BGRA2BGR);
  }
  return bgr;
}

// ---------------------------------------------------------------------------------------------
// The datasets.

// Frames that are image files.
class ImageFilesDataset : public Dataset {
 public:
  bool LoadImage(size_t i, cv::Mat* gray8, std::string* error) override {
    return Load(i, /*colour=*/false, gray8, error);
  }
  bool LoadColourImage(size_t i, cv::Mat* bgr8, std::string* error) override {
    return Load(i, /*colour=*/true, bgr8, error);
  }

 protected:
  virtual bool Load(size_t i, bool colour, cv::Mat* out, std::string* error) {
    CHECK_LT(i, frames_.size());
    const std::string& path = frames_[i].path;
    if (!IsFile(path)) {
      SetError(error, "image " + path + " (frame " + std::to_string(i) + ") does not exist");
      return false;
    }
    const std::string frame = "image " + path + " (frame " + std::to_string(i) + ")";
    std::vector<uchar> bytes;
    if (!ReadBytes(path, &bytes)) {
      SetError(error, frame + " cannot be read: " + std::strerror(errno));
      return false;
    }
    if (IsTruncatedJpeg(bytes)) {
      // libjpeg would decode it with a grey or smeared bottom and only a warning that names
      // no file; such a frame misleads the tracker.
      SetError(error, frame + " is a truncated JPEG (no end-of-image marker after its last scan)");
      return false;
    }
    cv::Mat image =
        cv::imdecode(bytes, colour ? cv::IMREAD_COLOR | cv::IMREAD_ANYDEPTH : cv::IMREAD_GRAYSCALE);
    if (image.empty()) {
      SetError(error, frame + " cannot be decoded");
      return false;
    }
    return Finish(image, path, colour, out, error);
  }

  // Checks the size of a decoded image (the size is taken from it when still unknown) and
  // converts it to 8-bit gray or BGR.
  bool Finish(const cv::Mat& image, const std::string& path, bool colour, cv::Mat* out,
              std::string* error) {
    if (width_ == 0) {
      width_ = image.cols;
      height_ = image.rows;
    }
    if (image.cols != width_ || image.rows != height_) {
      SetError(error, "image " + path + " is " + std::to_string(image.cols) + "x" +
                          std::to_string(image.rows) + ", not " + std::to_string(width_) + "x" +
                          std::to_string(height_) + " as the calibration (" + calibration_from_ +
                          ") says");
      return false;
    }
    *out = colour ? ToBgr8(image) : ToGray8(image);
    return true;
  }

  friend class DatasetBuilder;
};

class VideoDataset : public ImageFilesDataset {
 public:
  bool Load(size_t i, bool colour, cv::Mat* out, std::string* error) override {
    CHECK_LT(i, frames_.size());
    const int64_t target = frames_[i].index;
    if (!capture_.isOpened() || target < next_index_) {
      if (!Reopen(error)) return false;
    }
    while (next_index_ < target) {
      if (!capture_.grab()) return Ended(i, error);
      ++next_index_;
    }
    cv::Mat frame;
    if (!capture_.read(frame) || frame.empty()) return Ended(i, error);
    ++next_index_;
    return Finish(frame, path_ + " frame " + std::to_string(target), colour, out, error);
  }

  bool Reopen(std::string* error) {
    capture_.release();
    next_index_ = 0;
    if (!capture_.open(path_) || !capture_.isOpened()) {
      SetError(error, "video " + path_ + " cannot be opened");
      return false;
    }
    return true;
  }

  cv::VideoCapture& capture() { return capture_; }

 private:
  bool Ended(size_t i, std::string* error) {
    SetError(error, "video " + path_ + ": frame " + std::to_string(frames_[i].index) + " (frame " +
                        std::to_string(i) + " of the selection) cannot be read: " +
                        "the video ends after " + std::to_string(next_index_) + " frames");
    capture_.release();
    return false;
  }

  cv::VideoCapture capture_;
  int64_t next_index_ = 0;
};

// Reads a dataset's lists, calibration and ground truth into an ImageFilesDataset (a friend),
// selects the frame range and checks the first image.
class DatasetBuilder {
 public:
  DatasetBuilder(const DatasetOptions& options, ImageFilesDataset* dataset)
      : options_(options), d_(dataset) {
    d_->type_ = options.type;
    d_->path_ = options.path;
  }

  bool Build(std::string* error) {
    bool ok = false;
    if (options_.type == "tum") ok = OpenTum(error);
    if (options_.type == "euroc") ok = OpenEuroc(error);
    if (options_.type == "kitti") ok = OpenKitti(error);
    if (options_.type == "folder") ok = OpenFolder(error);
    if (options_.type == "video") ok = OpenVideo(error);
    return ok && ApplyGroundTruthFile(error) && SelectFrames(error) && CheckFirstImage(error);
  }

 private:
  // The override calibration, if any. *used is false when there is none.
  bool ApplyOverride(bool* used, std::string* error) {
    *used = !options_.calibration_file.empty();
    if (!*used) return true;
    return ApplyYaml(options_.calibration_file, error);
  }

  bool ApplyYaml(const std::string& path, std::string* error) {
    if (!ReadCalibrationYaml(path, &d_->camera_, &d_->width_, &d_->height_, error)) return false;
    d_->calibration_from_ = path;
    return true;
  }

  bool OpenTum(std::string* error) {
    const std::string folder = options_.path;
    const std::string list = folder + "/rgb.txt";
    std::vector<std::string> lines;
    if (!ReadTextLines(list, &lines, error)) return false;
    for (size_t i = 0; i < lines.size(); ++i) {
      const std::string content = Trim(lines[i]);
      if (content.empty() || content[0] == '#') continue;
      const std::vector<std::string> fields = SplitBlanks(content);
      const std::string where = At(list, static_cast<int>(i + 1));
      if (fields.size() != 2) {
        SetError(error, where + ": expected 'timestamp filename', found " +
                            std::to_string(fields.size()) + " field" +
                            (fields.size() == 1 ? "" : "s"));
        return false;
      }
      Dataset::Frame frame;
      if (!ParseDouble(fields[0], &frame.timestamp)) {
        SetError(error, where + ": timestamp " + QuoteToken(fields[0]) + " is not a number");
        return false;
      }
      frame.name = fields[1];
      frame.path = folder + "/" + fields[1];
      frame.index = static_cast<int64_t>(d_->frames_.size());
      d_->frames_.push_back(frame);
    }
    if (d_->frames_.empty()) {
      SetError(error, list + ": no frames");
      return false;
    }
    const std::string groundtruth = folder + "/groundtruth.txt";
    if (IsFile(groundtruth) && !ReadTumTrajectory(groundtruth, &d_->ground_truth_, error)) {
      return false;
    }
    // Calibration: the override, calibration.yaml, the Freiburg defaults.
    bool used = false;
    if (!ApplyOverride(&used, error)) return false;
    if (used) return true;
    if (IsFile(folder + "/calibration.yaml")) return ApplyYaml(folder + "/calibration.yaml", error);
    // The tag is looked for in the folder's own name first, then in its whole path.
    std::error_code ec;
    fs::path absolute = fs::weakly_canonical(fs::absolute(folder, ec), ec);
    if (absolute.empty()) absolute = fs::path(folder);
    if (absolute.filename().empty()) absolute = absolute.parent_path();
    const std::vector<std::string> names = {absolute.filename().string(), absolute.string()};
    struct Freiburg {
      const char* tag;
      double k[8];
    };
    static const Freiburg kFreiburg[] = {
        {"freiburg1", {517.3, 516.5, 318.6, 255.3, 0.2624, -0.9531, -0.0054, 0.0026}},
        {"freiburg2", {520.9, 521.0, 325.1, 249.7, 0.2312, -0.7849, -0.0033, -0.0001}},
        {"freiburg3", {535.4, 539.2, 320.1, 247.6, 0, 0, 0, 0}},
    };
    for (const std::string& name : names) {
      for (const Freiburg& f : kFreiburg) {
        if (name.find(f.tag) == std::string::npos) continue;
        d_->camera_ =
            Camera::PinholeRadTan(f.k[0], f.k[1], f.k[2], f.k[3], f.k[4], f.k[5], f.k[6], f.k[7]);
        d_->width_ = 640;
        d_->height_ = 480;
        d_->calibration_from_ = std::string("TUM ") + f.tag + " defaults";
        return true;
      }
    }
    SetError(error, folder +
                        ": a calibration is needed: no calibration.yaml in the folder, the "
                        "path names no freiburg1/2/3 sequence, and no calibration file "
                        "was given");
    return false;
  }

  bool OpenEuroc(std::string* error) {
    std::string mav0 = options_.path + "/mav0";
    if (!IsDirectory(mav0)) {
      if (!IsDirectory(options_.path + "/cam0")) {
        SetError(error, options_.path + ": not a EuRoC sequence (neither mav0/ nor cam0/ in it)");
        return false;
      }
      mav0 = options_.path;
    }
    const std::string list = mav0 + "/cam0/data.csv";
    std::vector<std::string> lines;
    if (!ReadTextLines(list, &lines, error)) return false;
    for (size_t i = 0; i < lines.size(); ++i) {
      const std::vector<std::string> fields = SplitCsv(lines[i]);
      if (fields.empty()) continue;
      const std::string where = At(list, static_cast<int>(i + 1));
      if (fields.size() != 2 || fields[1].empty()) {
        SetError(error, where + ": expected 'timestamp_ns,filename', found " +
                            std::to_string(fields.size()) + " field" +
                            (fields.size() == 1 ? "" : "s"));
        return false;
      }
      int64_t ns = 0;
      if (!ParseInt64(fields[0], &ns)) {
        SetError(error, where + ": timestamp " + QuoteToken(fields[0]) +
                            " is not an integer number of nanoseconds");
        return false;
      }
      Dataset::Frame frame;
      frame.timestamp = static_cast<double>(ns) / 1e9;
      frame.name = fields[1];
      frame.path = mav0 + "/cam0/data/" + fields[1];
      frame.index = static_cast<int64_t>(d_->frames_.size());
      d_->frames_.push_back(frame);
    }
    if (d_->frames_.empty()) {
      SetError(error, list + ": no frames");
      return false;
    }
    const std::string sensor_path = mav0 + "/cam0/sensor.yaml";
    bool used = false;
    if (!ApplyOverride(&used, error)) return false;
    // sensor.yaml gives T_BS for the ground truth, and the camera unless overridden.
    EurocCameraSensor sensor;
    if (!ReadEurocSensorYaml(sensor_path, /*need_camera=*/!used, &sensor, error)) return false;
    if (!used) {
      d_->camera_ = sensor.camera;
      d_->width_ = sensor.width;
      d_->height_ = sensor.height;
      d_->calibration_from_ = sensor_path;
    }
    const std::string groundtruth = mav0 + "/state_groundtruth_estimate0/data.csv";
    if (IsFile(groundtruth)) {
      Trajectory body;
      if (!ReadEurocGroundTruth(groundtruth, &body, error)) return false;
      d_->ground_truth_ = BodyToCameraTrajectory(body, sensor.T_BS);
    }
    return true;
  }

  bool OpenKitti(std::string* error) {
    // The sequence folder and number: "root#NN", a sequence folder, or a root with one sequence.
    std::string root;
    std::string sequence;
    std::string sequence_folder;
    const size_t hash = options_.path.rfind('#');
    if (hash != std::string::npos && options_.path.find('/', hash) == std::string::npos) {
      root = options_.path.substr(0, hash);
      sequence = options_.path.substr(hash + 1);
      sequence_folder = root + "/sequences/" + sequence;
      if (sequence.empty() || !IsDirectory(sequence_folder)) {
        SetError(error, options_.path + ": no sequence folder " + sequence_folder);
        return false;
      }
    } else if (IsDirectory(options_.path + "/image_0")) {
      sequence_folder = options_.path;
      fs::path p = fs::path(options_.path).lexically_normal();
      if (p.filename().empty()) p = p.parent_path();  // A trailing '/'.
      sequence = p.filename().string();
      root = (p.parent_path().parent_path()).string();
      if (root.empty()) root = ".";
    } else if (IsDirectory(options_.path + "/sequences")) {
      root = options_.path;
      std::vector<std::string> found;
      std::error_code ec;
      for (const auto& entry : fs::directory_iterator(root + "/sequences", ec)) {
        if (entry.is_directory()) found.push_back(entry.path().filename().string());
      }
      if (found.size() != 1) {
        SetError(error, options_.path + ": " + std::to_string(found.size()) +
                            " sequences in sequences/; choose one with a '#NN' suffix, e.g. " +
                            options_.path + "#" + (found.empty() ? "00" : found[0]));
        return false;
      }
      sequence = found[0];
      sequence_folder = root + "/sequences/" + sequence;
    } else {
      SetError(error, options_.path +
                          ": not a KITTI odometry root (no sequences/) nor a "
                          "sequence folder (no image_0/)");
      return false;
    }
    std::vector<double> times;
    if (!ReadKittiTimes(sequence_folder + "/times.txt", &times, error)) return false;
    if (times.empty()) {
      SetError(error, sequence_folder + "/times.txt: no frames");
      return false;
    }
    for (size_t k = 0; k < times.size(); ++k) {
      char name[32];
      std::snprintf(name, sizeof(name), "%06zu.png", k);
      Dataset::Frame frame;
      frame.timestamp = times[k];
      frame.name = name;
      frame.path = sequence_folder + "/image_0/" + name;
      frame.index = static_cast<int64_t>(k);
      d_->frames_.push_back(frame);
    }
    const std::string poses = root + "/poses/" + sequence + ".txt";
    if (IsFile(poses) &&
        !ReadKittiTrajectory(poses, sequence_folder + "/times.txt", &d_->ground_truth_, error)) {
      return false;
    }
    bool used = false;
    if (!ApplyOverride(&used, error)) return false;
    if (used) return true;
    return ReadKittiCalib(sequence_folder + "/calib.txt", error);
  }

  bool ReadKittiCalib(const std::string& path, std::string* error) {
    std::vector<std::string> lines;
    if (!ReadTextLines(path, &lines, error)) return false;
    for (size_t i = 0; i < lines.size(); ++i) {
      const std::vector<std::string> fields = SplitBlanks(lines[i]);
      if (fields.empty() || fields[0] != "P0:") continue;
      const std::string where = At(path, static_cast<int>(i + 1));
      if (fields.size() != 13) {
        SetError(error,
                 where + ": P0 needs 12 numbers, found " + std::to_string(fields.size() - 1));
        return false;
      }
      double P[12];
      for (int k = 0; k < 12; ++k) {
        if (!ParseDouble(fields[k + 1], &P[k])) {
          SetError(error, where + ": P0 entry " + std::to_string(k + 1) + " " +
                              QuoteToken(fields[k + 1]) + " is not a finite number");
          return false;
        }
      }
      if (!CheckIntrinsics(where, where, P[0], P[5], error)) return false;
      d_->camera_ = Camera::PinholeRadTan(P[0], P[5], P[2], P[6]);
      d_->calibration_from_ = path;
      return true;  // The size comes from the first image.
    }
    SetError(error, path + ": no 'P0:' line");
    return false;
  }

  bool RequireCalibration(const std::string& default_yaml, std::string* error) {
    bool used = false;
    if (!ApplyOverride(&used, error)) return false;
    if (used) return true;
    if (!default_yaml.empty() && IsFile(default_yaml)) return ApplyYaml(default_yaml, error);
    SetError(error, options_.path + ": a calibration is needed: give a calibration file" +
                        (default_yaml.empty() ? std::string() : " or put one at " + default_yaml));
    return false;
  }

  bool OpenFolder(std::string* error) {
    const std::string folder = options_.path;
    if (!IsDirectory(folder)) {
      SetError(error, folder + ": not a folder");
      return false;
    }
    std::vector<std::string> names;
    std::error_code ec;
    for (const auto& entry : fs::directory_iterator(folder, ec)) {
      if (!entry.is_regular_file()) continue;
      const std::string extension = Lowercase(entry.path().extension().string());
      if (extension == ".png" || extension == ".jpg" || extension == ".jpeg" ||
          extension == ".pgm" || extension == ".bmp") {
        names.push_back(entry.path().filename().string());
      }
    }
    if (ec) {
      SetError(error, folder + ": cannot list: " + ec.message());
      return false;
    }
    if (names.empty()) {
      SetError(error, folder + ": no images (png, jpg, jpeg, pgm, bmp)");
      return false;
    }
    std::sort(names.begin(), names.end());
    for (size_t k = 0; k < names.size(); ++k) {
      Dataset::Frame frame;
      frame.timestamp = static_cast<double>(k) / options_.fps;
      frame.name = names[k];
      frame.path = folder + "/" + names[k];
      frame.index = static_cast<int64_t>(k);
      d_->frames_.push_back(frame);
    }
    return RequireCalibration(folder + "/calibration.yaml", error);
  }

  bool OpenVideo(std::string* error) {
    VideoDataset* video = static_cast<VideoDataset*>(d_);
    if (!IsFile(options_.path)) {
      SetError(error, "video " + options_.path + " does not exist");
      return false;
    }
    if (!video->Reopen(error)) return false;
    cv::VideoCapture& capture = video->capture();
    double fps = capture.get(cv::CAP_PROP_FPS);
    if (!(fps > 0.0) || !std::isfinite(fps)) fps = options_.fps;
    int64_t count = static_cast<int64_t>(capture.get(cv::CAP_PROP_FRAME_COUNT));
    if (count <= 0) {  // No count in the container: decode through the file once.
      count = 0;
      while (capture.grab()) ++count;
      if (!video->Reopen(error)) return false;
    }
    if (count <= 0) {
      SetError(error, "video " + options_.path + ": no frames");
      return false;
    }
    for (int64_t k = 0; k < count; ++k) {
      char name[32];
      std::snprintf(name, sizeof(name), "frame_%06lld", static_cast<long long>(k));
      Dataset::Frame frame;
      frame.timestamp = static_cast<double>(k) / fps;
      frame.name = name;
      frame.index = k;
      d_->frames_.push_back(frame);
    }
    return RequireCalibration("", error);
  }

  // DatasetOptions::ground_truth_file, before the frame selection (frame numbers count all).
  bool ApplyGroundTruthFile(std::string* error) {
    const std::string& path = options_.ground_truth_file;
    if (path.empty()) return true;
    std::vector<std::string> lines;
    if (!ReadTextLines(path, &lines, error)) return false;
    size_t fields = 0;
    for (const std::string& line : lines) {
      const std::string content = Trim(line);
      if (content.empty() || content[0] == '#') continue;
      fields = SplitBlanks(content).size();
      break;
    }
    Trajectory ground_truth;
    const bool kitti = fields == 12;
    if (!(kitti ? ReadKittiTrajectory(path, "", &ground_truth, error)
                : ReadTumTrajectory(path, &ground_truth, error))) {
      return false;
    }
    bool frames = options_.ground_truth_time == "frames" || kitti;
    if (options_.ground_truth_time == "auto" && !kitti) {
      auto whole = [](double t) { return t == std::floor(t); };
      bool file_whole = true, clock_whole = true;
      for (const StampedPose& pose : ground_truth) file_whole = file_whole && whole(pose.timestamp);
      for (const Dataset::Frame& f : d_->frames_) clock_whole = clock_whole && whole(f.timestamp);
      frames = file_whole && !clock_whole;
    }
    if (frames) {
      for (StampedPose& pose : ground_truth) {
        const double n = pose.timestamp;
        if (!(n >= 0.0 && n < static_cast<double>(d_->frames_.size()) && n == std::floor(n))) {
          SetError(error, path + ": ground truth at frame " + FormatNumber(n) +
                              ", but frames are numbered 0 to " +
                              std::to_string(d_->frames_.size() - 1) +
                              " (ground truth times "
                              "read as frame numbers)");
          return false;
        }
        pose.timestamp = d_->frames_[static_cast<size_t>(n)].timestamp;
      }
    }
    d_->ground_truth_ = std::move(ground_truth);
    d_->ground_truth_from_ =
        path + (frames ? " (times read as frame numbers)" : " (times in seconds)");
    return true;
  }

  bool SelectFrames(std::string* error) {
    const size_t total = d_->frames_.size();
    d_->total_frames_ = total;
    if (static_cast<size_t>(options_.first_frame) >= total) {
      SetError(error, options_.path + ": first_frame " + std::to_string(options_.first_frame) +
                          " is past the last frame (" + std::to_string(total) + " frames)");
      return false;
    }
    const size_t last = options_.last_frame < 0
                            ? total - 1
                            : std::min(total - 1, static_cast<size_t>(options_.last_frame));
    std::vector<Dataset::Frame> selected;
    for (size_t k = options_.first_frame; k <= last; k += options_.step) {
      selected.push_back(std::move(d_->frames_[k]));
    }
    d_->frames_ = std::move(selected);
    return true;
  }

  bool CheckFirstImage(std::string* error) {
    cv::Mat image;
    return d_->LoadImage(0, &image, error);
  }

  const DatasetOptions& options_;
  ImageFilesDataset* d_;
};

}  // namespace

std::string Dataset::description() const {
  std::ostringstream out;
  out << type_ << " " << path_ << ": " << frames_.size() << " of " << total_frames_ << " frames, "
      << width_ << "x" << height_ << ", camera";
  for (double p : camera_.params) out << " " << p;
  out << " (" << calibration_from_ << "), ground truth " << ground_truth_.size() << " poses";
  if (!ground_truth_from_.empty()) out << " from " << ground_truth_from_;
  return out.str();
}

bool DatasetOptions::Check(std::string* error) const {
  if (type != "tum" && type != "euroc" && type != "kitti" && type != "folder" && type != "video") {
    SetError(error, "dataset type " + QuoteToken(type) +
                        " is not one of tum, euroc, kitti, folder, video");
    return false;
  }
  if (path.empty()) {
    SetError(error, "dataset path is empty");
    return false;
  }
  if (first_frame < 0) {
    SetError(error, "first_frame must be >= 0, got " + std::to_string(first_frame));
    return false;
  }
  if (last_frame < -1 || (last_frame >= 0 && last_frame < first_frame)) {
    SetError(error, "last_frame must be -1 or >= first_frame (" + std::to_string(first_frame) +
                        "), got " + std::to_string(last_frame));
    return false;
  }
  if (step < 1) {
    SetError(error, "step must be >= 1, got " + std::to_string(step));
    return false;
  }
  if (!(fps > 0.0) || !std::isfinite(fps)) {
    SetError(error, "fps must be positive");
    return false;
  }
  if (ground_truth_time != "auto" && ground_truth_time != "seconds" &&
      ground_truth_time != "frames") {
    SetError(error, "ground_truth_time " + QuoteToken(ground_truth_time) +
                        " is not one of auto, seconds, frames");
    return false;
  }
  return true;
}

bool OpenDataset(const DatasetOptions& options, std::unique_ptr<Dataset>* dataset,
                 std::string* error) {
  if (!options.Check(error)) return false;
  std::unique_ptr<ImageFilesDataset> d;
  if (options.type == "video") {
    d = std::make_unique<VideoDataset>();
  } else {
    d = std::make_unique<ImageFilesDataset>();
  }
  DatasetBuilder builder(options, d.get());
  if (!builder.Build(error)) return false;
  *dataset = std::move(d);
  return true;
}

namespace {

// The camera and image size once read: the distortion checked over the image, at `where_k1`.
bool AcceptCalibration(const Camera& parsed, int w, int h, const std::string& where_k1,
                       Camera* camera, int* width, int* height, std::string* error) {
  std::string why;
  if (!parsed.CheckDistortionOverImage(w, h, &why)) {
    SetError(error, where_k1 + ": " + why);
    return false;
  }
  *camera = parsed;
  *width = w;
  *height = h;
  return true;
}

bool ReadImageSize(const YamlSubset& yaml, const char* width_key, const char* height_key, int* w,
                   int* h, std::string* error) {
  if (!yaml.GetInt(width_key, true, w, error) || !yaml.GetInt(height_key, true, h, error)) {
    return false;
  }
  if (*w <= 0 || *h <= 0) {
    const char* key = *w <= 0 ? width_key : height_key;
    SetError(error, At(yaml.path(), yaml.LineOf(key)) + ": key '" + key + "' must be positive");
    return false;
  }
  return true;
}

// rba's own keys: width, height, fx, fy, cx, cy, k1, k2, p1, p2, k3.
bool ReadRbaCalibration(const YamlSubset& yaml, Camera* camera, int* width, int* height,
                        std::string* error) {
  const std::string& path = yaml.path();
  double k[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
  const char* kNames[9] = {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"};
  int w = 0, h = 0;
  if (!ReadImageSize(yaml, "width", "height", &w, &h, error)) return false;
  for (int i = 0; i < 9; ++i) {
    if (!yaml.GetDouble(kNames[i], /*required=*/i < 4, &k[i], error)) return false;
  }
  if (!CheckIntrinsics(At(path, yaml.LineOf("fx")), At(path, yaml.LineOf("fy")), k[0], k[1],
                       error)) {
    return false;
  }
  return AcceptCalibration(
      Camera::PinholeRadTan(k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7], k[8]), w, h,
      At(path, yaml.LineOf("k1")), camera, width, height, error);
}

// OpenCV's FileStorage calibration (image_width, image_height, camera_matrix and
// distortion_coefficients as !!opencv-matrix) and ROS's camera_info YAML (the same keys, plain
// maps, with distortion_model). Distortion: 4, 5, 8, 12 or 14 coefficients in OpenCV's order; the
// model has k1, k2, p1, p2, k3, so the rational, thin-prism and tilt terms must be zero.
bool ReadOpenCvCalibration(const YamlSubset& yaml, Camera* camera, int* width, int* height,
                           std::string* error) {
  const std::string& path = yaml.path();
  int w = 0, h = 0;
  if (!ReadImageSize(yaml, "image_width", "image_height", &w, &h, error)) return false;
  std::vector<double> K;
  if (!yaml.GetDoubles("camera_matrix.data", 9, &K, error)) return false;
  const std::string where_k = At(path, yaml.LineOf("camera_matrix.data"));
  if (K[3] != 0.0 || K[6] != 0.0 || K[7] != 0.0 || K[8] != 1.0) {
    SetError(error,
             where_k + ": camera_matrix is not [fx 0 cx; 0 fy cy; 0 0 1] (row 2 or 3 differs)");
    return false;
  }
  if (K[1] != 0.0) {
    SetError(error, where_k + ": camera_matrix has a skew of " + FormatNumber(K[1]) +
                        "; the pinhole model has none");
    return false;
  }
  if (!CheckIntrinsics(where_k, where_k, K[0], K[4], error)) return false;
  std::string model = "plumb_bob";
  if (!yaml.GetString("distortion_model", false, &model, error)) return false;
  if (model != "plumb_bob" && model != "rational_polynomial") {
    SetError(error, At(path, yaml.LineOf("distortion_model")) + ": distortion_model '" + model +
                        "' is not supported (plumb_bob or rational_polynomial: OpenCV's "
                        "radial-tangential model)");
    return false;
  }
  std::vector<double> d;
  const char* kDistortion = "distortion_coefficients.data";
  if (yaml.Has(kDistortion) && !yaml.GetDoubleList(kDistortion, &d, error)) return false;
  const std::string where_d = At(path, yaml.LineOf(kDistortion));
  const size_t n = d.size();
  if (n != 0 && n != 4 && n != 5 && n != 8 && n != 12 && n != 14) {
    SetError(error, where_d + ": distortion_coefficients has " + std::to_string(n) +
                        " values; OpenCV's models have 4, 5, 8, 12 or 14");
    return false;
  }
  for (size_t i = 5; i < n; ++i) {
    if (d[i] != 0.0) {
      SetError(error, where_d + ": distortion coefficient " + std::to_string(i + 1) + " is " +
                          FormatNumber(d[i]) +
                          ", but the model has only k1, k2, p1, p2, k3 (the first five)");
      return false;
    }
  }
  d.resize(std::max<size_t>(n, 5), 0.0);
  return AcceptCalibration(
      Camera::PinholeRadTan(K[0], K[4], K[2], K[5], d[0], d[1], d[2], d[3], d[4]), w, h,
      n > 0 ? where_d : where_k, camera, width, height, error);
}

}  // namespace

bool ReadCalibrationYaml(const std::string& path, Camera* camera, int* width, int* height,
                         std::string* error) {
  YamlSubset yaml;
  if (!yaml.Parse(path, error)) return false;
  if (yaml.Has("camera_matrix.data")) {
    return ReadOpenCvCalibration(yaml, camera, width, height, error);
  }
  if (!yaml.Has("fx") && !yaml.Has("width")) {
    SetError(error, path +
                        ": not a calibration: expected rba's keys (width, height, fx, fy, cx, "
                        "cy) or OpenCV's / ROS's camera_matrix (with image_width, image_height)");
    return false;
  }
  return ReadRbaCalibration(yaml, camera, width, height, error);
}

bool ReadEurocSensorYaml(const std::string& path, bool need_camera, EurocCameraSensor* sensor,
                         std::string* error) {
  YamlSubset yaml;
  if (!yaml.Parse(path, error)) return false;
  EurocCameraSensor out;
  std::vector<double> data;
  if (!yaml.GetDoubles("T_BS.data", 16, &data, error)) return false;
  Eigen::Matrix<double, 4, 4, Eigen::RowMajor> T(data.data());
  const std::string where = At(path, yaml.LineOf("T_BS.data"));
  const Eigen::Matrix3d M = T.topLeftCorner<3, 3>();
  const double orthogonality =
      (M.transpose() * M - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (!(orthogonality < 1e-3) || M.determinant() <= 0.0 ||
      (T.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > 1e-9) {
    SetError(error, where + ": T_BS is not a rigid transform (rotation block or last row)");
    return false;
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  out.T_BS.R = svd.matrixU() * svd.matrixV().transpose();
  out.T_BS.t = T.topRightCorner<3, 1>();
  if (need_camera) {
    std::string camera_model = "pinhole";
    std::string distortion_model = "radial-tangential";
    if (!yaml.GetString("camera_model", false, &camera_model, error) ||
        !yaml.GetString("distortion_model", false, &distortion_model, error)) {
      return false;
    }
    if (camera_model != "pinhole") {
      SetError(error, At(path, yaml.LineOf("camera_model")) + ": camera_model " +
                          QuoteToken(camera_model) + " is not supported (pinhole only)");
      return false;
    }
    if (distortion_model != "radial-tangential" && distortion_model != "radtan") {
      SetError(error, At(path, yaml.LineOf("distortion_model")) + ": distortion_model " +
                          QuoteToken(distortion_model) +
                          " is not supported (radial-tangential only)");
      return false;
    }
    std::vector<double> intrinsics;
    std::vector<double> distortion;
    std::vector<double> resolution;
    if (!yaml.GetDoubles("intrinsics", 4, &intrinsics, error) ||
        !yaml.GetDoubles("distortion_coefficients", 4, &distortion, error) ||
        !yaml.GetDoubles("resolution", 2, &resolution, error)) {
      return false;
    }
    const std::string where_intrinsics = At(path, yaml.LineOf("intrinsics"));
    if (!CheckIntrinsics(where_intrinsics, where_intrinsics, intrinsics[0], intrinsics[1], error)) {
      return false;
    }
    if (!(resolution[0] >= 1 && resolution[1] >= 1 && resolution[0] <= (1 << 20) &&
          resolution[1] <= (1 << 20) && resolution[0] == std::floor(resolution[0]) &&
          resolution[1] == std::floor(resolution[1]))) {
      SetError(error,
               At(path, yaml.LineOf("resolution")) + ": resolution must be two positive integers");
      return false;
    }
    out.camera = Camera::PinholeRadTan(intrinsics[0], intrinsics[1], intrinsics[2], intrinsics[3],
                                       distortion[0], distortion[1], distortion[2], distortion[3]);
    out.width = static_cast<int>(resolution[0]);
    out.height = static_cast<int>(resolution[1]);
    std::string why;
    if (!out.camera.CheckDistortionOverImage(out.width, out.height, &why)) {
      SetError(error, At(path, yaml.LineOf("distortion_coefficients")) + ": " + why);
      return false;
    }
  }
  *sensor = out;
  return true;
}

}  // namespace rba
