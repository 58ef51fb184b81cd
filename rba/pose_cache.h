// Per-keyframe transforms shared by every residual of a problem: exp(xi), its inverse and the
// left Jacobian of each twist, computed once per evaluation point (Ceres calls
// PrepareForEvaluation before it evaluates residuals or Jacobians at a new point) instead of
// once per residual and link. The analytic chain residual reads them; its result is the same
// as computing them from the parameters (a test checks it).
#ifndef RBA_POSE_CACHE_H_
#define RBA_POSE_CACHE_H_

#include <ceres/evaluation_callback.h>

#include <vector>

#include "rba/se3.h"

namespace rba {

class PoseCache final : public ceres::EvaluationCallback {
 public:
  struct Entry {
    const double* twist = nullptr;  // The parameter block (its first six values).
    Rigid3d T;                      // exp(xi).
    Rigid3d T_inverse;
    Matrix6d left_jacobian;  // Valid after an evaluation with Jacobians.
  };

  // Reserves room for `capacity` entries; Add never reallocates beyond it, so the entries'
  // addresses stay valid for the residuals that hold them.
  explicit PoseCache(size_t capacity) { entries_.reserve(capacity); }

  // Registers a twist and computes its entry from the current values.
  const Entry* Add(const double* twist);

  void PrepareForEvaluation(bool evaluate_jacobians, bool new_evaluation_point) override;

 private:
  void Update(bool with_jacobians);

  std::vector<Entry> entries_;
  bool jacobians_valid_ = false;
};

}  // namespace rba

#endif  // RBA_POSE_CACHE_H_
