// Recursive control-horizon extension (Lemma 8.1; 11.20-11.28): the moves for M = m + n from
// those for M = m with an (n nu) x (n nu) update, so a second controller that differs only in
// M costs one small solve per interval instead of a second design and solve.
#pragma once

#include "core/control/controller.hpp"

namespace armpc {

class HorizonExtension {
 public:
  HorizonExtension() = default;
  /// base: the M = m design; extra: n >= 1 more moves. Same N2, weights and gamma as base.
  HorizonExtension(const ControllerDesign& base, const ArmarkovModel& model, int extra);

  int extra() const { return extra_; }
  /// dU_{m+n} from dU_m and the error E (8.49-8.50, 11.23-11.24); no allocation.
  void extend(const Vector& base_moves, const Vector& error, Eigen::Ref<Vector> extended_moves);
  /// The unconstrained gains of the M = m + n design (8.65, 8.74) from the base's, by the same
  /// block solve (11.25-11.28) applied to every column: K_e's right-hand side G'Q gains the rows
  /// x'Q, K_inf's gamma_inf2 x_inf' gains zero rows (x_inf acts on the first move only).
  /// Setup only (allocates).
  void extend_gains(Matrix& gain_error, Matrix& gain_steady_state) const;

 private:
  const ControllerDesign* base_ = nullptr;
  int extra_ = 0;
  Matrix x_;                // x_{m+n}: the extra columns of G_{m+n} (11.21)
  Matrix xq_t_;             // x' Q
  Matrix g3_;               // G_3 = (G'QG + Lambda + ...)^-1 G'Q x  (11.28)
  Eigen::LDLT<Matrix> g2_;  // factor of G_2^-1 = x'Qx + Lambda_n - x'Q G_m G_3  (11.27)
  Vector residual_, rhs_, tail_;
};

}  // namespace armpc
