#include "frontend/two_view_initializer.h"

#include <ceres/ceres.h>
#include <glog/logging.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <iomanip>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <sstream>

#include "rba/bundle_adjuster.h"

namespace rba {
namespace {

constexpr double kChi2OneDof = 3.841;  // 95% quantiles of the chi-square distribution.
constexpr double kChi2TwoDof = 5.991;
constexpr double kAmbiguityRatio = 0.75;  // Second-best / best points in front (ORB-SLAM).
constexpr double kRansacConfidence = 0.999;
constexpr int kRansacIterations = 2000;
constexpr double kRadToDeg = 180.0 / M_PI;

std::string Format(double value) {
  std::ostringstream out;
  out << std::setprecision(3) << value;
  return out.str();
}

double Median(std::vector<double> values) {
  if (values.empty()) return 0.0;
  const auto middle = values.begin() + values.size() / 2;
  std::nth_element(values.begin(), middle, values.end());
  return *middle;
}

Eigen::Vector3d Homogeneous(const Eigen::Vector2d& x) { return Eigen::Vector3d(x.x(), x.y(), 1.0); }

// The matches whose pixels undistort: normalised coordinates, pixels, and the inverse
// transposed Jacobians of the projection (pixel by normalised point) at each, which turn a
// line normal in normalised coordinates into one in pixels.
struct UsableMatches {
  std::vector<int> match;  // Index into the input matches.
  std::vector<Eigen::Vector2d> x1, x2, pixel1, pixel2;
  std::vector<Eigen::Matrix2d> J1_inv_T, J2_inv_T;
  size_t size() const { return match.size(); }
};

bool AddUsable(const Camera& camera, int match, const Eigen::Vector2d& pixel1,
               const Eigen::Vector2d& pixel2, UsableMatches* usable) {
  Eigen::Vector2d x1, x2;
  if (!camera.Unproject(pixel1, &x1) || !camera.Unproject(pixel2, &x2)) return false;
  Eigen::Matrix2d J_inv_T[2];
  for (int view = 0; view < 2; ++view) {
    const Eigen::Vector2d& x = view == 0 ? x1 : x2;
    double uv[2], J[6];
    PinholeRadTanModel::ProjectWithJacobians(camera.params.data(), Homogeneous(x), uv, J, nullptr);
    Eigen::Matrix2d J_xy;  // At z = 1, d uv / d(x, y) is the first two columns.
    J_xy << J[0], J[1], J[3], J[4];
    if (!(std::abs(J_xy.determinant()) > 1e-12)) return false;
    J_inv_T[view] = J_xy.inverse().transpose();
  }
  usable->match.push_back(match);
  usable->x1.push_back(x1);
  usable->x2.push_back(x2);
  usable->pixel1.push_back(pixel1);
  usable->pixel2.push_back(pixel2);
  usable->J1_inv_T.push_back(J_inv_T[0]);
  usable->J2_inv_T.push_back(J_inv_T[1]);
  return true;
}

// A model's symmetric score and inliers (see the header, step 3).
struct ModelScore {
  double score = 0.0;
  std::vector<bool> inlier;  // Per usable match.
  int num_inliers = 0;
};

// Adds the score of one image error, e2 the squared error over sigma^2; false if the error
// fails its test (or is not finite).
bool AddError(double e2, double chi2, double* score) {
  if (!(e2 < chi2)) return false;
  *score += kChi2TwoDof - e2;
  return true;
}

// Squared pixel distance between the projection of the normalised point h (homogeneous) and a
// pixel; infinite if h is at infinity.
double TransferError2(const Camera& camera, const Eigen::Vector3d& h,
                      const Eigen::Vector2d& pixel) {
  if (!(std::abs(h.z()) > 1e-12)) return std::numeric_limits<double>::infinity();
  Eigen::Vector2d uv;
  camera.Project(Homogeneous(h.hnormalized()), &uv);
  return (uv - pixel).squaredNorm();
}

// Transfer errors x1 -> H x1 in image 2 and x2 -> H^-1 x2 in image 1, in pixels.
ModelScore ScoreHomography(const Camera& camera, const Eigen::Matrix3d& H, const UsableMatches& m,
                           double inv_sigma2) {
  ModelScore out;
  out.inlier.assign(m.size(), false);
  const Eigen::FullPivLU<Eigen::Matrix3d> lu(H);
  if (!lu.isInvertible()) return out;
  const Eigen::Matrix3d H_inv = lu.inverse();
  for (size_t k = 0; k < m.size(); ++k) {
    const double e2 = TransferError2(camera, H * Homogeneous(m.x1[k]), m.pixel2[k]) * inv_sigma2;
    const double e1 =
        TransferError2(camera, H_inv * Homogeneous(m.x2[k]), m.pixel1[k]) * inv_sigma2;
    // Not short-circuited: each image that passes scores.
    const bool in2 = AddError(e2, kChi2TwoDof, &out.score);
    const bool in1 = AddError(e1, kChi2TwoDof, &out.score);
    if (in1 && in2) {
      out.inlier[k] = true;
      ++out.num_inliers;
    }
  }
  return out;
}

// Distances to the epipolar lines in both images, in pixels: a line l in normalised
// coordinates is, near the point x, |[x; 1] . l| / |J^-T l_12| pixels away.
ModelScore ScoreEssential(const Eigen::Matrix3d& E, const UsableMatches& m, double inv_sigma2) {
  ModelScore out;
  out.inlier.assign(m.size(), false);
  for (size_t k = 0; k < m.size(); ++k) {
    const Eigen::Vector3d l2 = E * Homogeneous(m.x1[k]);              // Line in image 2.
    const Eigen::Vector3d l1 = E.transpose() * Homogeneous(m.x2[k]);  // Line in image 1.
    const double residual = Homogeneous(m.x2[k]).dot(l2);
    const double r2 = residual * residual * inv_sigma2;
    const double e2 = r2 / (m.J2_inv_T[k] * l2.head<2>()).squaredNorm();
    const double e1 = r2 / (m.J1_inv_T[k] * l1.head<2>()).squaredNorm();
    const bool in2 = AddError(e2, kChi2OneDof, &out.score);
    const bool in1 = AddError(e1, kChi2OneDof, &out.score);
    if (in1 && in2) {
      out.inlier[k] = true;
      ++out.num_inliers;
    }
  }
  return out;
}

// A pose candidate T_second_first (x2 = R x1 + t, |t| = 1 or 0) and how its inliers triangulate.
struct Candidate {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> points;  // First camera's frame, per match.
  std::vector<bool> in_front;           // Ahead of both cameras, small reprojection error.
  std::vector<double> parallax_deg;     // Per match, for the inliers.
  int num_in_front = 0;
};

// Triangulates the inliers by the midpoint of the rays, in the first camera's frame; per-match
// outputs are indexed by the input match.
void Triangulate(const Camera& camera, const UsableMatches& m, const std::vector<bool>& inlier,
                 size_t num_matches, double max_error_px, Candidate* candidate) {
  candidate->points.assign(num_matches, Eigen::Vector3d::Zero());
  candidate->in_front.assign(num_matches, false);
  candidate->parallax_deg.assign(num_matches, 0.0);
  candidate->num_in_front = 0;
  const Eigen::Matrix3d R_first_second = candidate->R.transpose();
  const Eigen::Vector3d center_second = -(R_first_second * candidate->t);
  const double max_error2 = max_error_px * max_error_px;
  for (size_t k = 0; k < m.size(); ++k) {
    if (!inlier[k]) continue;
    const int i = m.match[k];
    const Eigen::Vector3d r1 = Homogeneous(m.x1[k]);
    const Eigen::Vector3d r2 = R_first_second * Homogeneous(m.x2[k]);
    const double cos_angle = r1.dot(r2) / (r1.norm() * r2.norm());
    candidate->parallax_deg[i] = std::acos(std::clamp(cos_angle, -1.0, 1.0)) * kRadToDeg;
    // Depths l1, l2 along the rays minimising |l1 r1 - (c2 + l2 r2)|^2.
    Eigen::Matrix2d A;
    A << r1.dot(r1), -r1.dot(r2), r1.dot(r2), -r2.dot(r2);
    const double det = A.determinant();
    if (std::abs(det) < 1e-14 * r1.squaredNorm() * r2.squaredNorm()) continue;  // Parallel.
    const Eigen::Vector2d depths =
        A.inverse() * Eigen::Vector2d(r1.dot(center_second), r2.dot(center_second));
    if (!(depths(0) > 0.0 && depths(1) > 0.0)) continue;
    const Eigen::Vector3d p_first = 0.5 * (depths(0) * r1 + center_second + depths(1) * r2);
    const Eigen::Vector3d p_second = candidate->R * p_first + candidate->t;
    Eigen::Vector2d uv1, uv2;
    if (!camera.Project(p_first, &uv1) || !camera.Project(p_second, &uv2)) continue;
    if ((uv1 - m.pixel1[k]).squaredNorm() > max_error2 ||
        (uv2 - m.pixel2[k]).squaredNorm() > max_error2) {
      continue;
    }
    candidate->points[i] = p_first;
    candidate->in_front[i] = true;
    ++candidate->num_in_front;
  }
}

// The Sampson error of a match under E = [t]x R in pixels over sigma: the first-order distance
// of the pixel pair to the epipolar constraint, the normalised gradients mapped to pixels by
// the inverse transposed projection Jacobians. R = Exp(delta) R0.
struct SampsonError {
  template <typename T>
  bool operator()(const T* delta, const T* t, T* residual) const {
    const Matrix3<T> R = ExpSO3(Vector3<T>(delta[0], delta[1], delta[2])) * R0.cast<T>();
    const Matrix3<T> E = Hat(Vector3<T>(t[0], t[1], t[2])) * R;
    const Vector3<T> l2 = E * x1.cast<T>();
    const Vector3<T> l1 = E.transpose() * x2.cast<T>();
    const Eigen::Matrix<T, 2, 1> g2 = J2_inv_T.cast<T>() * l2.template head<2>();
    const Eigen::Matrix<T, 2, 1> g1 = J1_inv_T.cast<T>() * l1.template head<2>();
    using std::sqrt;
    residual[0] = x2.cast<T>().dot(l2) / sqrt(g1.squaredNorm() + g2.squaredNorm()) * T(inv_sigma);
    return true;
  }

  Eigen::Matrix3d R0;
  Eigen::Vector3d x1, x2;  // Homogeneous normalised points.
  Eigen::Matrix2d J1_inv_T, J2_inv_T;
  double inv_sigma;
};

// Refines the rotation and translation direction of an essential-matrix pose over the inliers
// by the Sampson error (Huber, scale sigma); false, leaving the pose as it was, if the solve
// fails.
bool RefineEssentialPose(const UsableMatches& m, const std::vector<bool>& inlier, double sigma_px,
                         Eigen::Matrix3d* R, Eigen::Vector3d* t) {
  double delta[3] = {0.0, 0.0, 0.0};
  double direction[3] = {t->x(), t->y(), t->z()};
  ceres::HuberLoss loss(1.0);  // In units of sigma; outlives the problem.
  ceres::Problem::Options problem_options;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  for (size_t k = 0; k < m.size(); ++k) {
    if (!inlier[k]) continue;
    auto* cost = new ceres::AutoDiffCostFunction<SampsonError, 1, 3, 3>(
        new SampsonError{*R, Homogeneous(m.x1[k]), Homogeneous(m.x2[k]), m.J1_inv_T[k],
                         m.J2_inv_T[k], 1.0 / sigma_px});
    problem.AddResidualBlock(cost, &loss, delta, direction);
  }
  if (problem.NumResidualBlocks() < 5) return false;
  problem.SetManifold(direction, new ceres::SphereManifold<3>());
  ceres::Solver::Options solver;
  solver.linear_solver_type = ceres::DENSE_QR;
  solver.max_num_iterations = 20;
  solver.num_threads = 1;
  solver.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(solver, &problem, &summary);
  if (!summary.IsSolutionUsable()) return false;
  *R = ExpSO3(Eigen::Vector3d(delta[0], delta[1], delta[2])) * *R;
  *t = Eigen::Vector3d(direction[0], direction[1], direction[2]).normalized();
  return true;
}

Eigen::Matrix3d ToEigen(const cv::Mat& m) {
  Eigen::Matrix3d out;
  cv::cv2eigen(m, out);
  return out;
}

std::vector<Candidate> HomographyCandidates(Eigen::Matrix3d H, const UsableMatches& m,
                                            const std::vector<bool>& inlier) {
  // H = R + t n^T / d maps X1 to X2 for points on the plane, so H x1 is a positive multiple of
  // x2: fix the sign that findHomography left free (the decomposition assumes it).
  int positive = 0, negative = 0;
  for (size_t k = 0; k < m.size(); ++k) {
    if (!inlier[k]) continue;
    (H * Homogeneous(m.x1[k])).dot(Homogeneous(m.x2[k])) > 0.0 ? ++positive : ++negative;
  }
  if (negative > positive) H = -H;
  cv::Mat H_cv;
  cv::eigen2cv(H, H_cv);
  std::vector<cv::Mat> rotations, translations, normals;
  cv::decomposeHomographyMat(H_cv, cv::Mat::eye(3, 3, CV_64F), rotations, translations, normals);
  std::vector<Candidate> candidates;
  for (size_t s = 0; s < rotations.size(); ++s) {
    Candidate c;
    c.R = ToEigen(rotations[s]);
    cv::cv2eigen(translations[s], c.t);
    const double norm = c.t.norm();
    c.t = norm > 1e-12 ? Eigen::Vector3d(c.t / norm) : Eigen::Vector3d::Zero();
    candidates.push_back(c);
  }
  return candidates;
}

std::vector<Candidate> EssentialCandidates(const Eigen::Matrix3d& E) {
  cv::Mat E_cv, R1, R2, t;
  cv::eigen2cv(E, E_cv);
  cv::decomposeEssentialMat(E_cv, R1, R2, t);
  Eigen::Vector3d t_e;
  cv::cv2eigen(t, t_e);
  t_e.normalize();
  std::vector<Candidate> candidates;
  for (const cv::Mat& R : {R1, R2}) {
    for (double sign : {1.0, -1.0}) {
      Candidate c;
      c.R = ToEigen(R);
      c.t = sign * t_e;
      candidates.push_back(c);
    }
  }
  return candidates;
}

}  // namespace

bool TwoViewOptions::Check(std::string* error) const {
  if (!(ransac_threshold_px > 0.0) || !std::isfinite(ransac_threshold_px)) {
    *error = "ransac_threshold_px must be > 0, got " + Format(ransac_threshold_px);
  } else if (!(min_parallax_deg > 0.0 && min_parallax_deg < 90.0)) {
    *error = "min_parallax_deg must be in (0, 90), got " + Format(min_parallax_deg);
  } else if (min_inliers < 8) {
    *error = "min_inliers must be >= 8, got " + std::to_string(min_inliers);
  } else if (min_triangulated < 1 || min_triangulated > min_inliers) {
    *error = "min_triangulated must be in [1, min_inliers = " + std::to_string(min_inliers) +
             "], got " + std::to_string(min_triangulated);
  } else if (!(homography_ratio > 0.0 && homography_ratio < 1.0)) {
    *error = "homography_ratio must be in (0, 1), got " + Format(homography_ratio);
  } else {
    return true;
  }
  return false;
}

TwoViewResult InitializeTwoView(const Camera& camera,
                                const std::vector<Eigen::Vector2d>& pixels_first,
                                const std::vector<Eigen::Vector2d>& pixels_second,
                                const TwoViewOptions& options) {
  CHECK_EQ(pixels_first.size(), pixels_second.size());
  TwoViewResult result;
  const size_t num_matches = pixels_first.size();
  result.points_first.assign(num_matches, Eigen::Vector3d::Zero());
  result.valid.assign(num_matches, false);
  if (!options.Check(&result.reason)) return result;
  if (camera.model != CameraModel::kPinholeRadTan) {
    result.reason = std::string("camera model ") + CameraModelName(camera.model) +
                    " is not supported (pinhole only)";
    return result;
  }

  // 1. Normalised coordinates of the matches that undistort.
  UsableMatches usable;
  for (size_t i = 0; i < num_matches; ++i) {
    AddUsable(camera, static_cast<int>(i), pixels_first[i], pixels_second[i], &usable);
  }
  const int num_usable = static_cast<int>(usable.size());
  if (num_usable < options.min_inliers) {
    result.reason = "too few matches: " + std::to_string(num_usable) + " usable of " +
                    std::to_string(num_matches) + " < min_inliers " +
                    std::to_string(options.min_inliers);
    return result;
  }

  // 2. Both models by RANSAC, in normalised coordinates.
  const double focal = 0.5 * (camera.params[0] + camera.params[1]);
  const double threshold = options.ransac_threshold_px / focal;
  std::vector<cv::Point2d> cv1, cv2;
  for (int k = 0; k < num_usable; ++k) {
    cv1.emplace_back(usable.x1[k].x(), usable.x1[k].y());
    cv2.emplace_back(usable.x2[k].x(), usable.x2[k].y());
  }
  const cv::Mat H_cv = cv::findHomography(cv1, cv2, cv::RANSAC, threshold, cv::noArray(),
                                          kRansacIterations, kRansacConfidence);
  const cv::Mat E_cv =
      cv::findEssentialMat(cv1, cv2, cv::Mat::eye(3, 3, CV_64F), cv::RANSAC, kRansacConfidence,
                           threshold, kRansacIterations, cv::noArray());

  // 3. Symmetric scores, in pixels. findEssentialMat may return several solutions stacked:
  // keep the best.
  const double inv_sigma2 = 1.0 / (options.ransac_threshold_px * options.ransac_threshold_px);
  ModelScore score_h, score_e;
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero(), E = Eigen::Matrix3d::Zero();
  if (H_cv.rows == 3 && H_cv.cols == 3) {
    H = ToEigen(H_cv);
    score_h = ScoreHomography(camera, H, usable, inv_sigma2);
    // Refit by least squares on the symmetric inliers, which RANSAC's one-sided test in
    // normalised units only approximates; kept if it scores better.
    std::vector<cv::Point2d> in1, in2;
    for (int k = 0; k < num_usable; ++k) {
      if (score_h.inlier[k]) {
        in1.push_back(cv1[k]);
        in2.push_back(cv2[k]);
      }
    }
    const cv::Mat refit = in1.size() >= 4 ? cv::findHomography(in1, in2, 0) : cv::Mat();
    if (refit.rows == 3 && refit.cols == 3) {
      ModelScore s = ScoreHomography(camera, ToEigen(refit), usable, inv_sigma2);
      if (s.score > score_h.score) {
        score_h = std::move(s);
        H = ToEigen(refit);
      }
    }
  }
  for (int row = 0; E_cv.cols == 3 && row + 3 <= E_cv.rows; row += 3) {
    const Eigen::Matrix3d E_candidate = ToEigen(E_cv.rowRange(row, row + 3));
    ModelScore s = ScoreEssential(E_candidate, usable, inv_sigma2);
    if (row == 0 || s.score > score_e.score) {
      score_e = std::move(s);
      E = E_candidate;
    }
  }
  result.score_homography = score_h.score;
  result.score_essential = score_e.score;
  const double total = score_h.score + score_e.score;
  if (!(total > 0.0)) {
    result.reason = "neither a homography nor an essential matrix fits the matches";
    return result;
  }
  const bool use_homography = score_h.score / total > options.homography_ratio;
  result.model = use_homography ? "homography" : "essential";
  const ModelScore& chosen = use_homography ? score_h : score_e;
  result.num_inliers = chosen.num_inliers;
  if (chosen.num_inliers < options.min_inliers) {
    result.reason = "too few inliers: " + std::to_string(chosen.num_inliers) + " of the " +
                    result.model + " < min_inliers " + std::to_string(options.min_inliers);
    return result;
  }

  // 4. The candidate poses, each triangulating the inliers; most points in front wins.
  std::vector<Candidate> candidates =
      use_homography ? HomographyCandidates(H, usable, chosen.inlier) : EssentialCandidates(E);
  if (candidates.empty()) {
    result.reason = "the " + result.model + " did not decompose into a pose";
    return result;
  }
  int best = 0, second_count = 0;
  for (size_t c = 0; c < candidates.size(); ++c) {
    Triangulate(camera, usable, chosen.inlier, num_matches, options.ransac_threshold_px,
                &candidates[c]);
    if (c == 0) continue;
    if (candidates[c].num_in_front > candidates[best].num_in_front) {
      second_count = candidates[best].num_in_front;
      best = static_cast<int>(c);
    } else {
      second_count = std::max(second_count, candidates[c].num_in_front);
    }
  }
  if (!use_homography) {
    Candidate refined = candidates[best];
    if (RefineEssentialPose(usable, chosen.inlier, options.ransac_threshold_px, &refined.R,
                            &refined.t)) {
      Triangulate(camera, usable, chosen.inlier, num_matches, options.ransac_threshold_px,
                  &refined);
      candidates[best] = std::move(refined);
    }
  }
  const Candidate& pose = candidates[best];
  result.T_first_second = Rigid3d{pose.R, pose.t}.Inverse();

  // 5. Parallax, ambiguity, enough valid points.
  std::vector<double> parallax_in_front, parallax_inliers;
  for (int k = 0; k < num_usable; ++k) {
    if (!chosen.inlier[k]) continue;
    const int i = usable.match[k];
    parallax_inliers.push_back(pose.parallax_deg[i]);
    if (pose.in_front[i]) parallax_in_front.push_back(pose.parallax_deg[i]);
  }
  result.median_parallax_deg =
      Median(parallax_in_front.empty() ? parallax_inliers : parallax_in_front);
  if (!(result.median_parallax_deg > options.min_parallax_deg)) {
    result.reason = "median parallax " + Format(result.median_parallax_deg) + " deg < " +
                    Format(options.min_parallax_deg) +
                    " deg (camera barely moved, or only rotated)";
    return result;
  }
  if (second_count > kAmbiguityRatio * pose.num_in_front) {
    result.reason = "ambiguous " + result.model + " pose: two solutions put " +
                    std::to_string(pose.num_in_front) + " and " + std::to_string(second_count) +
                    " points in front of both cameras";
    return result;
  }
  const double min_point_parallax_deg = 0.25 * options.min_parallax_deg;
  for (size_t i = 0; i < num_matches; ++i) {
    if (pose.in_front[i] && pose.parallax_deg[i] >= min_point_parallax_deg) {
      result.valid[i] = true;
      result.points_first[i] = pose.points[i];
      ++result.num_valid;
    }
  }
  if (result.num_valid < options.min_triangulated) {
    result.reason = "too few triangulated points: " + std::to_string(result.num_valid) + " of " +
                    std::to_string(chosen.num_inliers) +
                    " inliers in front with parallax >= " + Format(min_point_parallax_deg) +
                    " deg < min_triangulated " + std::to_string(options.min_triangulated);
    return result;
  }
  result.success = true;
  return result;
}

bool BuildInitialMap(const Camera& camera, const std::vector<Eigen::Vector2d>& pixels_first,
                     const std::vector<Eigen::Vector2d>& pixels_second, const TwoViewResult& result,
                     Map* map, std::vector<int>* landmark_of_match, std::string* error) {
  CHECK(map != nullptr);
  CHECK(landmark_of_match != nullptr);
  CHECK(error != nullptr);
  if (!result.success) {
    *error = "the two-view initialisation did not succeed: " + result.reason;
    return false;
  }
  const size_t num_matches = pixels_first.size();
  if (pixels_second.size() != num_matches || result.valid.size() != num_matches ||
      result.points_first.size() != num_matches) {
    *error = "the result has " + std::to_string(result.valid.size()) + " matches, the pixels " +
             std::to_string(num_matches) + " and " + std::to_string(pixels_second.size());
    return false;
  }
  Map built;
  const CameraId camera_id = built.AddCamera(camera);
  const KeyframeId first = built.AddKeyframe(kInvalidKeyframe, Vector6d::Zero(), camera_id);
  const KeyframeId second = built.AddKeyframe(first, LogSE3(result.T_first_second), camera_id);
  landmark_of_match->assign(num_matches, -1);
  for (size_t i = 0; i < num_matches; ++i) {
    if (!result.valid[i]) continue;
    const LandmarkId landmark = built.AddLandmark(first, result.points_first[i]);
    built.AddMeasurement(landmark, first, pixels_first[i]);
    built.AddMeasurement(landmark, second, pixels_second[i]);
    (*landmark_of_match)[i] = static_cast<int>(landmark);
  }
  if (built.num_landmarks() == 0) {
    *error = "the result has no valid match";
    return false;
  }

  BundleAdjusterOptions options;
  options.loss = LossType::kHuber;
  options.loss_scale = 1.0;
  options.fix_scale = true;
  // Two keyframes: the automatic linear solver choice factors their system densely.
  AdjustmentSummary summary;
  if (!Adjust(options, ProblemSelection(), &built, &summary, error)) {
    *error = "initial bundle adjustment: " + *error;
    return false;
  }
  VLOG(1) << "initial map: " << summary.BriefReport();
  *map = std::move(built);
  return true;
}

}  // namespace rba
