// The solver chain of the constrained move problem (docs/design.md section 4): the stages
// shortcut -> active set -> Ipopt -> NLopt -> clip over one row-form problem. The row form,
// its precomputed products and the dual active-set method live in working_set_kkt.hpp; this
// file holds the bounds, the warm start, the backends' start points and the stage logic.
#include "core/qp/move_solver_chain.hpp"

#include "core/qp/qp_backends.hpp"
#include "core/qp/working_set_kkt.hpp"

#include <malloc.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

namespace armpc::qp {

namespace {

using detail::kInf;
using detail::scale_of;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using Eigen::VectorXi;

std::int64_t now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

bool all_finite(const Eigen::Ref<const MatrixXd>& m) { return m.allFinite(); }

// The move of one input in one block, given the input u before it: inside the rate limits,
// and inside [u_min, u_max] whenever one rate-limited move can reach the box; otherwise the
// full rate step toward the box (recovery). Used by the clip stage and as the final guard.
double clip_one(double wanted, double u, double du_min, double du_max, double u_min, double u_max) {
  const double lo = std::max(du_min, u_min - u);
  const double hi = std::min(du_max, u_max - u);
  // min(max(.)) rather than std::clamp: the same value for lo <= hi, without the branches
  // (a move at its limit is above or below it by rounding at random).
  if (lo <= hi) return std::min(std::max(std::isfinite(wanted) ? wanted : 0.0, lo), hi);
  // Empty: the box is out of reach this block. u_min - u > du_max means the box is above.
  return (u_min - u > du_max) ? du_max : du_min;
}

}  // namespace

// The stages over the working-set KKT solver they share (its rows, factor and dual method).
struct MoveSolverChain::Impl : detail::WorkingSetKkt {
  bool set_up = false;
  bool hess_ok = false;
  MoveProblemDims dims;
  MoveLimits limits;

  VectorXi general_rows, jac_row, jac_col, hess_row, hess_col;
  detail::DenseQp qp_view;

  // Per-solve workspace.
  VectorXd u_prev, f;
  VectorXd clip_dU, x_start, x_backend, mult_backend;
  VectorXi recover_blocks;  // per input: blocks with a fixed full-rate move
  bool recovering = false;

  ActiveSet guess;
  bool seeded = false;
  MoveSolution sol;

  detail::IpoptBackend ipopt;
  detail::NloptBackend nlopt;
  bool ipopt_ready = false, nlopt_ready = false;

  void allocate() {
    allocate_rows();
    u_prev = VectorXd::Zero(nu);
    f = VectorXd::Zero(ns);
    clip_dU = VectorXd::Zero(n);
    x_start = VectorXd::Zero(nx);
    x_backend = VectorXd::Zero(nx);
    mult_backend = VectorXd::Zero(m);
    recover_blocks = VectorXi::Zero(nu);
    guess = make_active_set();
    sol = MoveSolution{};
    sol.dU = VectorXd::Zero(n);
    sol.slack = VectorXd::Zero(ns);
    build_backend_structure();
  }

  // Structure for Ipopt / NLopt: simple bounds (var_row) and general rows with the sparsity
  // of their Jacobian and of the Hessian.
  void build_backend_structure() {
    const Index n_general = (n - nu) + 2 * ns;  // absolute rows of blocks 1.., soft rows
    general_rows.resize(n_general);
    Index g = 0;
    for (Index j = 1; j < M; ++j)
      for (Index i = 0; i < nu; ++i) general_rows[g++] = static_cast<int>(abs_row(j, i));
    for (Index r = 0; r < ns; ++r) general_rows[g++] = static_cast<int>(soft_up_row(r));
    for (Index r = 0; r < ns; ++r) general_rows[g++] = static_cast<int>(soft_lo_row(r));
    Index nnz = 0;
    for (Index j = 1; j < M; ++j) nnz += nu * (j + 1);
    nnz += 2 * ns * (n + 1);
    jac_row.resize(nnz);
    jac_col.resize(nnz);
    Index e = 0;
    for (Index gi = 0; gi < n_general; ++gi) {
      const Index row = general_rows[gi];
      const bool soft = row >= 2 * n;
      for (Index col = 0; col < nx; ++col) {
        const bool structural = soft ? (col < n || A(row, col) != 0.0) : (A(row, col) != 0.0);
        if (structural) {
          jac_row[e] = static_cast<int>(gi);
          jac_col[e] = static_cast<int>(col);
          ++e;
        }
      }
    }
    const Index nnz_h = n * (n + 1) / 2 + ns;
    hess_row.resize(nnz_h);
    hess_col.resize(nnz_h);
    e = 0;
    for (Index r = 0; r < n; ++r)
      for (Index col = 0; col <= r; ++col) {
        hess_row[e] = static_cast<int>(r);
        hess_col[e] = static_cast<int>(col);
        ++e;
      }
    for (Index r = 0; r < ns; ++r) {
      hess_row[e] = static_cast<int>(n + r);
      hess_col[e] = static_cast<int>(n + r);
      ++e;
    }
    qp_view = detail::DenseQp{&H, &c, &A, &lo, &hi, &var_row, &general_rows, &jac_row, &jac_col, &hess_row, &hess_col};
  }

  ActiveSet make_active_set() const {
    ActiveSet a;
    a.nu = nu;
    a.M = M;
    a.n_soft = ns;
    a.side = VectorXi::Zero(2 * nu * M + 3 * ns);
    for (Index r = 0; r < ns; ++r) a.side[a.slack(r)] = kAtLower;  // s = 0 is the rule
    return a;
  }

  // Empty guess in place (no allocation): every row inactive except s >= 0.
  void reset_guess() {
    guess.side.setZero();
    for (Index r = 0; r < ns; ++r) guess.side[slack_row(r)] = kAtLower;
  }

  void set_slack_weights() {
    for (Index r = 0; r < ns; ++r) {
      H(n + r, n + r) = opt.soft_l2_weight;
      c[n + r] = opt.soft_l1_weight;
    }
  }

  // ---- per-solve bounds ------------------------------------------------------------------
  // The bounds that depend on neither u_prev nor f: rate rows of blocks 1.., block 0's
  // absolute row (merged into its rate row), slack rows. Set at setup and on new limits, and
  // again after a recovering solve fixed some rate rows.
  void set_constant_bounds() {
    for (Index i = 0; i < nu; ++i) {
      lo[abs_row(0, i)] = -kInf;
      hi[abs_row(0, i)] = kInf;
      for (Index j = 1; j < M; ++j) {
        lo[rate_row(j, i)] = limits.du_min[i];
        hi[rate_row(j, i)] = limits.du_max[i];
      }
    }
    for (Index r = 0; r < ns; ++r) {
      lo[slack_row(r)] = 0.0;
      hi[slack_row(r)] = kInf;
    }
  }

  void compute_bounds() {
    if (recovering) set_constant_bounds();  // the last solve fixed rate rows
    recovering = false;
    for (Index i = 0; i < nu; ++i) {
      const double dmin = limits.du_min[i], dmax = limits.du_max[i];
      const double umin = limits.u_min[i] - u_prev[i], umax = limits.u_max[i] - u_prev[i];
      for (Index j = 1; j < M; ++j) {
        lo[abs_row(j, i)] = umin;
        hi[abs_row(j, i)] = umax;
      }
      // Block 0: rate and absolute rows are the same function du(0,i); keep one row.
      lo[rate_row(0, i)] = std::max(dmin, umin);
      hi[rate_row(0, i)] = std::min(dmax, umax);
      recover_blocks[i] = 0;
      if (lo[rate_row(0, i)] > hi[rate_row(0, i)]) {
        // u_prev is beyond one rate step from the box: fix full-rate moves toward the box for
        // the blocks in which it stays out of reach; the absolute row of those blocks is
        // dropped (it cannot hold), everything after is the ordinary problem from there.
        recovering = true;
        const double step = (umin > dmax) ? dmax : dmin;
        double u = u_prev[i];
        Index j = 0;
        for (; j < M; ++j) {
          const double lo_j = std::max(dmin, limits.u_min[i] - u);
          const double hi_j = std::min(dmax, limits.u_max[i] - u);
          if (lo_j <= hi_j) break;
          lo[rate_row(j, i)] = step;
          hi[rate_row(j, i)] = step;
          lo[abs_row(j, i)] = -kInf;
          hi[abs_row(j, i)] = kInf;
          u += step;
        }
        recover_blocks[i] = static_cast<int>(j);
      }
    }
    for (Index r = 0; r < ns; ++r) {
      lo[soft_up_row(r)] = -kInf;
      hi[soft_up_row(r)] = limits.y_max[r] - f[r];
      lo[soft_lo_row(r)] = limits.y_min[r] - f[r];
      hi[soft_lo_row(r)] = kInf;
    }
  }

  // In place: every row reads a later one (block j+1, soft row r + step), which ascending
  // order has not overwritten yet.
  void shift_guess() {
    int* side = guess.side.data();
    // Block j takes block j+1's rows; the last block keeps its own (a limit that holds at the
    // end of the horizon usually holds one block later too: a wrong guess costs one drop).
    for (Index v = 0; v + nu < n; ++v) {
      side[v] = side[v + nu];          // rate rows
      side[n + v] = side[n + v + nu];  // absolute rows
    }
    for (Index i = 0; i < nu; ++i)  // block 0's absolute row is the merged rate row
      if (side[abs_row(0, i)] != 0) {
        if (side[rate_row(0, i)] == 0) side[rate_row(0, i)] = side[abs_row(0, i)];
        side[abs_row(0, i)] = 0;
      }
    const Index step = dims.soft_rows_per_step;
    for (Index r = 0; r < ns; ++r) {
      const Index from = (step > 0) ? r + step : r;
      const bool have = from < ns;
      side[soft_up_row(r)] = have ? side[soft_up_row(from)] : 0;
      side[soft_lo_row(r)] = have ? side[soft_lo_row(from)] : 0;
      side[slack_row(r)] = have ? side[slack_row(from)] : kAtLower;
    }
  }

  // ---- clip ------------------------------------------------------------------------------
  // Clip v (n moves) block by block: cumulative, so every block sees the input the previous
  // blocks produced. Writes out (n). v may alias out.
  void clip_moves(const VectorXd& v, VectorXd& out) const {
    const double* vd = v.data();
    double* od = out.data();
    for (Index i = 0; i < nu; ++i) {
      // Locals: out's stores could otherwise alias the limits, reloaded every block.
      const double dmin = limits.du_min[i], dmax = limits.du_max[i];
      const double umin = limits.u_min[i], umax = limits.u_max[i];
      double u = u_prev[i];
      for (Index j = 0; j < M; ++j) {
        const Index idx = j * nu + i;
        const double d = clip_one(vd[idx], u, dmin, dmax, umin, umax);
        od[idx] = d;
        u += d;
      }
    }
  }

  // Starting point for Ipopt / NLopt: the clipped move and the slacks it needs.
  void make_start_point() {
    clip_moves(x_unc, clip_dU);  // uses the first n entries: the unconstrained dU
    x_start.head(n) = clip_dU;
    for (Index r = 0; r < ns; ++r) {
      const double g = Gy.row(r).dot(clip_dU) + f[r];
      x_start[n + r] = std::max({0.0, g - limits.y_max[r], limits.y_min[r] - g});
    }
  }

  // ---- the chain -------------------------------------------------------------------------
  // Stage reports written since the last reset_solution (bit per stage): only those are reset.
  unsigned touched_reports = ~0u;
  StageReport& rep(Stage s) {
    touched_reports |= 1u << static_cast<int>(s);
    return sol.stages[static_cast<int>(s)];
  }

  void enter(Stage s) {
    StageReport& r = rep(s);
    r.ran = true;
    sol.path[sol.path_length++] = s;
  }

  void accept(Stage s, SolveStatus status) {
    StageReport& r = rep(s);
    r.accepted = true;
    r.status = status;
    sol.stage = s;
    sol.status = status;
  }

  // 1/2 x'Hx + c'x with hxp = H xp, in one pass (plain loop: at 5-10 variables two Eigen
  // reductions cost more in set-up than in arithmetic).
  double objective_with(const VectorXd& xp, const VectorXd& hxp) const {
    const double* xd = xp.data();
    const double* hd = hxp.data();
    const double* cd = c.data();
    double obj = 0.0;
    for (Index i = 0; i < nx; ++i) obj += xd[i] * (0.5 * hd[i] + cd[i]);
    return obj;
  }

  double objective_of(const VectorXd& xp) {
    hessian_times(xp, r1);
    return objective_with(xp, r1);
  }

  // hx_current: hx holds H xp (the certificate computed it), so the objective costs no
  // second product with H.
  void finish_with_point(const VectorXd& xp, bool hx_current = false) {
    // Final guard: the accepted point satisfies the limits to the tolerance; clipping makes it
    // satisfy them exactly (changes of at most the tolerance, none for an interior point).
    // clip_moves reads the first n entries of xp (its moves) and writes dU: no copy first.
    clip_moves(xp, sol.dU);
    if (ns > 0) sol.slack = xp.tail(ns);
    sol.objective = hx_current ? objective_with(xp, hx) : objective_of(xp);
  }

  void finish_with_clip(SolveStatus report_status) {
    enter(Stage::clip);
    StageReport& r = rep(Stage::clip);
    r.status = SolveStatus::fallback;
    r.iterations = 1;
    sol.dU = clip_dU;
    for (Index r2i = 0; r2i < ns; ++r2i) {
      const double g = Gy.row(r2i).dot(sol.dU) + f[r2i];
      sol.slack[r2i] = std::max({0.0, g - limits.y_max[r2i], limits.y_min[r2i] - g});
    }
    x.head(n) = sol.dU;
    x.tail(ns) = sol.slack;
    sol.objective = hess_ok ? objective_of(x) : 0.0;
    r.accepted = true;
    sol.stage = Stage::clip;
    sol.status = report_status;
    clear_working_set();
    reset_guess();
  }

  // The clock is read only with a budget (one read per stage gate).
  bool budget_left(std::int64_t t_start, double& remaining_s) const {
    if (opt.time_budget_ns <= 0) {
      remaining_s = 0.0;  // no limit
      return true;
    }
    const std::int64_t left = opt.time_budget_ns - (now_ns() - t_start);
    remaining_s = static_cast<double>(left) * 1e-9;
    return left > 0;
  }

  bool stage_enabled(Stage s) const { return (opt.stages & stage_bit(s)) != 0; }
  bool stage_forced(Stage s) const { return (opt.force_fail & stage_bit(s)) != 0; }

  // Polish a backend's point: seed the working set from it and run active-set iterations
  // (exact KKT solves) until certified. True when the polished point verifies.
  bool polish_from(const VectorXd& xp, const VectorXd* mult, int& solves, double& residual) {
    int s1 = 0;
    working_set_from_point(xp, mult, 0.0);
    if (run_dual(opt.active_set_max_iterations, s1, residual)) {
      solves = s1;
      return true;
    }
    if (mult != nullptr) {
      // Second try: distance only (a weakly active row with a tiny multiplier may be needed).
      int s2 = 0;
      working_set_from_point(xp, nullptr, 0.0);
      const bool ok = run_dual(opt.active_set_max_iterations, s2, residual);
      solves = s1 + s2;
      return ok;
    }
    solves = s1;
    return false;
  }

  // Raw point within accept_tolerance of every row.
  bool raw_acceptable(const VectorXd& xp) {
    eval_rows(xp, Ax);
    for (Index row = 0; row < m; ++row) {
      if (Ax[row] < lo[row] - opt.accept_tolerance * scale_of(lo[row])) return false;
      if (Ax[row] > hi[row] + opt.accept_tolerance * scale_of(hi[row])) return false;
    }
    return xp.allFinite();
  }

  // Stage 3/4 common tail: polish or accept the raw point. True when accepted.
  bool conclude_backend(Stage s, const detail::BackendResult& br, const VectorXd& xp, const VectorXd* mult) {
    StageReport& r = rep(s);
    r.iterations = br.iterations;
    r.status = br.status;
    if (br.status != SolveStatus::solved && br.status != SolveStatus::solved_inaccurate) return false;
    if (!xp.allFinite()) {
      r.status = SolveStatus::numerical_error;
      return false;
    }
    if (opt.polish) {
      int solves = 0;
      double residual = kInf;
      if (polish_from(xp, mult, solves, residual)) {
        accept_certified(s, residual);
        return true;
      }
    }
    if (raw_acceptable(xp)) {
      // Not certified by an exact KKT solve: say so.
      r.kkt_residual = kInf;
      working_set_from_point(xp, nullptr, 0.0);
      store_working_set(guess);
      finish_with_point(xp);
      accept(s, SolveStatus::solved_inaccurate);
      return true;
    }
    r.status = SolveStatus::numerical_error;
    return false;
  }

  void reset_solution() {
    for (unsigned t = touched_reports & ((1u << kStageCount) - 1); t != 0; t &= t - 1)
      sol.stages[static_cast<std::size_t>(__builtin_ctz(t))] = StageReport{};
    touched_reports = 0;
    sol.path_length = 0;
    sol.recovering = false;
    sol.status = SolveStatus::not_run;
    sol.stage = Stage::clip;
    sol.objective = 0.0;
    sol.time_ns = 0;
  }

  // Clock of the current solve: read only when asked for times or a budget (a read costs as
  // much as a small solve). A stage's time runs from the end of the previous one (the first
  // stage's includes the common preparation).
  bool timed = false;
  std::int64_t t_start = 0, t_mark = 0;
  double remaining_s = 0.0;  // the budget left at the last stage gate (0: no limit)

  const MoveSolution& solve(const Eigen::Ref<const VectorXd>& q, const Eigen::Ref<const VectorXd>& up,
                            const Eigen::Ref<const VectorXd>& fr) {
    timed = opt.measure_time;
    t_start = (timed || opt.time_budget_ns > 0) ? now_ns() : 0;
    t_mark = t_start;
    reset_solution();
    if (!set_up) {
      sol.status = SolveStatus::invalid_input;
      return sol;
    }
    if (!inputs_usable(q, up, fr)) {
      hold_exactly();
      return sol;
    }
    if (!load_interval(q, up, fr)) {
      clip_hold_move();
      return sol;
    }
    bool done = run_shortcut();
    if (!done) done = run_active_set();
    seeded = false;  // a seed serves one solve, whichever stage answered
    if (!done) done = run_ipopt();
    if (!done) done = run_nlopt();
    if (!done) run_clip();
    else if (recovering) sol.status = SolveStatus::infeasible;
    sol.time_ns = timed ? t_mark - t_start : 0;
    return sol;
  }

  bool inputs_usable(const Eigen::Ref<const VectorXd>& q, const Eigen::Ref<const VectorXd>& up,
                     const Eigen::Ref<const VectorXd>& fr) const {
    const bool sizes_ok = q.size() == n && up.size() == nu && (fr.size() == ns || (ns == 0 && fr.size() == 0));
    return sizes_ok && up.allFinite();
  }

  // No usable input: hold exactly (zero moves), never NaN.
  void hold_exactly() {
    sol.dU.setZero();
    sol.slack.setZero();
    enter(Stage::clip);
    rep(Stage::clip).status = SolveStatus::fallback;
    rep(Stage::clip).accepted = true;
    sol.stage = Stage::clip;
    sol.status = SolveStatus::invalid_input;
    clear_working_set();
    reset_guess();
    if (timed) sol.time_ns = now_ns() - t_start;
  }

  // The interval's data: u_prev, the soft rows' free response, the bounds, the linear term
  // and the unconstrained point. False when q, f or the Hessian cannot be used (the bounds
  // are still those of u_prev, for the clip of the hold move).
  bool load_interval(const Eigen::Ref<const VectorXd>& q, const Eigen::Ref<const VectorXd>& up,
                     const Eigen::Ref<const VectorXd>& fr) {
    u_prev = up;
    // One pass over q for both its finiteness and its scale.
    bool q_finite = true;
    double q_max = 0.0;
    for (Index i = 0; i < n; ++i) {
      const double v = q[i];
      q_finite = q_finite && std::isfinite(v);
      q_max = std::max(q_max, std::abs(v));
    }
    const bool data_ok = hess_ok && q_finite && (ns == 0 || fr.allFinite());
    if (ns > 0) {
      if (data_ok) f = fr;  // same size: a copy, no allocation
      else f.setZero();
    }
    compute_bounds();
    sol.recovering = recovering;
    if (!data_ok) return false;
    c.head(n) = q;
    q_scale = std::max(1.0, q_max);
    c_scale = ns > 0 ? std::max(q_scale, opt.soft_l1_weight) : q_scale;
    unconstrained_point();
    eval_rows(x_unc, Ax_unc);
    return true;
  }

  // invalid_input: the clip of a zero (hold) move.
  void clip_hold_move() {
    clip_dU.setZero();
    clip_moves(clip_dU, clip_dU);
    finish_with_clip(SolveStatus::invalid_input);
    if (timed) sol.time_ns = now_ns() - t_start;
    rep(Stage::clip).time_ns = sol.time_ns;
  }

  // One clock read per stage boundary.
  void stage_done(Stage s) {
    if (!timed) return;
    const std::int64_t t = now_ns();
    rep(s).time_ns = t - t_mark;
    t_mark = t;
  }

  // Whether stage s runs: enabled, budget left, not forced to fail (fault injection).
  bool run_gate(Stage s) {
    if (!stage_enabled(s)) return false;
    if (!budget_left(t_start, remaining_s)) {
      rep(s).status = SolveStatus::time_limit;
      return false;
    }
    enter(s);
    if (stage_forced(s)) {
      rep(s).forced_failure = true;
      rep(s).status = SolveStatus::numerical_error;
      return false;
    }
    return true;
  }

  // The answer is (x, W) with the exact KKT certificate: it becomes the next guess.
  void accept_certified(Stage s, double residual) {
    rep(s).kkt_residual = residual;
    store_working_set(guess);
    finish_with_point(x, true);
    // A slack whose row s >= 0 is in the working set is zero by construction; the factor's
    // rounding leaves it at +-1e-16 (the moves get the same treatment from the final clip).
    for (Index r = 0; r < ns; ++r)
      if (in_W[slack_row(r)] >= 0) sol.slack[r] = 0.0;
    accept(s, SolveStatus::solved);
  }

  // 1. shortcut: [-P^{-1} q; s = 0], i.e. the working set of all slack lower bounds.
  bool run_shortcut() {
    if (!run_gate(Stage::shortcut)) return false;
    StageReport& r = rep(Stage::shortcut);
    r.iterations = 1;
    r.status = SolveStatus::declined;
    bool done = false;
    // Its moves are x_unc's: a rate or absolute row they miss rules it out, whatever the
    // slacks, before any bookkeeping.
    if (!hard_row_violated(Ax_unc)) {
      load_slack_working_set();
      x.head(n) = x_unc.head(n);
      x.tail(ns).setZero();
      for (Index t = 0; t < k; ++t) lam[t] = -opt.soft_l1_weight;  // s-row multipliers: -rho
      double residual = kInf;
      if (ns == 0) Ax = Ax_unc;  // x is x_unc
      else eval_rows(x, Ax);
      if (certify(residual)) {
        accept_certified(Stage::shortcut, residual);
        done = true;
      }
    }
    stage_done(Stage::shortcut);
    return done;
  }

  // 2. dual active set, from the previous interval's working set shifted one block.
  bool run_active_set() {
    if (!run_gate(Stage::active_set)) return false;
    if (!seeded) {
      if (!opt.warm_start_active_set) reset_guess();
      else if (opt.shift_active_set) shift_guess();
    }
    load_working_set(guess);
    int iterations = 0;
    double residual = kInf;
    const bool done = run_dual(opt.active_set_max_iterations, iterations, residual);
    if (done) accept_certified(Stage::active_set, residual);
    else rep(Stage::active_set).status = SolveStatus::declined;
    rep(Stage::active_set).iterations = iterations;
    stage_done(Stage::active_set);
    return done;
  }

  // 3. Ipopt and 4. NLopt: from the clipped move, their points polished (conclude_backend).
  bool run_ipopt() {
    return run_backend(Stage::ipopt, ipopt_ready, &mult_backend,
                       [&] { return ipopt.solve(x_start, remaining_s, x_backend, mult_backend); });
  }

  bool run_nlopt() {
    return run_backend(Stage::nlopt, nlopt_ready, nullptr,
                       [&] { return nlopt.solve(x_start, remaining_s, x_backend); });
  }

  template <class BackendSolve>
  bool run_backend(Stage s, bool ready, const VectorXd* mult, BackendSolve backend_solve) {
    if (!run_gate(s)) return false;
    bool done = false;
    if (!ready) {
      rep(s).status = SolveStatus::numerical_error;
    } else {
      make_start_point();
      const detail::BackendResult br = backend_solve();
      done = conclude_backend(s, br, x_backend, mult);
    }
    stage_done(s);
    return done;
  }

  // 5. clip: always available. Its unconstrained move from the factor (two triangular
  // solves): x_unc is the fast product, refined only where a certificate asked.
  void run_clip() {
    h = -c;
    llt.solveInPlace(h);
    clip_moves(h, clip_dU);
    finish_with_clip(recovering ? SolveStatus::infeasible : SolveStatus::fallback);
    stage_done(Stage::clip);
  }
};
// ---- public API ------------------------------------------------------------------------

MoveSolverChain::MoveSolverChain() : impl_(std::make_unique<Impl>()) {}
MoveSolverChain::~MoveSolverChain() = default;
MoveSolverChain::MoveSolverChain(MoveSolverChain&&) noexcept = default;
MoveSolverChain& MoveSolverChain::operator=(MoveSolverChain&&) noexcept = default;

MoveSolverError MoveSolverChain::setup(const MoveProblemDims& dims, const MoveLimits& limits,
                                       const MoveSolverOptions& options) {
  Impl& s = *impl_;
  s.set_up = false;
  s.hess_ok = false;
  if (!dims.validate().empty()) return MoveSolverError::invalid_dimensions;
  if (!limits.validate(dims).empty()) return MoveSolverError::invalid_limits;
  if (!options.validate().empty()) return MoveSolverError::invalid_options;
  s.dims = dims;
  s.limits = limits;
  s.opt = options;
  s.nu = dims.nu;
  s.M = dims.M;
  s.ns = dims.n_soft_rows;
  s.allocate();
  s.set_constant_bounds();
  s.set_slack_weights();
  if (options.tune_heap) {
    // Keep the heap Ipopt/MUMPS grow on every solve instead of trimming it back to the OS
    // and regrowing it next interval (docs/design.md section 3: about 30 % of Ipopt's per-call time).
    mallopt(M_TOP_PAD, 16 * 1024 * 1024);
    mallopt(M_TRIM_THRESHOLD, 64 * 1024 * 1024);
  }
  s.ipopt_ready = s.ipopt.setup(s.qp_view, options);
  if (!s.ipopt_ready) return MoveSolverError::ipopt_setup_failed;
  s.nlopt_ready = s.nlopt.setup(s.qp_view, options);
  if (!s.nlopt_ready) return MoveSolverError::nlopt_setup_failed;
  s.seeded = false;
  s.set_up = true;
  return MoveSolverError::none;
}

MoveSolverError MoveSolverChain::update_hessian(const Eigen::Ref<const Eigen::MatrixXd>& P) {
  Impl& s = *impl_;
  if (!s.set_up) return MoveSolverError::not_set_up;
  s.hess_ok = false;
  if (P.rows() != s.n || P.cols() != s.n) return MoveSolverError::size_mismatch;
  if (!all_finite(P)) return MoveSolverError::non_finite;
  s.H.topLeftCorner(s.n, s.n) = P.selfadjointView<Eigen::Lower>();
  s.set_slack_weights();
  s.llt.compute(s.H);
  if (s.llt.info() != Eigen::Success) return MoveSolverError::not_positive_definite;
  s.rebuild_products();
  s.hess_ok = true;
  return MoveSolverError::none;
}

MoveSolverError MoveSolverChain::set_soft_output_matrix(const Eigen::Ref<const Eigen::MatrixXd>& Gy) {
  Impl& s = *impl_;
  if (!s.set_up) return MoveSolverError::not_set_up;
  if (Gy.rows() != s.ns || Gy.cols() != s.n) return MoveSolverError::size_mismatch;
  if (!all_finite(Gy)) return MoveSolverError::non_finite;
  s.Gy = Gy;
  for (Index r = 0; r < s.ns; ++r) {
    s.A.row(s.soft_up_row(r)).head(s.n) = Gy.row(r);
    s.A.row(s.soft_lo_row(r)).head(s.n) = Gy.row(r);
  }
  if (s.hess_ok) s.rebuild_products();
  return MoveSolverError::none;
}

MoveSolverError MoveSolverChain::update_limits(const MoveLimits& limits) {
  Impl& s = *impl_;
  if (!s.set_up) return MoveSolverError::not_set_up;
  if (!limits.validate(s.dims).empty()) return MoveSolverError::invalid_limits;
  s.limits.du_min = limits.du_min;  // same sizes: copies, no allocation
  s.limits.du_max = limits.du_max;
  s.limits.u_min = limits.u_min;
  s.limits.u_max = limits.u_max;
  s.limits.y_min = limits.y_min;
  s.limits.y_max = limits.y_max;
  s.set_constant_bounds();
  return MoveSolverError::none;
}

MoveSolverError MoveSolverChain::update_options(const MoveSolverOptions& options) {
  Impl& s = *impl_;
  if (!options.validate().empty()) return MoveSolverError::invalid_options;
  s.opt = options;
  if (!s.set_up) return MoveSolverError::none;
  s.set_slack_weights();
  if (s.hess_ok) {
    s.llt.compute(s.H);
    if (s.llt.info() != Eigen::Success) {
      s.hess_ok = false;
      return MoveSolverError::not_positive_definite;
    }
    s.rebuild_products();
  }
  if (!s.ipopt.apply_options(options)) return MoveSolverError::ipopt_setup_failed;
  if (!s.nlopt.apply_options(options)) return MoveSolverError::nlopt_setup_failed;
  return MoveSolverError::none;
}

const MoveSolution& MoveSolverChain::solve(const Eigen::Ref<const Eigen::VectorXd>& q,
                                           const Eigen::Ref<const Eigen::VectorXd>& u_prev,
                                           const Eigen::Ref<const Eigen::VectorXd>& free_response) {
  return impl_->solve(q, u_prev, free_response);
}

const ActiveSet& MoveSolverChain::active_set() const { return impl_->guess; }

MoveSolverError MoveSolverChain::seed_active_set(const ActiveSet& g) {
  Impl& s = *impl_;
  if (!s.set_up) return MoveSolverError::not_set_up;
  if (g.side.size() != s.m) return MoveSolverError::size_mismatch;
  s.guess.side = g.side;
  s.seeded = true;
  return MoveSolverError::none;
}

void MoveSolverChain::reset_active_set() {
  Impl& s = *impl_;
  if (!s.set_up) return;
  s.reset_guess();
  s.seeded = false;
}

ActiveSet MoveSolverChain::make_active_set() const { return impl_->make_active_set(); }
Eigen::Ref<const Eigen::MatrixXd> MoveSolverChain::hessian() const {
  return impl_->H.topLeftCorner(impl_->n, impl_->n);
}
Eigen::Ref<const Eigen::MatrixXd> MoveSolverChain::soft_output_matrix() const { return impl_->Gy; }
Eigen::Ref<const Eigen::VectorXd> MoveSolverChain::last_linear_term() const { return impl_->c.head(impl_->n); }
Eigen::Ref<const Eigen::VectorXd> MoveSolverChain::last_u_prev() const { return impl_->u_prev; }
Eigen::Ref<const Eigen::VectorXd> MoveSolverChain::last_free_response() const { return impl_->f; }
bool MoveSolverChain::is_set_up() const { return impl_->set_up; }
bool MoveSolverChain::has_hessian() const { return impl_->hess_ok; }
const MoveProblemDims& MoveSolverChain::dims() const { return impl_->dims; }
const MoveLimits& MoveSolverChain::limits() const { return impl_->limits; }
const MoveSolverOptions& MoveSolverChain::options() const { return impl_->opt; }
const MoveSolution& MoveSolverChain::last_solution() const { return impl_->sol; }

void prepare_solvers_for_this_thread() { detail::prepare_ipopt_for_this_thread(); }

void MoveSolverChain::plan_prefetch(PrefetchPlan& plan) const {
  if (!impl_) return;
  const Impl& m = *impl_;
  m.WorkingSetKkt::plan_prefetch(plan);
  const char* own = reinterpret_cast<const char*>(&m.set_up);  // the chain's members after the base
  plan.add(own, static_cast<std::size_t>(reinterpret_cast<const char*>(&m.ipopt) - own), 8 * cache_line);
  for (const auto* v : {&m.u_prev, &m.f, &m.clip_dU, &m.x_start, &m.sol.dU}) plan.add_data(*v, cache_line);
}

}  // namespace armpc::qp
