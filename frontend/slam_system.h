// A PTAM-style monocular SLAM frontend on the relative-frame map (paper, section 3): automatic
// two-view initialisation, frame-by-frame tracking against the map, keyframe selection, and new
// landmarks by epipolar search against the spatially nearest keyframe, in the relative or the
// global frame.
//
// The map is adjusted through the MapAdjuster seam (rba/map_adjuster.h): the system grows the
// map and tells an adjuster about each new keyframe; the strategy is the adjuster's. A caller
// picks it with a MapAdjusterFactory; without one it is PTAM's (frontend/ptam_adjuster.h: a
// local adjustment of the new keyframe and its nearest neighbours, and periodic full ones, from
// the fields of SlamOptions below). split_map/ provides SCISM and submapping, the tools choose.
// The keyframes of the initial map (two-view or seeded) are not announced; every later keyframe
// is announced once, in order, after its keyframe search and triangulation.
//
// Frames are processed in order by ProcessFrame. With threaded_mapping, new keyframes are
// mapped (searched for existing landmarks, new landmarks triangulated, handed to the adjuster)
// in a mapping thread while tracking goes on, as PTAM does; the adjuster is then built with the
// map's mutex (it may run threads of its own) and the hand-over is described beside the mutex
// below; the map may then already hold the keyframes queued behind the one announced (the
// tracker adds a keyframe to the map when it makes it; the mapping thread announces it once it
// is searched and triangulated). Without it, each keyframe is mapped right after the frame that
// made it and the adjuster is sequential, so a run is deterministic when the adjuster is (the
// tests' mode).
#ifndef FRONTEND_SLAM_SYSTEM_H_
#define FRONTEND_SLAM_SYSTEM_H_

#include <condition_variable>
#include <deque>
#include <memory>
#include <mutex>
#include <opencv2/core.hpp>
#include <string>
#include <thread>
#include <vector>

#include "frontend/frontend_map.h"
#include "frontend/initializer.h"
#include "frontend/keyframe_inserter.h"
#include "frontend/map_join.h"
#include "frontend/relocaliser.h"
#include "frontend/slam_options.h"
#include "frontend/tracker.h"
#include "frontend/trajectory_refiner.h"
#include "frontend/two_view_initializer.h"
#include "rba/bundle_adjuster.h"
#include "rba/keyframe_tree.h"
#include "rba/map.h"
#include "rba/map_adjuster.h"
#include "rba/stamped_pose.h"

namespace rba {

class SlamSystem {
 public:
  // `adjuster_factory` builds the mapping strategy on the system's map (with its mutex when
  // options.threaded_mapping, null otherwise); null: PTAM's, from `options`. CHECK-fails on
  // invalid options or camera; Create returns null with the reason instead (for options from
  // outside). The factory must return an adjuster (build it with CreateAdjuster from options
  // checked beforehand).
  SlamSystem(const Camera& camera, const SlamOptions& options,
             MapAdjusterFactory adjuster_factory = nullptr);
  static std::unique_ptr<SlamSystem> Create(const Camera& camera, const SlamOptions& options,
                                            MapAdjusterFactory adjuster_factory,
                                            std::string* error);
  // Stops the mapping thread, then the adjuster (and its threads), before the map goes.
  ~SlamSystem();
  SlamSystem(const SlamSystem&) = delete;
  SlamSystem& operator=(const SlamSystem&) = delete;

  FrameResult ProcessFrame(const cv::Mat& gray, double timestamp);

  // Starts from a known map instead of two-view initialisation: `gray` becomes the root
  // keyframe, with a landmark at each given point (camera coordinates of that frame, metric)
  // measured at its pixel. For tests of the tracker against a correct map, and for callers that
  // know depth (stereo, RGB-D, a known target). False if the system is already initialised or
  // fewer than 6 points are given.
  bool SeedMap(const cv::Mat& gray, double timestamp, const std::vector<Eigen::Vector2d>& pixels,
               const std::vector<Eigen::Vector3d>& points_camera);

  // Starts from a saved map instead of initialising (rba_reconstruct --load_map): the map and
  // the image each keyframe was made from (FrontendMap::Restore). The tracker starts lost, so
  // the first frames are relocalised against the map (frontend/relocaliser.h); tracking and
  // mapping then go on in the map's world frame and scale, the saved keyframes adjusted with
  // the new ones. False with the reason, nothing changed, if the system is already
  // initialised, the map's camera is not this system's or the images do not fit the map.
  bool LoadMap(Map map, const std::vector<cv::Mat>& keyframe_images, std::string* error);
  // The keyframes the map was loaded with (0: it was initialised or seeded), ids 0 to this - 1.
  size_t loaded_keyframes() const { return loaded_keyframes_; }

  // Waits for the mapping (WaitForMapping, the adjuster's background work ended early), then
  // makes a last full adjustment (call at the end of a sequence; with threaded_mapping on
  // final_ba_threads); false with a message on failure.
  bool FinalAdjustment(AdjustmentSummary* summary, std::string* error);
  // The same complete adjustment on a copy, the map left as it is (after the wait): the gap
  // between summary->initial_cost and final_cost is what the mapping has left undone so far.
  // For measurements during a run (the paper's Fig. 12b); with threaded mapping the wait
  // lets every running adjustment finish first, unless wait_for_mapping is false: the map is
  // then copied as the mapping threads have it at this moment (between two of their writes),
  // while they go on.
  bool CheckpointAdjustment(AdjustmentSummary* summary, std::string* error,
                            bool wait_for_mapping = true);
  // Waits for the mapping thread to map every queued keyframe and then for the adjuster to
  // finish (MapAdjuster::Flush), so that every result is in the map. The accessors below are
  // for when no frame is being processed and the mapping is idle (after this call). With
  // complete_adjustment_next (the caller adjusts the whole map next, as FinalAdjustment does)
  // the adjuster's background work may end early (MapAdjuster::FlushForCompleteAdjustment).
  void WaitForMapping(bool complete_adjustment_next = false);

  // Joining segments (frontend/map_join.h, frontend/segmented_slam.h). PlaceFrame places a
  // frame in this map by its corners' descriptors alone, with a relocaliser of its own: the
  // tracker is not disturbed. Takes the map's mutex.
  Relocalisation PlaceFrame(const std::vector<Corner>& corners,
                            const CornerDescriptors& descriptors);
  // Appends `newer`'s map (and its frame records) to this one as `join` says (AppendJoinedMap),
  // then adjusts the joined map completely. With continue_from_newer the tracker goes on from
  // where newer's tracker has the camera (the frame just joined); otherwise it keeps its pose.
  // Call with both systems' mapping idle (WaitForMapping); `newer` processes no frame after.
  // False with a message if the adjustment fails (the map is joined all the same).
  // *ids: where newer's keyframes and landmarks are in this map.
  bool Absorb(SlamSystem* newer, const MapJoin& join, bool continue_from_newer, JoinedIds* ids,
              AdjustmentSummary* summary, std::string* error);

  // Every frame this system tracked, as it was tracked (its keyframe, its pose relative to it,
  // the landmarks found in it), in the order tracked, with a joined segment's frames appended
  // (in this map's ids and scale) at the join: for the final refinement
  // (frontend/trajectory_refiner.h). Kept only with SlamOptions::keep_frame_records.
  const std::vector<TrackedFrameRecord>& frame_records() const { return frame_records_; }
  // RefineTrajectory on frame_records() in the map as it is (call after FinalAdjustment, with
  // the mapping idle).
  TrajectoryRefinement RefinedTrajectory() const;

  bool initialised() const { return initialised_; }
  // The tracker forgets its pose: the next frame is relocalised as after a loss (a test hook,
  // and how relocalisation is measured).
  void ForgetPose();
  const Map& map() const { return map_; }
  // The map with the frontend's side data (keyframe images, landmark descriptors).
  const FrontendMap& frontend_map() const { return frontend_map_; }
  // The map's keyframe and landmark counts (removed landmarks included), read under the map's
  // mutex: unlike map(), safe between two frames while the mapping thread appends (a tool's
  // progress line).
  struct MapCounts {
    size_t keyframes = 0;
    size_t landmarks = 0;
  };
  MapCounts map_counts() const;
  // Keyframe poses in the world (root) frame, with their frames' timestamps.
  Trajectory KeyframeTrajectory() const;
  // Wall time of each adjuster call (OnKeyframeAdded; with threaded_mapping, in the mapping
  // thread) and of each FinalAdjustment, milliseconds.
  const std::vector<double>& ba_milliseconds() const { return ba_ms_; }
  // Each keyframe's insertion by the mapping (in order; read after WaitForMapping): its corners'
  // descriptors (unless the tracker computed them), the keyframe search, the triangulation, the
  // adjuster call (with a threaded adjuster only the hand-over) and the outlier check,
  // milliseconds.
  struct KeyframeInsertion {
    KeyframeId keyframe = kInvalidKeyframe;
    size_t map_keyframes = 0;  // Keyframes in the map, the new one included.
    double descriptors_ms = 0.0;
    double search_ms = 0.0;
    double triangulate_ms = 0.0;
    double adjuster_ms = 0.0;
    double cull_ms = 0.0;
    double total_ms() const {
      return descriptors_ms + search_ms + triangulate_ms + adjuster_ms + cull_ms;
    }
  };
  const std::vector<KeyframeInsertion>& insertions() const { return insertions_; }
  // The adjuster's own account (strategy, foreground and background adjustment times, ...).
  MapAdjusterStats mapping_stats() const;
  std::string init_message() const { return init_message_; }
  int init_frame() const { return init_frame_; }

 private:
  struct MappingJob {
    KeyframeId keyframe;
    double median_depth;  // Of the landmarks tracked in it: sets the triangulation's depth range.
  };
  FrameResult TryInitialise(const cv::Mat& gray, double timestamp);
  // Builds the frontend map from the initialiser's two keyframes.
  void AdoptInitialMap(const InitialMap& initial, const cv::Mat& gray, double timestamp);
  // The tracked frame becomes a keyframe; it is mapped at once or queued for the thread.
  void AddKeyframe(const ImagePyramid& pyramid, std::vector<Corner> corners,
                   std::vector<CornerGrid> grids, const CornerDescriptors* descriptors,
                   const std::vector<FoundLandmark>& found, FrameResult* result);
  // Keyframe search, triangulation, adjustment (through the adjuster) and culling of a new
  // keyframe. With `lock` (the mapping thread), the adjuster is called with it released.
  void MapKeyframe(const MappingJob& job, std::unique_lock<std::mutex>* lock, FrameResult* result);
  void MappingLoop();
  bool CompleteAdjustment(bool write_back, bool wait_for_mapping, AdjustmentSummary* summary,
                          std::string* error);

  Camera camera_;
  SlamOptions options_;
  // The frontend map and the parts that work on it, each under the mutex below.
  FrontendMap frontend_map_;
  Map& map_;  // frontend_map_.map().
  Initializer initializer_;
  Tracker tracker_;
  KeyframeInserter inserter_;

  bool initialised_ = false;
  int frame_index_ = -1;
  double current_timestamp_ = 0.0;
  int init_frame_ = -1;
  std::string init_message_ = "no frame yet";
  bool width_set_ = false;
  size_t loaded_keyframes_ = 0;
  std::vector<double> ba_ms_;
  std::vector<KeyframeInsertion> insertions_;
  std::unique_ptr<Relocaliser> place_relocaliser_;  // PlaceFrame's, made at its first call.
  std::vector<TrackedFrameRecord> frame_records_;

  // The mapping thread and its hand-over with the tracker. One mutex guards all the state
  // above (the frontend map, the tracker's, the inserter's); the tracker holds it while it
  // tracks a frame (not while it detects corners), the mapping thread while it searches, reads
  // what its triangulation needs and adds the landmarks it found, and while it culls, never
  // while it scans epipolar segments (KeyframeInserter::MatchNewLandmarks) or calls the
  // adjuster. A threaded adjuster takes it
  // itself to copy a problem and to write the results back (rba/map_adjuster.h), never while a
  // solve runs.
  mutable std::mutex mutex_;
  std::condition_variable queue_changed_;
  std::deque<MappingJob> queue_;
  bool mapping_busy_ = false;
  bool triangulating_ = false;  // The mapping thread scans epipolar segments (without the lock).
  bool stop_ = false;
  // Declared after the map and the mutex, so destroyed before them (the destructor stops the
  // mapping thread first).
  std::unique_ptr<MapAdjuster> adjuster_;
  std::thread mapper_;
};

}  // namespace rba

#endif  // FRONTEND_SLAM_SYSTEM_H_
