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
  EXPECT_EQ(b.camera(0).params, a.camera(0).params);
}

TEST(MapFileTest, NewerTruncatedAndCorruptFilesAreRefusedByName) {
  const std::string bytes = Encode(Contents());
  MapFileContents loaded;
  loaded.keyframe_names = {"untouched"};
  std::string error;

  std::string newer = bytes;
  newer[8] = 2;  // Version 2.
  EXPECT_FALSE(DecodeMapFile(newer, "m.rbamap", &loaded, &error));
  EXPECT_EQ(error,
            "m.rbamap: map file version 2, but this build reads version 1 (the file is from a "
            "newer rba)");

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
}

}  // namespace
}  // namespace rba
