// A run that never gives up (issue 11): a sequence mapped in segments, one SlamSystem (one map)
// per segment.
//
// Frames go to the current segment. When it has not placed a frame for
// new_segment_after_seconds (by the frames' timestamps, so about a second of frames whatever
// the frame rate), a new segment starts: a fresh SlamSystem that initialises from two views of
// the frames that follow. While the current segment is lost or still initialising, every frame
// is also offered to the older segments, whose trackers are lost and so try to relocalise it
// (frontend/relocaliser.h); the first that places it becomes the current segment again (a
// segment that never initialised is dropped then). A segment keeps its own map, world frame and
// scale; the segments' frames are recorded as they were tracked, and RefineTrajectories places
// them again in the finished maps.
//
// Segments are joined (frontend/map_join.h) when they meet: now and then (join_every_frames)
// a frame placed in the current segment is placed in the current map and in every other segment's
// by their own relocalisers (neither tracker is disturbed), and when both place it the corners the
// two placements share give the Sim(3) between the maps. If it passes MapJoinOptions' checks,
// and the next try agrees (join_confirmations), the newer map is moved into the older one (its root
// hung under the older keyframe that placed the frame), the duplicate landmarks fused and the
// joined map adjusted; the run goes on in the older segment, whose trajectory then holds the newer
// one's frames too (each as tracked relative to its nearest keyframe, that keyframe as the joined
// adjustment left it). The newer segment keeps its own record (joined_to, joined_at_frame) and
// processes no more frames.
#ifndef FRONTEND_SEGMENTED_SLAM_H_
#define FRONTEND_SEGMENTED_SLAM_H_

#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "frontend/map_join.h"
#include "frontend/slam_options.h"
#include "frontend/slam_system.h"
#include "rba/camera.h"
#include "rba/map_adjuster.h"
#include "rba/stamped_pose.h"

namespace rba {

struct SegmentedSlamOptions {
  // A new segment starts after this long (seconds of timestamps) without a placed frame in the
  // current one, once it is initialised.
  double new_segment_after_seconds = 1.0;
  // Segments are joined when they meet (see above); not with SlamOptions::global_frame.
  bool join_segments = true;
  // A join is tried at each keyframe of the current segment, when it relocalises in an older
  // one, and otherwise every this many frames placed.
  int join_every_frames = 15;
  // A join is made only once this many later tries (of the same two segments, in a row) agree
  // with the first (JoinsAgree): one frame's view does not join two maps.
  int join_confirmations = 1;
  MapJoinOptions join;
  bool Check(std::string* error) const;
};

// One segment: its map and the frames it placed.
struct Segment {
  std::unique_ptr<SlamSystem> slam;
  int first_frame = -1;  // The caller's indices of the first and last frames placed in it.
  int last_frame = -1;
  // Every frame placed, as tracked (after RefineTrajectories: as refined), in the segment's
  // world frame.
  Trajectory trajectory;
  // The caller's frame indices of `trajectory`.
  std::vector<int> frame_indices;
  int joined_to = -1;        // The segment it was joined into (-1: none).
  int joined_at_frame = -1;  // The frame at which it was.
  MapJoin join;              // How (when joined_to >= 0).
};

struct SegmentedFrameResult {
  FrameResult frame;         // Of the segment that placed the frame, else of the current one.
  int segment = -1;          // The current segment after this frame (-1: none yet).
  bool new_segment = false;  // A new segment was started at this frame.
  // Placed by an older segment than the current one was (the current segment switched back).
  bool relocalised_in_older_segment = false;
  int joined = -1;  // The segment joined with the current one at this frame (-1: none).
};

class SegmentedSlam {
 public:
  // Each segment's SlamSystem is built from camera, slam_options and adjuster_factory (see
  // SlamSystem). CHECK-fails on invalid options; Create returns null with the reason instead.
  SegmentedSlam(const Camera& camera, const SlamOptions& slam_options,
                MapAdjusterFactory adjuster_factory, const SegmentedSlamOptions& options);
  static std::unique_ptr<SegmentedSlam> Create(const Camera& camera,
                                               const SlamOptions& slam_options,
                                               MapAdjusterFactory adjuster_factory,
                                               const SegmentedSlamOptions& options,
                                               std::string* error);

  // Before the first frame: the first segment starts from a saved map (SlamSystem::LoadMap)
  // instead of initialising, and is lost until a frame relocalises in it; after
  // new_segment_after_seconds without one, a new segment starts as after any loss, and the
  // saved map is still offered every frame while the current segment is lost.
  bool LoadMap(Map map, const std::vector<cv::Mat>& keyframe_images, std::string* error);

  // `frame_index` is the caller's number of the frame (recorded in the segments).
  SegmentedFrameResult ProcessFrame(const cv::Mat& gray, double timestamp, int frame_index);

  // The current segment forgets its pose (SlamSystem::ForgetPose).
  void ForgetPose();
  // Waits for every segment's mapping, then adjusts each initialised segment completely
  // (SlamSystem::FinalAdjustment); summaries[i] is segment i's (default for one not
  // initialised). False with the first failure's message; the others are still adjusted.
  bool FinalAdjustment(std::vector<AdjustmentSummary>* summaries, std::string* error);

  // After FinalAdjustment: every frame of each segment's trajectory placed again in its
  // finished map (SlamSystem::RefinedTrajectory, frontend/trajectory_refiner.h); a frame
  // without a record keeps its pose. Returns the refinements' totals (poses left empty).
  TrajectoryRefinement RefineTrajectories();

  // The segments so far: only initialised ones, except possibly the current (last) one.
  const std::vector<Segment>& segments() const { return segments_; }
  int current() const { return current_; }
  // The current segment's system (null before the first frame).
  SlamSystem* current_system() { return current_ < 0 ? nullptr : segments_[current_].slam.get(); }
  // The segment that placed the most frames (the first of equals; -1: no frame placed).
  int Largest() const;
  int frames_placed() const { return frames_placed_; }

 private:
  void StartSegment();
  // Records a placed frame in segment s.
  void Place(int s, const FrameResult& result, double timestamp, int frame_index);
  // After a placed frame: TryJoin when due (see join_every_frames), and the frame moved into
  // the joined segment's world.
  void JoinIfDue(const cv::Mat& gray, int frame_index, bool due, SegmentedFrameResult* out);
  // Joins the current segment with the first other segment that places the frame consistently;
  // the segment joined (-1: none).
  int TryJoin(const cv::Mat& gray, int frame_index);
  // Whether `join` of `older` and `newer` has had its confirmations (and records it otherwise).
  bool Confirmed(int older, int newer, const MapJoin& join, int frame_index);
  // Moves segment `newer` into `older` (see above).
  void Join(int older, int newer, const MapJoin& join, int frame_index);
  bool Joinable(int s) const;

  Camera camera_;
  SlamOptions slam_options_;
  MapAdjusterFactory adjuster_factory_;
  SegmentedSlamOptions options_;
  std::vector<Segment> segments_;
  int current_ = -1;
  // Of the current segment's last placed frame (of the first frame until one is placed).
  double last_placed_timestamp_ = 0.0;
  bool first_frame_seen_ = false;
  int frames_placed_ = 0;
  int frames_since_join_try_ = 0;
  // The join found at the last try, waiting for its confirmations.
  struct PendingJoin {
    int older = -1, newer = -1;
    int agreeing = 0;  // Later tries that agreed.
    MapJoin join;      // The latest.
  };
  PendingJoin pending_;
};

}  // namespace rba

#endif  // FRONTEND_SEGMENTED_SLAM_H_
