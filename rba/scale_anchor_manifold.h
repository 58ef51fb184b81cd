// The scale gauge of a monocular problem, held on the twist of one keyframe: the translational
// part rho keeps its norm while the rotation part moves freely.
//
// The block may carry more values after the twist (a keyframe block with intrinsics); they
// move freely too. The tangent space keeps all the block's dimensions: the first two move rho
// on its sphere (along an orthonormal basis u1, u2 of the plane orthogonal to rho), the third
// is the radial direction and does nothing (the Plus Jacobian has rank size - 1).
//
// Keeping the tangent size equal to every other twist's lets Ceres detect one camera block
// size and use its specialised Schur eliminator (2,3,6 or 2,3,9) instead of the dynamic one,
// about twice as fast on BAL problems. The idle direction has an exactly zero Jacobian column,
// so its pivot is Levenberg-Marquardt's damping alone, positive, and its step exactly zero.
#ifndef RBA_SCALE_ANCHOR_MANIFOLD_H_
#define RBA_SCALE_ANCHOR_MANIFOLD_H_

#include <ceres/manifold.h>

namespace rba {

class ScaleAnchorManifold final : public ceres::Manifold {
 public:
  explicit ScaleAnchorManifold(int size = 6);
  int AmbientSize() const override { return size_; }
  int TangentSize() const override { return size_; }
  // rho' = |rho| (rho + B d_rho) / |rho + B d_rho|, B = [u1, u2, 0]; the rest adds.
  // rho must not be zero.
  bool Plus(const double* x, const double* delta, double* x_plus_delta) const override;
  bool PlusJacobian(const double* x, double* jacobian) const override;
  // d_rho = B^T (y_rho - x_rho); the rest subtracts.
  bool Minus(const double* y, const double* x, double* y_minus_x) const override;
  bool MinusJacobian(const double* x, double* jacobian) const override;

 private:
  int size_;
};

}  // namespace rba

#endif  // RBA_SCALE_ANCHOR_MANIFOLD_H_
