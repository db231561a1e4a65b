#include "core/control/horizon_extension.hpp"

namespace armpc {

HorizonExtension::HorizonExtension(const ControllerDesign& base, const ArmarkovModel& model, int extra)
    : base_(&base), extra_(extra) {
  if (extra < 1) throw DesignError("horizon extension: extra moves must be >= 1");
  const int m = base.m(), n2 = base.n2(), nu = base.nu(), ny = base.ny();
  if (m + extra > n2) throw DesignError("horizon extension: M + n must not exceed N2");
  const Matrix g_full = dynamic_matrix(step_response(model, n2 + 1), n2, m + extra);
  x_ = g_full.rightCols(extra * nu);
  xq_t_ = x_.transpose() * base.q_stacked().asDiagonal();
  g3_ = base.hessian_factor().solve(Matrix(base.dynamic().transpose() * base.q_stacked().asDiagonal() * x_));
  Matrix schur = xq_t_ * x_;
  schur.diagonal() += base.tuning().lambda(nu).replicate(extra, 1);
  schur.noalias() -= xq_t_ * base.dynamic() * g3_;
  g2_.compute(schur);
  if (g2_.info() != Eigen::Success) throw DesignError("horizon extension: the Schur complement is singular");
  residual_ = Vector::Zero(n2 * ny);
  rhs_ = Vector::Zero(extra * nu);
  tail_ = Vector::Zero(extra * nu);
}

void HorizonExtension::extend_gains(Matrix& gain_error, Matrix& gain_steady_state) const {
  // Block solve of [P_m B; B' C] [head; tail] = [b_m; b_n], B = G_m'Q x, C = x'Qx + Lambda_n:
  // y = P_m^-1 b_m (the base's gain), tail = G_2 (b_n - B'y), head = y - G_3 tail (11.25-11.28).
  const Matrix& gm = base_->dynamic();
  Matrix rhs_error = xq_t_;  // b_n - B'y for K_e: x'Q (I - G_m K_e,m)
  rhs_error.noalias() -= xq_t_ * (gm * base_->gain_error());
  const Matrix tail_error = g2_.solve(rhs_error);
  const Matrix rhs_inf = -(xq_t_ * (gm * base_->gain_steady_state()));  // b_n = 0 for K_inf
  const Matrix tail_inf = g2_.solve(rhs_inf);
  const Eigen::Index mnu = base_->moves_size(), n = tail_error.rows();
  gain_error.resize(mnu + n, base_->gain_error().cols());
  gain_error.topRows(mnu) = base_->gain_error() - g3_ * tail_error;
  gain_error.bottomRows(n) = tail_error;
  gain_steady_state.resize(mnu + n, base_->gain_steady_state().cols());
  gain_steady_state.topRows(mnu) = base_->gain_steady_state() - g3_ * tail_inf;
  gain_steady_state.bottomRows(n) = tail_inf;
}

void HorizonExtension::extend(const Vector& base_moves, const Vector& error, Eigen::Ref<Vector> out) {
  const int mnu = base_->moves_size();
  // Residual after the m moves: E - G_m dU_m.
  residual_ = error;
  residual_.noalias() -= base_->dynamic() * base_moves;
  rhs_.noalias() = xq_t_ * residual_;
  tail_ = g2_.solve(rhs_);  // dU_{m+1..m+n} = G_2 x'Q (E - G_m dU_m)
  out.head(mnu) = base_moves;
  out.head(mnu).noalias() -= g3_ * tail_;  // dU_m - G_1 x'Q(...) with G_1 = G_3 G_2
  out.tail(tail_.size()) = tail_;
}

}  // namespace armpc
