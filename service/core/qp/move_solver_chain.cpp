// The solver chain of the constrained move problem (DESIGN.md section 4).
//
// Internally the problem is kept in one row form over x = [dU; s] (nx = M nu + n_soft):
//   minimize 1/2 x'Hx + c'x,  H = blkdiag(P, w I),  c = [q; rho 1]
//   subject to lo <= A x <= hi, rows
//     rate(j,i)      du(j,i)                         [du_min, du_max]      (block 0 merged
//                                                     with absolute(0,i): same function)
//     absolute(j,i)  sum_{l<=j} du(l,i)              [u_min - u_prev, u_max - u_prev]
//     soft upper r   Gy_r dU - s_r                   (-inf, y_max - f]
//     soft lower r   Gy_r dU + s_r                   [y_min - f, +inf)
//     slack r        s_r                             [0, +inf)
// A depends only on the structure and Gy, not on u_prev or the limits, so everything the
// active-set stage needs from A and H is precomputed when P or Gy change:
//   Z = H^{-1} A'  (two triangular solves with the Cholesky factor; no explicit inverse)
//   S = A Z        (the projected Gram matrix)
// A working set W then costs one |W| x |W| Cholesky of S(W,W) (range-space method):
//   lam = S_WW^{-1} (A_W x_unc - b_W),  x = x_unc - Z_W lam,  x_unc = -H^{-1} c,
// followed by one step of iterative refinement on the full KKT system, which restores the
// digits lost to the large unconstrained slack value -rho/w.
#include "core/qp/move_solver_chain.hpp"

#include "core/qp/qp_backends.hpp"

#include <Eigen/Cholesky>

#include <malloc.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

namespace armpc::qp {

namespace {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using Eigen::VectorXi;

constexpr double kInf = std::numeric_limits<double>::infinity();

std::int64_t now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

bool all_finite(const Eigen::Ref<const MatrixXd>& m) { return m.allFinite(); }

double scale_of(double bound) { return std::max(1.0, std::abs(bound)); }

// The move of one input in one block, given the input u before it: inside the rate limits,
// and inside [u_min, u_max] whenever one rate-limited move can reach the box; otherwise the
// full rate step toward the box (recovery). Used by the clip stage and as the final guard.
double clip_one(double wanted, double u, double du_min, double du_max, double u_min,
                double u_max) {
  const double lo = std::max(du_min, u_min - u);
  const double hi = std::min(du_max, u_max - u);
  if (lo <= hi) return std::clamp(std::isfinite(wanted) ? wanted : 0.0, lo, hi);
  // Empty: the box is out of reach this block. u_min - u > du_max means the box is above.
  return (u_min - u > du_max) ? du_max : du_min;
}

}  // namespace

struct MoveSolverChain::Impl {
  bool set_up = false;
  bool hess_ok = false;
  MoveProblemDims dims;
  MoveLimits limits;
  MoveSolverOptions opt;
  Index nu = 0, M = 0, n = 0, ns = 0, nx = 0, m = 0;

  // Row-form problem and precomputed products.
  MatrixXd H, A, Z, S, Gy;
  Eigen::LLT<MatrixXd> llt;
  VectorXd c, lo, hi;
  VectorXi var_row, general_rows, jac_row, jac_col, hess_row, hess_col;
  detail::DenseQp qp_view;

  // Per-solve workspace.
  VectorXd u_prev, f;
  VectorXd x_unc, Ax_unc;       // unconstrained point and A times it
  VectorXd x, Ax, lam;          // current working-set solution
  VectorXd r1, h, r2, dl;       // refinement
  MatrixXd Sw;                  // Cholesky factor of S(W, W), top-left k x k used
  VectorXi W, W_side, in_W;     // working set: rows, sides, membership (-1 = not in W)
  Index k = 0;
  VectorXd clip_dU, x_start, x_backend, mult_backend;
  VectorXi recover_blocks;      // per input: blocks with a fixed full-rate move
  bool recovering = false;
  double q_scale = 1.0;

  ActiveSet guess, shifted, unshifted;
  bool seeded = false;
  MoveSolution sol;

  detail::IpoptBackend ipopt;
  detail::NloptBackend nlopt;
  bool ipopt_ready = false, nlopt_ready = false;

  // ---- structure -------------------------------------------------------------------------
  Index rate_row(Index j, Index i) const { return j * nu + i; }
  Index abs_row(Index j, Index i) const { return n + j * nu + i; }
  Index soft_up_row(Index r) const { return 2 * n + r; }
  Index soft_lo_row(Index r) const { return 2 * n + ns + r; }
  Index slack_row(Index r) const { return 2 * n + 2 * ns + r; }

  void allocate() {
    n = nu * M;
    nx = n + ns;
    m = 2 * n + 3 * ns;
    H = MatrixXd::Zero(nx, nx);
    A = MatrixXd::Zero(m, nx);
    Z = MatrixXd::Zero(nx, m);
    S = MatrixXd::Zero(m, m);
    Gy = MatrixXd::Zero(ns, n);
    // Size the factor's storage now (and give it a defined state: LLT(Index) leaves its info
    // member uninitialised, so it must not be copied around before a compute()).
    llt.compute(MatrixXd::Identity(nx, nx));
    c = VectorXd::Zero(nx);
    lo = VectorXd::Constant(m, -kInf);
    hi = VectorXd::Constant(m, kInf);
    u_prev = VectorXd::Zero(nu);
    f = VectorXd::Zero(ns);
    x_unc = VectorXd::Zero(nx);
    Ax_unc = VectorXd::Zero(m);
    x = VectorXd::Zero(nx);
    Ax = VectorXd::Zero(m);
    lam = VectorXd::Zero(nx);
    r1 = VectorXd::Zero(nx);
    h = VectorXd::Zero(nx);
    r2 = VectorXd::Zero(nx);
    dl = VectorXd::Zero(nx);
    Sw = MatrixXd::Zero(nx, nx);
    W = VectorXi::Zero(nx);
    W_side = VectorXi::Zero(nx);
    in_W = VectorXi::Constant(m, -1);
    clip_dU = VectorXd::Zero(n);
    x_start = VectorXd::Zero(nx);
    x_backend = VectorXd::Zero(nx);
    mult_backend = VectorXd::Zero(m);
    recover_blocks = VectorXi::Zero(nu);
    guess = make_active_set();
    shifted = make_active_set();
    unshifted = make_active_set();
    sol = MoveSolution{};
    sol.dU = VectorXd::Zero(n);
    sol.slack = VectorXd::Zero(ns);

    // Constant rows of A.
    for (Index j = 0; j < M; ++j)
      for (Index i = 0; i < nu; ++i) {
        A(rate_row(j, i), j * nu + i) = 1.0;
        for (Index l = 0; l <= j; ++l) A(abs_row(j, i), l * nu + i) = 1.0;
      }
    for (Index r = 0; r < ns; ++r) {
      A(soft_up_row(r), n + r) = -1.0;
      A(soft_lo_row(r), n + r) = 1.0;
      A(slack_row(r), n + r) = 1.0;
    }

    // Structure for Ipopt / NLopt: simple bounds and general rows.
    var_row = VectorXi::Constant(nx, -1);
    for (Index v = 0; v < n; ++v) var_row[v] = static_cast<int>(rate_row(v / nu, v % nu));
    for (Index r = 0; r < ns; ++r) var_row[n + r] = static_cast<int>(slack_row(r));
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
    qp_view = detail::DenseQp{&H, &c, &A, &lo, &hi, &var_row, &general_rows,
                              &jac_row, &jac_col, &hess_row, &hess_col};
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

  // Z = H^{-1} A', S = A Z. Setup-time work (allocates temporaries; not on the solve path).
  void rebuild_products() {
    Z = A.transpose();
    llt.solveInPlace(Z);
    S.noalias() = A * Z;
  }

  // ---- per-solve bounds ------------------------------------------------------------------
  void compute_bounds() {
    recovering = false;
    for (Index i = 0; i < nu; ++i) {
      const double dmin = limits.du_min[i], dmax = limits.du_max[i];
      const double umin = limits.u_min[i] - u_prev[i], umax = limits.u_max[i] - u_prev[i];
      for (Index j = 0; j < M; ++j) {
        lo[rate_row(j, i)] = dmin;
        hi[rate_row(j, i)] = dmax;
        lo[abs_row(j, i)] = (j == 0) ? -kInf : umin;
        hi[abs_row(j, i)] = (j == 0) ? kInf : umax;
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
      lo[slack_row(r)] = 0.0;
      hi[slack_row(r)] = kInf;
    }
  }

  // ---- working-set machinery -------------------------------------------------------------
  double bound_of(Index row, int side) const { return side > 0 ? hi[row] : lo[row]; }

  void clear_working_set() {
    for (Index t = 0; t < k; ++t) in_W[W[t]] = -1;
    k = 0;
  }

  bool push_row(Index row, int side) {
    if (k >= nx || in_W[row] >= 0 || side == kInactive) return false;
    if (!std::isfinite(bound_of(row, side))) return false;
    W[k] = static_cast<int>(row);
    W_side[k] = side;
    in_W[row] = static_cast<int>(k);
    ++k;
    return true;
  }

  // push_row, but only when the row is independent of the rows already in W: extends the
  // Cholesky factor of S(W, W) in Sw by one row (the first k rows must be factored). At a
  // degenerate vertex (more rows at their bounds than needed, e.g. every rate row of an input
  // and its absolute row) this keeps an independent subset.
  bool push_row_independent(Index row, int side) {
    if (!push_row(row, side)) return false;
    const Index j = k - 1;
    double d = S(W[j], W[j]);
    for (Index p = 0; p < j; ++p) {
      double v = S(W[j], W[p]);
      for (Index r = 0; r < p; ++r) v -= Sw(j, r) * Sw(p, r);
      v /= Sw(p, p);
      Sw(j, p) = v;
      d -= v * v;
    }
    if (!(d > 1e-11 * std::max(S(W[j], W[j]), 1e-300))) {
      remove_at(j);
      return false;
    }
    Sw(j, j) = std::sqrt(d);
    return true;
  }

  void remove_at(Index t) {
    in_W[W[t]] = -1;
    --k;
    if (t != k) {
      W[t] = W[k];
      W_side[t] = W_side[k];
      in_W[W[t]] = static_cast<int>(t);
    }
  }

  void load_working_set(const ActiveSet& a) {
    clear_working_set();
    for (Index row = 0; row < m; ++row) {
      int side = a.side[row];
      if (side == kInactive) continue;
      // Absolute row of block 0 lives in the merged rate row (see compute_bounds).
      Index target = row;
      if (row >= n && row < n + nu) target = row - n;
      push_row_independent(target, side > 0 ? kAtUpper : kAtLower);
    }
  }

  void store_working_set(ActiveSet& a) const {
    a.side.setZero();
    for (Index t = 0; t < k; ++t) a.side[W[t]] = W_side[t];
  }

  // Rows within the activity tolerance of a bound: the active set a solver's point suggests.
  // With row multipliers (Ipopt) a near-active row also needs a multiplier of the right
  // sign larger than mult_floor to be taken.
  void working_set_from_point(const VectorXd& xp, const VectorXd* mult, double mult_floor) {
    clear_working_set();
    Ax.noalias() = A * xp;
    const double tol = opt.polish_activity_tolerance;
    for (Index row = 0; row < m && k < nx; ++row) {
      if (row >= n && row < n + nu) continue;  // merged into the rate row
      const bool near_lo = std::isfinite(lo[row]) && std::abs(Ax[row] - lo[row]) <= tol * scale_of(lo[row]);
      const bool near_hi = std::isfinite(hi[row]) && std::abs(Ax[row] - hi[row]) <= tol * scale_of(hi[row]);
      int side = kInactive;
      if (near_lo && near_hi) side = (lo[row] == hi[row]) ? kAtLower : (Ax[row] - lo[row] < hi[row] - Ax[row] ? kAtLower : kAtUpper);
      else if (near_lo) side = kAtLower;
      else if (near_hi) side = kAtUpper;
      if (side == kInactive) continue;
      if (mult != nullptr && lo[row] != hi[row]) {
        const double mu = (*mult)[row] * side;  // positive when the sign is right
        if (!(mu > mult_floor)) continue;
      }
      push_row_independent(row, side);
    }
  }

  // Cholesky of S(W, W) into Sw; false when the rows of W are (numerically) dependent.
  bool factor_working_set() {
    for (Index a = 0; a < k; ++a)
      for (Index b = 0; b <= a; ++b) Sw(a, b) = S(W[a], W[b]);
    for (Index j = 0; j < k; ++j) {
      double d = Sw(j, j);
      for (Index p = 0; p < j; ++p) d -= Sw(j, p) * Sw(j, p);
      if (!(d > 1e-11 * std::max(S(W[j], W[j]), 1e-300))) return false;
      const double ljj = std::sqrt(d);
      Sw(j, j) = ljj;
      for (Index i = j + 1; i < k; ++i) {
        double s = Sw(i, j);
        for (Index p = 0; p < j; ++p) s -= Sw(i, p) * Sw(j, p);
        Sw(i, j) = s / ljj;
      }
    }
    return true;
  }

  // Solve Sw_factor * y = b in place on the first k entries of v.
  void chol_solve(VectorXd& v) const {
    for (Index i = 0; i < k; ++i) {
      double s = v[i];
      for (Index p = 0; p < i; ++p) s -= Sw(i, p) * v[p];
      v[i] = s / Sw(i, i);
    }
    for (Index i = k - 1; i >= 0; --i) {
      double s = v[i];
      for (Index p = i + 1; p < k; ++p) s -= Sw(p, i) * v[p];
      v[i] = s / Sw(i, i);
    }
  }

  // Equality-constrained QP on W: x, lam (first k), Ax. False when W is dependent.
  bool solve_working_set() {
    if (!factor_working_set()) return false;
    for (Index t = 0; t < k; ++t) lam[t] = Ax_unc[W[t]] - bound_of(W[t], W_side[t]);
    chol_solve(lam);
    x = x_unc;
    for (Index t = 0; t < k; ++t) x.noalias() -= lam[t] * Z.col(W[t]);
    // One step of iterative refinement on [H A_W'; A_W 0].
    r1.noalias() = H * x;
    r1 += c;
    for (Index t = 0; t < k; ++t) r1.noalias() += lam[t] * A.row(W[t]).transpose();
    for (Index t = 0; t < k; ++t)
      dl[t] = A.row(W[t]).dot(x) - bound_of(W[t], W_side[t]) - Z.col(W[t]).dot(r1);
    chol_solve(dl);
    h = r1;
    llt.solveInPlace(h);
    x -= h;
    for (Index t = 0; t < k; ++t) {
      x.noalias() -= dl[t] * Z.col(W[t]);
      lam[t] += dl[t];
    }
    Ax.noalias() = A * x;
    return true;
  }

  struct Check {
    double primal = 0.0;  // worst scaled primal violation
    Index primal_row = -1;
    int primal_side = kInactive;
    double dual = 0.0;    // worst scaled multiplier-sign violation
    Index dual_pos = -1;
    double primal_abs = 0.0, dual_abs = 0.0;
  };

  Check check_point() const {
    Check ch;
    for (Index row = 0; row < m; ++row) {
      if (Ax[row] < lo[row]) {
        const double v = (lo[row] - Ax[row]) / scale_of(lo[row]);
        ch.primal_abs = std::max(ch.primal_abs, lo[row] - Ax[row]);
        if (v > ch.primal) { ch.primal = v; ch.primal_row = row; ch.primal_side = kAtLower; }
      } else if (Ax[row] > hi[row]) {
        const double v = (Ax[row] - hi[row]) / scale_of(hi[row]);
        ch.primal_abs = std::max(ch.primal_abs, Ax[row] - hi[row]);
        if (v > ch.primal) { ch.primal = v; ch.primal_row = row; ch.primal_side = kAtUpper; }
      }
    }
    for (Index t = 0; t < k; ++t) {
      if (lo[W[t]] == hi[W[t]]) continue;  // equality: either sign
      const double wrong = -lam[t] * W_side[t];
      if (wrong > 0.0) {
        ch.dual_abs = std::max(ch.dual_abs, wrong);
        if (wrong / q_scale > ch.dual) { ch.dual = wrong / q_scale; ch.dual_pos = t; }
      }
    }
    return ch;
  }

  bool certified(const Check& ch) const {
    return ch.primal <= opt.feasibility_tolerance && ch.dual <= opt.multiplier_tolerance;
  }

  // KKT residual of the current (x, lam on W): stationarity, primal and sign violations;
  // complementarity is zero by construction (rows in W are at their bound, others have
  // zero multiplier).
  double kkt_residual(const Check& ch) {
    r1.noalias() = H * x;
    r1 += c;
    for (Index t = 0; t < k; ++t) r1.noalias() += lam[t] * A.row(W[t]).transpose();
    return std::max({r1.lpNorm<Eigen::Infinity>(), ch.primal_abs, ch.dual_abs});
  }

  // Active-set iterations from the current W: at most max_solves KKT solves; each change
  // adds the most violated row or, when the point is feasible, drops the row with the worst
  // multiplier sign. True only with a certificate.
  bool run_active_set(int max_solves, int& solves, double& residual) {
    solves = 0;
    while (solves < max_solves) {
      ++solves;
      if (!solve_working_set()) return false;
      const Check ch = check_point();
      if (certified(ch)) {
        residual = kkt_residual(ch);
        return true;
      }
      if (solves >= max_solves) return false;
      if (ch.primal > opt.feasibility_tolerance) {
        if (!push_row(ch.primal_row, ch.primal_side)) return false;
      } else {
        remove_at(ch.dual_pos);
      }
    }
    return false;
  }

  void shift_guess() {
    shifted.side.setZero();
    for (Index j = 0; j + 1 < M; ++j)
      for (Index i = 0; i < nu; ++i) {
        shifted.side[rate_row(j, i)] = guess.side[rate_row(j + 1, i)];
        shifted.side[abs_row(j, i)] = guess.side[abs_row(j + 1, i)];
      }
    for (Index i = 0; i < nu; ++i)  // block 0's absolute row is the merged rate row
      if (shifted.side[abs_row(0, i)] != 0) {
        if (shifted.side[rate_row(0, i)] == 0) shifted.side[rate_row(0, i)] = shifted.side[abs_row(0, i)];
        shifted.side[abs_row(0, i)] = 0;
      }
    const Index step = dims.soft_rows_per_step;
    for (Index r = 0; r < ns; ++r) {
      const Index from = (step > 0) ? r + step : r;
      const bool have = from < ns;
      shifted.side[soft_up_row(r)] = have ? guess.side[soft_up_row(from)] : 0;
      shifted.side[soft_lo_row(r)] = have ? guess.side[soft_lo_row(from)] : 0;
      shifted.side[slack_row(r)] = have ? guess.side[slack_row(from)] : kAtLower;
    }
    guess.side = shifted.side;
  }

  // ---- clip ------------------------------------------------------------------------------
  // Clip v (n moves) block by block: cumulative, so every block sees the input the previous
  // blocks produced. Writes out (n). v may alias out.
  void clip_moves(const VectorXd& v, VectorXd& out) const {
    for (Index i = 0; i < nu; ++i) {
      double u = u_prev[i];
      for (Index j = 0; j < M; ++j) {
        const Index idx = j * nu + i;
        const double d = clip_one(v[idx], u, limits.du_min[i], limits.du_max[i],
                                  limits.u_min[i], limits.u_max[i]);
        out[idx] = d;
        u += d;
      }
    }
  }

  // Starting point for Ipopt / NLopt: the clipped move and the slacks it needs.
  void make_start_point() {
    x_start.head(n) = clip_dU;
    for (Index r = 0; r < ns; ++r) {
      const double g = Gy.row(r).dot(clip_dU) + f[r];
      x_start[n + r] = std::max({0.0, g - limits.y_max[r], limits.y_min[r] - g});
    }
  }

  // ---- the chain -------------------------------------------------------------------------
  StageReport& rep(Stage s) { return sol.stages[static_cast<int>(s)]; }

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

  double objective_of(const VectorXd& xp) {
    r1.noalias() = H * xp;
    return 0.5 * xp.dot(r1) + c.dot(xp);
  }

  void finish_with_point(const VectorXd& xp) {
    sol.dU = xp.head(n);
    // Final guard: the accepted point satisfies the limits to the tolerance; clipping makes it
    // satisfy them exactly (changes of at most the tolerance, none for an interior point).
    clip_moves(sol.dU, sol.dU);
    sol.slack = xp.tail(ns);
    sol.objective = objective_of(xp);
  }

  void finish_with_clip(SolveStatus report_status) {
    enter(Stage::clip);
    const std::int64_t t0 = now_ns();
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
    r.time_ns = now_ns() - t0;
    r.accepted = true;
    sol.stage = Stage::clip;
    sol.status = report_status;
    clear_working_set();
    reset_guess();
  }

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
    if (run_active_set(opt.active_set_max_iterations, s1, residual)) {
      solves = s1;
      return true;
    }
    if (mult != nullptr) {
      // Second try: distance only (a weakly active row with a tiny multiplier may be needed).
      int s2 = 0;
      working_set_from_point(xp, nullptr, 0.0);
      const bool ok = run_active_set(opt.active_set_max_iterations, s2, residual);
      solves = s1 + s2;
      return ok;
    }
    solves = s1;
    return false;
  }

  // Raw point within accept_tolerance of every row.
  bool raw_acceptable(const VectorXd& xp) {
    Ax.noalias() = A * xp;
    for (Index row = 0; row < m; ++row) {
      if (Ax[row] < lo[row] - opt.accept_tolerance * scale_of(lo[row])) return false;
      if (Ax[row] > hi[row] + opt.accept_tolerance * scale_of(hi[row])) return false;
    }
    return xp.allFinite();
  }

  // Stage 3/4 common tail: polish or accept the raw point. True when accepted.
  bool conclude_backend(Stage s, const detail::BackendResult& br, const VectorXd& xp,
                        const VectorXd* mult) {
    StageReport& r = rep(s);
    r.iterations = br.iterations;
    r.status = br.status;
    if (br.status != SolveStatus::solved && br.status != SolveStatus::solved_inaccurate)
      return false;
    if (!xp.allFinite()) {
      r.status = SolveStatus::numerical_error;
      return false;
    }
    if (opt.polish) {
      int solves = 0;
      double residual = kInf;
      if (polish_from(xp, mult, solves, residual)) {
        r.kkt_residual = residual;
        store_working_set(guess);
        finish_with_point(x);
        accept(s, SolveStatus::solved);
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
    for (auto& r : sol.stages) r = StageReport{};
    sol.path_length = 0;
    sol.recovering = false;
    sol.status = SolveStatus::not_run;
    sol.stage = Stage::clip;
    sol.objective = 0.0;
  }

  const MoveSolution& solve(const Eigen::Ref<const VectorXd>& q,
                            const Eigen::Ref<const VectorXd>& up,
                            const Eigen::Ref<const VectorXd>& fr) {
    const std::int64_t t_start = now_ns();
    reset_solution();
    if (!set_up) {
      sol.status = SolveStatus::invalid_input;
      return sol;
    }
    const bool sizes_ok = q.size() == n && up.size() == nu && (fr.size() == ns || (ns == 0 && fr.size() == 0));
    if (!sizes_ok || !up.allFinite()) {
      // No usable input: hold exactly (zero moves), never NaN.
      sol.dU.setZero();
      sol.slack.setZero();
      enter(Stage::clip);
      rep(Stage::clip).status = SolveStatus::fallback;
      rep(Stage::clip).accepted = true;
      sol.stage = Stage::clip;
      sol.status = SolveStatus::invalid_input;
      clear_working_set();
      reset_guess();
      sol.time_ns = now_ns() - t_start;
      return sol;
    }
    u_prev = up;
    const bool data_ok = hess_ok && q.allFinite() && (ns == 0 || fr.allFinite());
    if (ns > 0) {
      if (data_ok) f = fr;  // same size: a copy, no allocation
      else f.setZero();
    }
    compute_bounds();
    sol.recovering = recovering;

    if (!data_ok) {
      // invalid_input: the clip of a zero (hold) move.
      clip_dU.setZero();
      clip_moves(clip_dU, clip_dU);
      finish_with_clip(SolveStatus::invalid_input);
      sol.time_ns = now_ns() - t_start;
      return sol;
    }

    c.head(n) = q;
    q_scale = std::max(1.0, q.lpNorm<Eigen::Infinity>());
    x_unc = -c;
    llt.solveInPlace(x_unc);
    Ax_unc.noalias() = A * x_unc;
    clip_moves(x_unc, clip_dU);  // uses the first n entries: the unconstrained dU

    const SolveStatus overall_if_ok = recovering ? SolveStatus::infeasible : SolveStatus::solved;
    bool done = false;
    double remaining_s = 0.0;

    auto run_gate = [&](Stage s) -> bool {
      if (done || !stage_enabled(s)) return false;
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
    };

    // 1. shortcut: [-P^{-1} q; s = 0], i.e. the working set of all slack lower bounds.
    if (run_gate(Stage::shortcut)) {
      const std::int64_t t0 = now_ns();
      clear_working_set();
      for (Index r = 0; r < ns; ++r) push_row(slack_row(r), kAtLower);
      x.head(n) = x_unc.head(n);
      x.tail(ns).setZero();
      for (Index t = 0; t < k; ++t) lam[t] = -opt.soft_l1_weight;  // s-row multipliers: -rho
      Ax.noalias() = A * x;
      const Check ch = check_point();
      StageReport& r = rep(Stage::shortcut);
      r.iterations = 1;
      if (certified(ch)) {
        r.kkt_residual = kkt_residual(ch);
        store_working_set(guess);
        finish_with_point(x);
        accept(Stage::shortcut, SolveStatus::solved);
        done = true;
      } else {
        r.status = SolveStatus::declined;
      }
      r.time_ns = now_ns() - t0;
    }

    // 2. active set from the previous interval's, shifted one block.
    if (run_gate(Stage::active_set)) {
      const std::int64_t t0 = now_ns();
      // Two guesses: the previous interval's set shifted one block (the plan moves with the
      // horizon), then, if that fails, the same set unshifted (an input resting on a limit for
      // many intervals, or the same interval solved again). Each gets the iteration budget.
      const bool shift = !seeded && opt.shift_active_set;
      if (shift) {
        unshifted.side = guess.side;
        shift_guess();
      }
      load_working_set(guess);
      int solves = 0;
      double residual = kInf;
      StageReport& r = rep(Stage::active_set);
      bool ok = run_active_set(opt.active_set_max_iterations, solves, residual);
      if (!ok && shift && unshifted.side != guess.side) {
        int more = 0;
        load_working_set(unshifted);
        ok = run_active_set(opt.active_set_max_iterations, more, residual);
        solves += more;
      }
      if (ok) {
        r.kkt_residual = residual;
        store_working_set(guess);
        finish_with_point(x);
        accept(Stage::active_set, SolveStatus::solved);
        done = true;
      } else {
        r.status = SolveStatus::declined;
      }
      r.iterations = solves;
      r.time_ns = now_ns() - t0;
    }
    seeded = false;

    // 3. Ipopt.
    if (run_gate(Stage::ipopt)) {
      const std::int64_t t0 = now_ns();
      if (!ipopt_ready) {
        rep(Stage::ipopt).status = SolveStatus::numerical_error;
      } else {
        make_start_point();
        const detail::BackendResult br = ipopt.solve(x_start, remaining_s, x_backend, mult_backend);
        done = conclude_backend(Stage::ipopt, br, x_backend, &mult_backend);
      }
      rep(Stage::ipopt).time_ns = now_ns() - t0;
    }

    // 4. NLopt.
    if (run_gate(Stage::nlopt)) {
      const std::int64_t t0 = now_ns();
      if (!nlopt_ready) {
        rep(Stage::nlopt).status = SolveStatus::numerical_error;
      } else {
        make_start_point();
        const detail::BackendResult br = nlopt.solve(x_start, remaining_s, x_backend);
        done = conclude_backend(Stage::nlopt, br, x_backend, nullptr);
      }
      rep(Stage::nlopt).time_ns = now_ns() - t0;
    }

    if (done) {
      if (recovering) sol.status = overall_if_ok;
    } else {
      // 5. clip: always available.
      finish_with_clip(recovering ? SolveStatus::infeasible : SolveStatus::fallback);
    }
    sol.time_ns = now_ns() - t_start;
    return sol;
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
  s.set_slack_weights();
  if (options.tune_heap) {
    // Keep the heap Ipopt/MUMPS grow on every solve instead of trimming it back to the OS
    // and regrowing it next interval (DESIGN.md 3: about 30 % of Ipopt's per-call time).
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
bool MoveSolverChain::is_set_up() const { return impl_->set_up; }
bool MoveSolverChain::has_hessian() const { return impl_->hess_ok; }
const MoveProblemDims& MoveSolverChain::dims() const { return impl_->dims; }
const MoveLimits& MoveSolverChain::limits() const { return impl_->limits; }
const MoveSolverOptions& MoveSolverChain::options() const { return impl_->opt; }
const MoveSolution& MoveSolverChain::last_solution() const { return impl_->sol; }

}  // namespace armpc::qp
