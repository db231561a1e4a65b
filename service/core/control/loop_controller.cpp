#include "core/control/loop_controller.hpp"

#include <cmath>
#include <limits>

namespace armpc {

const char* solver_path_name(const ControllerSolveReport& r) {
  return r.constrained ? qp::to_string(r.stage) : "unconstrained";
}

OutputLimits OutputLimits::none(int ny) {
  const double inf = std::numeric_limits<double>::infinity();
  return {Vector::Constant(ny, -inf), Vector::Constant(ny, inf), Vector::Constant(ny, kDefaultOutputLimitWeight),
          Vector::Constant(ny, kDefaultOutputLimitWeight)};
}

bool OutputLimits::any_finite() const {
  auto finite = [](const Vector& v) { return v.size() && v.array().isFinite().any(); };
  return finite(y_min) || finite(y_max);
}

Validation OutputLimits::validate(int ny) const {
  const std::pair<const char*, const Vector*> all[] = {
      {"y_min", &y_min}, {"y_max", &y_max}, {"y_min_weight", &y_min_weight}, {"y_max_weight", &y_max_weight}};
  for (const auto& [name, v] : all) {
    if (v->size() != ny) return std::string("limits: ") + name + " needs " + std::to_string(ny) + " entries";
    for (Eigen::Index i = 0; i < ny; ++i)
      if (std::isnan((*v)(i))) return std::string("limits: ") + name + " is NaN";
  }
  for (Eigen::Index i = 0; i < ny; ++i) {
    const std::string out = " for output " + std::to_string(i + 1);
    if (y_min(i) > y_max(i)) return "limits: y_min > y_max" + out;
    if (y_min(i) == y_max(i)) return "limits: y_min = y_max" + out + " (a soft band needs width)";
    if (!(y_min_weight(i) > 0.0 && std::isfinite(y_min_weight(i))) ||
        !(y_max_weight(i) > 0.0 && std::isfinite(y_max_weight(i))))
      return "limits: y_min_weight and y_max_weight must be positive and finite" + out;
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
  if (output_limits.y_min.size() || output_limits.y_max.size())
    if (auto e = output_limits.validate(model.ny())) return e;
  return std::nullopt;
}

LoopDesign without_outputs(LoopDesign design, std::uint32_t outputs_out_of_service) {
  for (auto& t : design.controllers) t.outputs_out_of_service = outputs_out_of_service;
  return design;
}

// Long: setup, one piece of about 130 lines on purpose: the controllers are designed, folded
// into one step map (each block placed at the row and column offsets the previous ones leave)
// and given their solver chains from the soft rows counted on the way; split up, those offsets
// and counts would travel between the parts as a dozen out-parameters.
LoopController::LoopController(LoopDesign design) : design_(std::move(design)) {
  if (design_.limits.du_min.size() == 0) design_.limits = MoveLimits::unlimited(design_.model.nu());
  if (design_.output_limits.y_min.size() == 0) design_.output_limits = OutputLimits::none(design_.model.ny());
  if (auto e = design_.validate()) throw DesignError(*e);
  const ArmarkovModel& model = design_.model;
  int longest_n2 = 0;
  for (const auto& t : design_.controllers) {
    // A controller that differs from an earlier one only in a longer M is derived from it by
    // the horizon extension (Lemma 8.1), as chapter 11 builds the blended pair.
    const ControllerDesign* base = nullptr;
    for (const auto& d : designs_)
      if (!base && extends_horizon_of(t, d->tuning(), model.ny(), model.nu())) base = d.get();
    designs_.push_back(base ? std::make_unique<ControllerDesign>(*base, model, t)
                            : std::make_unique<ControllerDesign>(model, t));
    longest_n2 = std::max(longest_n2, t.prediction_horizon);
  }
  reference_steps_ = design_.reference_preview ? longest_n2 : 1;
  history_ = LoopHistory(design_.model, 0);
  soft_ = soft_rows_per_step();
  const std::vector<SoftRow>& soft = soft_;
  const bool constrained = design_.limits.any_finite() || !soft.empty();
  const int ny = model.ny();
  const Eigen::Index nr = reference_steps_ * ny;  // reference entries at the head of the state
  struct Piece {
    Matrix a;           // dU* or q = a [E; e_inf]
    PredictionMap map;  // [f; y_inf] = map z
  };
  std::vector<Piece> pieces;
  for (std::size_t i = 0; i < designs_.size(); ++i) {
    const auto& t = design_.controllers[i];
    const ControllerDesign& d = *designs_[i];
    predictors_.emplace_back(design_.model, t);
    move_.controller_moves.push_back(Vector::Zero(t.control_horizon * model.nu()));
    // With E = 1 (x) r - f and e_inf = r - y_inf, both the unconstrained optimum
    // K_e E + K_inf e_inf (8.65, 8.74) and the QP's linear term -(G'Q E + gamma_inf2 x_inf' e_inf)
    // are [A_e A_inf] ([1 (x) I; I] r - [f; y_inf]) with [f; y_inf] = PredictionMap z: fold it.
    const PredictionMap pm = predictors_.back().prediction_map(history_);
    // With soft rows, their scaled free response c f (6.15) follows the linear term.
    const Eigen::Index ns = constrained ? d.n2() * static_cast<Eigen::Index>(soft.size()) : 0;
    Matrix a = Matrix::Zero(d.moves_size() + ns, pm.outputs.rows());
    for (int step = 0; step < d.n2(); ++step)
      for (std::size_t s = 0; s < soft.size(); ++s)
        a(d.moves_size() + step * Eigen::Index(soft.size()) + Eigen::Index(s), step * ny + soft[s].output) =
            -soft[s].scale;
    if (constrained) {
      // ControllerDesign::linear_term's matrices: G'Q and gamma_inf2 x_inf', x_inf = [S_inf 0 .. 0].
      auto lin = a.topRows(d.moves_size());
      lin.leftCols(d.n2() * ny) = -(d.dynamic().transpose() * d.q_stacked().asDiagonal());
      lin.rightCols(ny).setZero();
      lin.rightCols(ny).topRows(d.nu()) = -t.gamma_inf2() * d.steady_state_gain().transpose();
    } else {
      a.leftCols(d.n2() * ny) = d.gain_error();
      a.rightCols(ny) = d.gain_steady_state();
    }
    pieces.push_back({std::move(a), pm});
  }
  // One matrix for the whole interval: rows [v_0; v_1; ..; f(k+1|k) of controller 0], columns
  // the state [r; vec(y lags); vec(u lags); vec(d lags); vec(x^f_0); vec(x^f_1); ..] (see step_map_).
  const Eigen::Index ys = history_.outputs_by_lag().size(), us = history_.inputs_by_lag().size(),
                     ds = history_.disturbances_by_lag().size();
  Eigen::Index rows = ny, cols = nr + ys + us + ds;
  for (const auto& pc : pieces) {
    rows += pc.a.rows();
    cols += pc.map.filter.cols();
  }
  step_map_.setZero(rows, cols);
  state_ = Vector::Zero(cols);
  step_out_ = Vector::Zero(rows);
  y_at_ = nr;
  u_at_ = nr + ys;
  d_at_ = nr + ys + us;
  Eigen::Index row = 0, col = nr + ys + us + ds;
  for (std::size_t i = 0; i < pieces.size(); ++i) {
    const Matrix& a = pieces[i].a;
    const PredictionMap& pm = pieces[i].map;
    const int n2 = designs_[i]->n2();
    // v = a ([1 (x) I; I] r - PredictionMap z); with a preview, v = a ([r(k+1); ..; r(k+N2);
    // r(k+N2)] - PredictionMap z): the reference at the end of the horizon is the steady one.
    auto rows_i = step_map_.middleRows(row, a.rows());
    const auto r_at = [&](int k) { return rows_i.middleCols(reference_steps_ > 1 ? k * ny : 0, ny); };
    r_at(n2 - 1) += a.rightCols(ny);
    for (int k = 0; k < n2; ++k) r_at(k) += a.middleCols(k * ny, ny);
    rows_i.bottomRows(a.rows() - designs_[i]->moves_size()).leftCols(nr).setZero();  // c f: no reference
    rows_i.middleCols(y_at_, ys).noalias() = -a * pm.outputs;
    rows_i.middleCols(u_at_, us).noalias() = -a * pm.inputs;
    rows_i.middleCols(d_at_, ds).noalias() = -a * pm.disturbances;
    rows_i.middleCols(col, pm.filter.cols()).noalias() = -a * pm.filter;
    out_at_.push_back(row);
    soft_at_.push_back(row + designs_[i]->moves_size());
    soft_rows_.push_back(a.rows() - designs_[i]->moves_size());
    xf_at_.push_back(col);
    xf_size_.push_back(pm.filter.cols());
    if (i == 0) {
      auto f1 = step_map_.bottomRows(ny);
      f1.middleCols(y_at_, ys) = pm.outputs.topRows(ny);
      f1.middleCols(u_at_, us) = pm.inputs.topRows(ny);
      f1.middleCols(d_at_, ds) = pm.disturbances.topRows(ny);
      f1.middleCols(col, pm.filter.cols()) = pm.filter.topRows(ny);
    }
    row += a.rows();
    col += pm.filter.cols();
  }
  fold_filter_update();
  // Constrained: one solver chain per controller, set up once with that controller's Hessian.
  if (constrained) {
    const Eigen::Index per_step = static_cast<Eigen::Index>(soft.size());
    for (std::size_t i = 0; i < designs_.size(); ++i) {
      const ControllerDesign& d = *designs_[i];
      qp::MoveSolverChain chain;
      const qp::MoveProblemDims dims{model.nu(), d.m(), soft_rows_[i], per_step};
      // Soft row (t, s): scale times output soft[s].output at k + 1 + t, i.e. row t ny + o of G.
      Matrix gy(soft_rows_[i], d.moves_size());
      for (Eigen::Index t = 0; t < d.n2(); ++t)
        for (Eigen::Index s = 0; s < per_step; ++s) {
          const SoftRow& sr = soft[static_cast<std::size_t>(s)];
          gy.row(t * per_step + s) = sr.scale * d.dynamic().row(t * ny + sr.output);
        }
      const qp::MoveLimits limits =
          chain_limits(i, design_.limits, design_.output_limits.y_min, design_.output_limits.y_max);
      const std::string who = "controller '" + d.tuning().id + "': ";
      if (const auto e = chain.setup(dims, limits, design_.solver); e != qp::MoveSolverError::none)
        throw DesignError(who + "solver setup: " + qp::to_string(e));
      if (const auto e = chain.update_hessian(d.hessian()); e != qp::MoveSolverError::none)
        throw DesignError(who + "solver Hessian: " + qp::to_string(e));
      if (per_step > 0)
        if (const auto e = chain.set_soft_output_matrix(gy); e != qp::MoveSolverError::none)
          throw DesignError(who + "soft output rows: " + qp::to_string(e));
      chains_.push_back(std::move(chain));
      linear_.push_back(Vector::Zero(designs_[i]->moves_size()));
    }
  }
  move_.reports.assign(designs_.size(), ControllerSolveReport{});
  next_prediction_ = Vector::Zero(model.ny());
  move_.du = Vector::Zero(model.nu());
  move_.u = Vector::Zero(model.nu());
  move_.prediction_error = Vector::Zero(model.ny());
  reset(Vector::Zero(model.ny()), Vector::Zero(model.nu()));
}

std::vector<LoopController::SoftRow> LoopController::soft_rows_per_step() const {
  const OutputLimits& ol = design_.output_limits;
  const double rho = design_.solver.soft_l1_weight;
  std::vector<SoftRow> rows;
  for (Eigen::Index o = 0; o < ol.y_min.size(); ++o) {
    const bool lo = std::isfinite(ol.y_min(o)), hi = std::isfinite(ol.y_max(o));
    if (lo && hi && ol.y_min_weight(o) == ol.y_max_weight(o)) {
      rows.push_back({o, ol.y_min_weight(o) / rho, true, true});
      continue;
    }
    if (lo) rows.push_back({o, ol.y_min_weight(o) / rho, true, false});
    if (hi) rows.push_back({o, ol.y_max_weight(o) / rho, false, true});
  }
  return rows;
}

qp::MoveLimits LoopController::chain_limits(std::size_t i, const MoveLimits& in, const Vector& y_min,
                                            const Vector& y_max) const {
  const double inf = std::numeric_limits<double>::infinity();
  qp::MoveLimits l{in.du_min, in.du_max, in.u_min, in.u_max, Vector(soft_rows_[i]), Vector(soft_rows_[i])};
  const Eigen::Index per_step = static_cast<Eigen::Index>(soft_.size());
  for (Eigen::Index r = 0; r < soft_rows_[i]; ++r) {
    const SoftRow& sr = soft_[static_cast<std::size_t>(r % per_step)];
    l.y_min(r) = sr.lower ? sr.scale * y_min(sr.output) : -inf;
    l.y_max(r) = sr.upper ? sr.scale * y_max(sr.output) : inf;
  }
  return l;
}

Validation LoopController::update_limits(const MoveLimits& limits, const Vector& y_min, const Vector& y_max) {
  if (auto e = limits.validate(nu())) return e;
  OutputLimits out = design_.output_limits;
  out.y_min = y_min;
  out.y_max = y_max;
  if (auto e = out.validate(ny())) return e;
  if (chains_.empty()) {
    if (limits.any_finite() || out.any_finite())
      return std::string(
          "the loop was configured without limits, so its controllers have no move problem to "
          "limit: configure one finite limit to change limits live");
  } else {
    for (Eigen::Index o = 0; o < ny(); ++o) {
      bool lower = false, upper = false;
      for (const SoftRow& sr : soft_)
        if (sr.output == o) lower = lower || sr.lower, upper = upper || sr.upper;
      const std::string which = " for output " + std::to_string(o + 1);
      if (std::isfinite(y_min(o)) && !lower)
        return "limits: y_min" + which +
               " was not configured (its soft rows do not exist); configure it to change it live";
      if (std::isfinite(y_max(o)) && !upper)
        return "limits: y_max" + which +
               " was not configured (its soft rows do not exist); configure it to change it live";
    }
    for (std::size_t i = 0; i < chains_.size(); ++i)  // all checked before any chain changes
      if (const std::string e = chain_limits(i, limits, y_min, y_max).validate(chains_[i].dims()); !e.empty())
        return "controller '" + designs_[i]->tuning().id + "': " + e;
    for (std::size_t i = 0; i < chains_.size(); ++i)
      if (const auto e = chains_[i].update_limits(chain_limits(i, limits, y_min, y_max));
          e != qp::MoveSolverError::none)
        return std::string("controller '") + designs_[i]->tuning().id + "': " + qp::to_string(e);
    for (auto& c : chains_) c.reset_active_set();  // the old working set describes the old limits
  }
  design_.limits = limits;
  design_.output_limits = out;
  return std::nullopt;
}

// The map above reads x^f(k), which the interval would first have to compute from the new lags:
// x^f(k) = x(k) - sum_l c_l x^f(k - l) with the residual x(k) = R [y lags; u lags; d lags] (7.9). Both are
// linear in the shifted state, so each row's weight on x^f(k) moves onto what x^f(k) is made
// of, and x^f(k) itself, needed again next interval only when C has lags (nc > 0), becomes an
// extra row of the same product (written back into the state after it). With C = 1 the residual
// and the filter cost nothing per interval.
void LoopController::fold_filter_update() {
  const Eigen::Index ny = design_.model.ny();
  const Eigen::Index lags_at = y_at_, lags = xf_at_[0] - y_at_;
  const Matrix r = history_.residual_map();  // ny x lags
  const Eigen::Index rows = step_map_.rows(), cols = step_map_.cols();
  Eigen::Index extra = 0;
  std::vector<Matrix> c;
  for (const auto& p : predictors_) {
    c.push_back(p.filter_coefficients());
    if (c.back().cols() > 1) extra += ny;
  }
  // Rows: the controllers' rows, then the x^f(k) rows, then f(k+1|k) (kept last: step_out_.tail).
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> f =
      Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>::Zero(rows + extra, cols);
  f.topRows(rows - ny) = step_map_.topRows(rows - ny);
  f.bottomRows(ny) = step_map_.bottomRows(ny);
  Eigen::Index xr = rows - ny;
  for (std::size_t i = 0; i < c.size(); ++i) {
    const Eigen::Index nl = c[i].cols();
    xf_row_.push_back(nl > 1 ? xr : -1);
    for (Eigen::Index o = 0; o < ny; ++o) {
      const Eigen::Index now = xf_at_[i] + o;  // x^f_o(k): column 0 of the filter state
      if (nl > 1) {                            // the row that computes x^f_o(k) for the next interval
        f.row(xr + o).segment(lags_at, lags) = r.row(o);
        for (Eigen::Index l = 1; l < nl; ++l) f(xr + o, xf_at_[i] + l * ny + o) = -c[i](o, l);
      }
      const Vector w = f.col(now);
      f.middleCols(lags_at, lags).noalias() += w * r.row(o);
      for (Eigen::Index l = 1; l < nl; ++l) f.col(xf_at_[i] + l * ny + o) -= c[i](o, l) * w;
      f.col(now).setZero();
    }
    if (nl > 1) xr += ny;
  }
  step_map_ = std::move(f);
  step_out_ = Vector::Zero(step_map_.rows());
}

void LoopController::reset(const Vector& y, const Vector& u_applied) { reset(y, u_applied, Vector::Zero(nd())); }

void LoopController::reset(const Vector& y, const Vector& u_applied, const Vector& measured_disturbance) {
  history_.reset(y, u_applied, measured_disturbance);
  for (auto& c : chains_) c.reset_active_set();
  for (auto& p : predictors_) p.reset(history_);
  const Matrix& ylags = history_.outputs_by_lag();
  const Matrix& ulags = history_.inputs_by_lag();
  state_.segment(y_at_, ylags.size()) = Eigen::Map<const Vector>(ylags.data(), ylags.size());
  state_.segment(u_at_, ulags.size()) = Eigen::Map<const Vector>(ulags.data(), ulags.size());
  const Matrix& dlags = history_.disturbances_by_lag();
  state_.segment(d_at_, dlags.size()) = Eigen::Map<const Vector>(dlags.data(), dlags.size());
  for (std::size_t i = 0; i < predictors_.size(); ++i) {
    const Matrix& xf = predictors_[i].filter_state();
    state_.segment(xf_at_[i], xf.size()) = Eigen::Map<const Vector>(xf.data(), xf.size());
  }
  next_prediction_ = y;
  move_.u = u_applied;
  move_.du.setZero();
}

bool LoopController::continue_from(const LoopController& other) {
  if (other.state_.size() != state_.size() || other.y_at_ != y_at_ || other.u_at_ != u_at_ || other.d_at_ != d_at_ ||
      other.xf_at_ != xf_at_ || other.xf_row_.size() != xf_row_.size())
    return false;
  state_ = other.state_;
  next_prediction_ = other.next_prediction_;
  move_.du = other.move_.du;
  move_.u = other.move_.u;
  // The other design's working sets describe its own problems.
  for (auto& c : chains_) c.reset_active_set();
  return true;
}

namespace {

// Step maps with at most this many rows are applied as dot products (see step()).
constexpr Eigen::Index few_rows = 4;

// v[0 .. n) moves up by `by` entries (the oldest `by` drop out); short: a loop, not memmove.
inline void shift_up(double* v, Eigen::Index n, Eigen::Index by) {
  for (Eigen::Index i = n - 1; i >= by; --i) v[i] = v[i - by];
}

// a . b over n entries, four partial sums (short rows: no set-up, the adds pipeline).
inline double dot(const double* a, const double* b, Eigen::Index n) {
  double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
  Eigen::Index i = 0;
  for (; i + 3 < n; i += 4) {
    s0 += a[i] * b[i];
    s1 += a[i + 1] * b[i + 1];
    s2 += a[i + 2] * b[i + 2];
    s3 += a[i + 3] * b[i + 3];
  }
  for (; i < n; ++i) s0 += a[i] * b[i];
  return (s0 + s1) + (s2 + s3);
}

}  // namespace

const LoopMove& LoopController::step(const Vector& y, const Vector& u_applied_prev, const Vector& setpoint,
                                     double alpha, double failsafe) {
  return advance(y, u_applied_prev, nullptr, setpoint, alpha, failsafe);
}

const LoopMove& LoopController::step(const Vector& y, const Vector& u_applied_prev, const Vector& measured_disturbance,
                                     const Vector& setpoint, double alpha, double failsafe) {
  return advance(y, u_applied_prev, &measured_disturbance, setpoint, alpha, failsafe);
}

const LoopMove& LoopController::advance(const Vector& y, const Vector& u_applied_prev,
                                        const Vector* measured_disturbance, const Vector& setpoint, double alpha,
                                        double failsafe) {
  const Eigen::Index ny = design_.model.ny(), nu = design_.model.nu(), nd = design_.model.nd();
  const Eigen::Index ys = u_at_ - y_at_, us = d_at_ - u_at_, ds = xf_at_[0] - d_at_;
  move_.prediction_error = y - next_prediction_;
  // The history lives in state_: shift its lags one interval in place (y(k-l) becomes
  // y(k-l-1)), then the new sample. Same as LoopHistory::push without copying the lags out.
  double* z = state_.data();
  shift_up(z + y_at_, ys, ny);
  shift_up(z + u_at_, us, nu);
  if (nd > 0) {  // d(k): measured, or held at d(k-1) (now in the next slot)
    shift_up(z + d_at_, ds, nd);
    if (measured_disturbance && measured_disturbance->size() == nd) state_.segment(d_at_, nd) = *measured_disturbance;
  }
  if (setpoint.size() == y_at_) {
    state_.head(y_at_) = setpoint;
  } else {
    for (Eigen::Index b = 0; b < y_at_; b += ny) state_.segment(b, ny) = setpoint.head(ny);
  }
  state_.segment(y_at_, ny) = y;
  state_.segment(u_at_, nu) = u_applied_prev;
  // The filter states with lags move one interval too; x^f(k) itself comes out of the product
  // (fold_filter_update), its slot's stale value has no weight.
  for (std::size_t i = 0; i < xf_row_.size(); ++i)
    if (xf_row_[i] >= 0) shift_up(z + xf_at_[i], xf_size_[i], ny);
  // Every controller's dU* (unconstrained) or q (constrained), and f(k+1|k): the free response,
  // the error vectors and the gains in one product (see step_map_). A few rows (SISO): one dot
  // product each, where a general gemv costs more in set-up than in arithmetic; more rows: the
  // gemv, which keeps several rows in flight (measured, bench_core).
  if (step_out_.size() <= few_rows) {
    const Eigen::Index cols = state_.size();
    for (Eigen::Index r = 0; r < step_out_.size(); ++r) step_out_(r) = dot(step_map_.row(r).data(), z, cols);
  } else {
    step_out_.noalias() = step_map_ * state_;
  }
  for (std::size_t i = 0; i < xf_row_.size(); ++i)
    if (xf_row_[i] >= 0) state_.segment(xf_at_[i], ny) = step_out_.segment(xf_row_[i], ny);
  next_prediction_ = step_out_.tail(ny);
  for (std::size_t i = 0; i < designs_.size(); ++i) {
    const auto v = step_out_.segment(out_at_[i], designs_[i]->moves_size());
    if (chains_.empty()) {
      move_.controller_moves[i] = v;
      continue;
    }
    linear_[i] = v;
    const qp::MoveSolution& sol =
        chains_[i].solve(linear_[i], u_applied_prev, step_out_.segment(soft_at_[i], soft_rows_[i]));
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
  // Blend (11.1) of the moves applied now, du(k): the first nu entries of each controller's dU
  // (receding horizon: the rest of the blended sequence is never applied).
  double w[3] = {1.0, 0.0, 0.0};
  if (designs_.size() > 1) {
    w[0] = (1.0 - alpha) * (1.0 - failsafe);
    w[1] = alpha * (1.0 - failsafe);
    w[2] = designs_.size() == 3 ? failsafe : 0.0;
  }
  for (Eigen::Index j = 0; j < nu; ++j) {
    double du = 0.0;
    for (std::size_t i = 0; i < designs_.size(); ++i) du += w[i] * move_.controller_moves[i](j);
    move_.du(j) = du;
    move_.u(j) = u_applied_prev(j) + du;
  }
  move_.alpha = alpha;
  move_.failsafe = designs_.size() == 3 ? failsafe : 0.0;
  // One-step prediction for the next sample's residual check: f(k+1|k) + S_1 du(k) (a few
  // multiply-adds: written out, a dynamic-size product costs more in dispatch than in flops).
  const Matrix& s1 = designs_[0]->dynamic();
  for (Eigen::Index j = 0; j < nu; ++j)
    for (Eigen::Index o = 0; o < ny; ++o) next_prediction_(o) += s1(o, j) * move_.du(j);
  return move_;
}

void LoopController::plan_prefetch(PrefetchPlan& plan) const {
  plan.add(this, sizeof(*this), sizeof(*this));
  plan.add_data(state_, 4 * cache_line);
  plan.add_data(step_map_, 16 * cache_line);
  for (const auto* v : {&step_out_, &next_prediction_, &move_.du, &move_.u}) plan.add_data(*v, cache_line);
  for (const auto& d : designs_) plan.add(d.get(), sizeof(ControllerDesign), cache_line);  // moves_size()
  plan.add_data(designs_[0]->dynamic(), cache_line);
  plan.add(linear_.data(), linear_.size() * sizeof(Vector));
  for (const auto& l : linear_) plan.add_data(l, cache_line);
  plan.add(move_.controller_moves.data(), move_.controller_moves.size() * sizeof(Vector));
  for (const auto& c : move_.controller_moves) plan.add_data(c, cache_line);
  plan.add(chains_.data(), chains_.size() * sizeof(qp::MoveSolverChain));
  for (const auto& c : chains_) c.plan_prefetch(plan);
}

}  // namespace armpc
