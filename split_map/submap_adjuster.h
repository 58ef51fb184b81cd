// Conventional submapping, the baseline that Holmes and Murray compare SCISM with (TPAMI 2013,
// section 7.4 and Fig. 13), as a MapAdjuster on the frontend's single relative-frame map.
//
// The method. The keyframes are partitioned into submaps, in the order they arrive: each
// keyframe belongs to the submap that was active (current) when it was added. Every submap
// keeps its own private copy of the values of its keyframes and of the landmarks measured from
// them, as world poses T_world_keyframe and world points; all submaps share the world frame
// (the frontend's root keyframe), as in the paper, to ease the tracker's transitions.
//  - After every keyframe the active submap is adjusted: a global-frame bundle adjustment (a
//    star-tree rba::Map rooted at its lowest-id keyframe, which is held fixed; with
//    ba.fix_scale the distance to its second keyframe is held too) of its keyframes and of
//    every landmark they measure, over the inlier measurements made in its keyframes only.
//    A landmark is copied into a submap's private values (from the frontend map) the first
//    time one of its keyframes measures it; while they measure it only once it keeps that
//    value and stays out of the problem (it would be free along its ray, and could run off to
//    where the next submap's keyframes see it behind them). The results go back into the
//    private values and, converted to the frontend's relative representation
//    (SetWorldValues), into the frontend map, so that the tracker sees the active submap's
//    estimate.
//  - Spawning: a new submap starts when a keyframe arrives and either the keyframe rate is
//    predicted to outstrip the adjustment rate (a running estimate of the active submap's
//    adjustment time per keyframe, times its keyframes plus one, exceeds spawn_time_fraction x
//    a running estimate of the interval between keyframe timestamps), or the active submap has
//    max_submap_keyframes keyframes; never before it has min_submap_keyframes. The new submap
//    is seeded with copies of the seed_keyframes keyframes nearest the new keyframe's centre
//    (the camera's position), and of the landmarks measured from them, with the values the
//    frontend map shows; the old submap keeps its own values for them, the new one adjusts its
//    copies freely. Then the new keyframe joins it. A transition table records each spawn:
//    the two submaps, the seed keyframes and the landmarks copied with them.
//  - Joining: a submap that is no longer active is joined to the unified map through its
//    predecessor (the submap active when it was spawned): the similarity that maps its private
//    copies of the landmarks common to both (and adjusted in both) onto the predecessor's
//    copies (Umeyama Sim(3), trimmed of gross misfits: EstimateSubmapJoin), composed with the
//    predecessor's own join, moves its keyframes and landmarks into the unified map. Keyframes
//    already there (shared with older submaps) keep the older values; so do landmarks, unless
//    keep_best_observed_landmarks (the default) gives the value of the copy measured most
//    often. The frontend map then shows the unified values of the joined submap's items
//    (except those that the active submap holds, which show the active estimate). Submap 0 is
//    the unified map's frame (the identity join). Flush joins the active submap too, so that
//    the frontend map becomes the single merged map (the paper's Fig. 15 "aligning the submaps
//    into a single map"); a complete adjustment started from it measures what submapping
//    leaves undone. A keyframe added after Flush spawns a new submap.
//
// Deviations from the paper:
//  - Our frontend associates landmarks across submaps: a keyframe of a new submap that sees a
//    landmark created in an older one measures that landmark, which the new submap then copies.
//    The paper's submaps create a new point instead, so its merged map holds duplicates (30%
//    more landmarks in its Table 1); ours holds none, and the common landmarks that the joins
//    are estimated from include these as well as the seeds' landmarks.
//  - The frontend keeps one map, not one per submap: the tracker does not switch maps; it
//    sees the active submap's values for the active submap's items and unified (or, until
//    their join, their own submap's) values elsewhere. The paper's tracker transfers between
//    submaps through the transition table; ours needs no transfer, and the table serves the
//    joins and the tests.
//  - Joins follow the spawn order (each submap to its predecessor, already unified), not the
//    paper's search for transitions between any two unused submaps, so a submap that revisits
//    old ground is aligned to its predecessor only, not to the older submaps it shares
//    keyframes with (those shared items keep their older values).
//  - Shared landmarks take, by default, the best-observed copy rather than the older one
//    (keep_best_observed_landmarks = false for the older). The older copy of a landmark that
//    the older submap saw from two neighbouring keyframes only can be metres off while the
//    newer submap measured it a dozen times. Measured on an explore scene of the test (48
//    keyframes, 5 submaps), the older-value rule leaves a merged map whose total reprojection
//    error is 3.6e12 px^2 (one such landmark lands next to a camera), the best-observed rule
//    1.6e4 px^2 (a complete adjustment: 5.4e3 px^2), with the same keyframes. The paper does
//    not say which value it keeps.
//  - The joins are fitted robustly (EstimateSubmapJoin): with a plain least-squares fit, an
//    explore scene of 60 keyframes merges 311 m off, from a few gross pairs. The paper does not
//    say how it fits.
//  - Measurements that a frontend adds later to a keyframe of a submap that is no longer
//    active enter no problem (that submap is frozen); the paper's submaps have the same blind
//    spot for measurements across submaps.
//
// Known behaviour (measured in the test): where the landmarks are far and the baselines short
// (the loop scene: a 1.2 m circle facing walls 10 m away), the common landmarks' depths are
// poorly determined, each join's similarity has a scale error of a few percent, and the
// errors compound along the chain of joins: the merged map is 0.17-0.8 m off (seeds 1-8), much
// worse than the start (0.06-0.15 m), and a complete adjustment then lowers the total
// reprojection error 9x to 190x more than it does from SCISM's result. (With every join the
// identity, the seeds' copies alone keep the submaps in one frame: 0.07-0.09 m.) On the
// explore scene (an open street) the merged map is within 2.2x of a complete adjustment's
// error, which drifts too.
//
// Threads (rba/map_adjuster.h). Without a mutex everything runs inside OnKeyframeAdded and
// Flush, in a fixed order (a spawn joins the old submap at once, before the new one is
// adjusted), so two runs on the same input give bitwise the same map when the time-based
// spawn is off (spawn_time_fraction = 0: it depends on wall time) and the solver's order is
// deterministic (a non-Schur linear solver; see scism_mapper_test). With a mutex:
//  - OnKeyframeAdded runs the active submap's adjustment in the caller's thread: under the
//    mutex it reads the new keyframes (every one in the map: a threaded frontend adds
//    keyframes before it announces them, and the newest, where the camera is, must be in the
//    adjustment, or the map there decays until the tracker is lost), landmarks and
//    measurements, spawns if due (queueing the old submap for its join) and copies the active
//    submap's problem; it solves without the mutex; under the mutex again it writes the
//    results into the private values and the frontend map, where what the frontend added
//    during the solve moves with the keyframes it was placed against. Only this thread
//    touches the active submap, so the private values need no other protection than the
//    mutex.
//  - A background thread joins the queued submaps, in spawn order: it takes the next one
//    under the mutex, estimates the similarity without it (an inactive submap and its
//    already-joined predecessor are frozen), and under the mutex moves the items into the
//    unified map and writes the frontend map.
//  - Flush waits until the queue is empty and no join runs, then joins the active submap
//    under the mutex.
#ifndef SPLIT_MAP_SUBMAP_ADJUSTER_H_
#define SPLIT_MAP_SUBMAP_ADJUSTER_H_

#include <Eigen/Core>
#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "rba/bundle_adjuster.h"
#include "rba/map.h"
#include "rba/map_adjuster.h"
#include "rba/se3.h"
#include "rba/trajectory_io.h"

namespace rba {

struct SubmapOptions {
  BundleAdjusterOptions ba;  // For the active submap's adjustments.
  // Keyframes copied into a new submap (the paper's eight). >= 2.
  int seed_keyframes = 8;
  // No spawn while the active submap has fewer keyframes (seeds included). > seed_keyframes.
  int min_submap_keyframes = 16;
  // Spawn when the active submap has this many keyframes (seeds included); 0: no bound.
  // Otherwise >= min_submap_keyframes.
  int max_submap_keyframes = 0;
  // Spawn when the predicted adjustment time exceeds this fraction of the predicted interval
  // between keyframes; 0: never (only max_submap_keyframes spawns). >= 0.
  double spawn_time_fraction = 1.0;
  // Weight of the newest sample in the running estimates of the adjustment time per keyframe
  // and of the keyframe interval (exponential smoothing). In (0, 1].
  double rate_smoothing = 0.3;
  // A join needs this many landmarks common to the submap and its predecessor (and adjusted
  // in both); with fewer it takes the predecessor's join unchanged (and logs a warning). >= 3.
  int min_join_landmarks = 6;
  // A landmark shared by several submaps takes, in the unified map, the value of the submap
  // whose last adjustment measured it most often (ties: the older). False: the older submap's
  // value, always.
  bool keep_best_observed_landmarks = true;

  // False, with the field and value at fault in *error (if not null), if an option is invalid.
  bool Check(std::string* error) const;
};

// One submap's private values and its join.
struct Submap {
  // The keyframes added while it was active (the partition), in id order.
  std::vector<KeyframeId> own_keyframes;
  // Private values of its keyframes (seeds and own) and of the landmarks they measure.
  std::map<KeyframeId, Rigid3d> T_world_keyframe;
  std::map<LandmarkId, Eigen::Vector3d> landmarks_world;
  // Per landmark, its inlier measurements in the submap's keyframes at the last adjustment
  // (landmarks measured once were left out of it: they would be free along their ray).
  std::map<LandmarkId, int> observations;
  int predecessor = -1;  // The submap active when it was spawned; -1 for submap 0.
  bool joined = false;
  // Its values into the unified map's (submap 0's) frame; set by the join.
  Similarity3 unified_from_submap;
  // Landmarks common to it and its predecessor, adjusted in both, that the join was estimated
  // from (before trimming); 0 for submap 0.
  size_t join_landmarks = 0;
};

// A spawn: the keyframes and landmarks that `to` shares with the others from the outset.
struct SubmapTransition {
  int from = -1;  // The submap active before (the predecessor of `to`).
  int to = -1;
  KeyframeId spawned_by = kInvalidKeyframe;  // The keyframe whose arrival spawned `to`.
  std::vector<KeyframeId> keyframes;         // The seeds, in id order.
  std::vector<LandmarkId> landmarks;         // Copied with them, in id order.
};

class SubmapAdjuster : public MapAdjuster {
 public:
  // Adjusts `map` (see above for `map_mutex`). CHECK-fails on invalid options.
  SubmapAdjuster(Map* map, std::mutex* map_mutex, const SubmapOptions& options);
  ~SubmapAdjuster() override;  // Stops the join thread (a running join completes first).

  SubmapAdjuster(const SubmapAdjuster&) = delete;
  SubmapAdjuster& operator=(const SubmapAdjuster&) = delete;

  // Takes in every keyframe of the map not taken in yet (`keyframe` among them, or taken in
  // already: a frontend may announce its keyframes late, or not its first ones), in id
  // order, then adjusts the active submap.
  void OnKeyframeAdded(KeyframeId keyframe) override;
  // Waits for the joins, then joins the active submap: the map becomes the merged map.
  void Flush() override;
  // mapping "submap"; local_ms (and local_map_keyframes): each active-submap adjustment;
  // bulk_ms: each join; submaps.
  MapAdjusterStats stats() const override { return stats_; }

  // Read after Flush (or, with a mutex, while holding it).
  int num_submaps() const { return static_cast<int>(submaps_.size()); }
  int active_submap() const { return num_submaps() - 1; }
  const Submap& submap(int index) const { return *submaps_[index]; }
  const std::vector<SubmapTransition>& transitions() const { return transitions_; }

 private:
  // The active submap's problem, copied out of the private values.
  struct Problem {
    int submap = -1;
    // Star tree rooted at keyframes[0], landmarks in its frame.
    Map map;
    std::vector<KeyframeId> keyframes;  // Local id -> frontend id.
    std::vector<LandmarkId> landmarks;
    Rigid3d T_world_root;
    int map_keyframes = 0;  // In the frontend map when it was built.
    // When it was built: the keyframes registered (announced) and the landmarks in the map.
    KeyframeId registered_keyframes = 0;
    LandmarkId map_landmarks = 0;
  };

  // With *mutex_ held, if any.
  void Register(KeyframeId keyframe);
  bool ShouldSpawn() const;
  void Spawn(KeyframeId keyframe);
  void IngestMeasurements();
  Problem BuildProblem();
  void WriteBack(const Problem& problem, bool solved, double ms);
  // The similarity of `submap` into the unified frame, from frozen data only (the inactive
  // submap and its joined predecessor, null for submap 0), so without the mutex.
  Similarity3 EstimateJoin(const Submap& submap, const Submap* predecessor,
                           size_t* num_common) const;
  // Moves submaps_[index] into the unified map and the frontend map (timed from `start`).
  void ApplyJoin(int index, const Similarity3& unified_from_submap, size_t num_common,
                 std::chrono::steady_clock::time_point start);
  void JoinNow(int index);  // Estimate and apply, with the mutex held.
  void JoinWorker();

  Map* map_;
  std::mutex* mutex_;
  SubmapOptions options_;
  MapAdjusterStats stats_;

  std::vector<std::unique_ptr<Submap>> submaps_;
  std::vector<SubmapTransition> transitions_;
  // The unified map's values (joined submaps, in submap 0's frame).
  std::map<KeyframeId, Rigid3d> unified_keyframes_;
  std::map<LandmarkId, Eigen::Vector3d> unified_landmarks_;
  std::map<LandmarkId, int> unified_observations_;  // Of the copy each unified value is from.

  KeyframeId next_keyframe_ = 0;  // Keyframes below it are registered.
  size_t measurements_seen_ = 0;
  std::vector<std::vector<size_t>> measurements_of_;  // Per keyframe, indices into the map.

  // Running estimates for the time-based spawn (milliseconds); negative: no sample yet.
  double ms_per_keyframe_ = -1.0;
  double keyframe_interval_ms_ = -1.0;
  double last_timestamp_ = 0.0;

  // The join thread (with a mutex), guarded by *mutex_.
  std::condition_variable cv_;
  std::deque<int> join_queue_;
  bool joining_ = false;
  bool stop_ = false;
  std::thread join_thread_;
};

// The similarity target_from_source that maps the source copies of the landmarks common to
// both sets onto their target copies (Umeyama, with scale), robustly: pairs with a point
// farther than 5x its copy's median distance from its copy's (componentwise) median are
// dropped first (nearly parallel rays put a landmark kilometres off), then, after each fit,
// the pairs farther than 3x the median residual, and the fit is repeated (at most 3 times; a
// copy triangulated from a short baseline can be metres off). *num_common (if not null) is the
// number of common landmarks. False (and *error) with fewer than 3 of them, fewer than 3 left
// by the first filter, or a degenerate alignment.
bool EstimateSubmapJoin(const std::map<LandmarkId, Eigen::Vector3d>& target,
                        const std::map<LandmarkId, Eigen::Vector3d>& source,
                        Similarity3* target_from_source, size_t* num_common, std::string* error);

// A pose T_world_keyframe moved by a similarity of the world: rotation S.R * R, centre S * t.
Rigid3d TransformPose(const Similarity3& similarity, const Rigid3d& T_world_keyframe);

// Sets the world poses and points of the given keyframes and landmarks in a relative map,
// parents before children; every other keyframe and landmark keeps its world value (its twist
// or position is re-expressed when its parent or reference moved), except that the keyframes
// from id follow_keyframes_from and the landmarks from id follow_landmarks_from that are not
// given keep their twists and positions instead, so they move with their parents and
// reference keyframes (for what a frontend added while an adjustment ran: it was placed
// against its neighbours' old values). The root's pose is the world frame by definition and
// is not written. Keyframe parents must have lower ids than their children.
void SetWorldValues(const std::map<KeyframeId, Rigid3d>& T_world_keyframe,
                    const std::map<LandmarkId, Eigen::Vector3d>& landmarks_world, Map* map,
                    KeyframeId follow_keyframes_from = kInvalidKeyframe,
                    LandmarkId follow_landmarks_from = kInvalidLandmark);

}  // namespace rba

#endif  // SPLIT_MAP_SUBMAP_ADJUSTER_H_
