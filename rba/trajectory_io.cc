#include "rba/trajectory_io.h"

#include <glog/logging.h>

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <numeric>
#include <sstream>
#include <tuple>

#include "rba/atomic_file.h"
#include "rba/se3.h"
#include "rba/text_io.h"

namespace rba {
namespace {

// Largest |R^T R - I| entry and smallest det accepted for a rotation matrix read from a file
// (KITTI prints 7 significant digits), and the accepted |1 - |q|| of a quaternion.
constexpr double kRotationTolerance = 1e-2;
constexpr double kQuaternionNormTolerance = 1e-2;

void SetError(std::string* error, const std::string& message) {
  if (error != nullptr) *error = message;
}

std::string At(const std::string& path, int line) { return path + ":" + std::to_string(line); }

// The fields of a line before any '#', split at blanks (and commas when `commas`).
std::vector<std::string> SplitFields(const std::string& line, bool commas) {
  std::vector<std::string> fields;
  std::string current;
  bool in_field = false;
  for (char c : line) {
    if (c == '#') break;
    const bool separator = c == ' ' || c == '\t' || c == '\v' || c == '\f' || (commas && c == ',');
    if (separator) {
      if (in_field) fields.push_back(current);
      current.clear();
      in_field = false;
    } else {
      current += c;
      in_field = true;
    }
  }
  if (in_field) fields.push_back(current);
  return fields;
}

// Splits a csv line at commas, keeping empty fields (trimmed of blanks); "" for a comment line.
std::vector<std::string> SplitCsv(const std::string& line) {
  std::vector<std::string> fields;
  size_t start = line.find_first_not_of(" \t");
  if (start == std::string::npos || line[start] == '#') return fields;
  std::string current;
  for (size_t i = start; i <= line.size(); ++i) {
    if (i == line.size() || line[i] == ',') {
      const size_t b = current.find_first_not_of(" \t");
      const size_t e = current.find_last_not_of(" \t");
      fields.push_back(b == std::string::npos ? "" : current.substr(b, e - b + 1));
      current.clear();
    } else {
      current += line[i];
    }
  }
  return fields;
}

// Parses fields[begin, begin + count) as finite numbers; on failure sets *error at `where`.
bool ParseNumbers(const std::vector<std::string>& fields, size_t begin, size_t count,
                  const std::string& where, double* out, std::string* error) {
  for (size_t k = 0; k < count; ++k) {
    if (!ParseDouble(fields[begin + k], &out[k])) {
      SetError(error, where + ": field " + std::to_string(begin + k + 1) + " " +
                          QuoteToken(fields[begin + k]) + " is not a finite number");
      return false;
    }
  }
  return true;
}

// A unit quaternion from (w, x, y, z) read from a file, or false if its norm is not near 1.
bool MakeRotation(double w, double x, double y, double z, const std::string& where,
                  Eigen::Matrix3d* R, std::string* error) {
  Eigen::Quaterniond q(w, x, y, z);
  const double norm = q.norm();
  if (std::abs(norm - 1.0) > kQuaternionNormTolerance) {
    std::ostringstream message;
    message << where << ": quaternion norm " << norm << " is not 1";
    SetError(error, message.str());
    return false;
  }
  q.coeffs() /= norm;
  *R = q.toRotationMatrix();
  return true;
}

// The nearest rotation to a matrix read from a file, or false if it is far from one.
bool ProjectToRotation(const Eigen::Matrix3d& M, const std::string& where, Eigen::Matrix3d* R,
                       std::string* error) {
  const double orthogonality =
      (M.transpose() * M - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (!(orthogonality <= kRotationTolerance) || M.determinant() <= 0.0) {
    std::ostringstream message;
    message << where << ": the 3x3 block is not a rotation (|R^T R - I| = " << orthogonality
            << ", det = " << M.determinant() << ")";
    SetError(error, message.str());
    return false;
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  *R = svd.matrixU() * svd.matrixV().transpose();  // det > 0 as det(M) > 0 and M is near O(3).
  return true;
}

void AppendNumber(double value, std::string* out) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.17g", value);
  *out += buffer;
}

double Rms(const std::vector<double>& values) {
  double sum = 0.0;
  for (double v : values) sum += v * v;
  return values.empty() ? 0.0 : std::sqrt(sum / values.size());
}

double Mean(const std::vector<double>& values) {
  return values.empty() ? 0.0 : std::accumulate(values.begin(), values.end(), 0.0) / values.size();
}

double Median(std::vector<double> values) {
  if (values.empty()) return 0.0;
  std::sort(values.begin(), values.end());
  const size_t n = values.size();
  return n % 2 == 1 ? values[n / 2] : 0.5 * (values[n / 2 - 1] + values[n / 2]);
}

}  // namespace

bool ReadTumTrajectory(const std::string& path, Trajectory* trajectory, std::string* error) {
  std::vector<std::string> lines;
  if (!ReadTextLines(path, &lines, error)) return false;
  Trajectory out;
  for (size_t i = 0; i < lines.size(); ++i) {
    const std::vector<std::string> fields = SplitFields(lines[i], /*commas=*/true);
    if (fields.empty()) continue;
    const std::string where = At(path, static_cast<int>(i + 1));
    if (fields.size() != 8) {
      SetError(error, where + ": expected 8 fields 'timestamp tx ty tz qx qy qz qw', found " +
                          std::to_string(fields.size()));
      return false;
    }
    double v[8];
    if (!ParseNumbers(fields, 0, 8, where, v, error)) return false;
    StampedPose pose;
    pose.timestamp = v[0];
    pose.T_world_camera.t = Eigen::Vector3d(v[1], v[2], v[3]);
    if (!MakeRotation(v[7], v[4], v[5], v[6], where, &pose.T_world_camera.R, error)) {
      return false;
    }
    out.push_back(pose);
  }
  *trajectory = std::move(out);
  return true;
}

std::string TumTrajectoryToString(const Trajectory& trajectory) {
  std::string text = "# timestamp tx ty tz qx qy qz qw\n";
  for (const StampedPose& pose : trajectory) {
    Eigen::Quaterniond q(pose.T_world_camera.R);
    q.normalize();
    if (q.w() < 0) q.coeffs() = -q.coeffs();
    const double values[8] = {pose.timestamp,
                              pose.T_world_camera.t.x(),
                              pose.T_world_camera.t.y(),
                              pose.T_world_camera.t.z(),
                              q.x(),
                              q.y(),
                              q.z(),
                              q.w()};
    for (int k = 0; k < 8; ++k) {
      if (k > 0) text += ' ';
      AppendNumber(values[k], &text);
    }
    text += '\n';
  }
  return text;
}

bool WriteTumTrajectory(const std::string& path, const Trajectory& trajectory, std::string* error) {
  return WriteFileAtomically(path, TumTrajectoryToString(trajectory), error);
}

bool ReadKittiTimes(const std::string& path, std::vector<double>* times, std::string* error) {
  std::vector<std::string> lines;
  if (!ReadTextLines(path, &lines, error)) return false;
  std::vector<double> out;
  for (size_t i = 0; i < lines.size(); ++i) {
    const std::vector<std::string> fields = SplitFields(lines[i], /*commas=*/false);
    if (fields.empty()) continue;
    const std::string where = At(path, static_cast<int>(i + 1));
    if (fields.size() != 1) {
      SetError(error, where + ": expected one time per line, found " +
                          std::to_string(fields.size()) + " fields");
      return false;
    }
    double t;
    if (!ParseNumbers(fields, 0, 1, where, &t, error)) return false;
    out.push_back(t);
  }
  *times = std::move(out);
  return true;
}

bool ReadKittiTrajectory(const std::string& poses_path, const std::string& times_path,
                         Trajectory* trajectory, std::string* error) {
  std::vector<std::string> lines;
  if (!ReadTextLines(poses_path, &lines, error)) return false;
  Trajectory out;
  for (size_t i = 0; i < lines.size(); ++i) {
    const std::vector<std::string> fields = SplitFields(lines[i], /*commas=*/false);
    if (fields.empty()) continue;
    const std::string where = At(poses_path, static_cast<int>(i + 1));
    if (fields.size() != 12) {
      SetError(error, where + ": expected 12 numbers (3x4 row-major pose), found " +
                          std::to_string(fields.size()));
      return false;
    }
    double v[12];
    if (!ParseNumbers(fields, 0, 12, where, v, error)) return false;
    Eigen::Matrix3d M;
    M << v[0], v[1], v[2], v[4], v[5], v[6], v[8], v[9], v[10];
    StampedPose pose;
    pose.timestamp = static_cast<double>(out.size());
    pose.T_world_camera.t = Eigen::Vector3d(v[3], v[7], v[11]);
    if (!ProjectToRotation(M, where, &pose.T_world_camera.R, error)) return false;
    out.push_back(pose);
  }
  if (!times_path.empty()) {
    std::vector<double> times;
    if (!ReadKittiTimes(times_path, &times, error)) return false;
    if (times.size() != out.size()) {
      SetError(error, times_path + ": " + std::to_string(times.size()) + " times for " +
                          std::to_string(out.size()) + " poses in " + poses_path);
      return false;
    }
    for (size_t i = 0; i < out.size(); ++i) out[i].timestamp = times[i];
  }
  *trajectory = std::move(out);
  return true;
}

bool WriteKittiPoses(const std::string& path, const Trajectory& trajectory, std::string* error) {
  std::string text;
  for (const StampedPose& pose : trajectory) {
    const Rigid3d& T = pose.T_world_camera;
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 4; ++c) {
        if (r > 0 || c > 0) text += ' ';
        AppendNumber(c < 3 ? T.R(r, c) : T.t(r), &text);
      }
    }
    text += '\n';
  }
  return WriteFileAtomically(path, text, error);
}

bool ReadEurocGroundTruth(const std::string& path, Trajectory* T_world_body, std::string* error) {
  std::vector<std::string> lines;
  if (!ReadTextLines(path, &lines, error)) return false;
  Trajectory out;
  for (size_t i = 0; i < lines.size(); ++i) {
    const std::vector<std::string> fields = SplitCsv(lines[i]);
    if (fields.empty()) continue;
    const std::string where = At(path, static_cast<int>(i + 1));
    if (fields.size() < 8) {
      SetError(error, where +
                          ": expected at least 8 comma-separated fields "
                          "'timestamp_ns, px, py, pz, qw, qx, qy, qz', found " +
                          std::to_string(fields.size()));
      return false;
    }
    int64_t ns;
    if (!ParseInt64(fields[0], &ns)) {
      SetError(error, where + ": timestamp " + QuoteToken(fields[0]) +
                          " is not an integer number of nanoseconds");
      return false;
    }
    double v[7];
    if (!ParseNumbers(fields, 1, 7, where, v, error)) return false;
    StampedPose pose;
    pose.timestamp = static_cast<double>(ns) / 1e9;
    pose.T_world_camera.t = Eigen::Vector3d(v[0], v[1], v[2]);
    if (!MakeRotation(v[3], v[4], v[5], v[6], where, &pose.T_world_camera.R, error)) {
      return false;
    }
    out.push_back(pose);
  }
  *T_world_body = std::move(out);
  return true;
}

Trajectory BodyToCameraTrajectory(const Trajectory& T_world_body, const Rigid3d& T_body_camera) {
  Trajectory out = T_world_body;
  for (StampedPose& pose : out) pose.T_world_camera = pose.T_world_camera * T_body_camera;
  return out;
}

std::vector<TimestampMatch> Associate(const Trajectory& estimate, const Trajectory& groundtruth,
                                      double max_dt) {
  // Ground truth indices sorted by time, so that each estimate finds its candidates in a window.
  std::vector<size_t> order(groundtruth.size());
  std::iota(order.begin(), order.end(), size_t{0});
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return groundtruth[a].timestamp < groundtruth[b].timestamp;
  });
  std::vector<std::tuple<double, size_t, size_t>> candidates;  // |dt|, estimate, ground truth.
  for (size_t i = 0; i < estimate.size(); ++i) {
    const double t = estimate[i].timestamp;
    auto it = std::lower_bound(order.begin(), order.end(), t - max_dt,
                               [&](size_t g, double v) { return groundtruth[g].timestamp < v; });
    for (; it != order.end() && groundtruth[*it].timestamp <= t + max_dt; ++it) {
      const double dt = std::abs(groundtruth[*it].timestamp - t);
      if (dt <= max_dt) candidates.emplace_back(dt, i, *it);
    }
  }
  std::sort(candidates.begin(), candidates.end());
  std::vector<bool> estimate_taken(estimate.size(), false);
  std::vector<bool> groundtruth_taken(groundtruth.size(), false);
  std::vector<TimestampMatch> matches;
  for (const auto& [dt, i, g] : candidates) {
    if (estimate_taken[i] || groundtruth_taken[g]) continue;
    estimate_taken[i] = true;
    groundtruth_taken[g] = true;
    matches.push_back({i, g});
  }
  std::sort(matches.begin(), matches.end(), [&](const TimestampMatch& a, const TimestampMatch& b) {
    const double ta = estimate[a.estimate_index].timestamp;
    const double tb = estimate[b.estimate_index].timestamp;
    return ta != tb ? ta < tb : a.estimate_index < b.estimate_index;
  });
  return matches;
}

StampedPose Similarity3::operator*(const StampedPose& pose) const {
  StampedPose out;
  out.timestamp = pose.timestamp;
  out.T_world_camera.R = R * pose.T_world_camera.R;
  out.T_world_camera.t = *this * pose.T_world_camera.t;
  return out;
}

bool UmeyamaAlignment(const std::vector<Eigen::Vector3d>& source,
                      const std::vector<Eigen::Vector3d>& target, bool with_scale,
                      Similarity3* target_from_source, std::string* error) {
  if (source.size() != target.size()) {
    SetError(error, "alignment: " + std::to_string(source.size()) + " source points but " +
                        std::to_string(target.size()) + " target points");
    return false;
  }
  const size_t n = source.size();
  if (n < 2) {
    SetError(error, "alignment: needs at least 2 point pairs, got " + std::to_string(n));
    return false;
  }
  Eigen::Vector3d mean_source = Eigen::Vector3d::Zero();
  Eigen::Vector3d mean_target = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < n; ++i) {
    mean_source += source[i];
    mean_target += target[i];
  }
  mean_source /= static_cast<double>(n);
  mean_target /= static_cast<double>(n);
  double variance_source = 0.0;
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();  // 1/n sum (t - mt)(s - ms)^T.
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d s = source[i] - mean_source;
    variance_source += s.squaredNorm();
    covariance += (target[i] - mean_target) * s.transpose();
  }
  variance_source /= static_cast<double>(n);
  covariance /= static_cast<double>(n);
  if (with_scale && !(variance_source > 0.0)) {
    SetError(error, "alignment: the source points coincide, so the scale is undetermined");
    return false;
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(covariance, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Vector3d sign = Eigen::Vector3d::Ones();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0.0) sign(2) = -1.0;
  Similarity3 result;
  result.R = svd.matrixU() * sign.asDiagonal() * svd.matrixV().transpose();
  result.scale = with_scale ? svd.singularValues().dot(sign) / variance_source : 1.0;
  result.t = mean_target - result.scale * (result.R * mean_source);
  *target_from_source = result;
  return true;
}

bool AlignTrajectories(const Trajectory& estimate, const Trajectory& groundtruth,
                       const std::vector<TimestampMatch>& matches, bool with_scale,
                       Similarity3* groundtruth_from_estimate, std::string* error) {
  std::vector<Eigen::Vector3d> source;
  std::vector<Eigen::Vector3d> target;
  source.reserve(matches.size());
  target.reserve(matches.size());
  for (const TimestampMatch& m : matches) {
    CHECK_LT(m.estimate_index, estimate.size());
    CHECK_LT(m.groundtruth_index, groundtruth.size());
    source.push_back(estimate[m.estimate_index].T_world_camera.t);
    target.push_back(groundtruth[m.groundtruth_index].T_world_camera.t);
  }
  return UmeyamaAlignment(source, target, with_scale, groundtruth_from_estimate, error);
}

Trajectory TransformTrajectory(const Similarity3& similarity, const Trajectory& trajectory) {
  Trajectory out;
  out.reserve(trajectory.size());
  for (const StampedPose& pose : trajectory) out.push_back(similarity * pose);
  return out;
}

bool ComputeAte(const Trajectory& estimate, const Trajectory& groundtruth,
                const AteOptions& options, AteResult* result, std::string* error) {
  if (!(options.max_dt >= 0.0)) {
    SetError(error, "ATE: max_dt must be >= 0");
    return false;
  }
  if (!(options.min_matched_fraction >= 0.0 && options.min_matched_fraction <= 1.0)) {
    SetError(error, "ATE: min_matched_fraction must be in [0, 1]");
    return false;
  }
  AteResult out;
  if (options.by_index) {
    for (size_t i = 0; i < std::min(estimate.size(), groundtruth.size()); ++i) {
      out.matches.push_back({i, i});
    }
  } else {
    out.matches = Associate(estimate, groundtruth, options.max_dt);
  }
  const double needed =
      std::max(2.0, std::ceil(options.min_matched_fraction * static_cast<double>(estimate.size())));
  if (static_cast<double>(out.matches.size()) < needed) {
    std::ostringstream message;
    message << "ATE: only " << out.matches.size() << " of " << estimate.size()
            << " estimated poses have a ground truth pose";
    if (!options.by_index) message << " within " << options.max_dt << " s";
    message << " (ground truth: " << groundtruth.size() << " poses";
    auto span = [&message](const Trajectory& t) {
      double lo = std::numeric_limits<double>::infinity(), hi = -lo;
      for (const StampedPose& p : t) lo = std::min(lo, p.timestamp), hi = std::max(hi, p.timestamp);
      message << lo << " to " << hi << " s";
    };
    if (!estimate.empty() && !groundtruth.empty() && !options.by_index) {
      message << "; times: estimate ";
      span(estimate);
      message << ", ground truth ";
      span(groundtruth);
    }
    message << ")";
    SetError(error, message.str());
    return false;
  }
  if (!AlignTrajectories(estimate, groundtruth, out.matches, options.with_scale, &out.alignment,
                         error)) {
    return false;
  }
  out.errors.reserve(out.matches.size());
  for (const TimestampMatch& m : out.matches) {
    const Eigen::Vector3d p = out.alignment * estimate[m.estimate_index].T_world_camera.t;
    out.errors.push_back((groundtruth[m.groundtruth_index].T_world_camera.t - p).norm());
  }
  out.matched = out.matches.size();
  out.scale = out.alignment.scale;
  out.rmse = Rms(out.errors);
  out.mean = Mean(out.errors);
  out.median = Median(out.errors);
  out.max = *std::max_element(out.errors.begin(), out.errors.end());
  *result = std::move(out);
  return true;
}

bool ComputeRpe(const Trajectory& estimate, const Trajectory& groundtruth,
                const std::vector<TimestampMatch>& matches, const RpeOptions& options,
                RpeResult* result, std::string* error) {
  const bool by_distance = options.delta_metres > 0.0;
  if (!by_distance && options.delta_frames < 1) {
    SetError(error, "RPE: delta_frames must be >= 1 (or delta_metres > 0)");
    return false;
  }
  if (!(options.delta_metres >= 0.0)) {
    SetError(error, "RPE: delta_metres must be >= 0");
    return false;
  }
  const size_t n = matches.size();
  // Distance travelled by the ground truth up to each match.
  std::vector<double> travelled(n, 0.0);
  for (size_t k = 1; k < n; ++k) {
    travelled[k] =
        travelled[k - 1] + (groundtruth[matches[k].groundtruth_index].T_world_camera.t -
                            groundtruth[matches[k - 1].groundtruth_index].T_world_camera.t)
                               .norm();
  }
  std::vector<double> translation_errors;
  std::vector<double> rotation_errors;
  size_t j = 0;
  for (size_t i = 0; i < n; ++i) {
    if (by_distance) {
      j = std::max(j, i + 1);
      while (j < n && travelled[j] - travelled[i] < options.delta_metres) ++j;
    } else {
      j = i + static_cast<size_t>(options.delta_frames);
    }
    if (j >= n) break;
    const Rigid3d& Gi = groundtruth[matches[i].groundtruth_index].T_world_camera;
    const Rigid3d& Gj = groundtruth[matches[j].groundtruth_index].T_world_camera;
    const Rigid3d& Pi = estimate[matches[i].estimate_index].T_world_camera;
    const Rigid3d& Pj = estimate[matches[j].estimate_index].T_world_camera;
    const Rigid3d E = (Gi.Inverse() * Gj).Inverse() * (Pi.Inverse() * Pj);
    translation_errors.push_back(E.t.norm());
    rotation_errors.push_back(LogSO3(E.R).norm() * 180.0 / M_PI);
  }
  if (translation_errors.empty()) {
    std::ostringstream message;
    message << "RPE: no pair of the " << n << " matched poses is ";
    if (by_distance) {
      message << options.delta_metres << " m of ground truth travel apart";
    } else {
      message << options.delta_frames << " frames apart";
    }
    SetError(error, message.str());
    return false;
  }
  RpeResult out;
  out.pairs = translation_errors.size();
  out.translation_rmse = Rms(translation_errors);
  out.translation_mean = Mean(translation_errors);
  out.translation_max = *std::max_element(translation_errors.begin(), translation_errors.end());
  out.rotation_rmse_deg = Rms(rotation_errors);
  *result = out;
  return true;
}

bool ComputeScaleProfile(const Trajectory& estimate, const Trajectory& groundtruth,
                         const std::vector<TimestampMatch>& matches, size_t window,
                         std::vector<ScaleWindow>* profile, std::string* error) {
  profile->clear();
  if (window < 2) {
    SetError(error, "scale profile: window must be >= 2 poses, got " + std::to_string(window));
    return false;
  }
  if (matches.size() < 2) {
    SetError(error, "scale profile: fewer than 2 matched poses");
    return false;
  }
  for (size_t first = 0; first + 1 < matches.size(); first += window) {
    ScaleWindow w;
    w.first = first;
    w.count = std::min(window, matches.size() - first);
    if (w.count < 2) break;
    w.groundtruth_time = groundtruth[matches[first].groundtruth_index].timestamp;
    std::vector<Eigen::Vector3d> source, target;
    double estimate_length = 0.0, groundtruth_length = 0.0;
    for (size_t i = first; i < first + w.count; ++i) {
      source.push_back(estimate[matches[i].estimate_index].T_world_camera.t);
      target.push_back(groundtruth[matches[i].groundtruth_index].T_world_camera.t);
      if (i > first) {
        estimate_length += (source.back() - source[source.size() - 2]).norm();
        groundtruth_length += (target.back() - target[target.size() - 2]).norm();
      }
    }
    Similarity3 similarity;
    std::string ignored;
    w.scale = UmeyamaAlignment(source, target, /*with_scale=*/true, &similarity, &ignored)
                  ? similarity.scale
                  : std::numeric_limits<double>::quiet_NaN();
    w.spacing_ratio = groundtruth_length > 0.0 ? estimate_length / groundtruth_length
                                               : std::numeric_limits<double>::quiet_NaN();
    profile->push_back(w);
  }
  return true;
}

}  // namespace rba
