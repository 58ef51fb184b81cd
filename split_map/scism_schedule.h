// The hand-over rules of SCISM (Holmes and Murray, section 6.4) as a deterministic state
// machine. It decides what each local and bulk adjustment contains and what happens when one
// completes; it solves nothing and starts no thread. A driver (threaded or scripted) feeds it
// the events in the order they happen and runs the requests it returns with rba::Adjust:
//
//   OnKeyframeAdded  the frontend added a keyframe (and its landmarks and measurements);
//   OnLocalFinished  the running local adjustment finished, its results already in the map;
//   OnBulkFinished   the running bulk adjustment finished, its results already in the map.
//
// There is always at most one local and one bulk adjustment running. The local one starts with
// the second keyframe and is restarted at every OnLocalFinished; the bulk one is started only
// there (cases 3 and 4 below), when |K_B| > 1, as in the paper.
//
// Ownership. While a bulk adjustment runs it owns a snapshot, fixed when it started: its
// keyframes K_B^run, landmarks X_B^run and measurements Z_B^run. The local request built while it
// runs never optimises any of them: its keyframes meet K_B^run at most in the partition keyframe
// p (held constant in the local problem), and a landmark of X_B^run never joins the local
// problem, even when the partition definitions (split_map/partition.h) would now put it in X_L;
// its measurements from the local map are then excluded until the bulk is done.
//
// Every inlier measurement of the map is at every moment in exactly one of:
//   - the running local request (AdjustmentRequest::selection.measurements);
//   - the running bulk request (Z_B^run);
//   - limbo: the bulk side of the current partition (Z_B) that no running bulk holds, waiting
//     for the next bulk request (after a partition move, the measurements between the old and
//     the new partition; while the bulk never ran, the few measurements of K_B = {p});
//   - excluded: every other measurement of the current partition, the crossing ones (and those
//     of X_B^run landmarks seen from the local map); they rejoin the bulk problem when the
//     partition is rebuilt with no bulk running (cases 3 and 4), unless they still cross it;
//   - pending: added to the map since the running local request was built; the next
//     OnLocalFinished assigns them.
// (With ScismOptions::retain_bulk_measurements or retain_local_measurements, a crossing
// measurement that a running request retains is in that request, or in both, not excluded;
// with complete_bulk, the running bulk request holds every measurement that existed when it
// started, the local request's among them.)
// Limbo keyframes and landmarks are, likewise, those of K_B and X_B outside the running bulk.
//
// The four cases of OnLocalFinished (n is the newest keyframe, |K_L|max = max_local_keyframes):
//   1. Bulk running and p's subtree, with the keyframes that arrived since, holds n and at most
//      |K_L|max keyframes: keep p, K_L = p's subtree (the old K_L plus the new keyframes below
//      it: updated, not rebuilt), re-derive X_L/Z_L for the same p, restart the local.
//   2. Bulk running, otherwise (K_L would exceed |K_L|max, or n is not below p): move the
//      partition: p' = head of K_L rebuilt from n (ComputePartition), raised no higher than a
//      keyframe with no child in K_B^run (so the new K_L meets K_B^run only in p' at most). What
//      lies between the old and the new partition joins limbo. Restart the local. (p' equals p
//      when no subtree below p that holds n has |K_L|min keyframes: K_L then stays large until
//      the bulk finishes.)
//   3. Bulk not running and it has run before (it finished; its results are in the map):
//      rebuild K_L from n and then K_B (ComputePartition); restart the local and, if |K_B| > 1,
//      the bulk with all of Z_B (the former limbo and the excluded measurements that no longer
//      cross the partition included).
//   4. The bulk never ran: the same rebuild; restart the local, start the bulk for the first
//      time if |K_B| > 1 (otherwise Z_B stays in limbo).
// OnBulkFinished releases the bulk snapshot: its measurements, keyframes and landmarks, like
// everything else on the bulk side of the current partition, join limbo, i.e. the next bulk
// request, which case 3 builds when the running local adjustment finishes. It starts nothing
// itself: rebuilding K_L while the local adjustment runs would change that problem under it.
//
// All id lists are sorted ascending. An event that keeps or moves the partition while the bulk
// runs (cases 1 and 2, OnBulkFinished, a keyframe added) costs what the local map holds and
// what its landmarks are seen by (ComputeLocalSide) plus O(keyframes), not O(measurements); one
// that starts a bulk adjustment (cases 3 and 4) also finds the bulk side, O(landmarks +
// measurements), as the bulk adjustment itself is. Limbo's landmarks and measurements and the
// excluded measurements are not kept: the functions that list them find them on demand, at the
// cost of the bulk side.
#ifndef SPLIT_MAP_SCISM_SCHEDULE_H_
#define SPLIT_MAP_SCISM_SCHEDULE_H_

#include <cstddef>
#include <string>
#include <vector>

#include "rba/bundle_adjuster.h"
#include "rba/map.h"
#include "split_map/partition.h"

namespace rba {

struct ScismOptions {
  PartitionOptions partition;  // |K_L|min (min_local_keyframes) for every rebuild.
  // |K_L|max: while the bulk runs, the local map grows in place up to this many keyframes (case
  // 1); beyond it the partition moves (case 2). The paper uses 40. Must be >=
  // partition.min_local_keyframes.
  int max_local_keyframes = 40;
  // A rebuilt K_L (cases 2-4) does not grow by a generation that would take it past this many
  // keyframes (PartitionOptions::max_local_keyframes, unless that is set), even if it stays
  // below |K_L|min: in a broad tree one more generation can add hundreds. 0: no bound; a bound
  // below max_local_keyframes counts as max_local_keyframes. >= 0.
  int max_rebuilt_local_keyframes = 80;
  // A keyframe of K_L (p aside) with fewer local measurements (Z_L) than this is held constant
  // in the local problem, and one of K_B (the root aside) with fewer bulk measurements (Z_B)
  // in the bulk problem: adjusted freely, a pose that few measurements see can slide far
  // along a direction they hardly constrain. >= 0; 0 holds none.
  int min_keyframe_measurements = 30;
  // Off (the paper's SCISM): the local map's measurements of bulk-side landmarks cross the
  // partition and are excluded. On: they join the local problem with those landmarks and the
  // bulk keyframes held constant (AdjustmentRequest::selection.constant_*), which the paper
  // (section 7.3) found to preserve the scale better, at the price of conditional independence:
  // the local result then depends on the bulk's values when the request was built.
  bool retain_bulk_measurements = false;
  // Off (the paper's SCISM): the bulk problem holds Z_B only. On: the crossing measurements
  // that involve a bulk parameter (local landmarks seen from bulk keyframes, bulk landmarks
  // seen from the local map) join it, with the local keyframes below p and the landmarks
  // outside X_B held at their values when the adjustment starts. With
  // retain_bulk_measurements too, each problem minimises every measurement that involves its
  // parameters with the other's held: block coordinate descent on the complete cost, which a
  // complete adjustment then barely lowers (Fig. 12b), when the two run one after the other
  // (ScismMapper's sequential mode). Run at the same time (threaded), both correct the
  // measurements they share against each other's old values and can overshoot: the gain
  // there varies from run to run (complete_bulk avoids the overshoot).
  // Conditional independence is given up as with retain_bulk_measurements; the two still
  // never optimise the same parameter.
  bool retain_local_measurements = false;
  // Off: the bulk problem optimises the bulk side (with retain_local_measurements, the local
  // map held). On: the bulk request is a complete adjustment of the map as it is when the bulk
  // starts (every inlier measurement, nothing held but barely seen keyframes), and its result
  // replaces the whole map as it was then, the local map's values included (ScismMapper:
  // keyframes and landmarks added since keep their values relative to their parents and
  // reference keyframes, so they move with them; a local adjustment that started before the
  // bulk result was written is dropped). The local map keeps adjusting the newest keyframes
  // in real time; the bulk, which cannot overshoot against the local map's old values (it
  // moves them too), brings the whole map to the complete optimum of its start. Not the
  // paper's SCISM: the bulk results do disturb the local map, and the bulk problem grows by
  // it. The request's `keyframes` and `landmarks` still name the bulk side (the running bulk's
  // ownership for the local requests built meanwhile). Best with retain_bulk_measurements (the
  // local map then fits itself to the bulk's landmarks between bulk results).
  bool complete_bulk = false;
  // With retain_bulk_measurements: only landmarks measured from at least this many bulk
  // keyframes are retained (held constant, a poorly seen one would drag the local scale). >= 1.
  int min_retained_bulk_observations = 5;

  // False, with the field and value at fault in *error (if not null), if an option is invalid.
  bool Check(std::string* error) const;
};

// What an adjustment is asked to do: a selection of the map for rba::Adjust plus bookkeeping.
struct AdjustmentRequest {
  enum Kind { kLocal, kBulk };
  Kind kind = kLocal;
  // For rba::Adjust: the measurements (all_measurements false); a local request holds p
  // constant.
  ProblemSelection selection;
  std::vector<KeyframeId> keyframes;  // Local: K_L (p included, constant). Bulk: K_B.
  std::vector<LandmarkId> landmarks;  // The landmarks of selection.measurements' problem.
  KeyframeId partition_keyframe = kInvalidKeyframe;  // p when the request was built.
  int id = 0;                                        // 1, 2, ... in the order of creation.
};

class ScismSchedule {
 public:
  // CHECK-fails on invalid options.
  explicit ScismSchedule(const ScismOptions& options);

  // The frontend added `keyframe` (the newest from now on), with its landmarks and measurements,
  // to `map`; every measurement added since the previous event becomes pending. Returns the
  // first local request (and a bulk one if |K_B| > 1) when no local adjustment is running yet
  // and the map holds at least two keyframes (as case 4); otherwise nothing.
  std::vector<AdjustmentRequest> OnKeyframeAdded(const Map& map, KeyframeId keyframe);

  // The running local adjustment finished and its results are in `map`. Applies the case of
  // 6.4 (see above) and returns the next local request, preceded by a bulk request when one
  // starts. CHECK-fails if no local adjustment is running.
  std::vector<AdjustmentRequest> OnLocalFinished(const Map& map);

  // The running bulk adjustment finished and its results are in `map`. Its snapshot joins limbo
  // (the next bulk request, built by case 3 at the next OnLocalFinished). It starts nothing: a
  // local adjustment is always running then (the bulk only ever starts beside one), and 6.4
  // restarts the bulk when that local adjustment completes. CHECK-fails if no bulk adjustment
  // is running.
  void OnBulkFinished(const Map& map);

  const ScismOptions& options() const { return options_; }
  bool local_running() const { return local_running_; }
  bool bulk_running() const { return bulk_running_; }
  bool bulk_ever_ran() const { return bulk_ever_ran_; }
  // The case (1..4) taken by the last OnLocalFinished; 0 before the first.
  int case_taken() const { return case_taken_; }
  KeyframeId newest_keyframe() const { return newest_; }

  // The local side (ComputeLocalSide: X_B and Z_B left empty) of the partition by the
  // definitions of partition.h for the current p, before the ownership of the running bulk is
  // taken into account (the requests have it).
  const Partition& partition() const { return partition_; }
  const AdjustmentRequest& local_request() const { return local_; }  // Valid if local_running().
  const AdjustmentRequest& bulk_request() const { return bulk_; }    // Valid if bulk_running().

  const std::vector<KeyframeId>& limbo_keyframes() const { return limbo_keyframes_; }
  const std::vector<size_t>& pending_measurements() const { return pending_; }
  // Limbo's landmarks and measurements and the excluded measurements (see above) as of the last
  // event, found from `map` (the map the events were given; it may have grown since, and
  // measurements flagged outliers since are left out). O(landmarks + measurements).
  std::vector<LandmarkId> LimboLandmarks(const Map& map) const;
  std::vector<size_t> LimboMeasurements(const Map& map) const;
  std::vector<size_t> Excluded(const Map& map) const;

 private:
  // Makes `partition` (headed by p, K_L = p's subtree) the current one and builds local_, limbo
  // and excluded from it, honouring the running bulk's snapshot. Clears pending.
  void BuildLocal(const Map& map, Partition partition);
  // Every measurement added to the map since the last look becomes pending.
  void AbsorbNewMeasurements(const Map& map);
  // Limbo's keyframes: K_B of the current partition outside the running bulk's.
  void UpdateLimboKeyframes();
  // Whether the running bulk owns landmark i (false when no bulk runs).
  bool BulkOwns(LandmarkId i) const;
  // The current partition with its bulk side, as the map was when it was built.
  Partition WholePartition(const Map& map) const;
  // The inlier measurements, up to the last event, that no request holds and that are not
  // pending: *limbo those of Z_B, *excluded the others.
  void Outside(const Map& map, std::vector<size_t>* limbo, std::vector<size_t>* excluded) const;
  // Cases 3 and 4 (and the first start): rebuild from the newest keyframe with no bulk running;
  // starts the bulk when |K_B| > 1. Returns the requests, bulk first.
  std::vector<AdjustmentRequest> RebuildAndStart(const Map& map);
  // Case 2: the new partition keyframe for the newest keyframe, kept below K_B^run.
  KeyframeId MovedPartitionKeyframe(const Map& map) const;

  ScismOptions options_;
  // options_.partition, bounded by max_local_keyframes unless it has a bound of its own.
  PartitionOptions rebuild_options_;
  KeyframeId newest_ = kInvalidKeyframe;
  size_t measurements_seen_ = 0;
  int next_id_ = 1;
  int case_taken_ = 0;
  bool local_running_ = false;
  bool bulk_running_ = false;
  bool bulk_ever_ran_ = false;

  Partition partition_;  // Its local side.
  // The map's landmarks and measurements when partition_ was built.
  size_t partition_landmarks_ = 0;
  size_t partition_measurements_ = 0;
  AdjustmentRequest local_;
  AdjustmentRequest bulk_;  // The running bulk's snapshot; empty (default) when none runs.
  std::vector<char> bulk_owns_landmark_;  // Per landmark, bulk_.landmarks (empty: none runs).
  std::vector<KeyframeId> limbo_keyframes_;
  std::vector<size_t> pending_;
};

}  // namespace rba

#endif  // SPLIT_MAP_SCISM_SCHEDULE_H_
