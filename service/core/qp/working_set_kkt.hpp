// Internal to service/core/qp: the working-set KKT solver of the move problem, the part of
// the solver chain (move_solver_chain.cpp) that the shortcut, the active-set stage and the
// polish of the Ipopt/NLopt points share.
//
// The problem (docs/design.md section 4).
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
#pragma once

#include "core/prefetch.hpp"
#include "core/qp/move_problem.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <limits>
#include <type_traits>

namespace armpc::qp::detail {

constexpr double kInf = std::numeric_limits<double>::infinity();

// The scale a violation of a bound is measured in: relative for large bounds, absolute near 0.
inline double scale_of(double bound) { return std::max(1.0, std::abs(bound)); }

// ---- fixed-size kernels ----------------------------------------------------------------
// Problems of at most kFixedMax variables run their vector kernels (the Z-column updates,
// H x, the unconstrained point, the point on a working set) with nx as a compile-time
// constant: the loops unroll and vectorise, where a run-time length pays loop and packet
// set-up on every call, as much as the arithmetic at 5 variables. Same operations in the
// same order as the run-time loops, so the results are the same to the bit.
constexpr Eigen::Index kFixedMax = 10;

// Calls f(std::integral_constant<int, nx>) and returns true when nx <= kFixedMax.
template <class F>
bool with_fixed_size(Eigen::Index nx, F&& f) {
  switch (nx) {
    case 1: f(std::integral_constant<int, 1>{}); return true;
    case 2: f(std::integral_constant<int, 2>{}); return true;
    case 3: f(std::integral_constant<int, 3>{}); return true;
    case 4: f(std::integral_constant<int, 4>{}); return true;
    case 5: f(std::integral_constant<int, 5>{}); return true;
    case 6: f(std::integral_constant<int, 6>{}); return true;
    case 7: f(std::integral_constant<int, 7>{}); return true;
    case 8: f(std::integral_constant<int, 8>{}); return true;
    case 9: f(std::integral_constant<int, 9>{}); return true;
    case 10: f(std::integral_constant<int, 10>{}); return true;
    default: return false;
  }
}

// x += a z (N entries).
template <int N>
inline void axpy_fixed(double a, const double* __restrict z, double* __restrict x) {
#pragma GCC unroll 16
  for (int i = 0; i < N; ++i) x[i] += a * z[i];
}

// out = sum_{j < cols} v[j] * column j of the column-major N-row matrix mat (columns j*N),
// the columns added in order j = 0, 1, ...
template <int N>
inline void columns_times_fixed(const double* __restrict mat, int cols, const double* __restrict v,
                                double* __restrict out) {
  double acc[N];
#pragma GCC unroll 16
  for (int i = 0; i < N; ++i) acc[i] = v[0] * mat[i];
  for (int j = 1; j < cols; ++j) {
    const double a = v[j];
    const double* col = mat + j * N;
#pragma GCC unroll 16
    for (int i = 0; i < N; ++i) acc[i] += a * col[i];
  }
#pragma GCC unroll 16
  for (int i = 0; i < N; ++i) out[i] = acc[i];
}

// out = base - sum_t coef[t] * column rows[t] of mat (columns row*N), in the order t = 0..k-1.
template <int N>
inline void base_minus_columns_fixed(const double* __restrict base, const double* __restrict mat,
                                     const int* __restrict rows, const double* __restrict coef, Eigen::Index k,
                                     double* __restrict out) {
  double acc[N];
#pragma GCC unroll 16
  for (int i = 0; i < N; ++i) acc[i] = base[i];
  for (Eigen::Index t = 0; t < k; ++t) {
    const double a = -coef[t];
    const double* col = mat + static_cast<Eigen::Index>(rows[t]) * N;
#pragma GCC unroll 16
    for (int i = 0; i < N; ++i) acc[i] += a * col[i];
  }
#pragma GCC unroll 16
  for (int i = 0; i < N; ++i) out[i] = acc[i];
}

// The row-form problem, its precomputed products, the working set with its factor and the
// dual active-set method over them. Sized once by allocate_rows (setup); no method of it
// allocates except rebuild_products (a new P or Gy).
struct WorkingSetKkt {
  using Index = Eigen::Index;
  using MatrixXd = Eigen::MatrixXd;
  using VectorXd = Eigen::VectorXd;
  using VectorXi = Eigen::VectorXi;

  MoveSolverOptions opt;  // the tolerances are read here; the chain reads the rest
  Index nu = 0, M = 0, n = 0, ns = 0, nx = 0, m = 0;

  // Row-form problem and precomputed products.
  MatrixXd H, A, Z, S, Gy;
  Eigen::LLT<MatrixXd> llt;
  VectorXd c, lo, hi;
  VectorXi var_row;  // the simple-bound row of each variable

  // Per-solve workspace.
  VectorXd x_unc, Ax_unc;     // unconstrained point and A times it
  VectorXd x, Ax, lam;        // current working-set solution
  VectorXd r1, h, hx, dl;     // stationarity residual, refinement, H x
  VectorXd v_new, r_dir, gy;  // new factor column, dual direction, Gy dU
  MatrixXd R;                 // upper Cholesky factor of S(W, W) = R'R, top-left k x k used
  // 1 / R(t, t), kept with R: the triangular solves multiply by it. A division is a long
  // dependent latency, and each solve is a chain of k of them in each direction.
  VectorXd R_inv_diag;
  // R^{-1} (upper), its first r_inv_cols columns those of the current R: a leading block of
  // an inverse triangle is the inverse of the leading block, so a row appended or removed
  // at position t leaves columns 0..t-1 as they are.
  MatrixXd R_inv;
  Index r_inv_cols = 0;
  VectorXd w_rhs, w_mid;     // solve_on_working_set: A_W x_unc - b_W and R^{-T} of it
  VectorXi W, W_side, in_W;  // working set: rows, sides, membership (-1 = not in W)
  Index k = 0;
  double q_scale = 1.0;
  double c_scale = 1.0;  // max(1, |c|_inf): the stationarity acceptance scale

  /// Adds the lines one solve reads first: the look-ahead's plan (core/prefetch.hpp).
  void plan_prefetch(PrefetchPlan& plan) const;

  // ---- structure -------------------------------------------------------------------------
  Index rate_row(Index j, Index i) const { return j * nu + i; }
  Index abs_row(Index j, Index i) const { return n + j * nu + i; }
  Index soft_up_row(Index r) const { return 2 * n + r; }
  Index soft_lo_row(Index r) const { return 2 * n + ns + r; }
  Index slack_row(Index r) const { return 2 * n + 2 * ns + r; }

  // Sizes every matrix and vector above from nu, M, ns and writes the constant rows of A.
  void allocate_rows();

  // Z = H^{-1} A', S = A Z. Setup-time work (allocates temporaries; not on the solve path).
  void rebuild_products();

  struct Check {
    // Worst scaled primal violation among the rows beyond the feasibility tolerance (0 when
    // none is: certified() needs no more) and its row.
    double primal = 0.0;
    Index primal_row = -1;
    int primal_side = kInactive;
    double dual = 0.0;  // worst scaled multiplier-sign violation
    Index dual_pos = -1;
    double primal_abs = 0.0, dual_abs = 0.0;
    // The worst row outside W violated by more than the tolerance (what the dual method adds
    // next), -1 when there is none.
    Index add_row = -1;
    int add_side = kInactive;
  };

  // ---- rows by structure -----------------------------------------------------------------
  // Constraint values A x without a product with A: rate rows are the moves themselves
  // (simple bounds), absolute rows their running sums per input (the cumulative-sum
  // structure, linear time), soft rows Gy dU -+ s, slack rows s.
  void eval_rows(const VectorXd& xp, VectorXd& out);

  // a_row . xp by structure.
  double row_value(Index row, const VectorXd& xp) const;

  // out += coef * a_row' by structure.
  void add_row_transpose(Index row, double coef, VectorXd& out) const;

  // ---- the working set and its factor ----------------------------------------------------
  // W holds k linearly independent rows with their sides; R (upper, k x k used) is the
  // Cholesky factor of S(W, W) = R'R, kept up to date by one column per added row and one
  // Givens sweep per removed row: never refactored during the iterations.
  double bound_of(Index row, int side) const { return side > 0 ? hi[row] : lo[row]; }
  bool is_equality(Index row) const { return lo[row] == hi[row]; }

  void clear_working_set();

  // W = every slack row at s >= 0 (the shortcut's set). These rows are orthogonal in the
  // H^{-1} metric (H is diagonal on the slacks), so their factor is the diagonal sqrt(1/w).
  void load_slack_working_set();

  // Column of R the row would get: v = R'^{-1} S(W, row) into v_new; returns the Schur
  // complement d = S(row,row) - v'v (zero when the row depends on W).
  double factor_column(Index row);

  bool independent(Index row, double d) const;

  // Appends row (with the column factor_column just computed and its Schur complement d).
  void append_row(Index row, int side, double d);

  // Appends the row when it has a finite bound on that side and is independent of W (at a
  // degenerate vertex, e.g. every rate row of an input and its absolute row, this keeps an
  // independent subset).
  bool push_row_independent(Index row, int side);

  // Removes W[t] keeping the order of the others: column t leaves R, and one Givens rotation
  // per later row restores the triangle (S(W,W) without row t is still R'R).
  void remove_at(Index t);

  // W from a guess (rows in ascending order, each kept when independent and bounded on its
  // side), reusing the factor columns of the rows W already holds in that order.
  void load_working_set(const ActiveSet& a);

  void store_working_set(ActiveSet& a) const;

  // Rows within the activity tolerance of a bound: the active set a solver's point suggests.
  // With row multipliers (Ipopt) a near-active row also needs a multiplier of the right
  // sign larger than mult_floor to be taken.
  void working_set_from_point(const VectorXd& xp, const VectorXd* mult, double mult_floor);

  // R'R y = v on the first k entries.
  void chol_solve(VectorXd& v) const;

  // R y = v in place (column-oriented: R is stored by columns).
  void back_solve(VectorXd& v) const;

  // The exact equality-constrained solution on W from the factor (range-space method):
  //   lam = S_WW^{-1} (A_W x_unc - b_W),  x = x_unc - Z_W lam.
  void solve_on_working_set();

  // Brings R_inv's columns up to k.
  void extend_inverse_factor();

  // One pass over the rows (Ax current) and the multipliers of W: the certificate's primal
  // and sign checks and the dual method's next row together.
  Check check_point() const;

  // A rate or absolute row of ax (the moves' rows) missing its bound by more than the
  // tolerance, scaled as in check_point; stops at the first.
  bool hard_row_violated(const VectorXd& ax) const;

  bool certified(const Check& ch) const;

  // out = H xp by columns (fixed-size up to kFixedMax, packet axpys above): at these sizes a
  // general product costs more in set-up than in arithmetic.
  void hessian_times(const VectorXd& xp, VectorXd& out) const;

  // x_unc = -H^{-1} c as one product with columns Z already holds: every variable has a
  // simple-bound row (a rate row for a move, a slack row for a slack) whose row of A is the
  // unit vector, so Z.col(var_row[v]) = H^{-1} e_v. One vectorised pass instead of two
  // dependent triangular sweeps; the certificate's stationarity residual (H x + c, with H
  // itself) asks for refinement with the factor when this product lost digits.
  void unconstrained_point();

  // xp += a * Z.col(row): Z = H^{-1} A' holds one column per row. Inline: it runs a few
  // times per working-set change, and at 5 variables the call costs as much as the loop.
  void add_z(Index row, double a, VectorXd& xp) const {
    const double* z = Z.data() + row * nx;
    if (with_fixed_size(nx, [&](auto N) { axpy_fixed<decltype(N)::value>(a, z, xp.data()); })) return;
    Eigen::Map<VectorXd>(xp.data(), nx) += a * Eigen::Map<const VectorXd>(z, nx);
  }

  // Stationarity H x + c + A_W' lam into r1 and H x into hx (also used for the objective).
  double stationarity();

  // Largest |a_t x - b_t| over the rows of W (Ax current).
  double working_set_gap() const;

  // One step of iterative refinement on [H A_W'; A_W 0] from the residual in r1.
  void refine();

  // The exact KKT certificate of the current (x, lam on W): primal rows, multiplier signs,
  // stationarity (complementarity is zero by construction: rows in W sit at their bound,
  // the others have zero multiplier). Refines only when the stationarity residual or a row
  // of W asks (the slack of an unconstrained soft row, -rho/w, costs digits). True when
  // certified. Ax must hold A x.
  bool certify(double& residual);
  bool certify(double& residual, Check ch);

  // Drops wrong-sign rows one at a time (the worst first, re-solving after each) until every
  // multiplier has its sign: then (x, W) solves the problem restricted to W's rows, the
  // starting point the dual method needs. Counts one iteration per drop.
  bool drop_wrong_signs(int max_iterations, int& iterations);

  // One Goldfarb-Idnani major iteration: add the violated row p (side sp). Its multiplier
  // grows from zero along the dual direction; each row of W whose multiplier would change
  // sign first is dropped (partial step), until p's own row is met (full step) and p joins W.
  // Directions from the factor: v = R'^{-1} S(W,p), r = S_WW^{-1} S(W,p) = R^{-1} v,
  // d = S_pp - v'v (the Schur complement), primal step dx = -sp (Z_p - Z_W r).
  // False on a numerically infeasible row (dependent and nothing to drop) or at the cap.
  bool add_row(Index p, int sp, int max_iterations, int& iterations);

  // The dual active-set method (Goldfarb-Idnani) from the current W. Terminates: every full
  // step raises the dual objective strictly (the added row is violated by more than the
  // tolerance), so no working set recurs at the end of a major iteration, and a major
  // iteration makes at most nx partial steps (each removes a row) before its full step.
  // iterations counts the first solve plus every working-set change. True only with the
  // exact KKT certificate.
  bool run_dual(int max_iterations, int& iterations, double& residual);
};

}  // namespace armpc::qp::detail
