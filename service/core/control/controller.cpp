#include "core/control/controller.hpp"

#include "core/control/horizon_extension.hpp"

namespace armpc {

Matrix dynamic_matrix(const std::vector<Matrix>& s, int n2, int m) {
  const Eigen::Index ny = s[0].rows(), nu = s[0].cols();
  Matrix g = Matrix::Zero(n2 * ny, m * nu);
  for (int i = 1; i <= n2; ++i)
    for (int j = 1; j <= std::min(i, m); ++j)
      g.block((i - 1) * ny, (j - 1) * nu, ny, nu) = s[static_cast<std::size_t>(i - j + 1)];
  return g;
}

bool extends_horizon_of(const ControllerTuning& longer, const ControllerTuning& base, int ny, int nu) {
  return longer.control_horizon > base.control_horizon && longer.prediction_horizon == base.prediction_horizon &&
         longer.q(ny) == base.q(ny) && longer.lambda(nu) == base.lambda(nu) &&
         longer.steady_state_weight == base.steady_state_weight && longer.gamma_inf2() == base.gamma_inf2() &&
         longer.outputs_out_of_service == base.outputs_out_of_service;
}

ControllerDesign::ControllerDesign(const ArmarkovModel& model, const ControllerTuning& tuning)
    : tuning_(tuning), ny_(model.ny()), nu_(model.nu()) {
  design_objective(model);
  // Gains by Cholesky solves, never an explicit inverse.
  k_error_ = llt_.solve(gq_t_);
  k_inf_ = llt_.solve(xinf_weighted_t_);
}

ControllerDesign::ControllerDesign(const ControllerDesign& base, const ArmarkovModel& model,
                                   const ControllerTuning& tuning)
    : tuning_(tuning), derived_(true), ny_(model.ny()), nu_(model.nu()) {
  if (!extends_horizon_of(tuning, base.tuning(), ny_, nu_))
    throw DesignError("controller '" + tuning.id + "': not derivable from '" + base.tuning().id +
                      "' by the horizon extension (it must differ only in a longer control_horizon)");
  design_objective(model);
  HorizonExtension(base, model, tuning.control_horizon - base.m()).extend_gains(k_error_, k_inf_);
}

void ControllerDesign::design_objective(const ArmarkovModel& model) {
  const ControllerTuning& tuning = tuning_;
  if (auto e = model.validate()) throw DesignError(*e);
  if (auto e = tuning.validate(ny_, nu_)) throw DesignError(*e);
  if (model.has_feedthrough())
    throw DesignError("controller '" + tuning.id +
                      "': the model has direct feedthrough (H_0 != 0); "
                      "ARM-MPC needs H_0 = 0 (sampled plant with its hold)");
  const int n2 = tuning.prediction_horizon, m = tuning.control_horizon;
  g_ = dynamic_matrix(step_response(model, n2 + 1), n2, m);
  // Steady-state gain by (8.61) on the integrator-free state-space form; only needed when weighted.
  s_inf_ = tuning.steady_state_weight > 0.0 ? armpc::steady_state_gain(model) : Matrix::Zero(ny_, nu_);
  for (int o = 0; o < ny_; ++o)  // an output out of service has no steady-state row either
    if (!tuning.output_in_service(o)) s_inf_.row(o).setZero();
  q_ = tuning.q(ny_).replicate(n2, 1);
  const Vector lam = tuning.lambda(nu_).replicate(m, 1);
  // x_inf = [S_inf, 0, ..., 0]: the steady-state row of (8.65).
  xinf_ = Matrix::Zero(ny_, m * nu_);
  xinf_.leftCols(nu_) = s_inf_;
  gq_t_ = g_.transpose() * q_.asDiagonal();
  hessian_ = gq_t_ * g_;
  hessian_.diagonal() += lam;
  hessian_.noalias() += tuning.steady_state_weight * xinf_.transpose() * xinf_;
  llt_.compute(hessian_);
  if (llt_.info() != Eigen::Success)
    throw DesignError("controller '" + tuning.id +
                      "': G'QG + Lambda is not positive definite; "
                      "raise move_weight or the output weights");
  xinf_weighted_t_ = tuning.gamma_inf2() * xinf_.transpose();
}

void ControllerDesign::linear_term(const Vector& error, const Vector& steady_error, Eigen::Ref<Vector> q) const {
  q.noalias() = -gq_t_ * error;
  q.noalias() -= xinf_weighted_t_ * steady_error;
}

void ControllerDesign::unconstrained_moves(const Vector& error, const Vector& steady_error,
                                           Eigen::Ref<Vector> moves) const {
  moves.noalias() = k_error_ * error;
  moves.noalias() += k_inf_ * steady_error;
}

double ControllerDesign::objective(const Vector& moves, const Vector& q) const {
  return 0.5 * moves.dot(hessian_ * moves) + q.dot(moves);
}

}  // namespace armpc
