#include "rba/map_file.h"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

namespace rba {
namespace {

constexpr char kMagic[8] = {'R', 'B', 'A', 'M', 'A', 'P', '\r', '\n'};
// Bounds on the counts a file may claim, far above any real map, so that a corrupt count is an
// error before it is an allocation.
constexpr uint64_t kMaxCount = uint64_t{1} << 32;
constexpr uint32_t kMaxNameBytes = 4096;
constexpr uint64_t kMaxImageBytes = uint64_t{1} << 30;

uint64_t Fnv1a(const char* data, size_t size) {
  uint64_t hash = 14695981039346656037ull;
  for (size_t i = 0; i < size; ++i) {
    hash ^= static_cast<uint8_t>(data[i]);
    hash *= 1099511628211ull;
  }
  return hash;
}

class Writer {
 public:
  void U8(uint8_t v) { bytes_.push_back(static_cast<char>(v)); }
  void U32(uint32_t v) {
    for (int i = 0; i < 4; ++i) U8(static_cast<uint8_t>(v >> (8 * i)));
  }
  void U64(uint64_t v) {
    for (int i = 0; i < 8; ++i) U8(static_cast<uint8_t>(v >> (8 * i)));
  }
  void F64(double v) {
    uint64_t bits;
    std::memcpy(&bits, &v, sizeof(bits));
    U64(bits);
  }
  void Bytes(const void* data, size_t size) { bytes_.append(static_cast<const char*>(data), size); }
  std::string& bytes() { return bytes_; }

 private:
  std::string bytes_;
};

class Reader {
 public:
  Reader(const std::string& bytes, size_t begin, size_t end, const std::string& name)
      : bytes_(bytes), at_(begin), end_(end), name_(name) {}

  // What is being read, for messages.
  void Section(const std::string& section) { section_ = section; }
  bool ok() const { return error_.empty(); }
  const std::string& error() const { return error_; }
  bool Fail(const std::string& what) {
    if (error_.empty()) error_ = name_ + ": " + what + " (in " + section_ + ")";
    return false;
  }

  bool U8(uint8_t* v) {
    if (!Need(1)) return false;
    *v = static_cast<uint8_t>(bytes_[at_++]);
    return true;
  }
  bool U32(uint32_t* v) {
    if (!Need(4)) return false;
    *v = 0;
    for (int i = 0; i < 4; ++i) *v |= uint32_t{static_cast<uint8_t>(bytes_[at_++])} << (8 * i);
    return true;
  }
  bool U64(uint64_t* v) {
    if (!Need(8)) return false;
    *v = 0;
    for (int i = 0; i < 8; ++i) *v |= uint64_t{static_cast<uint8_t>(bytes_[at_++])} << (8 * i);
    return true;
  }
  // A finite double.
  bool F64(double* v, const char* what) {
    uint64_t bits;
    if (!U64(&bits)) return false;
    std::memcpy(v, &bits, sizeof(bits));
    if (!std::isfinite(*v)) return Fail(std::string(what) + " is not finite");
    return true;
  }
  // A count of records of `record_bytes` each that must fit in what is left.
  bool Count(uint64_t* count, size_t record_bytes, const char* what) {
    if (!U64(count)) return false;
    if (*count > kMaxCount || *count * record_bytes > end_ - at_) {
      return Fail(std::string(what) + " count " + std::to_string(*count) +
                  " is more than the file holds");
    }
    return true;
  }
  bool Bytes(void* out, size_t size) {
    if (!Need(size)) return false;
    std::memcpy(out, bytes_.data() + at_, size);
    at_ += size;
    return true;
  }
  bool AtEnd() const { return at_ == end_; }
  size_t remaining() const { return end_ - at_; }

 private:
  bool Need(size_t n) {
    if (end_ - at_ < n) return Fail("truncated at byte " + std::to_string(at_));
    return true;
  }
  const std::string& bytes_;
  size_t at_;
  size_t end_;
  const std::string& name_;
  std::string section_ = "header";
  std::string error_;
};

}  // namespace

bool EncodeMapFile(const MapFileContents& contents, std::string* bytes, std::string* error) {
  const Map& map = contents.map;
  if (!contents.keyframe_names.empty() && contents.keyframe_names.size() != map.num_keyframes()) {
    *error = "map file: " + std::to_string(contents.keyframe_names.size()) + " names for " +
             std::to_string(map.num_keyframes()) + " keyframes";
    return false;
  }
  for (const std::string& name : contents.keyframe_names) {
    if (name.size() > kMaxNameBytes) {
      *error = "map file: a keyframe name is longer than " + std::to_string(kMaxNameBytes);
      return false;
    }
  }
  if (contents.descriptors.size() != contents.descriptor_valid.size() ||
      (!contents.descriptors.empty() && contents.descriptors.size() != map.num_landmarks())) {
    *error = "map file: descriptors must be none or one per landmark";
    return false;
  }
  if (!contents.keyframe_images.empty() && contents.keyframe_images.size() != map.num_keyframes()) {
    *error = "map file: " + std::to_string(contents.keyframe_images.size()) + " images for " +
             std::to_string(map.num_keyframes()) + " keyframes";
    return false;
  }
  for (const std::string& image : contents.keyframe_images) {
    if (image.empty() || image.size() > kMaxImageBytes) {
      *error = "map file: a keyframe image is empty or larger than " +
               std::to_string(kMaxImageBytes) + " bytes";
      return false;
    }
  }
  Writer w;
  w.Bytes(kMagic, sizeof(kMagic));
  w.U32(kMapFileVersion);
  w.U64(0);  // The body's size, set below.
  const size_t body_start = w.bytes().size();
  w.U64(map.num_cameras());
  for (const Camera& camera : map.cameras()) {
    w.U32(static_cast<uint32_t>(camera.model));
    w.U32(static_cast<uint32_t>(camera.params.size()));
    for (double p : camera.params) w.F64(p);
  }
  w.U64(map.num_keyframes());
  for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
    const Keyframe& kf = map.keyframe(k);
    w.U32(kf.parent);
    w.U32(kf.camera);
    for (int i = 0; i < 6; ++i) w.F64(kf.twist_parent_keyframe[i]);
    w.F64(kf.timestamp);
  }
  w.U64(map.num_landmarks());
  for (const Landmark& landmark : map.landmarks()) {
    w.U32(landmark.reference);
    for (int i = 0; i < 3; ++i) w.F64(landmark.position[i]);
    w.U8(landmark.removed ? 1 : 0);
  }
  w.U64(map.num_measurements());
  for (const Measurement& z : map.measurements()) {
    w.U32(z.landmark);
    w.U32(z.keyframe);
    w.F64(z.pixel.x());
    w.F64(z.pixel.y());
    w.F64(z.sigma);
    w.U8(z.outlier ? 1 : 0);
  }
  w.U64(contents.keyframe_names.size());
  for (const std::string& name : contents.keyframe_names) {
    w.U32(static_cast<uint32_t>(name.size()));
    w.Bytes(name.data(), name.size());
  }
  w.U64(contents.descriptors.size());
  for (size_t i = 0; i < contents.descriptors.size(); ++i) {
    w.U8(contents.descriptor_valid[i] ? 1 : 0);
    w.Bytes(contents.descriptors[i].data(), 32);
  }
  w.U64(contents.keyframe_images.size());
  for (const std::string& image : contents.keyframe_images) {
    w.U64(image.size());
    w.Bytes(image.data(), image.size());
  }
  std::string& out = w.bytes();
  const uint64_t body_size = out.size() - body_start;
  for (int i = 0; i < 8; ++i) out[body_start - 8 + i] = static_cast<char>(body_size >> (8 * i));
  const uint64_t checksum = Fnv1a(out.data(), out.size());
  w.U64(checksum);
  *bytes = std::move(out);
  return true;
}

bool DecodeMapFile(const std::string& bytes, const std::string& name, MapFileContents* contents,
                   std::string* error) {
  constexpr size_t kHeader = sizeof(kMagic) + 4 + 8;
  if (bytes.size() < sizeof(kMagic) || std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) != 0) {
    *error = name + ": not an rba map file (no 'RBAMAP' signature)";
    return false;
  }
  Reader header(bytes, sizeof(kMagic), bytes.size(), name);
  uint32_t version = 0;
  uint64_t body_size = 0;
  if (!header.U32(&version) || !header.U64(&body_size)) {
    *error = header.error();
    return false;
  }
  if (version == 0 || version > kMapFileVersion) {
    *error = name + ": map file version " + std::to_string(version) +
             ", but this build reads version " + std::to_string(kMapFileVersion) +
             (version > kMapFileVersion ? " (the file is from a newer rba)" : "");
    return false;
  }
  if (body_size > bytes.size() - kHeader || bytes.size() - kHeader - body_size < 8) {
    *error = name + ": truncated: the header announces " + std::to_string(body_size) +
             " bytes of map and a checksum, the file holds " +
             std::to_string(bytes.size() - kHeader);
    return false;
  }
  const size_t body_end = kHeader + body_size;
  if (bytes.size() != body_end + 8) {
    *error = name + ": " + std::to_string(bytes.size() - body_end - 8) +
             " unexpected bytes after the checksum";
    return false;
  }
  uint64_t stored = 0;
  for (int i = 0; i < 8; ++i)
    stored |= uint64_t{static_cast<uint8_t>(bytes[body_end + i])} << (8 * i);
  if (stored != Fnv1a(bytes.data(), body_end)) {
    *error = name + ": corrupt: the checksum does not match the contents";
    return false;
  }

  Reader r(bytes, kHeader, body_end, name);
  auto fail = [&r, error] {
    *error = r.error();
    return false;
  };
  MapFileContents out;
  Map& map = out.map;
  uint64_t count = 0;
  r.Section("cameras");
  if (!r.Count(&count, 8, "camera")) return fail();
  for (uint64_t c = 0; c < count; ++c) {
    uint32_t model = 0, num_params = 0;
    if (!r.U32(&model) || !r.U32(&num_params)) return fail();
    if (model > static_cast<uint32_t>(CameraModel::kBal) || num_params > 16) {
      r.Fail("camera " + std::to_string(c) + " has an unknown model " + std::to_string(model));
      return fail();
    }
    Camera camera{static_cast<CameraModel>(model), std::vector<double>(num_params)};
    for (double& p : camera.params) {
      if (!r.F64(&p, "a camera parameter")) return fail();
    }
    if (version == 1 && camera.model == CameraModel::kPinholeRadTan && num_params == 8) {
      camera.params.push_back(0.0);  // k3, which version 1 did not have.
    }
    std::string why;
    if (!camera.Check(&why)) {
      r.Fail("camera " + std::to_string(c) + ": " + why);
      return fail();
    }
    map.AddCamera(camera);
  }
  r.Section("keyframes");
  if (!r.Count(&count, 64, "keyframe")) return fail();
  for (uint64_t k = 0; k < count; ++k) {
    uint32_t parent = 0, camera = 0;
    Vector6d twist;
    double timestamp = 0.0;
    if (!r.U32(&parent) || !r.U32(&camera)) return fail();
    for (int i = 0; i < 6; ++i) {
      if (!r.F64(&twist[i], "a twist")) return fail();
    }
    if (!r.F64(&timestamp, "a timestamp")) return fail();
    const bool root_ok = k == 0 ? parent == kInvalidKeyframe : parent < k;
    if (!root_ok || camera >= map.num_cameras()) {
      r.Fail("keyframe " + std::to_string(k) + ": parent " + std::to_string(parent) +
             " or camera " + std::to_string(camera) +
             " out of range (the root first, parents before their children)");
      return fail();
    }
    map.AddKeyframe(parent, twist, camera);
    map.mutable_timestamp(static_cast<KeyframeId>(k)) = timestamp;
  }
  r.Section("landmarks");
  if (!r.Count(&count, 29, "landmark")) return fail();
  std::vector<LandmarkId> removed;
  for (uint64_t i = 0; i < count; ++i) {
    uint32_t reference = 0;
    Eigen::Vector3d position;
    uint8_t is_removed = 0;
    if (!r.U32(&reference)) return fail();
    for (int j = 0; j < 3; ++j) {
      if (!r.F64(&position[j], "a landmark position")) return fail();
    }
    if (!r.U8(&is_removed)) return fail();
    if (reference >= map.num_keyframes() || is_removed > 1) {
      r.Fail("landmark " + std::to_string(i) + ": reference keyframe " + std::to_string(reference) +
             " out of range or a bad flag");
      return fail();
    }
    map.AddLandmark(reference, position);
    if (is_removed) removed.push_back(static_cast<LandmarkId>(i));
  }
  r.Section("measurements");
  if (!r.Count(&count, 33, "measurement")) return fail();
  std::vector<size_t> outliers;
  for (uint64_t m = 0; m < count; ++m) {
    uint32_t landmark = 0, keyframe = 0;
    Eigen::Vector2d pixel;
    double sigma = 0.0;
    uint8_t outlier = 0;
    if (!r.U32(&landmark) || !r.U32(&keyframe) || !r.F64(&pixel.x(), "a pixel") ||
        !r.F64(&pixel.y(), "a pixel") || !r.F64(&sigma, "a sigma") || !r.U8(&outlier)) {
      return fail();
    }
    if (landmark >= map.num_landmarks() || keyframe >= map.num_keyframes() || !(sigma > 0.0) ||
        outlier > 1) {
      r.Fail("measurement " + std::to_string(m) + ": landmark " + std::to_string(landmark) +
             " or keyframe " + std::to_string(keyframe) + " out of range, or a bad sigma or flag");
      return fail();
    }
    map.AddMeasurement(landmark, keyframe, pixel, sigma);
    if (outlier) outliers.push_back(m);
  }
  map.RemoveLandmarks(removed);
  for (size_t m : outliers) map.mutable_measurement(m).outlier = true;
  r.Section("keyframe names");
  if (!r.Count(&count, 4, "name")) return fail();
  if (count != 0 && count != map.num_keyframes()) {
    r.Fail(std::to_string(count) + " names for " + std::to_string(map.num_keyframes()) +
           " keyframes");
    return fail();
  }
  for (uint64_t k = 0; k < count; ++k) {
    uint32_t size = 0;
    if (!r.U32(&size)) return fail();
    if (size > kMaxNameBytes) {
      r.Fail("name " + std::to_string(k) + " is " + std::to_string(size) + " bytes long");
      return fail();
    }
    std::string keyframe_name(size, '\0');
    if (!r.Bytes(keyframe_name.data(), size)) return fail();
    out.keyframe_names.push_back(std::move(keyframe_name));
  }
  r.Section("descriptors");
  if (!r.Count(&count, 33, "descriptor")) return fail();
  if (count != 0 && count != map.num_landmarks()) {
    r.Fail(std::to_string(count) + " descriptors for " + std::to_string(map.num_landmarks()) +
           " landmarks");
    return fail();
  }
  out.descriptors.resize(count);
  out.descriptor_valid.resize(count);
  for (uint64_t i = 0; i < count; ++i) {
    if (!r.U8(&out.descriptor_valid[i]) || !r.Bytes(out.descriptors[i].data(), 32)) {
      return fail();
    }
    if (out.descriptor_valid[i] > 1) {
      r.Fail("descriptor " + std::to_string(i) + " has a bad flag");
      return fail();
    }
  }
  if (version >= 3) {
    r.Section("keyframe images");
    if (!r.Count(&count, 9, "keyframe image")) return fail();
    if (count != 0 && count != map.num_keyframes()) {
      r.Fail(std::to_string(count) + " images for " + std::to_string(map.num_keyframes()) +
             " keyframes");
      return fail();
    }
    for (uint64_t k = 0; k < count; ++k) {
      uint64_t size = 0;
      if (!r.U64(&size)) return fail();
      if (size == 0 || size > kMaxImageBytes || size > r.remaining()) {
        r.Fail("image " + std::to_string(k) + " claims " + std::to_string(size) + " bytes, " +
               std::to_string(r.remaining()) + " are left");
        return fail();
      }
      std::string image(size, '\0');
      if (!r.Bytes(image.data(), size)) return fail();
      out.keyframe_images.push_back(std::move(image));
    }
  }
  if (!r.AtEnd()) {
    r.Fail("unexpected bytes after the last section");
    return fail();
  }
  *contents = std::move(out);
  return true;
}

bool ReadMapFile(const std::string& path, MapFileContents* contents, std::string* error) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    *error = path + ": not a map file (missing, or not a regular file)";
    return false;
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    *error = path + ": cannot open: " + std::strerror(errno);
    return false;
  }
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) {
    *error = path + ": read error";
    return false;
  }
  return DecodeMapFile(buffer.str(), path, contents, error);
}

}  // namespace rba
