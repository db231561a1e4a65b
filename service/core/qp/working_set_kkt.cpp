// The working-set KKT solver of the move problem (see working_set_kkt.hpp).
#include "core/qp/working_set_kkt.hpp"

namespace armpc::qp::detail {

namespace {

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

}  // namespace

void WorkingSetKkt::plan_prefetch(PrefetchPlan& plan) const {
  plan.add(this, sizeof(*this), 12 * cache_line);
  for (const auto* v : {&c, &lo, &hi, &x_unc, &Ax_unc, &x, &Ax, &lam, &hx, &R_inv_diag, &w_rhs, &w_mid})
    plan.add_data(*v, 2 * cache_line);
  for (const auto* v : {&var_row, &W, &W_side, &in_W}) plan.add_data(*v, cache_line);
  for (const auto* m : {&H, &Z, &R_inv}) plan.add_data(*m, 2 * cache_line);
}

void WorkingSetKkt::allocate_rows() {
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
  R_inv_diag = VectorXd::Zero(nx);
  R_inv = MatrixXd::Zero(nx, nx);
  r_inv_cols = 0;
  w_rhs = VectorXd::Zero(nx);
  w_mid = VectorXd::Zero(nx);
  W = VectorXi::Zero(nx);
  W_side = VectorXi::Zero(nx);
  in_W = VectorXi::Constant(m, -1);
  k = 0;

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
  var_row = VectorXi::Constant(nx, -1);
  for (Index v = 0; v < n; ++v) var_row[v] = static_cast<int>(rate_row(v / nu, v % nu));
  for (Index r = 0; r < ns; ++r) var_row[n + r] = static_cast<int>(slack_row(r));
}

void WorkingSetKkt::rebuild_products() {
  Z = A.transpose();
  llt.solveInPlace(Z);
  S.noalias() = A * Z;
  // R factors S(W, W) of the old S: a new S starts from the empty set (load_working_set
  // reuses whatever prefix of W it finds, so R must always belong to the current S).
  clear_working_set();
}

// ---- rows by structure -----------------------------------------------------------------
void WorkingSetKkt::eval_rows(const VectorXd& xp, VectorXd& out) {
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

double WorkingSetKkt::row_value(Index row, const VectorXd& xp) const {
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

void WorkingSetKkt::add_row_transpose(Index row, double coef, VectorXd& out) const {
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
void WorkingSetKkt::clear_working_set() {
  for (Index t = 0; t < k; ++t) in_W[W[t]] = -1;
  k = 0;
  r_inv_cols = 0;
}

void WorkingSetKkt::load_slack_working_set() {
  clear_working_set();
  for (Index r = 0; r < ns; ++r) {
    R.col(k).head(k).setZero();
    R(k, k) = std::sqrt(S(slack_row(r), slack_row(r)));
    R_inv_diag[k] = 1.0 / R(k, k);
    W[k] = static_cast<int>(slack_row(r));
    W_side[k] = kAtLower;
    in_W[slack_row(r)] = static_cast<int>(k);
    ++k;
  }
}

double WorkingSetKkt::factor_column(Index row) {
  for (Index p = 0; p < k; ++p) {
    double s = S(W[p], row);
    for (Index r = 0; r < p; ++r) s -= R(r, p) * v_new[r];
    v_new[p] = s * R_inv_diag[p];
  }
  double d = S(row, row);
  for (Index p = 0; p < k; ++p) d -= v_new[p] * v_new[p];
  return d;
}

bool WorkingSetKkt::independent(Index row, double d) const {
  return k < nx && d > kDependence * std::max(S(row, row), 1e-300);
}

void WorkingSetKkt::append_row(Index row, int side, double d) {
  r_inv_cols = std::min(r_inv_cols, k);  // column k of R is new
  for (Index p = 0; p < k; ++p) R(p, k) = v_new[p];
  R(k, k) = std::sqrt(d);
  R_inv_diag[k] = 1.0 / R(k, k);
  W[k] = static_cast<int>(row);
  W_side[k] = side;
  in_W[row] = static_cast<int>(k);
  ++k;
}

bool WorkingSetKkt::push_row_independent(Index row, int side) {
  if (in_W[row] >= 0 || side == kInactive || !std::isfinite(bound_of(row, side))) return false;
  const double d = factor_column(row);
  if (!independent(row, d)) return false;
  append_row(row, side, d);
  return true;
}

void WorkingSetKkt::remove_at(Index t) {
  r_inv_cols = std::min(r_inv_cols, t);  // columns t.. of R change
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
    R_inv_diag[j] = 1.0 / rr;
    R(j + 1, j) = 0.0;
    for (Index c = j + 1; c < k; ++c) {
      const double x1 = R(j, c), x2 = R(j + 1, c);
      R(j, c) = cs * x1 + sn * x2;
      R(j + 1, c) = cs * x2 - sn * x1;
    }
  }
}

void WorkingSetKkt::load_working_set(const ActiveSet& a) {
  // The rows are pushed in ascending order. While they are the rows W already holds, in the
  // same order (the last interval's answer: at a steady limit the shifted set is the same
  // set), the factor's leading columns are already those of S(W, W) for them (a leading
  // block of a Cholesky factor factors the leading block of the matrix): only the sides are
  // set. From the first row that differs on, W is cut and the rest pushed with new columns.
  Index kept = 0;
  bool reusing = true;
  for (Index row = 0; row < m; ++row) {
    int side = a.side[row];
    if (side == kInactive) continue;
    // Absolute row of block 0 lives in the merged rate row (see compute_bounds).
    Index target = row;
    if (row >= n && row < n + nu) target = row - n;
    side = side > 0 ? kAtUpper : kAtLower;
    if (reusing) {
      if (kept < k && W[kept] == target && std::isfinite(bound_of(target, side))) {
        W_side[kept++] = side;
        continue;
      }
      reusing = false;
      for (Index t = kept; t < k; ++t) in_W[W[t]] = -1;
      k = kept;
      r_inv_cols = std::min(r_inv_cols, k);
    }
    push_row_independent(target, side);
  }
  if (reusing) {  // every guessed row matched: drop what W held beyond them
    for (Index t = kept; t < k; ++t) in_W[W[t]] = -1;
    k = kept;
    r_inv_cols = std::min(r_inv_cols, k);
  }
}

void WorkingSetKkt::store_working_set(ActiveSet& a) const {
  a.side.setZero();
  for (Index t = 0; t < k; ++t) a.side[W[t]] = W_side[t];
}

void WorkingSetKkt::working_set_from_point(const VectorXd& xp, const VectorXd* mult, double mult_floor) {
  clear_working_set();
  eval_rows(xp, Ax);
  const double tol = opt.polish_activity_tolerance;
  for (Index row = 0; row < m && k < nx; ++row) {
    if (row >= n && row < n + nu) continue;  // merged into the rate row
    const bool near_lo = std::isfinite(lo[row]) && std::abs(Ax[row] - lo[row]) <= tol * scale_of(lo[row]);
    const bool near_hi = std::isfinite(hi[row]) && std::abs(Ax[row] - hi[row]) <= tol * scale_of(hi[row]);
    int side = kInactive;
    if (near_lo && near_hi)
      side = is_equality(row) ? kAtLower : (Ax[row] - lo[row] < hi[row] - Ax[row] ? kAtLower : kAtUpper);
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

void WorkingSetKkt::chol_solve(VectorXd& v) const {
  for (Index i = 0; i < k; ++i) {
    double s = v[i];
    for (Index p = 0; p < i; ++p) s -= R(p, i) * v[p];
    v[i] = s * R_inv_diag[i];
  }
  back_solve(v);
}

void WorkingSetKkt::back_solve(VectorXd& v) const {
  for (Index c = k - 1; c >= 0; --c) {
    v[c] *= R_inv_diag[c];
    const double vc = v[c];
    for (Index r = 0; r < c; ++r) v[r] -= R(r, c) * vc;
  }
}

void WorkingSetKkt::extend_inverse_factor() {
  for (Index j = r_inv_cols; j < k; ++j) {
    // Column j of R^{-1} from R R^{-1} = I, bottom up: (R^{-1})(i, j) =
    // -sum_{l = i+1..j} R(i, l) (R^{-1})(l, j) / R(i, i).
    R_inv(j, j) = R_inv_diag[j];
    for (Index i = j - 1; i >= 0; --i) {
      double s = 0.0;
      for (Index l = i + 1; l <= j; ++l) s += R(i, l) * R_inv(l, j);
      R_inv(i, j) = -s * R_inv_diag[i];
    }
  }
  r_inv_cols = k;
}

void WorkingSetKkt::solve_on_working_set() {
  // Small problems: lam = S_WW^{-1} b = R^{-1} (R^{-T} b) as two triangular products with
  // R^{-1}: independent dot products, where substitution is a chain of k dependent steps each
  // way (the latency of every constrained solve at 5-10 variables). R^{-1} is extended only
  // for the columns that changed since, at most k^3/6 multiply-adds: above kFixedMax
  // variables, where the working set changes more per solve, substitution stays.
  if (nx > kFixedMax) {
    for (Index t = 0; t < k; ++t) lam[t] = Ax_unc[W[t]] - bound_of(W[t], W_side[t]);
    chol_solve(lam);
    x = x_unc;
    for (Index t = 0; t < k; ++t) add_z(W[t], -lam[t], x);
    return;
  }
  extend_inverse_factor();
  double* b = w_rhs.data();
  for (Index t = 0; t < k; ++t) b[t] = Ax_unc[W[t]] - bound_of(W[t], W_side[t]);
  double* y = w_mid.data();
  for (Index i = 0; i < k; ++i) {
    const double* col = R_inv.data() + i * nx;  // column i of R^{-1}: entries 0..i
    double s = 0.0;
    for (Index p = 0; p <= i; ++p) s += col[p] * b[p];
    y[i] = s;
  }
  for (Index i = 0; i < k; ++i) {
    double s = 0.0;
    for (Index j = i; j < k; ++j) s += R_inv(i, j) * y[j];
    lam[i] = s;
  }
  with_fixed_size(nx, [&](auto N) {  // nx <= kFixedMax here
    base_minus_columns_fixed<decltype(N)::value>(x_unc.data(), Z.data(), W.data(), lam.data(), k, x.data());
  });
}

WorkingSetKkt::Check WorkingSetKkt::check_point() const {
  // Raw pointers and local results: written through the returned struct, every Eigen access
  // would reload its data pointer (the compiler cannot rule out aliasing).
  const double* ax = Ax.data();
  const double* l = lo.data();
  const double* u = hi.data();
  const double tol = opt.feasibility_tolerance;
  double primal = 0.0, primal_abs = 0.0, add_worst = tol;
  Index primal_row = -1, add_row_found = -1;
  int primal_side = kInactive, add_side = kInactive;
  for (Index row = 0; row < m; ++row) {
    const double a = ax[row];
    int side;
    double miss;
    double bound;
    if (a < l[row]) {
      bound = l[row];
      miss = bound - a;
      side = kAtLower;
    } else if (a > u[row]) {
      bound = u[row];
      miss = a - bound;
      side = kAtUpper;
    } else {
      continue;
    }
    primal_abs = std::max(primal_abs, miss);
    // Within the tolerance (a row at its bound, off by rounding): no division, which is a
    // long latency on the path of every solve; only rows beyond it are ranked.
    const double scale = scale_of(bound);
    if (!(miss > tol * scale)) continue;
    const double v = miss / scale;
    if (v > primal) {
      primal = v;
      primal_row = row;
      primal_side = side;
    }
    if (v > add_worst && in_W[row] < 0) {
      add_worst = v;
      add_row_found = row;
      add_side = side;
    }
  }
  // The loop's locals stored once; alike in shape only to other records filled field by field.
  Check ch;
  ch.primal = primal;
  ch.primal_abs = primal_abs;
  ch.primal_row = primal_row;
  ch.primal_side = primal_side;
  ch.add_row = add_row_found;
  ch.add_side = add_side;
  const double* lm = lam.data();
  for (Index t = 0; t < k; ++t) {
    const double wrong = -lm[t] * W_side[t];
    if (wrong > 0.0 && !is_equality(W[t])) {  // equality: either sign
      ch.dual_abs = std::max(ch.dual_abs, wrong);
      if (wrong / q_scale > ch.dual) {
        ch.dual = wrong / q_scale;
        ch.dual_pos = t;
      }
    }
  }
  return ch;
}

bool WorkingSetKkt::hard_row_violated(const VectorXd& ax) const {
  const double tol = opt.feasibility_tolerance;
  const double* a = ax.data();
  const double* l = lo.data();
  const double* u = hi.data();
  for (Index row = 0; row < 2 * n; ++row) {
    // tol * scale, not a division by the scale: a division's latency is paid on every decline.
    if (a[row] < l[row] && l[row] - a[row] > tol * scale_of(l[row])) return true;
    if (a[row] > u[row] && a[row] - u[row] > tol * scale_of(u[row])) return true;
  }
  return false;
}

bool WorkingSetKkt::certified(const Check& ch) const {
  return ch.primal <= opt.feasibility_tolerance && ch.dual <= opt.multiplier_tolerance;
}

void WorkingSetKkt::hessian_times(const VectorXd& xp, VectorXd& out) const {
  const double* col = H.data();
  const double* xd = xp.data();
  if (with_fixed_size(nx, [&](auto N) {
        constexpr int kN = decltype(N)::value;
        columns_times_fixed<kN>(col, kN, xd, out.data());
      }))
    return;
  Eigen::Map<VectorXd> o(out.data(), nx);  // above kFixedMax: packet axpys
  o = xd[0] * Eigen::Map<const VectorXd>(col, nx);
  for (Index j = 1; j < nx; ++j) {
    col += nx;
    o += xd[j] * Eigen::Map<const VectorXd>(col, nx);  // packet axpy (SSE2 at -O2 too)
  }
}

void WorkingSetKkt::unconstrained_point() {
  // Without slacks the simple-bound rows of the moves are rows 0..n-1 (var_row[v] = v), so
  // the columns are Z's first n, side by side: one fixed-size product -(Z_0..n-1 c).
  if (ns == 0 && with_fixed_size(nx, [&](auto N) {
        constexpr int kN = decltype(N)::value;
        columns_times_fixed<kN>(Z.data(), kN, c.data(), x_unc.data());
      })) {
    for (Index i = 0; i < nx; ++i) x_unc[i] = -x_unc[i];
    return;
  }
  double* xd = x_unc.data();
  for (Index i = 0; i < nx; ++i) xd[i] = 0.0;
  for (Index v = 0; v < nx; ++v) add_z(var_row[v], -c[v], x_unc);
}

double WorkingSetKkt::stationarity() {
  hessian_times(x, hx);
  double* r = r1.data();
  for (Index i = 0; i < nx; ++i) r[i] = hx[i] + c[i];
  for (Index t = 0; t < k; ++t) {
    // The moves' rows inline (a rate row is a unit vector, an absolute row a running sum
    // over its input's blocks); soft and slack rows through add_row_transpose.
    const Index row = W[t];
    const double l = lam[t];
    if (row < n) {
      r[row] += l;
    } else if (row < 2 * n) {
      const Index v = row - n;
      for (Index j = v % nu; j <= v; j += nu) r[j] += l;
    } else {
      add_row_transpose(row, l, r1);
    }
  }
  double worst = 0.0;
  for (Index i = 0; i < nx; ++i) worst = std::max(worst, std::abs(r[i]));
  return worst;
}

double WorkingSetKkt::working_set_gap() const {
  double g = 0.0;
  for (Index t = 0; t < k; ++t) g = std::max(g, std::abs(Ax[W[t]] - bound_of(W[t], W_side[t])));
  return g;
}

void WorkingSetKkt::refine() {
  for (Index t = 0; t < k; ++t) dl[t] = row_value(W[t], x) - bound_of(W[t], W_side[t]) - Z.col(W[t]).dot(r1);
  chol_solve(dl);
  h = r1;
  llt.solveInPlace(h);
  x -= h;
  for (Index t = 0; t < k; ++t) {
    add_z(W[t], -dl[t], x);
    lam[t] += dl[t];
  }
}

bool WorkingSetKkt::certify(double& residual) { return certify(residual, check_point()); }

bool WorkingSetKkt::certify(double& residual, Check ch) {
  // A wrong sign or a violated row outside W is no rounding: refinement cannot mend it.
  if (!certified(ch) && (ch.dual > opt.multiplier_tolerance || in_W[ch.primal_row] < 0)) return false;
  double st = stationarity();
  // Refine when stationarity or a row of W (at its bound by construction) is off by more
  // than rounding should leave.
  // (st > kRefineResidual * c_scale, not st / c_scale: no division on every solve's path.)
  for (int pass = 0; pass < kMaxRefinements && (st > kRefineResidual * c_scale || working_set_gap() > kRefineResidual);
       ++pass) {
    refine();
    eval_rows(x, Ax);
    ch = check_point();
    st = stationarity();
  }
  residual = std::max({st, ch.primal_abs, ch.dual_abs});
  return certified(ch) && st <= kAcceptResidual * c_scale;
}

bool WorkingSetKkt::drop_wrong_signs(int max_iterations, int& iterations) {
  for (;;) {
    solve_on_working_set();
    Index worst = -1;
    double worst_v = opt.multiplier_tolerance * q_scale;
    for (Index t = 0; t < k; ++t) {
      if (is_equality(W[t])) continue;
      const double wrong = -lam[t] * W_side[t];
      if (wrong > worst_v) {
        worst_v = wrong;
        worst = t;
      }
    }
    if (worst < 0) return true;
    if (iterations >= max_iterations) return false;
    remove_at(worst);
    ++iterations;
  }
}

bool WorkingSetKkt::add_row(Index p, int sp, int max_iterations, int& iterations) {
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
      if (ratio < t_partial) {
        t_partial = ratio;
        block = t;
      }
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

bool WorkingSetKkt::run_dual(int max_iterations, int& iterations, double& residual) {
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

}  // namespace armpc::qp::detail
