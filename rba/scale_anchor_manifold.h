// The scale gauge of a monocular problem, held on the twist of one keyframe: the translational
// part rho keeps its norm while the rotation part moves freely.
//
// The block may carry more values after the twist (a keyframe block with intrinsics); they
// move freely too. The tangent space keeps all the block's dimensions; the increment along rho itself is projected out
// (the Plus Jacobian has rank 5). Keeping the tangent size equal to every other twist's lets
// Ceres detect a uniform camera block size and use its specialised Schur eliminator (2,3,6)
// instead of the dynamic one, about twice as fast on BAL problems. The projected direction has
// an exactly zero Jacobian column and Levenberg-Marquardt's diagonal damping keeps it at zero.
#ifndef RBA_SCALE_ANCHOR_MANIFOLD_H_
#define RBA_SCALE_ANCHOR_MANIFOLD_H_

#include <ceres/manifold.h>

namespace rba {

class ScaleAnchorManifold final : public ceres::Manifold {
 public:
  explicit ScaleAnchorManifold(int size = 6);
  int AmbientSize() const override { return size_; }
  int TangentSize() const override { return size_; }
  // rho' = |rho| (rho + P d_rho) / |rho + P d_rho|, P = I - rho rho^T / |rho|^2;
  // phi' = phi + d_phi. rho must not be zero.
  bool Plus(const double* x, const double* delta, double* x_plus_delta) const override;
  bool PlusJacobian(const double* x, double* jacobian) const override;
  // d_rho = P (y_rho - x_rho), d_phi = y_phi - x_phi.
  bool Minus(const double* y, const double* x, double* y_minus_x) const override;
  bool MinusJacobian(const double* x, double* jacobian) const override;

 private:
  int size_;
};

}  // namespace rba

#endif  // RBA_SCALE_ANCHOR_MANIFOLD_H_
