// Bundle adjustment of a Map (or a selection of it) with Ceres, in whatever tree the map has:
// a relative-frame map gives relative-frame BA (RBA), and a global-frame map (star tree, see
// ToGlobalFrame) gives the classical global-frame BA, with the same residuals, camera, loss and
// ceres::Solver::Options, so that the two can be compared like for like.
//
// Gauge: the root keyframe has no parameters (its pose is the identity). Monocular problems
// also have a free scale; with fix_scale the translational part rho of the twist of the scale
// anchor (the lowest-id child of the root, the same keyframe in both frames when keyframes
// were added in order) keeps its norm (ScaleAnchorManifold).
//
// With optimize_intrinsics each keyframe block also carries its camera's intrinsics, which needs
// one camera per keyframe (as in BAL problems); a shared camera is refused with a message.
//
// Each call builds its own problem on its own copies of the parameters (a SchurProblem for
// rba's minimiser, a ceres::Problem only where ceres::Solve runs) and writes the results back
// into the map when the solve ends, so a caller may hold other copies meanwhile;
// PreparedAdjustment splits the call so that the map need not be locked while it solves.
#ifndef RBA_BUNDLE_ADJUSTER_H_
#define RBA_BUNDLE_ADJUSTER_H_

#include <ceres/solver.h>

#include <Eigen/Core>
#include <atomic>
#include <string>
#include <vector>

#include "rba/map.h"
#include "rba/se3.h"

namespace rba {

enum class LossType { kNone, kHuber, kCauchy };
enum class JacobianType { kAnalytic, kAutomatic };
// Who runs Levenberg-Marquardt on the problem Adjust builds: ceres::Solve, or rba's minimiser
// on the reduced camera system (rba/schur_minimizer.h, the default) where the linear solver is
// DENSE_SCHUR or SPARSE_SCHUR (chosen or given) and the problem fits it, ceres::Solve elsewhere
// (ITERATIVE_SCHUR, the other solvers). The same iterations to within rounding, two to four
// times as fast (BENCHMARKS.md, "The Schur minimiser" and "The Schur minimiser's sparse reduced
// system").
enum class MinimizerType { kCeres, kSchur };

bool ParseLossType(const std::string& name, LossType* out);
bool ParseJacobianType(const std::string& name, JacobianType* out);
bool ParseMinimizerType(const std::string& name, MinimizerType* out);  // "ceres", "schur".
const char* LossTypeName(LossType loss);
const char* MinimizerTypeName(MinimizerType minimizer);

struct BundleAdjusterOptions {
  BundleAdjusterOptions();

  // Passed to Ceres as is, except that a Schur ordering (landmarks eliminated first) is set
  // when the linear solver is a Schur type and no ordering was given, and that with
  // automatic_linear_solver its linear solver and preconditioner types are replaced.
  ceres::Solver::Options solver;
  // Choose the linear solver from the problem's reduced camera system (dense, sparse or
  // iterative Schur, rba/linear_solver_choice.h); false keeps solver.linear_solver_type.
  bool automatic_linear_solver = true;
  LossType loss = LossType::kHuber;
  double loss_scale = 1.0;  // In units of sigma (the residual is already divided by it).
  JacobianType jacobian = JacobianType::kAnalytic;
  MinimizerType minimizer = MinimizerType::kSchur;
  bool optimize_intrinsics = false;
  // The gauge: what the measurements cannot determine. The root keyframe is always the world.
  // Monocular input has a free scale too: with fix_scale the scale anchor keeps its distance
  // to its parent (whatever the initialisation gave it, noise included).
  bool fix_scale = true;
  // Input whose first keyframes' poses are known (metric, from a survey, a robot's odometry or
  // a stereo rig): keyframes 0 .. known_first_keyframes - 1 keep the poses the map holds, which
  // fixes the scale when two of them are apart, so fix_scale is then not applied. Parents come
  // before children in id order (rba/map.h), so holding their twists holds their poses, in
  // either frame.
  int known_first_keyframes = 0;
  // Cheirality: a step that puts a measured point behind its camera is rejected (Ceres shrinks
  // the trust region and tries again), and a measurement whose point is behind its camera at
  // the start is left out of the solve (AdjustmentSummary::behind_camera counts them).
  bool reject_behind_camera = true;
  // Outliers found in the solve: with outlier_sigma > 0, a first Ceres solve of a quarter of
  // solver.max_num_iterations (at least 2), then every measurement whose reprojection error
  // exceeds outlier_sigma times its sigma is left out and the rest solved on from there (a
  // second solve of up to solver.max_num_iterations; none if the first converged with no
  // outlier), and WriteBack flags those left out as outliers in the map. AdjustmentSummary's
  // initial cost is then the first solve's, its final cost the second's (without them). A robust
  // loss bounds a wrong match's pull but does not remove it; this does, as a SLAM system's local
  // adjustment wants (3 is usual). 0 (the default) leaves every selected measurement in and the
  // flags alone.
  double outlier_sigma = 0.0;
  // Where ceres::Solve runs (not rba's minimiser, whose problem is a list rebuilt without
  // the outliers at once), the outlier round takes up to this many outliers out of the
  // ceres::Problem one by one (each a linear search of its residual blocks: about 1 ns a
  // residual); more, and it builds the problem again without them (about 1 us a residual). The
  // same solution either way, to within rounding (the residuals' order differs). >= 0.
  int max_residual_removals = 500;
  // Not owned; null: never. When it reads true at the end of an iteration the solve ends there
  // (AdjustmentSummary::stopped) and keeps the values reached, each step so far having lowered
  // the cost. With outlier_sigma nothing more is solved; a stop in the first solve after a step
  // still leaves out and flags the measurements beyond outlier_sigma at the values reached.
  // Already true when the set-up ends (and min_iterations_before_stop is 0): nothing is solved
  // and nothing written back (no keyframe or landmark optimised). What a mapping thread sets
  // when a new keyframe waits, as PTAM's mapper abandons a global adjustment for the newest
  // keyframe.
  const std::atomic<bool>* stop = nullptr;
  // The stop is read only once this many iterations (successful and unsuccessful steps, both
  // solves counted) have run, so that an adjustment stopped as often as keyframes come still
  // makes progress. >= 0.
  int min_iterations_before_stop = 0;

  // False, with the field and value at fault in *error, if an option is invalid.
  bool Check(std::string* error) const;
};

// What a problem contains. By default: every inlier measurement, every keyframe and landmark
// they touch, nothing held constant but the intrinsics (unless optimize_intrinsics).
struct ProblemSelection {
  // Every measurement not flagged as an outlier (the default), or, with all_measurements
  // false, exactly the listed indices into map.measurements() (none: nothing to adjust).
  // Adjust refuses a list given while all_measurements is still true, so that a caller who
  // fills the list without clearing the flag gets an error, not every measurement.
  bool all_measurements = true;
  std::vector<size_t> measurements;
  // Held constant (their values enter the residuals but are not changed). Ids out of range
  // are refused.
  std::vector<KeyframeId> constant_keyframes;
  std::vector<LandmarkId> constant_landmarks;
  // With fix_scale, the keyframe whose |rho| (distance to its parent) is held; by default
  // (kInvalidKeyframe) ScaleAnchor(map), the root's first child. A problem that holds some
  // keyframe p but not the root (a submap) names a child of p here, or its scale is free.
  // Ignored when that keyframe is not in the problem or is held constant; out of range refused.
  KeyframeId scale_anchor = kInvalidKeyframe;
};

struct AdjustmentSummary {
  double initial_cost = 0.0;  // Ceres cost: 1/2 sum of robustified squared residuals.
  double final_cost = 0.0;
  int iterations = 0;          // Successful and unsuccessful steps.
  double solve_seconds = 0.0;  // Wall time of ceres::Solve, problem construction excluded.
  double setup_seconds = 0.0;  // Building the problem.
  // CPU time of the calling thread in Solve (building the problem and solving it): with
  // one solver thread, the adjustment's work whatever else the machine runs.
  double solve_cpu_seconds = 0.0;
  double rms_reprojection_px = 0.0;  // Final, over the selected measurements (outliers too), px.
  int num_residuals = 0;
  int num_keyframes = 0;  // Keyframes whose twists were optimised.
  int num_landmarks = 0;
  int behind_camera = 0;   // Measurements left out: point behind the camera at the start.
  int outliers = 0;        // Left out after the first solve (outlier_sigma), then flagged.
  int solves = 0;          // Ceres solves: 2 when the outlier search solved on (outlier_sigma).
  bool converged = false;  // Ceres reported CONVERGENCE.
  bool stopped = false;    // Ended early by BundleAdjusterOptions::stop.
  // The minimiser that ran (the last solve's): kSchur only where it was asked for and fits.
  MinimizerType minimizer = MinimizerType::kCeres;
  std::string termination;  // Why it stopped (Ceres' message).
  ceres::Solver::Summary ceres;

  std::string BriefReport() const;
};

// An adjustment in three phases, for a map that other threads share (the mapping strategies of
// rba/map_adjuster.h):
//   1. Prepare, under the caller's lock: copies from the map only what the selection touches:
//      its measurements, their landmarks, the keyframes of their chains (each chain's links
//      with their directions) and the cameras, and numbers the keyframes.
//   2. Solve, without the lock: numbers the landmarks and orders the residuals by them, builds
//      the problem on those copies (rba/schur_minimizer.h's SchurProblem, and a ceres::Problem
//      only if ceres::Solve runs) and solves it.
//   3. WriteBack, under the lock again: stores the optimised twists and positions (and, with
//      optimize_intrinsics, the intrinsics), and flags the outliers found (outlier_sigma).
// Between the phases the map may grow (keyframes, landmarks and measurements appended) and
// values that the adjustment does not optimise may change; the structure of what was copied
// (parents, references) may not. Time and memory of each phase are proportional to the
// selection and its chains, not to the map (but for Prepare's index of an int per keyframe of
// the map), except where the selection is the whole map (all_measurements) or
// known_first_keyframes / optimize_intrinsics ask for a check over every keyframe.
class PreparedAdjustment {
 public:
  // False with the option or selection at fault in *error; nothing to solve then.
  bool Prepare(const BundleAdjusterOptions& options, const ProblemSelection& selection,
               const Map& map, std::string* error);
  // False with Ceres' message if the solve failed (nothing to write back then). Once per
  // Prepare.
  bool Solve(AdjustmentSummary* summary, std::string* error);
  // Writes the solved values into `map`: the map Prepare read, or the same map grown since.
  void WriteBack(Map* map) const;

  // The map's keyframes and landmarks that Solve optimised, in increasing id order.
  std::vector<KeyframeId> optimised_keyframes() const;
  std::vector<LandmarkId> optimised_landmarks() const;

 private:
  struct Residual {
    int landmark = 0;  // Local indices (into landmark_ids_, keyframe_ids_).
    int observer = 0;
    int first_link = 0;  // Into links_: links_[first_link .. first_link + num_links).
    int num_links = 0;
    Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
    double sigma = 1.0;
    CameraId camera = 0;
    size_t measurement = 0;  // Index into the map's measurements.
  };
  struct Link {
    int keyframe = 0;  // Local index.
    bool inverse = false;
  };
  // Numbers the landmarks and sorts the residuals by landmark (Prepare leaves the residuals'
  // landmarks as map ids, their positions in residual_points_); once, at the start of Solve.
  void Index();
  // p_observer of residual r at the current values.
  Eigen::Vector3d PointInObserver(const Residual& r, const std::vector<Rigid3d>& T,
                                  const std::vector<Rigid3d>& T_inverse) const;
  double* block(int k) { return storage_.data() + k * block_size_; }

  BundleAdjusterOptions options_;
  int block_size_ = 6;
  KeyframeId root_ = kInvalidKeyframe;
  std::vector<Camera> cameras_;
  std::vector<KeyframeId> keyframe_ids_;  // Sorted: local index -> map id.
  std::vector<LandmarkId> landmark_ids_;
  std::vector<double> storage_;  // Per local keyframe: [twist, intrinsics if optimised].
  std::vector<Eigen::Vector3d> points_;
  std::vector<char> keyframe_held_, landmark_held_;
  std::vector<char> keyframe_optimised_, landmark_optimised_;  // Filled by Solve.
  std::vector<size_t> outlier_measurements_;                   // Found by Solve.
  int scale_anchor_ = -1;                                      // Local index, or -1.
  std::vector<Residual> residuals_;
  std::vector<Eigen::Vector3d> residual_points_;  // Until Index: each residual's landmark.
  std::vector<LandmarkId> constant_landmarks_;    // Until Index: the selection's.
  bool indexed_ = false;
  std::vector<Link> links_;
  double prepare_seconds_ = 0.0;
  bool solved_ = false;
};

// Adjusts the selected part of the map in place: Prepare, Solve and WriteBack above in one
// call. Returns false with a message if the options are invalid or the solve failed (the map is
// then left as it was).
bool Adjust(const BundleAdjusterOptions& options, const ProblemSelection& selection, Map* map,
            AdjustmentSummary* summary, std::string* error);

// Reprojection statistics of a map over its inlier measurements (or the given ones).
struct ReprojectionStats {
  size_t count = 0;
  double sum_squared_px = 0.0;  // Sum over measurements of |predicted - measured|^2, pixels^2.
  double rms_px = 0.0;          // sqrt(sum_squared_px / count).
  size_t behind_camera = 0;
};
ReprojectionStats ComputeReprojectionStats(const Map& map,
                                           const std::vector<size_t>* measurements = nullptr);

// The lowest-id child of the root, whose |rho| fixes the scale; kInvalidKeyframe if none.
KeyframeId ScaleAnchor(const Map& map);

}  // namespace rba

#endif  // RBA_BUNDLE_ADJUSTER_H_
