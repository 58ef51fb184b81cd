// pyrba: the solver and the SLAM system from Python (pybind11, numpy arrays).
//
//   import pyrba
//   result = pyrba.solve_bal("problem.txt", frame="relative", max_iterations=50)
//   result = pyrba.solve(cameras, points, observations, frame="global")
//   run = pyrba.reconstruct("kitti", "/data/kitti/odometry_06_first51", max_frames=40)
//
// Problems follow BAL's conventions (rba/bal_io.h): cameras is (C, 9), each row R (angle-axis),
// t, f, k1, k2 with P = R X + t mapping world into camera; points (P, 3) in the world;
// observations (M, 4), each row camera index, point index, x, y. Both frames start from the
// same state and use the same options; results are returned in BAL's world. Errors (a bad
// file, bad arrays or options, a failed solve) raise ValueError or RuntimeError with the
// library's message, which names the file or the row at fault.
#include <glog/logging.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <memory>
#include <string>
#include <vector>

#include "frontend/dataset.h"
#include "frontend/slam_system.h"
#include "rba/bal_io.h"
#include "rba/bundle_adjuster.h"
#include "rba/keyframe_tree.h"

namespace py = pybind11;

namespace rba {
namespace {

using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

struct SolveOptions {
  std::string frame = "relative";
  int max_iterations = 50;
  std::string loss = "huber";
  double loss_scale = 1.0;
  bool optimize_intrinsics = true;
  bool fix_scale = true;
  int num_threads = 1;
};

BundleAdjusterOptions AdjusterOptions(const SolveOptions& in) {
  if (in.frame != "relative" && in.frame != "global") {
    throw py::value_error("frame must be 'relative' or 'global', got '" + in.frame + "'");
  }
  BundleAdjusterOptions options;
  if (!ParseLossType(in.loss, &options.loss)) {
    throw py::value_error("loss must be 'none', 'huber' or 'cauchy', got '" + in.loss + "'");
  }
  if (in.max_iterations < 0) {
    throw py::value_error("max_iterations must be >= 0, got " + std::to_string(in.max_iterations));
  }
  if (in.num_threads < 1) {
    throw py::value_error("num_threads must be >= 1, got " + std::to_string(in.num_threads));
  }
  options.loss_scale = in.loss_scale;
  options.optimize_intrinsics = in.optimize_intrinsics;
  options.fix_scale = in.fix_scale;
  options.solver.max_num_iterations = in.max_iterations;
  options.solver.num_threads = in.num_threads;
  std::string error;
  if (!options.Check(&error)) throw py::value_error(error);
  return options;
}

// A (rows, 4, 4) array of camera-to-world matrices.
Array PoseArray(const std::vector<Rigid3d>& poses) {
  Array out({static_cast<py::ssize_t>(poses.size()), py::ssize_t{4}, py::ssize_t{4}});
  auto a = out.mutable_unchecked<3>();
  for (size_t k = 0; k < poses.size(); ++k) {
    const py::ssize_t i = static_cast<py::ssize_t>(k);
    for (int r = 0; r < 4; ++r) {
      for (int c = 0; c < 4; ++c) {
        a(i, r, c) = r == 3 ? (c == 3 ? 1.0 : 0.0) : (c == 3 ? poses[k].t(r) : poses[k].R(r, c));
      }
    }
  }
  return out;
}

py::dict SummaryDict(const AdjustmentSummary& s, const std::string& frame) {
  py::dict d;
  d["frame"] = frame;
  d["initial_cost"] = s.initial_cost;
  d["final_cost"] = s.final_cost;
  d["iterations"] = s.iterations;
  d["converged"] = s.converged;
  d["termination"] = s.termination;
  d["rms_reprojection_px"] = s.rms_reprojection_px;
  d["num_residuals"] = s.num_residuals;
  d["num_keyframes"] = s.num_keyframes;
  d["num_landmarks"] = s.num_landmarks;
  d["behind_camera"] = s.behind_camera;
  d["solve_seconds"] = s.solve_seconds;
  d["brief_report"] = s.BriefReport();
  return d;
}

// Solves a BAL scene in the chosen frame; the result in BAL's world: summary, poses (C, 4, 4)
// camera to world, cameras (C, 9) as BAL rows, points (P, 3).
py::dict SolveScene(BalScene scene, const SolveOptions& in) {
  const BundleAdjusterOptions options = AdjusterOptions(in);
  Map map = in.frame == "global" ? std::move(scene.map) : ToRelativeFrame(scene.map);
  AdjustmentSummary summary;
  std::string error;
  bool ok = false;
  {
    py::gil_scoped_release release;
    ok = Adjust(options, ProblemSelection(), &map, &summary, &error);
  }
  if (!ok) throw std::runtime_error(error);

  std::vector<Rigid3d> T_world_camera(map.num_keyframes());
  Array cameras({static_cast<py::ssize_t>(map.num_keyframes()), py::ssize_t{9}});
  auto c = cameras.mutable_unchecked<2>();
  for (KeyframeId k = 0; k < map.num_keyframes(); ++k) {
    T_world_camera[k] = scene.T_world_root * map.T_root_keyframe(k);
    const Rigid3d T_camera_world = T_world_camera[k].Inverse();
    const Eigen::Vector3d angle_axis = LogSO3(T_camera_world.R);
    const std::vector<double>& intrinsics = map.camera(map.keyframe(k).camera).params;
    for (int j = 0; j < 3; ++j) {
      c(k, j) = angle_axis(j);
      c(k, 3 + j) = T_camera_world.t(j);
      c(k, 6 + j) = intrinsics.at(j);
    }
  }
  Array points({static_cast<py::ssize_t>(map.num_landmarks()), py::ssize_t{3}});
  auto p = points.mutable_unchecked<2>();
  for (LandmarkId i = 0; i < map.num_landmarks(); ++i) {
    const Eigen::Vector3d x = scene.T_world_root * map.PositionInRoot(i);
    for (int j = 0; j < 3; ++j) p(i, j) = x(j);
  }
  py::dict result;
  result["summary"] = SummaryDict(summary, in.frame);
  result["poses"] = PoseArray(T_world_camera);
  result["cameras"] = cameras;
  result["points"] = points;
  return result;
}

py::dict SolveBal(const std::string& path, const SolveOptions& options) {
  BalScene scene;
  std::string error;
  if (!ReadBal(path, &scene, &error)) throw py::value_error(error);
  return SolveScene(std::move(scene), options);
}

// The rows of a 2-D array with `columns` columns, flattened; ValueError naming `name` otherwise.
std::vector<double> Rows(const Array& a, py::ssize_t columns, const char* name) {
  if (a.ndim() != 2 || a.shape(1) != columns) {
    std::string shape;
    for (py::ssize_t d = 0; d < a.ndim(); ++d) {
      shape += (d > 0 ? ", " : "") + std::to_string(a.shape(d));
    }
    throw py::value_error(std::string(name) + " must have shape (n, " + std::to_string(columns) +
                          "), got (" + shape + ")");
  }
  return std::vector<double>(a.data(), a.data() + a.size());
}

py::dict Solve(const Array& cameras, const Array& points, const Array& observations,
               const SolveOptions& options) {
  const std::vector<double> obs = Rows(observations, 4, "observations");
  std::vector<BalObservation> parsed(obs.size() / 4);
  for (size_t m = 0; m < parsed.size(); ++m) {
    const double* o = &obs[4 * m];
    for (int j = 0; j < 2; ++j) {
      if (!(o[j] >= 0 && o[j] < 4294967295.0) || o[j] != static_cast<double>(int64_t(o[j]))) {
        throw py::value_error("observations row " + std::to_string(m) + ": " +
                              (j == 0 ? "camera" : "point") + " index " + std::to_string(o[j]) +
                              " is not a non-negative integer");
      }
    }
    parsed[m] = {static_cast<uint32_t>(o[0]), static_cast<uint32_t>(o[1]),
                 Eigen::Vector2d(o[2], o[3])};
  }
  BalScene scene;
  std::string error;
  if (!MakeBalScene(Rows(cameras, 9, "cameras"), Rows(points, 3, "points"), parsed, &scene,
                    &error)) {
    throw py::value_error(error);
  }
  return SolveScene(std::move(scene), options);
}

// Runs the SLAM system (PTAM's adjustments, default options) over a dataset frame by frame.
py::dict Reconstruct(const std::string& type, const std::string& path, int max_frames,
                     const std::string& calibration) {
  DatasetOptions dataset_options;
  dataset_options.type = type;
  dataset_options.path = path;
  dataset_options.calibration_file = calibration;
  if (max_frames > 0) dataset_options.last_frame = max_frames - 1;
  std::string error;
  std::unique_ptr<Dataset> dataset;
  if (!OpenDataset(dataset_options, &dataset, &error)) throw py::value_error(error);
  std::unique_ptr<SlamSystem> slam =
      SlamSystem::Create(dataset->camera(), SlamOptions(), nullptr, &error);
  if (slam == nullptr) throw py::value_error(error);
  std::vector<double> timestamps;
  std::vector<Rigid3d> poses;
  bool ok = true;
  AdjustmentSummary summary;
  {
    py::gil_scoped_release release;
    for (size_t i = 0; i < dataset->size() && ok; ++i) {
      cv::Mat gray;
      ok = dataset->LoadImage(i, &gray, &error);
      if (!ok) break;
      const FrameResult result = slam->ProcessFrame(gray, dataset->timestamp(i));
      if (!result.tracked) continue;
      timestamps.push_back(dataset->timestamp(i));
      poses.push_back(result.T_world_camera);
    }
    if (ok && slam->initialised()) ok = slam->FinalAdjustment(&summary, &error);
    if (ok && slam->initialised()) {
      // Every tracked frame placed again in the finished map (frontend/trajectory_refiner.h):
      // one record per tracked frame, in order.
      const TrajectoryRefinement refined = slam->RefinedTrajectory();
      CHECK_EQ(refined.poses.size(), poses.size());
      for (size_t k = 0; k < poses.size(); ++k) poses[k] = refined.poses[k].T_world_camera;
    }
  }
  if (!ok) throw std::runtime_error(error);
  std::vector<double> keyframe_timestamps;
  std::vector<Rigid3d> keyframe_poses;
  for (const StampedPose& pose : slam->KeyframeTrajectory()) {
    keyframe_timestamps.push_back(pose.timestamp);
    keyframe_poses.push_back(pose.T_world_camera);
  }
  Array positions({static_cast<py::ssize_t>(poses.size()), py::ssize_t{3}});
  auto p = positions.mutable_unchecked<2>();
  for (size_t k = 0; k < poses.size(); ++k) {
    for (int j = 0; j < 3; ++j) p(static_cast<py::ssize_t>(k), j) = poses[k].t(j);
  }
  py::dict run;
  run["frames"] = dataset->size();
  run["initialised"] = slam->initialised();
  run["timestamps"] = Array(static_cast<py::ssize_t>(timestamps.size()), timestamps.data());
  run["positions"] = positions;
  run["poses"] = PoseArray(poses);
  run["keyframe_timestamps"] =
      Array(static_cast<py::ssize_t>(keyframe_timestamps.size()), keyframe_timestamps.data());
  run["keyframe_poses"] = PoseArray(keyframe_poses);
  run["num_landmarks"] = slam->map().num_landmarks();
  run["final_adjustment"] =
      SummaryDict(summary, SlamOptions().global_frame ? "global" : "relative");
  return run;
}

}  // namespace
}  // namespace rba

PYBIND11_MODULE(pyrba, m) {
  using rba::SolveOptions;
  m.doc() = "Relative-frame bundle adjustment (rba): BAL problems and monocular SLAM";
  if (!google::IsGoogleLoggingInitialized()) {
    FLAGS_logtostderr = true;  // The library's warnings go to stderr, no log files.
    google::InitGoogleLogging("pyrba");
  }
  const SolveOptions d;
  m.def(
      "solve_bal",
      [](const std::string& path, const std::string& frame, int max_iterations,
         const std::string& loss, double loss_scale, bool optimize_intrinsics, bool fix_scale,
         int num_threads) {
        return rba::SolveBal(path, {frame, max_iterations, loss, loss_scale, optimize_intrinsics,
                                    fix_scale, num_threads});
      },
      py::arg("path"), py::arg("frame") = d.frame, py::arg("max_iterations") = d.max_iterations,
      py::arg("loss") = d.loss, py::arg("loss_scale") = d.loss_scale,
      py::arg("optimize_intrinsics") = d.optimize_intrinsics, py::arg("fix_scale") = d.fix_scale,
      py::arg("num_threads") = d.num_threads,
      "Solves a BAL file in the 'relative' or 'global' frame; returns a dict with 'summary', "
      "'poses' (C, 4, 4 camera to world), 'cameras' (C, 9 BAL rows) and 'points' (P, 3).");
  m.def(
      "solve",
      [](const rba::Array& cameras, const rba::Array& points, const rba::Array& observations,
         const std::string& frame, int max_iterations, const std::string& loss, double loss_scale,
         bool optimize_intrinsics, bool fix_scale, int num_threads) {
        return rba::Solve(
            cameras, points, observations,
            {frame, max_iterations, loss, loss_scale, optimize_intrinsics, fix_scale, num_threads});
      },
      py::arg("cameras"), py::arg("points"), py::arg("observations"), py::arg("frame") = d.frame,
      py::arg("max_iterations") = d.max_iterations, py::arg("loss") = d.loss,
      py::arg("loss_scale") = d.loss_scale, py::arg("optimize_intrinsics") = d.optimize_intrinsics,
      py::arg("fix_scale") = d.fix_scale, py::arg("num_threads") = d.num_threads,
      "Solves a BAL problem given as arrays: cameras (C, 9), points (P, 3), observations (M, 4: "
      "camera, point, x, y); the same options and result as solve_bal.");
  m.def("reconstruct", &rba::Reconstruct, py::arg("type"), py::arg("path"),
        py::arg("max_frames") = 0, py::arg("calibration") = "",
        "Runs monocular SLAM over a dataset ('tum', 'euroc', 'kitti', 'folder' or 'video') frame "
        "by frame; returns a dict with the tracked frames' 'timestamps' (N), 'positions' (N, 3) "
        "and 'poses' (N, 4, 4 camera to world), and the keyframes', after a final adjustment "
        "(each frame then placed again in the finished map, as rba_reconstruct does).");
}
