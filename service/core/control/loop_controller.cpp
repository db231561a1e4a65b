#include "core/control/loop_controller.hpp"

#include <cmath>
#include <limits>

namespace armpc {

const char* solver_path_name(const ControllerSolveReport& r) {
  return r.constrained ? qp::to_string(r.stage) : "unconstrained";
}

MoveLimits MoveLimits::unlimited(int nu) {
  const double inf = std::numeric_limits<double>::infinity();
  return {Vector::Constant(nu, -inf), Vector::Constant(nu, inf), Vector::Constant(nu, -inf), Vector::Constant(nu, inf)};
}

bool MoveLimits::any_finite() const {
  auto finite = [](const Vector& v) { return v.size() && v.array().isFinite().any(); };
  return finite(du_min) || finite(du_max) || finite(u_min) || finite(u_max);
}

Validation MoveLimits::validate(int nu) const {
  const std::pair<const char*, const Vector*> all[] = {{"du_min", &du_min}, {"du_max", &du_max}, {"u_min", &u_min}, {"u_max", &u_max}};
  for (const auto& [name, v] : all) {
    if (v->size() != nu) return std::string("limits: ") + name + " needs " + std::to_string(nu) + " entries";
    for (Eigen::Index i = 0; i < nu; ++i)
      if (std::isnan((*v)(i))) return std::string("limits: ") + name + " is NaN";
  }
  for (Eigen::Index i = 0; i < nu; ++i) {
    const std::string in = " for input " + std::to_string(i + 1);
    if (du_min(i) > 0.0 || du_max(i) < 0.0) return "limits: du_min <= 0 <= du_max must hold" + in + " (holding the input must be allowed)";
    if (u_min(i) > u_max(i)) return "limits: u_min > u_max" + in;
  }
  return std::nullopt;
}

Validation LoopDesign::validate() const {
  if (auto e = model.validate()) return e;
  if (controllers.size() < 1 || controllers.size() > 3)
    return "loop needs one, two or three controllers, got " + std::to_string(controllers.size());
  for (const auto& c : controllers)
    if (auto e = c.validate(model.ny(), model.nu())) return e;
  const bool no_limits = !limits.du_min.size() && !limits.du_max.size() && !limits.u_min.size() && !limits.u_max.size();
  if (!no_limits)
    if (auto e = limits.validate(model.nu())) return e;
  return std::nullopt;
}

LoopController::LoopController(LoopDesign design) : design_(std::move(design)) {
  if (design_.limits.du_min.size() == 0) design_.limits = MoveLimits::unlimited(design_.model.nu());
  if (auto e = design_.validate()) throw DesignError(*e);
  const ArmarkovModel& model = design_.model;
  int longest_n2 = 0;
  for (const auto& t : design_.controllers) {
    designs_.push_back(std::make_unique<ControllerDesign>(model, t));
    longest_m_ = std::max(longest_m_, t.control_horizon);
    longest_n2 = std::max(longest_n2, t.prediction_horizon);
  }
  history_ = LoopHistory(design_.model, 0);
  const bool constrained = design_.limits.any_finite();
  const int ny = model.ny();
  for (std::size_t i = 0; i < designs_.size(); ++i) {
    const auto& t = design_.controllers[i];
    const ControllerDesign& d = *designs_[i];
    predictors_.emplace_back(design_.model, t);
    move_.controller_moves.push_back(Vector::Zero(t.control_horizon * model.nu()));
    // With E = 1 (x) r - f and e_inf = r - y_inf, both the unconstrained optimum
    // K_e E + K_inf e_inf (8.65, 8.74) and the QP's linear term -(G'Q E + gamma_inf2 x_inf' e_inf)
    // are [A_e A_inf] ([1 (x) I; I] r - [f; y_inf]) with [f; y_inf] = PredictionMap z: fold it.
    const PredictionMap pm = predictors_.back().prediction_map(history_);
    Matrix a(d.moves_size(), pm.outputs.rows());
    if (constrained) {
      // ControllerDesign::linear_term's matrices: G'Q and gamma_inf2 x_inf', x_inf = [S_inf 0 .. 0].
      a.leftCols(d.n2() * ny) = -(d.dynamic().transpose() * d.q_stacked().asDiagonal());
      a.rightCols(ny).setZero();
      a.rightCols(ny).topRows(d.nu()) = -t.gamma_inf2() * d.steady_state_gain().transpose();
    } else {
      a.leftCols(d.n2() * ny) = d.gain_error();
      a.rightCols(ny) = d.gain_steady_state();
    }
    StepMap sm;
    sm.setpoint = a.rightCols(ny);
    for (int k = 0; k < d.n2(); ++k) sm.setpoint += a.middleCols(k * ny, ny);
    sm.outputs = -a * pm.outputs;
    sm.inputs = -a * pm.inputs;
    sm.filter = -a * pm.filter;
    step_maps_.push_back(std::move(sm));
    if (i == 0) {
      one_step_.outputs = pm.outputs.topRows(ny);
      one_step_.inputs = pm.inputs.topRows(ny);
      one_step_.filter = pm.filter.topRows(ny);
    }
  }
  // Constrained: one solver chain per controller, set up once with that controller's Hessian.
  if (constrained) {
    qp::MoveLimits limits;
    limits.du_min = design_.limits.du_min;
    limits.du_max = design_.limits.du_max;
    limits.u_min = design_.limits.u_min;
    limits.u_max = design_.limits.u_max;
    for (std::size_t i = 0; i < designs_.size(); ++i) {
      qp::MoveSolverChain chain;
      const qp::MoveProblemDims dims{model.nu(), designs_[i]->m(), 0, 0};
      if (const auto e = chain.setup(dims, limits, design_.solver); e != qp::MoveSolverError::none)
        throw DesignError("controller '" + designs_[i]->tuning().id + "': solver setup: " + qp::to_string(e));
      if (const auto e = chain.update_hessian(designs_[i]->hessian()); e != qp::MoveSolverError::none)
        throw DesignError("controller '" + designs_[i]->tuning().id + "': solver Hessian: " + qp::to_string(e));
      chains_.push_back(std::move(chain));
      linear_.push_back(Vector::Zero(designs_[i]->moves_size()));
    }
  }
  move_.reports.assign(designs_.size(), ControllerSolveReport{});
  blended_ = Vector::Zero(longest_m_ * model.nu());
  next_prediction_ = Vector::Zero(model.ny());
  move_.du = Vector::Zero(model.nu());
  move_.u = Vector::Zero(model.nu());
  move_.prediction_error = Vector::Zero(model.ny());
  reset(Vector::Zero(model.ny()), Vector::Zero(model.nu()));
}

void LoopController::reset(const Vector& y, const Vector& u_applied) {
  history_.reset(y, u_applied);
  for (auto& c : chains_) c.reset_active_set();
  for (auto& p : predictors_) p.reset(history_);
  next_prediction_ = y;
  move_.u = u_applied;
  move_.du.setZero();
}

const LoopMove& LoopController::step(const Vector& y, const Vector& u_applied_prev, const Vector& setpoint,
                                     double alpha, double failsafe) {
  const int ny = design_.model.ny(), nu = design_.model.nu();
  move_.prediction_error = y - next_prediction_;
  history_.push(y, u_applied_prev);
  const Matrix& ylags = history_.outputs_by_lag();
  const Matrix& ulags = history_.inputs_by_lag();
  const Eigen::Map<const Vector> yv(ylags.data(), ylags.size()), uv(ulags.data(), ulags.size());
  for (std::size_t i = 0; i < designs_.size(); ++i) {
    FreeResponsePredictor& p = predictors_[i];
    p.update(history_);
    const Matrix& xf = p.filter_state();
    const Eigen::Map<const Vector> xv(xf.data(), xf.size());
    const StepMap& sm = step_maps_[i];
    // dU* (unconstrained) or q (constrained) of this interval: the free response, the errors
    // and the gain in one pass (see StepMap).
    Vector& v = chains_.empty() ? move_.controller_moves[i] : linear_[i];
    v.noalias() = sm.setpoint * setpoint;
    v.noalias() += sm.outputs * yv;
    v.noalias() += sm.inputs * uv;
    v.noalias() += sm.filter * xv;
    if (i == 0) {
      next_prediction_.noalias() = one_step_.outputs * yv;
      next_prediction_.noalias() += one_step_.inputs * uv;
      next_prediction_.noalias() += one_step_.filter * xv;
    }
    if (chains_.empty()) continue;
    const qp::MoveSolution& sol = chains_[i].solve(linear_[i], u_applied_prev);
    move_.controller_moves[i] = sol.dU;
    ControllerSolveReport& rep = move_.reports[i];
    rep.constrained = true;
    rep.stage = sol.stage;
    rep.status = sol.status;
    rep.iterations = sol.report(sol.stage).iterations;
    rep.time_ns = sol.time_ns;
    rep.recovering = sol.recovering;
  }
  // Under constraints each controller's move is a feasible point of the same convex set (the
  // controllers share u(k-1) and the limits, and a shorter horizon padded with zero moves holds
  // u constant, which stays inside the box), so the convex blend below obeys every limit.
  // Blend (11.1): shorter horizons are padded with zeros (their moves beyond M are zero).
  auto add = [&](std::size_t i, double w) {
    const Vector& d = move_.controller_moves[i];
    blended_.head(d.size()) += w * d;
  };
  blended_.setZero();
  if (designs_.size() == 1) {
    add(0, 1.0);
  } else {
    add(0, (1.0 - alpha) * (1.0 - failsafe));
    add(1, alpha * (1.0 - failsafe));
    if (designs_.size() == 3) add(2, failsafe);
  }
  move_.alpha = alpha;
  move_.failsafe = designs_.size() == 3 ? failsafe : 0.0;
  move_.du = blended_.head(nu);
  move_.u = u_applied_prev + move_.du;
  // One-step prediction for the next sample's residual check: f(k+1|k) + S_1 du(k).
  next_prediction_.noalias() += designs_[0]->dynamic().topLeftCorner(ny, nu) * move_.du;
  return move_;
}

}  // namespace armpc
