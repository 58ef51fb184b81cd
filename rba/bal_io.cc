#include "rba/bal_io.h"

#include <glog/logging.h>

#include <Eigen/Core>
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <sstream>
#include <string_view>
#include <utility>
#include <vector>

#include "rba/atomic_file.h"
#include "rba/camera.h"
#include "rba/text_io.h"

namespace rba {
namespace {

// Counts above this are rejected: ids are 32-bit and no real problem comes near.
constexpr long long kMaxCount = 1LL << 31;

constexpr const char* kObservationFields = "'camera_index point_index x y'";
constexpr const char* kCameraParameterNames[9] = {"rotation[0]",
                                                  "rotation[1]",
                                                  "rotation[2]",
                                                  "translation[0]",
                                                  "translation[1]",
                                                  "translation[2]",
                                                  "f",
                                                  "k1",
                                                  "k2"};
constexpr const char* kPointCoordinateNames[3] = {"X", "Y", "Z"};

bool IsBlank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }
bool IsSpace(char c) { return IsBlank(c) || c == '\n'; }

// A cursor over the whole file text that counts lines. The text is a std::string, so that it
// is NUL-terminated and std::strtod / std::strtoll stop at its end.
class Scanner {
 public:
  explicit Scanner(const std::string& text) : p_(text.c_str()), end_(text.c_str() + text.size()) {}

  int line() const { return line_; }
  bool AtEnd() const { return p_ == end_; }

  // Skips blanks on the current line.
  void SkipBlanks() {
    while (p_ != end_ && IsBlank(*p_)) ++p_;
  }
  // Skips all whitespace, blank lines included.
  void SkipWhitespace() {
    while (p_ != end_ && IsSpace(*p_)) {
      if (*p_ == '\n') ++line_;
      ++p_;
    }
  }
  // True when only blanks remain on the current line (or the text has ended).
  bool AtEndOfLine() {
    SkipBlanks();
    return p_ == end_ || *p_ == '\n';
  }
  // Moves past the end of the current line; call when AtEndOfLine().
  void NextLine() {
    if (p_ != end_) {
      ++p_;
      ++line_;
    }
  }
  // The run of non-whitespace characters at the cursor (empty at a line end).
  std::string_view Token() {
    const char* begin = p_;
    while (p_ != end_ && !IsSpace(*p_)) ++p_;
    return std::string_view(begin, static_cast<size_t>(p_ - begin));
  }

 private:
  const char* p_;
  const char* end_;
  int line_ = 1;
};

enum class NumberStatus { kOk, kNotANumber, kNotFinite };

// Parses a whole token as a double. The token lies in a NUL-terminated buffer and is followed
// by whitespace or the end, so strtod cannot read past it.
NumberStatus ParseDouble(std::string_view token, double* value) {
  char* end = nullptr;
  *value = std::strtod(token.data(), &end);
  if (token.empty() || end != token.data() + token.size()) return NumberStatus::kNotANumber;
  if (!std::isfinite(*value)) return NumberStatus::kNotFinite;
  return NumberStatus::kOk;
}

// Parses a whole token as a decimal integer; false if it is not one or does not fit.
bool ParseInteger(std::string_view token, long long* value) {
  if (token.empty()) return false;
  char* end = nullptr;
  errno = 0;
  *value = std::strtoll(token.data(), &end, 10);
  return end == token.data() + token.size() && errno != ERANGE;
}

// The scene of checked numbers (ReadBal's parser and MakeBalScene check them first).
BalScene BuildBalScene(const std::vector<double>& cameras, const std::vector<double>& points,
                       const std::vector<BalObservation>& observations) {
  std::vector<Rigid3d> T_world_camera(cameras.size() / 9);
  for (size_t k = 0; k < T_world_camera.size(); ++k) {
    const double* c = &cameras[9 * k];
    Rigid3d T_camera_world;
    T_camera_world.R = ExpSO3(Eigen::Vector3d(c[0], c[1], c[2]));
    T_camera_world.t = Eigen::Vector3d(c[3], c[4], c[5]);
    T_world_camera[k] = T_camera_world.Inverse();
  }
  BalScene out;
  out.T_world_root = T_world_camera[0];
  const Rigid3d T_root_world = out.T_world_root.Inverse();
  for (size_t k = 0; k < T_world_camera.size(); ++k) {
    const double* c = &cameras[9 * k];
    const CameraId camera = out.map.AddCamera(Camera::Bal(c[6], c[7], c[8]));
    if (k == 0) {
      out.map.AddKeyframe(kInvalidKeyframe, Vector6d::Zero(), camera);
    } else {
      out.map.AddKeyframe(0, LogSE3(T_root_world * T_world_camera[k]), camera);
    }
  }
  for (size_t i = 0; i < points.size() / 3; ++i) {
    const double* x = &points[3 * i];
    out.map.AddLandmark(0, T_root_world * Eigen::Vector3d(x[0], x[1], x[2]));
  }
  for (const BalObservation& obs : observations) {
    out.map.AddMeasurement(obs.point, obs.camera, obs.pixel, 1.0);
  }
  return out;
}

class BalParser {
 public:
  BalParser(const std::string& path, const std::string& text) : path_(path), scanner_(text) {
    // No allocation from the header alone beyond what the file could hold: a corrupt header
    // must give an error, not an out-of-memory abort.
    max_reserve_ = text.size() / 2 + 1;
  }

  bool Parse(BalScene* scene) {
    if (!ParseHeader() || !ParseObservations() || !ParseCameras() || !ParsePoints() ||
        !ParseEnd()) {
      return false;
    }
    Build(scene);
    return true;
  }

  const std::string& error() const { return error_; }

 private:
  bool Fail(int line, const std::string& what) {
    error_ = path_ + ":" + std::to_string(line) + ": " + what;
    return false;
  }

  std::string Counts() const {
    return "the header claims " + std::to_string(num_cameras_) + " cameras, " +
           std::to_string(num_points_) + " points and " + std::to_string(num_observations_) +
           " observations";
  }

  bool ParseHeader() {
    static constexpr const char* kNames[3] = {"num_cameras", "num_points", "num_observations"};
    static constexpr const char* kExpected =
        "expected the header 'num_cameras num_points num_observations'";
    scanner_.SkipWhitespace();
    if (scanner_.AtEnd()) return Fail(scanner_.line(), std::string("empty file: ") + kExpected);
    const int line = scanner_.line();
    long long counts[3];
    for (int i = 0; i < 3; ++i) {
      if (scanner_.AtEndOfLine()) {
        return Fail(line, "header has " + std::to_string(i) + " field(s), " + kExpected);
      }
      const std::string_view token = scanner_.Token();
      if (!ParseInteger(token, &counts[i]) || counts[i] < 0) {
        return Fail(line, std::string("header: ") + kNames[i] + " " + QuoteToken(token) +
                              " is not a non-negative integer; " + kExpected);
      }
      if (counts[i] >= kMaxCount) {
        return Fail(line, std::string("header: ") + kNames[i] + " " + std::to_string(counts[i]) +
                              " is too large");
      }
    }
    if (!scanner_.AtEndOfLine()) {
      return Fail(line, "header: unexpected extra field " + QuoteToken(scanner_.Token()) + "; " +
                            kExpected);
    }
    scanner_.NextLine();
    num_cameras_ = counts[0];
    num_points_ = counts[1];
    num_observations_ = counts[2];
    if (num_cameras_ == 0) {
      return Fail(line, "header: num_cameras is 0; a BAL problem needs at least one camera");
    }
    return true;
  }

  // Reads an index field of an observation line, in [0, limit).
  bool ParseIndex(int line, long long ordinal, const char* name, long long limit,
                  std::string_view token, uint32_t* index) {
    const std::string where = "observation " + std::to_string(ordinal) + " of " +
                              std::to_string(num_observations_) + ": ";
    long long value = 0;
    if (!ParseInteger(token, &value)) {
      return Fail(line, where + name + " " + QuoteToken(token) + " is not an integer");
    }
    if (value < 0) {
      return Fail(line, where + "negative " + name + " " + std::to_string(value));
    }
    if (value >= limit) {
      return Fail(line, where + name + " " + std::to_string(value) + " out of range [0, " +
                            std::to_string(limit) + ")");
    }
    *index = static_cast<uint32_t>(value);
    return true;
  }

  bool ParseObservations() {
    static constexpr const char* kNames[4] = {"camera index", "point index", "x coordinate",
                                              "y coordinate"};
    observations_.reserve(static_cast<size_t>(
        std::min<long long>(num_observations_, static_cast<long long>(max_reserve_))));
    for (long long j = 1; j <= num_observations_; ++j) {
      scanner_.SkipWhitespace();
      const int line = scanner_.line();
      const std::string where =
          "observation " + std::to_string(j) + " of " + std::to_string(num_observations_);
      if (scanner_.AtEnd()) {
        return Fail(line, "unexpected end of file: expected " + where + " " + kObservationFields +
                              "; the file is truncated (" + Counts() + ")");
      }
      std::string_view tokens[4];
      for (int i = 0; i < 4; ++i) {
        if (scanner_.AtEndOfLine()) {
          if (scanner_.AtEnd()) {
            return Fail(line, "unexpected end of file in " + where + ": missing the " + kNames[i] +
                                  "; the file is truncated");
          }
          return Fail(line, where + ": expected 4 fields " + kObservationFields + ", found " +
                                std::to_string(i) + " (" + Counts() + ")");
        }
        tokens[i] = scanner_.Token();
      }
      if (!scanner_.AtEndOfLine()) {
        return Fail(line, where + ": unexpected extra field " + QuoteToken(scanner_.Token()) +
                              "; expected 4 fields " + kObservationFields);
      }
      scanner_.NextLine();
      BalObservation obs;
      if (!ParseIndex(line, j, kNames[0], num_cameras_, tokens[0], &obs.camera) ||
          !ParseIndex(line, j, kNames[1], num_points_, tokens[1], &obs.point)) {
        return false;
      }
      for (int i = 0; i < 2; ++i) {
        switch (ParseDouble(tokens[2 + i], &obs.pixel[i])) {
          case NumberStatus::kOk:
            break;
          case NumberStatus::kNotANumber:
            return Fail(line, where + ": " + kNames[2 + i] + " " + QuoteToken(tokens[2 + i]) +
                                  " is not a number");
          case NumberStatus::kNotFinite:
            return Fail(line, where + ": " + kNames[2 + i] + " " + QuoteToken(tokens[2 + i]) +
                                  " is not a finite number");
        }
      }
      observations_.push_back(obs);
    }
    return true;
  }

  // Reads `count` numbers laid out with any whitespace; `what` names number i for messages,
  // `refuse` says why number i is refused (empty: taken).
  template <typename Describe, typename Refuse>
  bool ParseNumbers(long long count, std::vector<double>* values, Describe&& what,
                    Refuse&& refuse) {
    values->reserve(
        static_cast<size_t>(std::min<long long>(count, static_cast<long long>(max_reserve_))));
    for (long long i = 0; i < count; ++i) {
      scanner_.SkipWhitespace();
      const int line = scanner_.line();
      if (scanner_.AtEnd()) {
        return Fail(line, "unexpected end of file: expected " + what(i) +
                              "; the file is truncated (" + Counts() + ")");
      }
      const std::string_view token = scanner_.Token();
      double value = 0.0;
      switch (ParseDouble(token, &value)) {
        case NumberStatus::kOk:
          break;
        case NumberStatus::kNotANumber:
          return Fail(line, what(i) + ": " + QuoteToken(token) + " is not a number");
        case NumberStatus::kNotFinite:
          return Fail(line, what(i) + ": " + QuoteToken(token) + " is not a finite number");
      }
      const std::string refused = refuse(i, value);
      if (!refused.empty()) return Fail(line, what(i) + ": " + refused);
      values->push_back(value);
    }
    return true;
  }

  bool ParseCameras() {
    return ParseNumbers(
        9 * num_cameras_, &camera_values_,
        [this](long long i) {
          return "camera " + std::to_string(i / 9) + " (of " + std::to_string(num_cameras_) +
                 ") parameter " + kCameraParameterNames[i % 9];
        },
        [](long long i, double value) {
          // The focal length: the projection divides by nothing, but a camera with f <= 0
          // mirrors or collapses the image, which no real camera does.
          if (i % 9 == 6 && !(value > 0.0)) {
            std::ostringstream out;
            out << "the focal length must be positive, got " << value;
            return out.str();
          }
          return std::string();
        });
  }

  bool ParsePoints() {
    return ParseNumbers(
        3 * num_points_, &point_values_,
        [this](long long i) {
          return "point " + std::to_string(i / 3) + " (of " + std::to_string(num_points_) +
                 ") coordinate " + kPointCoordinateNames[i % 3];
        },
        [](long long, double) { return std::string(); });
  }

  bool ParseEnd() {
    scanner_.SkipWhitespace();
    if (scanner_.AtEnd()) return true;
    const int line = scanner_.line();
    return Fail(line, "unexpected content " + QuoteToken(scanner_.Token()) +
                          " after the last point coordinate (" + Counts() + ")");
  }

  void Build(BalScene* scene) const {
    *scene = BuildBalScene(camera_values_, point_values_, observations_);
  }

  const std::string& path_;
  Scanner scanner_;
  size_t max_reserve_ = 0;
  std::string error_;
  long long num_cameras_ = 0;
  long long num_points_ = 0;
  long long num_observations_ = 0;
  std::vector<BalObservation> observations_;
  std::vector<double> camera_values_;
  std::vector<double> point_values_;
};

bool SetError(std::string* error, const std::string& message) {
  if (error != nullptr) *error = message;
  return false;
}

// The reader's bounds: the header must fit in its first kMaxHeaderBytes, and the whole text
// in kMaxBytesPerNumber per number the header announces (4 per observation, 9 per camera, 3 per
// point; a real file uses about 25) plus kSlackBytes. A file or device that goes on (a wrong
// header, /dev/zero) is refused once it passes the bound, with memory held to the bound.
constexpr size_t kMaxHeaderBytes = 4096;
constexpr double kMaxBytesPerNumber = 128.0;
constexpr double kSlackBytes = 1 << 20;

// The byte bound for the text whose first line is `header`; 0 when the header has no three
// non-negative counts (the parser then reports what is wrong with it).
size_t TextBound(const std::string& header) {
  std::istringstream in(header);
  long long counts[3];
  for (long long& c : counts) {
    if (!(in >> c) || c < 0 || c >= kMaxCount) return 0;
  }
  const double numbers = 9.0 * counts[0] + 3.0 * counts[1] + 4.0 * counts[2];
  return static_cast<size_t>(std::min(numbers * kMaxBytesPerNumber + kSlackBytes,
                                      static_cast<double>(std::numeric_limits<size_t>::max() / 2)));
}

bool ReadBoundedText(const std::string& path, std::string* text, std::string* error) {
  std::FILE* file = std::fopen(path.c_str(), "rb");
  if (file == nullptr) {
    return SetError(error, path + ": cannot open for reading: " + std::strerror(errno));
  }
  text->clear();
  char buffer[1 << 16];
  size_t bound = 0;  // Known once the header line has been read.
  bool too_long = false;
  size_t n = 0;
  while ((n = std::fread(buffer, 1, bound == 0 ? kMaxHeaderBytes : sizeof(buffer), file)) > 0) {
    text->append(buffer, n);
    if (bound == 0) {
      const size_t newline = text->find('\n');
      if (newline == std::string::npos && text->size() < kMaxHeaderBytes) continue;
      bound = TextBound(text->substr(0, std::min(newline, kMaxHeaderBytes)));
      if (bound == 0) break;  // No header: the parser says so from what was read.
    }
    if (text->size() > bound) {
      too_long = true;
      break;
    }
  }
  const bool failed = std::ferror(file) != 0;
  const int read_errno = errno;
  std::fclose(file);
  if (failed) return SetError(error, path + ": read error: " + std::strerror(read_errno));
  if (too_long) {
    return SetError(error, path + ": more than " + std::to_string(bound) +
                               " bytes, more than the counts of its header (line 1) can take (" +
                               std::to_string(static_cast<int>(kMaxBytesPerNumber)) +
                               " bytes per number); the header is wrong or this is not a BAL "
                               "file");
  }
  return true;
}

}  // namespace

bool ReadBal(const std::string& path, BalScene* scene, std::string* error) {
  CHECK(scene != nullptr);
  std::string text;
  if (!ReadBoundedText(path, &text, error)) return false;
  BalParser parser(path, text);
  if (!parser.Parse(scene)) return SetError(error, parser.error());
  return true;
}

bool MakeBalScene(const std::vector<double>& cameras, const std::vector<double>& points,
                  const std::vector<BalObservation>& observations, BalScene* scene,
                  std::string* error) {
  CHECK(scene != nullptr);
  if (cameras.empty() || cameras.size() % 9 != 0) {
    return SetError(error, "cameras: " + std::to_string(cameras.size()) +
                               " numbers; expected 9 per camera and at least one camera");
  }
  if (points.size() % 3 != 0) {
    return SetError(error,
                    "points: " + std::to_string(points.size()) + " numbers; expected 3 per point");
  }
  const std::pair<const char*, const std::vector<double>*> arrays[] = {{"cameras", &cameras},
                                                                       {"points", &points}};
  for (const auto& [name, values] : arrays) {
    const size_t width = values == &cameras ? 9 : 3;
    for (size_t i = 0; i < values->size(); ++i) {
      if (!std::isfinite((*values)[i])) {
        return SetError(error, std::string(name) + " row " + std::to_string(i / width) +
                                   " column " + std::to_string(i % width) + ": " +
                                   std::to_string((*values)[i]) + " is not finite");
      }
    }
  }
  const size_t num_cameras = cameras.size() / 9, num_points = points.size() / 3;
  for (size_t m = 0; m < observations.size(); ++m) {
    const BalObservation& obs = observations[m];
    const std::string row = "observations row " + std::to_string(m) + ": ";
    if (obs.camera >= num_cameras) {
      return SetError(error, row + "camera index " + std::to_string(obs.camera) +
                                 " out of range (" + std::to_string(num_cameras) + " cameras)");
    }
    if (obs.point >= num_points) {
      return SetError(error, row + "point index " + std::to_string(obs.point) + " out of range (" +
                                 std::to_string(num_points) + " points)");
    }
    if (!obs.pixel.allFinite()) return SetError(error, row + "the pixel is not finite");
  }
  *scene = BuildBalScene(cameras, points, observations);
  return true;
}

bool FormatBal(const std::string& path, const Map& map, const Rigid3d& T_world_root,
               std::string* text_out, std::string* error) {
  if (map.num_keyframes() == 0) {
    return SetError(error, path + ": cannot write a map with no keyframes as a BAL file");
  }
  if (!T_world_root.R.allFinite() || !T_world_root.t.allFinite()) {
    return SetError(error, path + ": T_world_root is not finite");
  }
  // Everything is computed and checked before the text is made.
  std::vector<Rigid3d> T_camera_world(map.num_keyframes());
  std::vector<Rigid3d> T_world_keyframe(map.num_keyframes());
  for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
    const Camera& camera = map.camera(map.keyframe(k).camera);
    if (camera.model != CameraModel::kBal || camera.params.size() != 3) {
      return SetError(error, path + ": keyframe " + std::to_string(k) + " uses camera " +
                                 std::to_string(map.keyframe(k).camera) + " of model '" +
                                 CameraModelName(camera.model) +
                                 "'; a BAL file holds only 'bal' cameras");
    }
    T_world_keyframe[k] = T_world_root * map.T_root_keyframe(k);
    T_camera_world[k] = T_world_keyframe[k].Inverse();
    if (!T_camera_world[k].R.allFinite() || !T_camera_world[k].t.allFinite() ||
        !std::all_of(camera.params.begin(), camera.params.end(),
                     [](double v) { return std::isfinite(v); })) {
      return SetError(error, path + ": keyframe " + std::to_string(k) +
                                 " has a non-finite pose or camera parameter");
    }
  }
  std::vector<Eigen::Vector3d> points(map.num_landmarks());
  for (LandmarkId i = 0; i < map.num_landmarks(); ++i) {
    const Landmark& landmark = map.landmark(i);
    // Same as T_world_root * map.PositionInRoot(i), with the keyframe poses computed once.
    points[i] = T_world_keyframe[landmark.reference] * landmark.position;
    if (!points[i].allFinite()) {
      return SetError(error, path + ": landmark " + std::to_string(i) + " is not finite");
    }
  }
  for (size_t j = 0; j < map.num_measurements(); ++j) {
    if (!map.measurements()[j].pixel.allFinite()) {
      return SetError(error, path + ": measurement " + std::to_string(j) + " is not finite");
    }
  }

  std::string text;
  char line[160];
  std::snprintf(line, sizeof(line), "%zu %zu %zu\n", map.num_keyframes(), map.num_landmarks(),
                map.num_measurements());
  text += line;
  for (const Measurement& m : map.measurements()) {
    std::snprintf(line, sizeof(line), "%u %u %.17g %.17g\n", m.keyframe.value(), m.landmark.value(),
                  m.pixel.x(), m.pixel.y());
    text += line;
  }
  for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
    const Eigen::Vector3d rotation = LogSO3(T_camera_world[k].R);
    const Eigen::Vector3d& t = T_camera_world[k].t;
    const std::vector<double>& params = map.camera(map.keyframe(k).camera).params;
    const double values[9] = {rotation.x(), rotation.y(), rotation.z(), t.x(),    t.y(),
                              t.z(),        params[0],    params[1],    params[2]};
    for (double v : values) {
      std::snprintf(line, sizeof(line), "%.17g\n", v);
      text += line;
    }
  }
  for (const Eigen::Vector3d& x : points) {
    std::snprintf(line, sizeof(line), "%.17g\n%.17g\n%.17g\n", x.x(), x.y(), x.z());
    text += line;
  }
  *text_out = std::move(text);
  return true;
}

bool WriteBal(const std::string& path, const Map& map, const Rigid3d& T_world_root,
              std::string* error) {
  std::string text;
  return FormatBal(path, map, T_world_root, &text, error) && WriteFileAtomically(path, text, error);
}

}  // namespace rba
