#include "rba/pose_cache.h"

#include <glog/logging.h>

namespace rba {

const PoseCache::Entry* PoseCache::Add(const double* twist) {
  CHECK_LT(entries_.size(), entries_.capacity()) << "PoseCache capacity exceeded";
  Entry entry;
  entry.twist = twist;
  entry.T = ExpSE3(twist);
  entry.T_inverse = entry.T.Inverse();
  entry.left_jacobian = LeftJacobianSE3(Eigen::Map<const Vector6d>(twist));
  entries_.push_back(entry);
  return &entries_.back();
}

void PoseCache::Update(bool with_jacobians) {
  for (Entry& entry : entries_) {
    entry.T = ExpSE3(entry.twist);
    entry.T_inverse = entry.T.Inverse();
    if (with_jacobians) {
      entry.left_jacobian = LeftJacobianSE3(Eigen::Map<const Vector6d>(entry.twist));
    }
  }
  jacobians_valid_ = with_jacobians;
}

void PoseCache::PrepareForEvaluation(bool evaluate_jacobians, bool new_evaluation_point) {
  if (new_evaluation_point) {
    Update(evaluate_jacobians);
  } else if (evaluate_jacobians && !jacobians_valid_) {
    for (Entry& entry : entries_) {
      entry.left_jacobian = LeftJacobianSE3(Eigen::Map<const Vector6d>(entry.twist));
    }
    jacobians_valid_ = true;
  }
}

}  // namespace rba
