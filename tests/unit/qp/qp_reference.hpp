// Independent reference for the move-problem tests: the constraints written straight from the
// problem statement (docs/design.md section 4), and an exhaustive active-set enumeration that solves every
// equality-constrained QP with a dense LU of the full KKT matrix. Shares no code with
// service/core/qp.
#pragma once

#include "support/random_qp.hpp"

#include <Eigen/Dense>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

namespace qp_test {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Generic inequality form lo <= C x <= hi over x, objective 1/2 x'Hx + c'x.
struct DenseProblem {
  Eigen::MatrixXd H;
  Eigen::VectorXd c;
  Eigen::MatrixXd C;
  Eigen::VectorXd lo, hi;
};

using Limits = armpc::test::HardLimits;
using armpc::test::random_spd;

// Rows: rate(j,i) then absolute(j,i) for j = 0..M-1 (block 0's absolute row kept as its own
// row: the reference does not merge anything).
inline DenseProblem hard_problem(const Eigen::MatrixXd& P, const Eigen::VectorXd& q, const Limits& lim,
                                 const Eigen::VectorXd& u_prev, int nu, int M) {
  const int n = nu * M;
  DenseProblem d;
  d.H = P;
  d.c = q;
  d.C = Eigen::MatrixXd::Zero(2 * n, n);
  d.lo.resize(2 * n);
  d.hi.resize(2 * n);
  for (int j = 0; j < M; ++j)
    for (int i = 0; i < nu; ++i) {
      const int r = j * nu + i;
      d.C(r, r) = 1.0;
      d.lo[r] = lim.du_min[i];
      d.hi[r] = lim.du_max[i];
      for (int l = 0; l <= j; ++l) d.C(n + r, l * nu + i) = 1.0;
      d.lo[n + r] = lim.u_min[i] - u_prev[i];
      d.hi[n + r] = lim.u_max[i] - u_prev[i];
    }
  return d;
}

struct Reference {
  bool found = false;
  Eigen::VectorXd x;
  std::vector<int> rows, sides;  // the certified active set
  double objective = 0.0;
  long systems = 0;  // equality QPs solved
};

class Enumerator {
 public:
  explicit Enumerator(const DenseProblem& p, double tol = 1e-9) : p_(p), tol_(tol) {}

  // Active sets in order of size; the first KKT point (primal feasible, multipliers of the
  // right sign) is the optimum: the problem is strictly convex, so it is unique.
  Reference solve() {
    const int m = static_cast<int>(p_.C.rows());
    const int n = static_cast<int>(p_.H.rows());
    for (int k = 0; k <= std::min(n, m) && !ref_.found; ++k) {
      rows_.clear();
      sides_.clear();
      dfs(0, k, m);
    }
    return ref_;
  }

 private:
  void dfs(int start, int k, int m) {
    if (ref_.found) return;
    if (static_cast<int>(rows_.size()) == k) {
      try_set();
      return;
    }
    for (int r = start; r < m && !ref_.found; ++r) {
      for (int side : {-1, +1}) {
        const double b = side > 0 ? p_.hi[r] : p_.lo[r];
        if (!std::isfinite(b)) continue;
        if (side > 0 && p_.lo[r] == p_.hi[r]) continue;  // equality row: one side suffices
        rows_.push_back(r);
        sides_.push_back(side);
        dfs(r + 1, k, m);
        rows_.pop_back();
        sides_.pop_back();
        if (ref_.found) return;
      }
    }
  }

  void try_set() {
    const int n = static_cast<int>(p_.H.rows());
    const int k = static_cast<int>(rows_.size());
    Eigen::MatrixXd K = Eigen::MatrixXd::Zero(n + k, n + k);
    Eigen::VectorXd rhs(n + k);
    K.topLeftCorner(n, n) = p_.H;
    rhs.head(n) = -p_.c;
    for (int t = 0; t < k; ++t) {
      K.block(n + t, 0, 1, n) = p_.C.row(rows_[t]);
      K.block(0, n + t, n, 1) = p_.C.row(rows_[t]).transpose();
      rhs[n + t] = sides_[t] > 0 ? p_.hi[rows_[t]] : p_.lo[rows_[t]];
    }
    ++ref_.systems;
    Eigen::FullPivLU<Eigen::MatrixXd> lu(K);
    lu.setThreshold(1e-10);
    if (lu.rank() < n + k) return;  // dependent rows: another subset describes this vertex
    const Eigen::VectorXd sol = lu.solve(rhs);
    const Eigen::VectorXd x = sol.head(n);
    const Eigen::VectorXd Cx = p_.C * x;
    for (int r = 0; r < Cx.size(); ++r) {
      if (Cx[r] < p_.lo[r] - tol_ * std::max(1.0, std::abs(p_.lo[r]))) return;
      if (Cx[r] > p_.hi[r] + tol_ * std::max(1.0, std::abs(p_.hi[r]))) return;
    }
    // Multiplier nu_t of row t in H x + c + sum nu_t C_t' = 0: >= 0 at an upper bound,
    // <= 0 at a lower bound.
    for (int t = 0; t < k; ++t) {
      if (p_.lo[rows_[t]] == p_.hi[rows_[t]]) continue;
      if (sides_[t] * sol[n + t] < -1e-9 * std::max(1.0, p_.c.lpNorm<Eigen::Infinity>())) return;
    }
    ref_.found = true;
    ref_.x = x;
    ref_.rows = rows_;
    ref_.sides = sides_;
    ref_.objective = 0.5 * x.dot(p_.H * x) + p_.c.dot(x);
  }

  const DenseProblem& p_;
  double tol_;
  std::vector<int> rows_, sides_;
  Reference ref_;
};

// KKT certificate of x written from the definitions: rows within act_tol of a bound are taken
// as active, their multipliers fitted to H x + c + C_A' nu = 0 by least squares (column-
// pivoted QR); returns max(stationarity residual, primal violation, wrong-sign multiplier).
// Meant for generic problems (a degenerate vertex may need NNLS to find right-signed
// multipliers; use the Enumerator there).
inline double kkt_violation(const DenseProblem& p, const Eigen::VectorXd& x, double act_tol = 1e-8) {
  const Eigen::VectorXd Cx = p.C * x;
  std::vector<int> rows, sides;
  double primal = 0.0;
  for (int r = 0; r < Cx.size(); ++r) {
    primal = std::max({primal, p.lo[r] - Cx[r], Cx[r] - p.hi[r]});
    if (std::isfinite(p.lo[r]) && std::abs(Cx[r] - p.lo[r]) <= act_tol * std::max(1.0, std::abs(p.lo[r]))) {
      rows.push_back(r);
      sides.push_back(-1);
    } else if (std::isfinite(p.hi[r]) && std::abs(Cx[r] - p.hi[r]) <= act_tol * std::max(1.0, std::abs(p.hi[r]))) {
      rows.push_back(r);
      sides.push_back(+1);
    }
  }
  const Eigen::VectorXd g = p.H * x + p.c;
  Eigen::MatrixXd CA(x.size(), static_cast<Eigen::Index>(rows.size()));
  for (std::size_t t = 0; t < rows.size(); ++t) CA.col(static_cast<Eigen::Index>(t)) = p.C.row(rows[t]).transpose();
  Eigen::VectorXd nu = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(rows.size()));
  if (!rows.empty()) nu = CA.colPivHouseholderQr().solve(-g);
  const double stationarity = (g + CA * nu).lpNorm<Eigen::Infinity>();
  double wrong = 0.0;
  for (std::size_t t = 0; t < rows.size(); ++t) {
    const int r = rows[t];
    if (p.lo[r] == p.hi[r]) continue;
    wrong = std::max(wrong, -sides[t] * nu[static_cast<Eigen::Index>(t)]);
  }
  return std::max({stationarity, primal, wrong});
}

// Absolute input trajectory u_prev + cumulative moves; true when every limit holds to tol.
inline bool within_limits(const Eigen::VectorXd& dU, const Eigen::VectorXd& u_prev, const Limits& lim, int nu,
                          double tol) {
  const int M = static_cast<int>(dU.size()) / nu;
  for (int i = 0; i < nu; ++i) {
    double u = u_prev[i];
    for (int j = 0; j < M; ++j) {
      const double d = dU[j * nu + i];
      if (!std::isfinite(d)) return false;
      if (d < lim.du_min[i] - tol || d > lim.du_max[i] + tol) return false;
      u += d;
      if (u < lim.u_min[i] - tol || u > lim.u_max[i] + tol) return false;
    }
  }
  return true;
}

}  // namespace qp_test
