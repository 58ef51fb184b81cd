#include "rba/map_file.h"

#include <gtest/gtest.h>

#include <string>

#include "rba/synthetic_scene.h"

namespace rba {
namespace {

MapFileContents Contents() {
  SyntheticSceneOptions options;
  options.num_keyframes = 12;
  options.tree.max_children = 2;  // A deep tree.
  SyntheticScene scene;
  std::string error;
  EXPECT_TRUE(GenerateSyntheticScene(options, &scene, &error)) << error;
  MapFileContents contents;
  contents.map = scene.map;
  contents.map.mutable_measurement(5).outlier = true;
  contents.map.RemoveLandmarks({3});
  contents.map.mutable_timestamp(2) = 1403715273.262142976;
  for (KeyframeId k = 0; k < contents.map.num_keyframes(); ++k) {
    contents.keyframe_names.push_back("images/" + std::to_string(k) + ".png");
  }
  contents.descriptors.resize(contents.map.num_landmarks());
  contents.descriptor_valid.resize(contents.map.num_landmarks());
  for (size_t i = 0; i < contents.descriptors.size(); ++i) {
    contents.descriptor_valid[i] = i % 3 != 0;
    for (int b = 0; b < 32; ++b) contents.descriptors[i][b] = static_cast<uint8_t>(i * 7 + b);
  }
  // Bytes that are no image: rba stores them as they are and never decodes them.
  for (KeyframeId k = 0; k < contents.map.num_keyframes(); ++k) {
    contents.keyframe_images.push_back(std::string("\x89PNG\0", 5) + std::to_string(k * k));
  }
  return contents;
}

std::string Encode(const MapFileContents& contents) {
  std::string bytes, error;
  EXPECT_TRUE(EncodeMapFile(contents, &bytes, &error)) << error;
  return bytes;
}

TEST(MapFileTest, SaveLoadSaveGivesTheSameBytesAndTheSameMap) {
  const MapFileContents contents = Contents();
  const std::string bytes = Encode(contents);
  MapFileContents loaded;
  std::string error;
  ASSERT_TRUE(DecodeMapFile(bytes, "map.rbamap", &loaded, &error)) << error;
  EXPECT_EQ(Encode(loaded), bytes);
  const Map& a = contents.map;
  const Map& b = loaded.map;
  ASSERT_EQ(b.num_keyframes(), a.num_keyframes());
  ASSERT_EQ(b.num_landmarks(), a.num_landmarks());
  ASSERT_EQ(b.num_measurements(), a.num_measurements());
  for (KeyframeId k = 0; k < a.num_keyframes(); ++k) {
    EXPECT_EQ(b.keyframe(k).parent, a.keyframe(k).parent);
    EXPECT_EQ(b.keyframe(k).twist_parent_keyframe, a.keyframe(k).twist_parent_keyframe);
    EXPECT_EQ(b.keyframe(k).depth, a.keyframe(k).depth);
    EXPECT_EQ(b.keyframe(k).timestamp, a.keyframe(k).timestamp);
  }
  EXPECT_TRUE(b.landmark(3).removed);
  EXPECT_EQ(b.landmark(7).position, a.landmark(7).position);
  for (size_t m = 0; m < a.num_measurements(); ++m) {
    EXPECT_EQ(b.measurements()[m].outlier, a.measurements()[m].outlier);
    EXPECT_EQ(b.measurements()[m].pixel, a.measurements()[m].pixel);
  }
  EXPECT_EQ(loaded.keyframe_names, contents.keyframe_names);
  EXPECT_EQ(loaded.descriptors, contents.descriptors);
  EXPECT_EQ(loaded.descriptor_valid, contents.descriptor_valid);
  EXPECT_EQ(loaded.keyframe_images, contents.keyframe_images);
  EXPECT_EQ(b.camera(0).params, a.camera(0).params);
}

// Sets a little-endian value in a file's bytes.
void Put(std::string* bytes, size_t at, uint64_t value, int size) {
  for (int i = 0; i < size; ++i) (*bytes)[at + i] = static_cast<char>(value >> (8 * i));
}

// Header: 8 bytes of signature, the version (4), the body's size (8).
constexpr size_t kVersionAt = 8, kBodySizeAt = 12;

// After an edit of the body: its size and the checksum (FNV-1a over everything before it).
void Reseal(std::string* bytes, uint64_t body_size) {
  Put(bytes, kBodySizeAt, body_size, 8);
  uint64_t hash = 14695981039346656037ull;
  for (size_t i = 0; i + 8 < bytes->size(); ++i) {
    hash ^= static_cast<uint8_t>((*bytes)[i]);
    hash *= 1099511628211ull;
  }
  Put(bytes, bytes->size() - 8, hash, 8);
}

uint64_t BodySize(const std::string& bytes) {
  uint64_t body_size = 0;
  for (int i = 0; i < 8; ++i)
    body_size |= uint64_t{static_cast<uint8_t>(bytes[kBodySizeAt + i])} << (8 * i);
  return body_size;
}

// A version 2 file is today's without the keyframe images section (its count, 8 bytes, when
// there are none): it loads without images.
TEST(MapFileTest, ReadsVersionTwoFilesWithoutImages) {
  MapFileContents contents = Contents();
  contents.keyframe_images.clear();
  std::string bytes = Encode(contents);
  const uint64_t body_size = BodySize(bytes);
  Put(&bytes, kVersionAt, 2, 4);
  bytes.erase(bytes.size() - 16, 8);
  Reseal(&bytes, body_size - 8);
  MapFileContents loaded;
  std::string error;
  ASSERT_TRUE(DecodeMapFile(bytes, "v2.rbamap", &loaded, &error)) << error;
  EXPECT_TRUE(loaded.keyframe_images.empty());
  EXPECT_EQ(loaded.map.num_measurements(), contents.map.num_measurements());
  EXPECT_EQ(Encode(loaded), Encode(contents));  // Saved again: today's version.
}

// Version 1 stored the pinhole camera with 8 parameters (no k3) and had no images: such a file
// still loads, k3 = 0.
TEST(MapFileTest, ReadsVersionOneFilesWithoutK3) {
  MapFileContents contents = Contents();
  contents.keyframe_images.clear();
  ASSERT_EQ(contents.map.camera(0).params.size(), 9u);
  ASSERT_EQ(contents.map.camera(0).params[8], 0.0);
  std::string bytes = Encode(contents);
  // The body opens with the camera count (8), the first camera's model (4), its parameter
  // count (4), its parameters.
  constexpr size_t kNumParams = 32, kK3 = 36 + 8 * 8;
  const uint64_t body_size = BodySize(bytes);
  Put(&bytes, kVersionAt, 1, 4);
  Put(&bytes, kNumParams, 8, 4);
  bytes.erase(bytes.size() - 16, 8);  // The images' count.
  bytes.erase(kK3, 8);
  Reseal(&bytes, body_size - 16);

  MapFileContents loaded;
  std::string error;
  ASSERT_TRUE(DecodeMapFile(bytes, "v1.rbamap", &loaded, &error)) << error;
  EXPECT_EQ(loaded.map.camera(0).params, contents.map.camera(0).params);
  EXPECT_EQ(loaded.map.num_measurements(), contents.map.num_measurements());
  EXPECT_EQ(Encode(loaded), Encode(contents));  // Saved again: today's version.
}

TEST(MapFileTest, NewerTruncatedAndCorruptFilesAreRefusedByName) {
  const std::string bytes = Encode(Contents());
  MapFileContents loaded;
  loaded.keyframe_names = {"untouched"};
  std::string error;

  std::string newer = bytes;
  newer[8] = static_cast<char>(kMapFileVersion + 1);
  EXPECT_FALSE(DecodeMapFile(newer, "m.rbamap", &loaded, &error));
  EXPECT_EQ(error, "m.rbamap: map file version " + std::to_string(kMapFileVersion + 1) +
                       ", but this build reads version " + std::to_string(kMapFileVersion) +
                       " (the file is from a newer rba)");

  EXPECT_FALSE(DecodeMapFile(bytes.substr(0, bytes.size() / 2), "m.rbamap", &loaded, &error));
  EXPECT_EQ(error.rfind("m.rbamap: truncated: ", 0), 0u) << error;
  EXPECT_FALSE(DecodeMapFile(bytes.substr(0, 10), "m.rbamap", &loaded, &error));
  EXPECT_EQ(error, "m.rbamap: truncated at byte 8 (in header)");

  std::string flipped = bytes;
  flipped[bytes.size() / 2] ^= 0x10;
  EXPECT_FALSE(DecodeMapFile(flipped, "m.rbamap", &loaded, &error));
  EXPECT_EQ(error, "m.rbamap: corrupt: the checksum does not match the contents");

  EXPECT_FALSE(DecodeMapFile("P1\n2 2\n", "m.rbamap", &loaded, &error));
  EXPECT_EQ(error, "m.rbamap: not an rba map file (no 'RBAMAP' signature)");
  EXPECT_FALSE(DecodeMapFile(bytes + "x", "m.rbamap", &loaded, &error));
  EXPECT_EQ(error, "m.rbamap: 1 unexpected bytes after the checksum");
  EXPECT_EQ(loaded.keyframe_names, std::vector<std::string>{"untouched"});

  EXPECT_FALSE(ReadMapFile("/dev/zero", &loaded, &error));
  EXPECT_EQ(error, "/dev/zero: not a map file (missing, or not a regular file)");
}

TEST(MapFileTest, MismatchedNamesOrDescriptorsAreNotWritten) {
  MapFileContents contents = Contents();
  contents.keyframe_names.pop_back();
  std::string bytes, error;
  EXPECT_FALSE(EncodeMapFile(contents, &bytes, &error));
  EXPECT_EQ(error, "map file: 11 names for 12 keyframes");
  contents = Contents();
  contents.descriptor_valid.pop_back();
  EXPECT_FALSE(EncodeMapFile(contents, &bytes, &error));
  EXPECT_EQ(error, "map file: descriptors must be none or one per landmark");
  contents = Contents();
  contents.keyframe_images.resize(3);
  EXPECT_FALSE(EncodeMapFile(contents, &bytes, &error));
  EXPECT_EQ(error, "map file: 3 images for 12 keyframes");
}

// An image that claims more bytes than the file holds is refused by name, not allocated.
TEST(MapFileTest, AnImageLongerThanTheFileIsRefused) {
  MapFileContents contents = Contents();
  contents.keyframe_images.assign(contents.map.num_keyframes(), "");
  for (std::string& image : contents.keyframe_images) image = "abc";
  std::string bytes = Encode(contents);
  // The last image: its size (8), its 3 bytes, then the checksum (8).
  Put(&bytes, bytes.size() - 8 - 3 - 8, 1000, 8);
  Reseal(&bytes, BodySize(bytes));
  MapFileContents loaded;
  std::string error;
  EXPECT_FALSE(DecodeMapFile(bytes, "m.rbamap", &loaded, &error));
  EXPECT_EQ(error, "m.rbamap: image 11 claims 1000 bytes, 3 are left (in keyframe images)");
}

}  // namespace
}  // namespace rba
