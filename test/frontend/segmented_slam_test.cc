#include "frontend/segmented_slam.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <string>
#include <vector>

#include "frontend/synthetic_renderer.h"
#include "rba/trajectory_io.h"
#include "test/support/join_error.h"

namespace rba {
namespace {

constexpr int kWidth = 320, kHeight = 240;
constexpr int kBefore = 90;  // Frames of the exploration before the blank stretch,
constexpr int kBlank = 45;   // blank frames (1.5 s at 30 Hz),
constexpr int kAfter = 90;   // frames looking outwards at the walls after it,
constexpr int kReturn = 50;  // and, after a second blank stretch, exploration frames 40-89.
constexpr int kReturnStart = kBefore + kBlank + kAfter + kBlank;

// The rendered room at 320 x 240 (1 grey level of noise): the exploration (looking inwards at
// the boxes), black frames, the start of the long walk (looking outwards at the walls, a view
// the exploration never had), black frames again, then the exploration's frames 40-89 again,
// with timestamps at 30 Hz throughout.
struct BlankSequence {
  RenderOptions render;
  Trajectory truth;  // Of the rendered frames (none for the blank ones).
  std::vector<cv::Mat> images;
  std::vector<double> timestamps;
};

const BlankSequence& Blank() {
  static const BlankSequence* sequence = [] {
    auto* s = new BlankSequence;
    s->render = DefaultRenderOptions(kWidth, kHeight);
    s->render.noise_sigma = 1.0;
    const SyntheticRoom room(s->render);
    const Trajectory explore = MakeTrajectory(RenderScenario::kExplore, kBefore);
    const Trajectory walls = MakeTrajectory(RenderScenario::kLong, kAfter);
    for (int i = 0; i < kReturnStart + kReturn; ++i) {
      const double t = i / 30.0;
      s->timestamps.push_back(t);
      const Rigid3d* T = nullptr;
      if (i < kBefore) {
        T = &explore[i].T_world_camera;
      } else if (i >= kBefore + kBlank && i < kBefore + kBlank + kAfter) {
        T = &walls[i - kBefore - kBlank].T_world_camera;
      } else if (i >= kReturnStart) {
        T = &explore[40 + i - kReturnStart].T_world_camera;
      }
      if (T == nullptr) {
        s->images.push_back(cv::Mat::zeros(kHeight, kWidth, CV_8UC1));
      } else {
        s->images.push_back(room.Render(*T, i));
        s->truth.push_back({t, *T});
      }
    }
    return s;
  }();
  return *sequence;
}

// Every join brings the segments' ground-truth-aligned trajectories within 5% of the path
// length of each other (the "no wrong join").
void ExpectJoinsRight(const SegmentedSlam& slam, const Trajectory& truth) {
  const double length = test::PathLength(truth);
  for (size_t s = 0; s < slam.segments().size(); ++s) {
    if (slam.segments()[s].joined_to < 0) continue;
    double rmse = 0.0;
    std::string error;
    ASSERT_TRUE(test::JoinError(slam, static_cast<int>(s), truth, &rmse, &error)) << error;
    std::printf("segment %zu joined %.3f m from the truth, path %.2f m\n", s, rmse, length);
    EXPECT_LT(rmse, 0.05 * length) << "segment " << s << ", path " << length << " m";
  }
}

TEST(SegmentedSlamTest, CreateRefusesBadOptions) {
  const RenderOptions render;
  SegmentedSlamOptions options;
  options.new_segment_after_seconds = 0.0;
  std::string error;
  EXPECT_EQ(SegmentedSlam::Create(render.camera, SlamOptions(), nullptr, options, &error), nullptr);
  EXPECT_EQ(error, "new_segment_after_seconds must be finite and > 0, got 0.000000");
  options = SegmentedSlamOptions();
  options.join_every_frames = 0;
  EXPECT_EQ(SegmentedSlam::Create(render.camera, SlamOptions(), nullptr, options, &error), nullptr);
  EXPECT_EQ(error, "join_every_frames must be >= 1, got 0");
  options = SegmentedSlamOptions();
  options.join_confirmations = -1;
  EXPECT_EQ(SegmentedSlam::Create(render.camera, SlamOptions(), nullptr, options, &error), nullptr);
  EXPECT_EQ(error, "join_confirmations must be >= 0, got -1");
  options = SegmentedSlamOptions();
  options.join.min_pairs = 2;
  EXPECT_EQ(SegmentedSlam::Create(render.camera, SlamOptions(), nullptr, options, &error), nullptr);
  EXPECT_EQ(error, "map join min_pairs must be >= 3, got 2");
  SlamOptions slam;
  slam.max_verify_distance = 300;
  EXPECT_EQ(SegmentedSlam::Create(render.camera, slam, nullptr, SegmentedSlamOptions(), &error),
            nullptr);
  EXPECT_EQ(error, "max_verify_distance must be in [0, 256], got 300");
}

// After a second of blank frames a new segment starts, initialises on the walls and tracks
// them; the first segment keeps the frames before the blank stretch. After the second blank
// stretch the first segment relocalises the returning camera (the third segment, still
// initialising, is dropped) and places every frame from there. Each segment's own
// Sim(3)-aligned trajectory is within 3 cm of the truth.
TEST(SegmentedSlamTest, BlankFramesStartANewSegment) {
  const BlankSequence& sequence = Blank();
  std::string error;
  std::unique_ptr<SegmentedSlam> slam = SegmentedSlam::Create(
      sequence.render.camera, SlamOptions(), nullptr, SegmentedSlamOptions(), &error);
  ASSERT_NE(slam, nullptr) << error;
  std::vector<int> new_segment_at;
  int returned_at = -1;
  for (size_t i = 0; i < sequence.images.size(); ++i) {
    const SegmentedFrameResult r =
        slam->ProcessFrame(sequence.images[i], sequence.timestamps[i], static_cast<int>(i));
    if (r.new_segment) new_segment_at.push_back(static_cast<int>(i));
    if (r.relocalised_in_older_segment) {
      EXPECT_EQ(returned_at, -1) << "relocalised in an older segment again at frame " << i;
      returned_at = static_cast<int>(i);
      EXPECT_EQ(r.segment, 0);
      EXPECT_TRUE(r.frame.relocalised);
    }
    EXPECT_EQ(r.segment, slam->current());
  }
  ASSERT_EQ(slam->segments().size(), 2u);
  // One second (30 frames) after the last frame placed before each blank stretch.
  ASSERT_EQ(new_segment_at.size(), 2u);
  EXPECT_EQ(new_segment_at[0], kBefore - 1 + 30);
  EXPECT_EQ(new_segment_at[1], kBefore + kBlank + kAfter - 1 + 30);
  EXPECT_EQ(returned_at, kReturnStart);
  const Segment& first = slam->segments()[0];
  const Segment& second = slam->segments()[1];
  EXPECT_LT(first.first_frame, 30);
  EXPECT_EQ(first.last_frame, kReturnStart + kReturn - 1);
  EXPECT_GE(second.first_frame, kBefore + kBlank);
  EXPECT_LT(second.first_frame, kBefore + kBlank + 30);
  EXPECT_EQ(second.last_frame, kBefore + kBlank + kAfter - 1);
  // Every frame with an image after each segment's initialisation is placed.
  EXPECT_EQ(first.trajectory.size(), static_cast<size_t>(kBefore - first.first_frame + kReturn));
  EXPECT_EQ(second.trajectory.size(),
            static_cast<size_t>(second.last_frame - second.first_frame + 1));
  EXPECT_EQ(slam->frames_placed(),
            static_cast<int>(first.trajectory.size() + second.trajectory.size()));
  EXPECT_EQ(slam->Largest(), first.trajectory.size() >= second.trajectory.size() ? 0 : 1);
  for (const Segment& segment : slam->segments()) {
    EXPECT_EQ(segment.joined_to, -1);
    AteResult ate;
    ASSERT_TRUE(ComputeAte(segment.trajectory, sequence.truth, AteOptions(), &ate, &error))
        << error;
    EXPECT_LT(ate.rmse, 0.03);
  }
  std::vector<AdjustmentSummary> summaries;
  ASSERT_TRUE(slam->FinalAdjustment(&summaries, &error)) << error;
  ASSERT_EQ(summaries.size(), 2u);
  EXPECT_GT(summaries[1].num_residuals, 0);
}

// The kidnap scenario as rba_render renders it (640 x 480): the first segment loses the camera at
// the jump (frame 120);
// a second starts a second after and initialises on the unseen wall, tracks the camera through
// the half turn and back into the first segment's places, and is joined into the first there.
// One map at the end holds every frame placed, and its trajectory's ATE is within twice that of
// the same places played without the jump (frames 120-479). (At 320 x 240 the second segment
// loses the camera in the half turn, where it turns with almost no translation, and the first
// places it again only after that: no frame is placed in both maps, BENCHMARKS.md.)
TEST(SegmentedSlamTest, KidnappedCameraGetsASegmentThatIsJoinedIntoTheFirst) {
  RenderOptions render = DefaultRenderOptions(640, 480);
  render.noise_sigma = 1.0;
  const SyntheticRoom room(render);
  const Trajectory truth = MakeTrajectory(RenderScenario::kKidnap);
  std::vector<cv::Mat> images;
  for (size_t i = 0; i < truth.size(); ++i)
    images.push_back(room.Render(truth[i].T_world_camera, i));
  std::string error;
  std::unique_ptr<SegmentedSlam> slam =
      SegmentedSlam::Create(render.camera, SlamOptions(), nullptr, SegmentedSlamOptions(), &error);
  ASSERT_NE(slam, nullptr) << error;
  int joined_at = -1;
  std::vector<int> segment_of(truth.size(), -1);
  for (size_t i = 0; i < truth.size(); ++i) {
    const SegmentedFrameResult r =
        slam->ProcessFrame(images[i], truth[i].timestamp, static_cast<int>(i));
    if (r.frame.tracked) segment_of[i] = r.segment;
    if (r.joined >= 0) {
      EXPECT_EQ(joined_at, -1) << "joined again at frame " << i;
      joined_at = static_cast<int>(i);
    }
  }
  ASSERT_EQ(slam->segments().size(), 2u);
  const Segment& first = slam->segments()[0];
  const Segment& second = slam->segments()[1];
  EXPECT_LT(first.first_frame, 30);
  EXPECT_GE(second.first_frame, 150);  // A second after the jump at frame 120, and
  EXPECT_LT(second.first_frame, 190);  // within 40 frames of it.
  std::printf("second segment %d-%d, joined at frame %d\n", second.first_frame, second.last_frame,
              joined_at);
  // One map: the second joined into the first, on the way back (the half turn ends at frame
  // 359), holding every frame placed.
  EXPECT_EQ(second.joined_to, 0);
  EXPECT_EQ(second.joined_at_frame, joined_at);
  EXPECT_GT(joined_at, 300);
  EXPECT_EQ(slam->Largest(), 0);
  EXPECT_EQ(static_cast<int>(first.trajectory.size()), slam->frames_placed());
  EXPECT_EQ(first.last_frame, 479);
  // Every frame from the second segment's initialisation on is placed (and the first's).
  for (int i = second.first_frame; i < 480; ++i) EXPECT_GE(segment_of[i], 0) << "frame " << i;
  EXPECT_GE(slam->frames_placed(), 420);
  AteResult joined;
  ASSERT_TRUE(ComputeAte(first.trajectory, truth, AteOptions(), &joined, &error)) << error;
  ExpectJoinsRight(*slam, truth);

  // The same places without the jump.
  std::unique_ptr<SegmentedSlam> straight =
      SegmentedSlam::Create(render.camera, SlamOptions(), nullptr, SegmentedSlamOptions(), &error);
  for (size_t i = 120; i < truth.size(); ++i) {
    straight->ProcessFrame(images[i], truth[i].timestamp, static_cast<int>(i));
  }
  ASSERT_EQ(straight->segments().size(), 1u);
  AteResult reference;
  ASSERT_TRUE(
      ComputeAte(straight->segments()[0].trajectory, truth, AteOptions(), &reference, &error))
      << error;
  std::printf("joined ATE %.4f m over %zu frames, straight %.4f m over %zu\n", joined.rmse,
              first.trajectory.size(), reference.rmse, straight->segments()[0].trajectory.size());
  EXPECT_LT(joined.rmse, 2.0 * reference.rmse)
      << "joined " << joined.rmse << " m, straight " << reference.rmse << " m";
  EXPECT_LT(joined.rmse, 0.03);
}

// The rendered exploration at 320 x 240 (1 grey level of noise), cut and played out of order:
// its second half (frames 150-299), a second and a half of black frames, then the whole of it
// from the start (frames 0-299), at 30 Hz throughout. The first segment maps the second half;
// a second starts in the black frames and initialises on the first half, which the first never
// saw, and tracks on into the second half.
struct SplitSequence {
  RenderOptions render;
  Trajectory truth;
  std::vector<cv::Mat> images;
  std::vector<double> timestamps;
};

const SplitSequence& Split() {
  static const SplitSequence* sequence = [] {
    auto* s = new SplitSequence;
    s->render = DefaultRenderOptions(kWidth, kHeight);
    s->render.noise_sigma = 1.0;
    const SyntheticRoom room(s->render);
    const Trajectory explore = MakeTrajectory(RenderScenario::kExplore, 300);
    std::vector<int> frames;
    for (int i = 150; i < 300; ++i) frames.push_back(i);
    for (int i = 0; i < kBlank; ++i) frames.push_back(-1);
    for (int i = 0; i < 300; ++i) frames.push_back(i);
    for (size_t k = 0; k < frames.size(); ++k) {
      const double t = k / 30.0;
      s->timestamps.push_back(t);
      if (frames[k] < 0) {
        s->images.push_back(cv::Mat::zeros(kHeight, kWidth, CV_8UC1));
      } else {
        s->images.push_back(room.Render(explore[frames[k]].T_world_camera, frames[k]));
        s->truth.push_back({t, explore[frames[k]].T_world_camera});
      }
    }
    return s;
  }();
  return *sequence;
}

// Once the second segment's camera reaches the places the first mapped, the two are joined:
// one map at the end (the first), holding every frame either placed, in the first's world, and
// the second's join puts it where it belongs. The joined trajectory's ATE is within twice that
// of a run over the same 300 frames played straight.
TEST(SegmentedSlamTest, SegmentsThatMeetAreJoined) {
  const SplitSequence& sequence = Split();
  std::string error;
  std::unique_ptr<SegmentedSlam> slam = SegmentedSlam::Create(
      sequence.render.camera, SlamOptions(), nullptr, SegmentedSlamOptions(), &error);
  ASSERT_NE(slam, nullptr) << error;
  int joined_at = -1;
  for (size_t i = 0; i < sequence.images.size(); ++i) {
    const SegmentedFrameResult r =
        slam->ProcessFrame(sequence.images[i], sequence.timestamps[i], static_cast<int>(i));
    if (r.joined >= 0) {
      EXPECT_EQ(joined_at, -1) << "joined again at frame " << i;
      joined_at = static_cast<int>(i);
      EXPECT_EQ(r.segment, 0);
    }
    EXPECT_EQ(r.segment, slam->current());
  }
  ASSERT_EQ(slam->segments().size(), 2u);
  const Segment& first = slam->segments()[0];
  const Segment& second = slam->segments()[1];
  EXPECT_EQ(second.joined_to, 0);
  EXPECT_EQ(second.joined_at_frame, joined_at);
  EXPECT_EQ(first.joined_to, -1);
  EXPECT_EQ(slam->current(), 0);
  EXPECT_EQ(slam->Largest(), 0);
  // The second segment starts in the black frames and is joined once it nears the second half.
  EXPECT_GE(second.first_frame, 150 + kBlank);
  EXPECT_GT(joined_at, second.first_frame);
  // The first segment's trajectory holds both segments' frames, once each, in order, and the
  // frames after the join.
  EXPECT_EQ(static_cast<int>(first.trajectory.size()), slam->frames_placed());
  for (size_t i = 1; i < first.frame_indices.size(); ++i) {
    EXPECT_LT(first.frame_indices[i - 1], first.frame_indices[i]);
  }
  EXPECT_EQ(first.last_frame, static_cast<int>(sequence.images.size()) - 1);
  EXPECT_GE(slam->frames_placed(), 400);

  AteResult joined;
  ASSERT_TRUE(ComputeAte(first.trajectory, sequence.truth, AteOptions(), &joined, &error)) << error;
  // The same places played straight.
  std::unique_ptr<SegmentedSlam> straight = SegmentedSlam::Create(
      sequence.render.camera, SlamOptions(), nullptr, SegmentedSlamOptions(), &error);
  const Trajectory explore = MakeTrajectory(RenderScenario::kExplore, 300);
  const SyntheticRoom room(sequence.render);
  for (int i = 0; i < 300; ++i) {
    straight->ProcessFrame(room.Render(explore[i].T_world_camera, i), explore[i].timestamp, i);
  }
  ASSERT_EQ(straight->segments().size(), 1u);
  AteResult reference;
  ASSERT_TRUE(
      ComputeAte(straight->segments()[0].trajectory, explore, AteOptions(), &reference, &error))
      << error;
  EXPECT_LT(joined.rmse, 2.0 * reference.rmse)
      << "joined " << joined.rmse << " m, straight " << reference.rmse << " m";
  ExpectJoinsRight(*slam, sequence.truth);

  // The final adjustment adjusts the joined map, not the segment joined into it.
  std::vector<AdjustmentSummary> summaries;
  ASSERT_TRUE(slam->FinalAdjustment(&summaries, &error)) << error;
  EXPECT_GT(summaries[0].num_residuals, 0);
  EXPECT_EQ(summaries[1].num_residuals, 0);
}

// The other way round: the older segment is current and the newer one lost. The exploration
// at 320 x 240: frames 150-299 (the first segment), black frames, frames 0-140 (a second
// segment, which never reaches the first one's places), black frames again, then frames 299
// down to 60, played backwards: the first segment relocalises the camera at frame 299, tracks it
// back past its own start into the places the second mapped, and absorbs the second (the
// first's tracker goes on undisturbed).
TEST(SegmentedSlamTest, TheCurrentSegmentAbsorbsALostOneItMeets) {
  RenderOptions render = DefaultRenderOptions(kWidth, kHeight);
  render.noise_sigma = 1.0;
  const SyntheticRoom room(render);
  const Trajectory explore = MakeTrajectory(RenderScenario::kExplore, 300);
  std::vector<int> frames;
  for (int i = 150; i < 300; ++i) frames.push_back(i);
  frames.insert(frames.end(), kBlank, -1);
  for (int i = 0; i <= 140; ++i) frames.push_back(i);
  frames.insert(frames.end(), kBlank, -1);
  for (int i = 299; i >= 60; --i) frames.push_back(i);
  Trajectory truth;
  std::string error;
  std::unique_ptr<SegmentedSlam> slam =
      SegmentedSlam::Create(render.camera, SlamOptions(), nullptr, SegmentedSlamOptions(), &error);
  ASSERT_NE(slam, nullptr) << error;
  int joined_at = -1;
  std::vector<int> segment_of(frames.size(), -1);
  for (size_t k = 0; k < frames.size(); ++k) {
    const double t = k / 30.0;
    cv::Mat image = cv::Mat::zeros(kHeight, kWidth, CV_8UC1);
    if (frames[k] >= 0) {
      image = room.Render(explore[frames[k]].T_world_camera, frames[k]);
      truth.push_back({t, explore[frames[k]].T_world_camera});
    }
    const SegmentedFrameResult r = slam->ProcessFrame(image, t, static_cast<int>(k));
    if (r.frame.tracked) segment_of[k] = r.segment;
    if (r.joined >= 0) {
      EXPECT_EQ(joined_at, -1) << "joined again at frame " << k;
      joined_at = static_cast<int>(k);
      EXPECT_EQ(r.joined, 1);
      EXPECT_EQ(r.segment, 0);
      EXPECT_FALSE(r.frame.initialised_here);
    }
  }
  ASSERT_EQ(slam->segments().size(), 2u);
  const Segment& first = slam->segments()[0];
  const Segment& second = slam->segments()[1];
  EXPECT_EQ(second.joined_to, 0);
  EXPECT_EQ(second.joined_at_frame, joined_at);
  // The join comes on the way back, after the second segment's last frame.
  EXPECT_GT(joined_at, second.last_frame);
  const int back = 150 + kBlank + 141 + kBlank;  // The first frame of the way back.
  EXPECT_GT(joined_at, back);
  // Every frame of the way back from the relocalisation on is placed, in the first segment.
  int relocalised_at = -1;
  for (int k = back; k < static_cast<int>(frames.size()); ++k) {
    if (relocalised_at < 0 && segment_of[k] == 0) relocalised_at = k;
    if (relocalised_at >= 0) {
      EXPECT_EQ(segment_of[k], 0) << "frame " << k;
    }
  }
  EXPECT_GE(relocalised_at, back);
  EXPECT_LT(relocalised_at, back + 5);
  EXPECT_EQ(static_cast<int>(first.trajectory.size()), slam->frames_placed());
  AteResult joined;
  ASSERT_TRUE(ComputeAte(first.trajectory, truth, AteOptions(), &joined, &error)) << error;
  EXPECT_LT(joined.rmse, 0.03);
  ExpectJoinsRight(*slam, truth);
}

}  // namespace
}  // namespace rba
