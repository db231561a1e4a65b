// The solver chain of the constrained move problem (docs/design.md section 4).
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
// On a working set W (range-space method) lam = S_WW^{-1} (A_W x_unc - b_W) and
// x = x_unc - Z_W lam, x_unc = -H^{-1} c (one product with the columns of Z that belong
// to the simple-bound rows: unconstrained_point), with S_WW = R'R kept as a factor that
// each added or removed row updates (never refactored inside a solve). Per solve, values
// come from the structure (rate rows are simple bounds, absolute rows running sums): no
// product with A. Iterative refinement on the full KKT system runs only when the
// stationarity residual asks for it (the unconstrained slack value -rho/w costs digits).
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
// A row joins the working set only when its Schur complement against W exceeds this share of
// S(row,row): below it the row is (numerically) a combination of the rows already there.
constexpr double kDependence = 1e-11;
// Dual-direction entries below this share of the largest are rounding, not a blocking row.
constexpr double kDirectionFloor = 1e-12;
// Iterative refinement runs only when the stationarity residual exceeds
// kRefineResidual * max(1, |c|_inf) (relative to the data, as rounding in H x + c is) or a
// row of the working set misses its bound by more than kRefineResidual, at most
// kMaxRefinements times; a point whose residual stays above kAcceptResidual * max(1, |c|_inf)
// is not certified.
constexpr double kRefineResidual = 1e-10;
constexpr int kMaxRefinements = 2;
constexpr double kAcceptResidual = 1e-7;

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
  VectorXd r1, h, hx, dl;       // stationarity residual, refinement, H x
  VectorXd v_new, r_dir, gy;    // new factor column, dual direction, Gy dU
  MatrixXd R;                   // upper Cholesky factor of S(W, W) = R'R, top-left k x k used
  VectorXi W, W_side, in_W;     // working set: rows, sides, membership (-1 = not in W)
  Index k = 0;
  VectorXd clip_dU, x_start, x_backend, mult_backend;
  VectorXi recover_blocks;      // per input: blocks with a fixed full-rate move
  bool recovering = false;
  double q_scale = 1.0;
  double c_scale = 1.0;  // max(1, |c|_inf): the stationarity acceptance scale

  ActiveSet guess;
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
    hx = VectorXd::Zero(nx);
    dl = VectorXd::Zero(nx);
    v_new = VectorXd::Zero(nx);
    r_dir = VectorXd::Zero(nx);
    gy = VectorXd::Zero(ns);
    R = MatrixXd::Zero(nx, nx);
    W = VectorXi::Zero(nx);
    W_side = VectorXi::Zero(nx);
    in_W = VectorXi::Constant(m, -1);
    clip_dU = VectorXd::Zero(n);
    x_start = VectorXd::Zero(nx);
    x_backend = VectorXd::Zero(nx);
    mult_backend = VectorXd::Zero(m);
    recover_blocks = VectorXi::Zero(nu);
    guess = make_active_set();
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

  // ---- rows by structure -----------------------------------------------------------------
  // Constraint values A x without a product with A: rate rows are the moves themselves
  // (simple bounds), absolute rows their running sums per input (the cumulative-sum
  // structure, linear time), soft rows Gy dU -+ s, slack rows s.
  void eval_rows(const VectorXd& xp, VectorXd& out) {
    const double* xd = xp.data();
    double* rate = out.data();
    double* cum = rate + n;
    for (Index v = 0; v < nu; ++v) {  // block 0: the running sum starts at the move
      rate[v] = xd[v];
      cum[v] = xd[v];
    }
    for (Index v = nu; v < n; ++v) {  // the running sum per input: block j adds du(j)
      rate[v] = xd[v];
      cum[v] = cum[v - nu] + xd[v];
    }
    if (ns == 0) return;
    gy.noalias() = Gy * xp.head(n);
    for (Index r = 0; r < ns; ++r) {
      const double s = xp[n + r];
      out[soft_up_row(r)] = gy[r] - s;
      out[soft_lo_row(r)] = gy[r] + s;
      out[slack_row(r)] = s;
    }
  }

  // a_row . xp by structure.
  double row_value(Index row, const VectorXd& xp) const {
    if (row < n) return xp[row];
    if (row < 2 * n) {
      const Index v = row - n, i = v % nu;
      double u = 0.0;
      for (Index l = i; l <= v; l += nu) u += xp[l];
      return u;
    }
    const Index r = (row - 2 * n) % ns;
    const double s = xp[n + r];
    if (row >= slack_row(0)) return s;
    const double g = Gy.row(r).dot(xp.head(n));
    return row < soft_lo_row(0) ? g - s : g + s;
  }

  // out += coef * a_row' by structure.
  void add_row_transpose(Index row, double coef, VectorXd& out) const {
    if (row < n) {
      out[row] += coef;
    } else if (row < 2 * n) {
      const Index v = row - n, i = v % nu;
      for (Index l = i; l <= v; l += nu) out[l] += coef;
    } else {
      const Index r = (row - 2 * n) % ns;
      if (row >= slack_row(0)) {
        out[n + r] += coef;
        return;
      }
      out.head(n).noalias() += coef * Gy.row(r).transpose();
      out[n + r] += row < soft_lo_row(0) ? -coef : coef;
    }
  }

  // ---- the working set and its factor ----------------------------------------------------
  // W holds k linearly independent rows with their sides; R (upper, k x k used) is the
  // Cholesky factor of S(W, W) = R'R, kept up to date by one column per added row and one
  // Givens sweep per removed row: never refactored during the iterations.
  double bound_of(Index row, int side) const { return side > 0 ? hi[row] : lo[row]; }
  bool is_equality(Index row) const { return lo[row] == hi[row]; }

  void clear_working_set() {
    for (Index t = 0; t < k; ++t) in_W[W[t]] = -1;
    k = 0;
  }

  // W = every slack row at s >= 0 (the shortcut's set). These rows are orthogonal in the
  // H^{-1} metric (H is diagonal on the slacks), so their factor is the diagonal sqrt(1/w).
  void load_slack_working_set() {
    clear_working_set();
    for (Index r = 0; r < ns; ++r) {
      R.col(k).head(k).setZero();
      R(k, k) = std::sqrt(S(slack_row(r), slack_row(r)));
      W[k] = static_cast<int>(slack_row(r));
      W_side[k] = kAtLower;
      in_W[slack_row(r)] = static_cast<int>(k);
      ++k;
    }
  }

  // Column of R the row would get: v = R'^{-1} S(W, row) into v_new; returns the Schur
  // complement d = S(row,row) - v'v (zero when the row depends on W).
  double factor_column(Index row) {
    for (Index p = 0; p < k; ++p) {
      double s = S(W[p], row);
      for (Index r = 0; r < p; ++r) s -= R(r, p) * v_new[r];
      v_new[p] = s / R(p, p);
    }
    double d = S(row, row);
    for (Index p = 0; p < k; ++p) d -= v_new[p] * v_new[p];
    return d;
  }

  bool independent(Index row, double d) const {
    return k < nx && d > kDependence * std::max(S(row, row), 1e-300);
  }

  // Appends row (with the column factor_column just computed and its Schur complement d).
  void append_row(Index row, int side, double d) {
    for (Index p = 0; p < k; ++p) R(p, k) = v_new[p];
    R(k, k) = std::sqrt(d);
    W[k] = static_cast<int>(row);
    W_side[k] = side;
    in_W[row] = static_cast<int>(k);
    ++k;
  }

  // Appends the row when it has a finite bound on that side and is independent of W (at a
  // degenerate vertex, e.g. every rate row of an input and its absolute row, this keeps an
  // independent subset).
  bool push_row_independent(Index row, int side) {
    if (in_W[row] >= 0 || side == kInactive || !std::isfinite(bound_of(row, side))) return false;
    const double d = factor_column(row);
    if (!independent(row, d)) return false;
    append_row(row, side, d);
    return true;
  }

  // Removes W[t] keeping the order of the others: column t leaves R, and one Givens rotation
  // per later row restores the triangle (S(W,W) without row t is still R'R).
  void remove_at(Index t) {
    in_W[W[t]] = -1;
    for (Index c = t; c + 1 < k; ++c) {
      for (Index r = 0; r <= c + 1; ++r) R(r, c) = R(r, c + 1);
      W[c] = W[c + 1];
      W_side[c] = W_side[c + 1];
      lam[c] = lam[c + 1];
      in_W[W[c]] = static_cast<int>(c);
    }
    --k;
    for (Index j = t; j < k; ++j) {
      const double a = R(j, j), b = R(j + 1, j);
      const double rr = std::sqrt(a * a + b * b);
      const double cs = a / rr, sn = b / rr;
      R(j, j) = rr;
      R(j + 1, j) = 0.0;
      for (Index c = j + 1; c < k; ++c) {
        const double x1 = R(j, c), x2 = R(j + 1, c);
        R(j, c) = cs * x1 + sn * x2;
        R(j + 1, c) = cs * x2 - sn * x1;
      }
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
    eval_rows(xp, Ax);
    const double tol = opt.polish_activity_tolerance;
    for (Index row = 0; row < m && k < nx; ++row) {
      if (row >= n && row < n + nu) continue;  // merged into the rate row
      const bool near_lo = std::isfinite(lo[row]) && std::abs(Ax[row] - lo[row]) <= tol * scale_of(lo[row]);
      const bool near_hi = std::isfinite(hi[row]) && std::abs(Ax[row] - hi[row]) <= tol * scale_of(hi[row]);
      int side = kInactive;
      if (near_lo && near_hi) side = is_equality(row) ? kAtLower : (Ax[row] - lo[row] < hi[row] - Ax[row] ? kAtLower : kAtUpper);
      else if (near_lo) side = kAtLower;
      else if (near_hi) side = kAtUpper;
      if (side == kInactive) continue;
      if (mult != nullptr && !is_equality(row)) {
        const double mu = (*mult)[row] * side;  // positive when the sign is right
        if (!(mu > mult_floor)) continue;
      }
      push_row_independent(row, side);
    }
  }

  // R'R y = v on the first k entries.
  void chol_solve(VectorXd& v) const {
    for (Index i = 0; i < k; ++i) {
      double s = v[i];
      for (Index p = 0; p < i; ++p) s -= R(p, i) * v[p];
      v[i] = s / R(i, i);
    }
    back_solve(v);
  }

  // R y = v in place (column-oriented: R is stored by columns).
  void back_solve(VectorXd& v) const {
    for (Index c = k - 1; c >= 0; --c) {
      v[c] /= R(c, c);
      const double vc = v[c];
      for (Index r = 0; r < c; ++r) v[r] -= R(r, c) * vc;
    }
  }

  // The exact equality-constrained solution on W from the factor (range-space method):
  //   lam = S_WW^{-1} (A_W x_unc - b_W),  x = x_unc - Z_W lam.
  void solve_on_working_set() {
    for (Index t = 0; t < k; ++t) lam[t] = Ax_unc[W[t]] - bound_of(W[t], W_side[t]);
    chol_solve(lam);
    x = x_unc;
    for (Index t = 0; t < k; ++t) add_z(W[t], -lam[t], x);
  }

  struct Check {
    double primal = 0.0;  // worst scaled primal violation
    Index primal_row = -1;
    int primal_side = kInactive;
    double dual = 0.0;    // worst scaled multiplier-sign violation
    Index dual_pos = -1;
    double primal_abs = 0.0, dual_abs = 0.0;
    // The worst row outside W violated by more than the tolerance (what the dual method adds
    // next), -1 when there is none.
    Index add_row = -1;
    int add_side = kInactive;
  };

  // One pass over the rows (Ax current) and the multipliers of W: the certificate's primal
  // and sign checks and the dual method's next row together.
  Check check_point() const {
    Check ch;
    double add_worst = opt.feasibility_tolerance;
    for (Index row = 0; row < m; ++row) {
      int side = kInactive;
      double v = 0.0;
      if (Ax[row] < lo[row]) {
        v = (lo[row] - Ax[row]) / scale_of(lo[row]);
        ch.primal_abs = std::max(ch.primal_abs, lo[row] - Ax[row]);
        side = kAtLower;
      } else if (Ax[row] > hi[row]) {
        v = (Ax[row] - hi[row]) / scale_of(hi[row]);
        ch.primal_abs = std::max(ch.primal_abs, Ax[row] - hi[row]);
        side = kAtUpper;
      } else {
        continue;
      }
      if (v > ch.primal) { ch.primal = v; ch.primal_row = row; ch.primal_side = side; }
      if (in_W[row] < 0 && v > add_worst) { add_worst = v; ch.add_row = row; ch.add_side = side; }
    }
    for (Index t = 0; t < k; ++t) {
      if (is_equality(W[t])) continue;  // equality: either sign
      const double wrong = -lam[t] * W_side[t];
      if (wrong > 0.0) {
        ch.dual_abs = std::max(ch.dual_abs, wrong);
        if (wrong / q_scale > ch.dual) { ch.dual = wrong / q_scale; ch.dual_pos = t; }
      }
    }
    return ch;
  }

  // A rate or absolute row of ax (the moves' rows) missing its bound by more than the
  // tolerance, scaled as in check_point; stops at the first.
  bool hard_row_violated(const VectorXd& ax) const {
    const double tol = opt.feasibility_tolerance;
    for (Index row = 0; row < 2 * n; ++row) {
      if (ax[row] < lo[row] && (lo[row] - ax[row]) / scale_of(lo[row]) > tol) return true;
      if (ax[row] > hi[row] && (ax[row] - hi[row]) / scale_of(hi[row]) > tol) return true;
    }
    return false;
  }

  bool certified(const Check& ch) const {
    return ch.primal <= opt.feasibility_tolerance && ch.dual <= opt.multiplier_tolerance;
  }

  // out = H xp by columns in plain loops: at these sizes a general product costs more in
  // set-up than in arithmetic.
  void hessian_times(const VectorXd& xp, VectorXd& out) const {
    const double* col = H.data();
    const double* xd = xp.data();
    Eigen::Map<VectorXd> o(out.data(), nx);
    o = xd[0] * Eigen::Map<const VectorXd>(col, nx);
    for (Index j = 1; j < nx; ++j) {
      col += nx;
      o += xd[j] * Eigen::Map<const VectorXd>(col, nx);  // packet axpy (SSE2 at -O2 too)
    }
  }

  // x_unc = -H^{-1} c as one product with columns Z already holds: every variable has a
  // simple-bound row (a rate row for a move, a slack row for a slack) whose row of A is the
  // unit vector, so Z.col(var_row[v]) = H^{-1} e_v. One vectorised pass instead of two
  // dependent triangular sweeps; the certificate's stationarity residual (H x + c, with H
  // itself) asks for refinement with the factor when this product lost digits.
  void unconstrained_point() {
    double* xd = x_unc.data();
    for (Index i = 0; i < nx; ++i) xd[i] = 0.0;
    for (Index v = 0; v < nx; ++v) add_z(var_row[v], -c[v], x_unc);
  }

  // xp += a * Z.col(row): Z = H^{-1} A' holds one column per row.
  void add_z(Index row, double a, VectorXd& xp) const {
    const double* z = Z.data() + row * nx;
    if (nx < 8) {  // below two packets' worth the packet loop's set-up costs more than it saves
      double* xd = xp.data();
      for (Index i = 0; i < nx; ++i) xd[i] += a * z[i];
      return;
    }
    Eigen::Map<VectorXd>(xp.data(), nx) += a * Eigen::Map<const VectorXd>(z, nx);
  }

  // Stationarity H x + c + A_W' lam into r1 and H x into hx (also used for the objective).
  double stationarity() {
    hessian_times(x, hx);
    for (Index i = 0; i < nx; ++i) r1[i] = hx[i] + c[i];
    for (Index t = 0; t < k; ++t) add_row_transpose(W[t], lam[t], r1);
    double worst = 0.0;
    for (Index i = 0; i < nx; ++i) worst = std::max(worst, std::abs(r1[i]));
    return worst;
  }

  // Largest |a_t x - b_t| over the rows of W (Ax current).
  double working_set_gap() const {
    double g = 0.0;
    for (Index t = 0; t < k; ++t) g = std::max(g, std::abs(Ax[W[t]] - bound_of(W[t], W_side[t])));
    return g;
  }

  // One step of iterative refinement on [H A_W'; A_W 0] from the residual in r1.
  void refine() {
    for (Index t = 0; t < k; ++t)
      dl[t] = row_value(W[t], x) - bound_of(W[t], W_side[t]) - Z.col(W[t]).dot(r1);
    chol_solve(dl);
    h = r1;
    llt.solveInPlace(h);
    x -= h;
    for (Index t = 0; t < k; ++t) {
      add_z(W[t], -dl[t], x);
      lam[t] += dl[t];
    }
  }

  // The exact KKT certificate of the current (x, lam on W): primal rows, multiplier signs,
  // stationarity (complementarity is zero by construction: rows in W sit at their bound,
  // the others have zero multiplier). Refines only when the stationarity residual or a row
  // of W asks (the slack of an unconstrained soft row, -rho/w, costs digits). True when
  // certified. Ax must hold A x.
  bool certify(double& residual) { return certify(residual, check_point()); }
  bool certify(double& residual, Check ch) {
    // A wrong sign or a violated row outside W is no rounding: refinement cannot mend it.
    if (!certified(ch) && (ch.dual > opt.multiplier_tolerance || in_W[ch.primal_row] < 0))
      return false;
    double st = stationarity();
    // Refine when stationarity or a row of W (at its bound by construction) is off by more
    // than rounding should leave.
    for (int pass = 0; pass < kMaxRefinements && std::max(st / c_scale, working_set_gap()) > kRefineResidual; ++pass) {
      refine();
      eval_rows(x, Ax);
      ch = check_point();
      st = stationarity();
    }
    residual = std::max({st, ch.primal_abs, ch.dual_abs});
    return certified(ch) && st <= kAcceptResidual * c_scale;
  }

  // Drops wrong-sign rows one at a time (the worst first, re-solving after each) until every
  // multiplier has its sign: then (x, W) solves the problem restricted to W's rows, the
  // starting point the dual method needs. Counts one iteration per drop.
  bool drop_wrong_signs(int max_iterations, int& iterations) {
    for (;;) {
      solve_on_working_set();
      Index worst = -1;
      double worst_v = opt.multiplier_tolerance * q_scale;
      for (Index t = 0; t < k; ++t) {
        if (is_equality(W[t])) continue;
        const double wrong = -lam[t] * W_side[t];
        if (wrong > worst_v) { worst_v = wrong; worst = t; }
      }
      if (worst < 0) return true;
      if (iterations >= max_iterations) return false;
      remove_at(worst);
      ++iterations;
    }
  }

  // One Goldfarb-Idnani major iteration: add the violated row p (side sp). Its multiplier
  // grows from zero along the dual direction; each row of W whose multiplier would change
  // sign first is dropped (partial step), until p's own row is met (full step) and p joins W.
  // Directions from the factor: v = R'^{-1} S(W,p), r = S_WW^{-1} S(W,p) = R^{-1} v,
  // d = S_pp - v'v (the Schur complement), primal step dx = -sp (Z_p - Z_W r).
  // False on a numerically infeasible row (dependent and nothing to drop) or at the cap.
  bool add_row(Index p, int sp, int max_iterations, int& iterations) {
    double mu_p = 0.0;
    for (;;) {
      const double d = factor_column(p);
      double r_max = 0.0;
      for (Index t = 0; t < k; ++t) r_dir[t] = v_new[t];
      back_solve(r_dir);
      for (Index t = 0; t < k; ++t) r_max = std::max(r_max, std::abs(r_dir[t]));
      const double floor = kDirectionFloor * r_max;
      double t_partial = kInf;
      Index block = -1;
      for (Index t = 0; t < k; ++t) {
        if (is_equality(W[t])) continue;  // equality rows are never dropped
        const double rate = W_side[t] * sp * r_dir[t];
        if (!(rate > floor)) continue;
        const double ratio = std::max(0.0, W_side[t] * lam[t]) / rate;
        if (ratio < t_partial) { t_partial = ratio; block = t; }
      }
      const bool indep = independent(p, d);
      const double gap = sp * (row_value(p, x) - bound_of(p, sp));  // > 0: p violated
      const double t_full = indep ? std::max(gap, 0.0) / d : kInf;
      if (!std::isfinite(t_full) && !std::isfinite(t_partial)) return false;
      const double step = std::min(t_full, t_partial);
      if (step > 0.0) {
        const double a = step * sp;
        add_z(p, -a, x);
        for (Index t = 0; t < k; ++t) {
          add_z(W[t], a * r_dir[t], x);
          lam[t] -= a * r_dir[t];
        }
        mu_p += step;
      }
      ++iterations;
      if (t_full <= t_partial) {
        append_row(p, sp, d);
        lam[k - 1] = sp * mu_p;
        return true;
      }
      remove_at(block);
      if (iterations >= max_iterations) return false;
    }
  }

  // The dual active-set method (Goldfarb-Idnani) from the current W. Terminates: every full
  // step raises the dual objective strictly (the added row is violated by more than the
  // tolerance), so no working set recurs at the end of a major iteration, and a major
  // iteration makes at most nx partial steps (each removes a row) before its full step.
  // iterations counts the first solve plus every working-set change. True only with the
  // exact KKT certificate.
  bool run_dual(int max_iterations, int& iterations, double& residual) {
    iterations = 1;
    if (!drop_wrong_signs(max_iterations, iterations)) return false;
    bool exact = true;  // (x, lam) solved on W directly, no step updates since
    for (;;) {
      eval_rows(x, Ax);
      const Check ch = check_point();
      const Index p = ch.add_row;
      if (p < 0) {
        // The stepped point is certified as it is (refined only when its residual asks).
        if (certify(residual, ch)) return true;
        if (exact) return false;
        // The steps' rounding hid a violation or a sign: solve exactly on the final W and
        // look again; a row the exact point still violates continues the iterations.
        solve_on_working_set();
        exact = true;
        continue;
      }
      if (iterations >= max_iterations) return false;
      if (!add_row(p, ch.add_side, max_iterations, iterations)) return false;
      exact = false;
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

  double objective_of(const VectorXd& xp) {
    hessian_times(xp, r1);
    return 0.5 * xp.dot(r1) + c.dot(xp);
  }

  // hx_current: hx holds H xp (the certificate computed it), so the objective costs no
  // second product with H.
  void finish_with_point(const VectorXd& xp, bool hx_current = false) {
    sol.dU = xp.head(n);
    // Final guard: the accepted point satisfies the limits to the tolerance; clipping makes it
    // satisfy them exactly (changes of at most the tolerance, none for an interior point).
    clip_moves(sol.dU, sol.dU);
    sol.slack = xp.tail(ns);
    sol.objective = hx_current ? 0.5 * xp.dot(hx) + c.dot(xp) : objective_of(xp);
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
        finish_with_point(x, true);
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
    for (int st = 0; st < kStageCount; ++st)
      if (touched_reports & (1u << st)) sol.stages[static_cast<std::size_t>(st)] = StageReport{};
    touched_reports = 0;
    sol.path_length = 0;
    sol.recovering = false;
    sol.status = SolveStatus::not_run;
    sol.stage = Stage::clip;
    sol.objective = 0.0;
    sol.time_ns = 0;
  }

  const MoveSolution& solve(const Eigen::Ref<const VectorXd>& q,
                            const Eigen::Ref<const VectorXd>& up,
                            const Eigen::Ref<const VectorXd>& fr) {
    // The clock only when asked for times or a budget: a read costs as much as a small solve.
    const bool timed = opt.measure_time;
    const std::int64_t t_start = (timed || opt.time_budget_ns > 0) ? now_ns() : 0;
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
      if (timed) sol.time_ns = now_ns() - t_start;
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
      if (timed) sol.time_ns = now_ns() - t_start;
      rep(Stage::clip).time_ns = sol.time_ns;
      return sol;
    }

    c.head(n) = q;
    q_scale = std::max(1.0, q.lpNorm<Eigen::Infinity>());
    c_scale = ns > 0 ? std::max(q_scale, opt.soft_l1_weight) : q_scale;
    unconstrained_point();
    eval_rows(x_unc, Ax_unc);

    const SolveStatus overall_if_ok = recovering ? SolveStatus::infeasible : SolveStatus::solved;
    bool done = false;
    double remaining_s = 0.0;
    // One clock read per stage boundary: a stage's time runs from the end of the previous
    // one (the first stage's includes the common preparation above).
    std::int64_t t_mark = t_start;
    auto stage_done = [&](Stage s) {
      if (!timed) return;
      const std::int64_t t = now_ns();
      rep(s).time_ns = t - t_mark;
      t_mark = t;
    };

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
      StageReport& r = rep(Stage::shortcut);
      r.iterations = 1;
      r.status = SolveStatus::declined;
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
          r.kkt_residual = residual;
          store_working_set(guess);
          finish_with_point(x, true);
          accept(Stage::shortcut, SolveStatus::solved);
          done = true;
        }
      }
      stage_done(Stage::shortcut);
    }

    // 2. dual active set, from the previous interval's working set shifted one block.
    if (run_gate(Stage::active_set)) {
      if (!seeded) {
        if (!opt.warm_start_active_set) reset_guess();
        else if (opt.shift_active_set) shift_guess();
      }
      load_working_set(guess);
      int iterations = 0;
      double residual = kInf;
      StageReport& r = rep(Stage::active_set);
      if (run_dual(opt.active_set_max_iterations, iterations, residual)) {
        r.kkt_residual = residual;
        store_working_set(guess);
        finish_with_point(x, true);
        accept(Stage::active_set, SolveStatus::solved);
        done = true;
      } else {
        r.status = SolveStatus::declined;
      }
      r.iterations = iterations;
      stage_done(Stage::active_set);
    }
    seeded = false;

    // 3. Ipopt.
    if (run_gate(Stage::ipopt)) {
      if (!ipopt_ready) {
        rep(Stage::ipopt).status = SolveStatus::numerical_error;
      } else {
        make_start_point();
        const detail::BackendResult br = ipopt.solve(x_start, remaining_s, x_backend, mult_backend);
        done = conclude_backend(Stage::ipopt, br, x_backend, &mult_backend);
      }
      stage_done(Stage::ipopt);
    }

    // 4. NLopt.
    if (run_gate(Stage::nlopt)) {
      if (!nlopt_ready) {
        rep(Stage::nlopt).status = SolveStatus::numerical_error;
      } else {
        make_start_point();
        const detail::BackendResult br = nlopt.solve(x_start, remaining_s, x_backend);
        done = conclude_backend(Stage::nlopt, br, x_backend, nullptr);
      }
      stage_done(Stage::nlopt);
    }

    if (done) {
      if (recovering) sol.status = overall_if_ok;
    } else {
      // 5. clip: always available. Its unconstrained move from the factor (two triangular
      // solves): x_unc is the fast product, refined only where a certificate asked.
      h = -c;
      llt.solveInPlace(h);
      clip_moves(h, clip_dU);
      finish_with_clip(recovering ? SolveStatus::infeasible : SolveStatus::fallback);
      stage_done(Stage::clip);
    }
    sol.time_ns = timed ? t_mark - t_start : 0;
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

}  // namespace armpc::qp
