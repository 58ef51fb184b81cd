#include "frontend/saved_map.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <memory>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "frontend/slam_system.h"
#include "frontend/synthetic_renderer.h"
#include "rba/trajectory_io.h"
#include "test/support/explored_room.h"
#include "test/support/temp_dir_test.h"

namespace rba {
namespace {

constexpr int kFrames = test::ExploredRoom::kFrames;

// The exploration and its map saved.
struct Explored {
  const test::ExploredRoom& room = test::Exploration();
  const RenderOptions& render = room.render;
  const Trajectory& truth = room.truth;
  const SlamSystem* slam = room.slam.get();
  std::string bytes;
};

const Explored& Exploration() {
  static const Explored* explored = [] {
    auto* e = new Explored;
    std::string error;
    EXPECT_TRUE(EncodeMapFile(SavedMapContents(e->slam->frontend_map(), {}), &e->bytes, &error))
        << error;
    return e;
  }();
  return *explored;
}

class SavedMapTest : public test::TempDirTest {
 protected:
  SavedMap Read(const std::string& bytes) {
    const std::string path = WriteText("map.rbamap", bytes);
    SavedMap saved;
    std::string error;
    EXPECT_TRUE(ReadSavedMap(path, &saved, &error)) << error;
    return saved;
  }
};

// Loaded again, the map's side data (keyframe corners and descriptors, landmark patch sources,
// descriptors, observers) is what the run that built it had: it is rebuilt from the keyframe
// images and the measurements, not stored.
TEST_F(SavedMapTest, ALoadedMapHasTheSideDataOfTheRunThatBuiltIt) {
  const Explored& explored = Exploration();
  ASSERT_GE(explored.slam->map().num_keyframes(), 4u);
  SavedMap saved = Read(explored.bytes);
  ASSERT_EQ(saved.keyframe_images.size(), explored.slam->map().num_keyframes());
  SlamSystem loaded(explored.render.camera, SlamOptions());
  std::string error;
  ASSERT_TRUE(loaded.LoadMap(saved.contents.map, saved.keyframe_images, &error)) << error;
  EXPECT_TRUE(loaded.initialised());
  EXPECT_EQ(loaded.loaded_keyframes(), explored.slam->map().num_keyframes());
  const FrontendMap& a = explored.slam->frontend_map();
  const FrontendMap& b = loaded.frontend_map();
  for (KeyframeId k = 0; k < a.map().num_keyframes(); ++k) {
    ASSERT_EQ(b.image(k).corners.size(), a.image(k).corners.size()) << "keyframe " << k;
    EXPECT_EQ(b.image(k).descriptors.valid, a.image(k).descriptors.valid);
    EXPECT_EQ(b.map().T_root_keyframe(k).t, a.map().T_root_keyframe(k).t);
  }
  int compared = 0;
  for (LandmarkId l = 0; l < a.map().num_landmarks(); ++l) {
    EXPECT_EQ(b.observers(l), a.observers(l)) << "landmark " << l;
    EXPECT_EQ(b.source(l).keyframe, a.source(l).keyframe) << "landmark " << l;
    EXPECT_EQ(b.source(l).pixel, a.source(l).pixel) << "landmark " << l;
    EXPECT_EQ(b.source(l).level, a.source(l).level) << "landmark " << l;
    EXPECT_EQ(b.appearance(l).valid, a.appearance(l).valid) << "landmark " << l;
    if (a.appearance(l).valid) {
      EXPECT_EQ(b.appearance(l).descriptor.bits, a.appearance(l).descriptor.bits) << l;
      ++compared;
    }
  }
  EXPECT_GT(compared, 100);
  // Saved again, the same bytes.
  std::string bytes;
  ASSERT_TRUE(EncodeMapFile(SavedMapContents(b, {}), &bytes, &error)) << error;
  EXPECT_EQ(bytes, explored.bytes);
}

// A second pass over the room (other noise, the camera 3 cm higher) is not initialised but
// relocalised at its first frame and tracked in the saved map's world frame: with the
// similarity that aligns the first run to the truth, its poses are within a centimetre of it.
TEST_F(SavedMapTest, ASecondPassIsTrackedInTheSavedMapsWorldFrame) {
  const Explored& explored = Exploration();
  SavedMap saved = Read(explored.bytes);
  SlamSystem slam(explored.render.camera, SlamOptions());
  std::string error;
  ASSERT_TRUE(slam.LoadMap(saved.contents.map, saved.keyframe_images, &error)) << error;
  AteResult first;
  ASSERT_TRUE(
      ComputeAte(explored.slam->KeyframeTrajectory(), explored.truth, AteOptions(), &first, &error))
      << error;
  const SyntheticRoom room(explored.render);
  int tracked = 0;
  double worst = 0.0;
  for (int i = 20; i < kFrames; ++i) {
    Rigid3d T = explored.truth[i].T_world_camera;
    T.t.z() += 0.03;
    const FrameResult r = slam.ProcessFrame(room.Render(T, 1000 + i), i / 30.0);
    if (i == 20) {
      EXPECT_TRUE(r.relocalised) << r.message;
      EXPECT_FALSE(r.initialised_here);
    }
    if (!r.tracked) continue;
    ++tracked;
    const StampedPose aligned = first.alignment * StampedPose{0.0, r.T_world_camera};
    worst = std::max(worst, (aligned.T_world_camera.t - T.t).norm());
  }
  EXPECT_EQ(tracked, kFrames - 20);
  EXPECT_LT(worst, 0.01);
  EXPECT_GE(slam.map().num_keyframes(), slam.loaded_keyframes());
}

TEST_F(SavedMapTest, AMapThatDoesNotFitIsRefused) {
  const Explored& explored = Exploration();
  SavedMap saved = Read(explored.bytes);
  std::string error;
  {
    SlamSystem slam(explored.render.camera, SlamOptions());
    std::vector<cv::Mat> images = saved.keyframe_images;
    images.pop_back();
    EXPECT_FALSE(slam.LoadMap(saved.contents.map, images, &error));
    EXPECT_EQ(error, "the map has " + std::to_string(saved.keyframe_images.size()) +
                         " keyframes and " + std::to_string(images.size()) + " keyframe images");
    images = saved.keyframe_images;
    cv::resize(images[1], images[1], cv::Size(160, 120));
    EXPECT_FALSE(slam.LoadMap(saved.contents.map, images, &error));
    EXPECT_EQ(error,
              "keyframe 1's image is 160x120 with 1 channels; keyframe 0's is 320x240, and all "
              "must be 8-bit grayscale");
    EXPECT_FALSE(slam.initialised());
    ASSERT_TRUE(slam.LoadMap(saved.contents.map, saved.keyframe_images, &error)) << error;
    EXPECT_FALSE(slam.LoadMap(saved.contents.map, saved.keyframe_images, &error));
    EXPECT_EQ(error, "the system already has a map");
  }
  Camera other = explored.render.camera;
  other.params[3] += 2.0;
  SlamSystem slam(other, SlamOptions());
  EXPECT_FALSE(slam.LoadMap(saved.contents.map, saved.keyframe_images, &error));
  EXPECT_EQ(error, "the map's camera is not this sequence's: cy is 119.5 in the map, 121.5 here");

  // A map file without images (as version 2 wrote them) is refused by name.
  MapFileContents no_images;
  no_images.map = saved.contents.map;
  std::string bytes;
  ASSERT_TRUE(EncodeMapFile(no_images, &bytes, &error)) << error;
  const std::string path = WriteText("old.rbamap", bytes);
  SavedMap untouched;
  EXPECT_FALSE(ReadSavedMap(path, &untouched, &error));
  EXPECT_EQ(error, path + ": holds " + std::to_string(saved.keyframe_images.size()) +
                       " keyframes and no keyframe images (a map file from before version 3, or "
                       "not written by rba_reconstruct); localising against a map needs them: "
                       "write it again with this version");
  EXPECT_TRUE(untouched.keyframe_images.empty());
}

}  // namespace
}  // namespace rba
