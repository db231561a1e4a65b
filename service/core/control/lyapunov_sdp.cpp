#include "core/control/lyapunov_sdp.hpp"

#include <dsdp5.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <algorithm>
#include <deque>
#include <limits>

namespace armpc {

Validation CommonLyapunovOptions::validate() const {
  if (!(rho_tolerance > 0.0 && rho_tolerance < 0.5)) return "rho_tolerance must be in (0, 0.5)";
  if (!(rho_max > 0.0 && std::isfinite(rho_max))) return "rho_max must be positive and finite";
  if (max_sdp_iterations < 10) return "max_sdp_iterations must be >= 10";
  return std::nullopt;
}

Matrix lyapunov_sum(const Matrix& a, const Matrix& w) {
  // Doubling: P_{j+1} = P_j + (A^(2^j))' P_j A^(2^j).
  Matrix p = w, ak = a;
  for (int i = 0; i < 60; ++i) {
    const Matrix next = p + ak.transpose() * p * ak;
    ak = ak * ak;
    const double change = (next - p).cwiseAbs().maxCoeff();
    p = next;
    if (change < 1e-15 * p.cwiseAbs().maxCoeff() || !p.allFinite()) break;
  }
  return p;
}

Vector balancing_scale(const std::vector<Matrix>& vertices) {
  const Eigen::Index n = vertices.front().rows();
  Matrix s = Matrix::Zero(n, n);
  for (const Matrix& a : vertices) s += a.cwiseAbs();
  Vector d = Vector::Ones(n);
  // Osborne's iteration with powers of two (exact in floating point): scale state i so that
  // the off-diagonal row and column sums of D^-1 S D agree within a factor of 2.
  for (int sweep = 0; sweep < 50; ++sweep) {
    bool changed = false;
    for (Eigen::Index i = 0; i < n; ++i) {
      double row = 0.0, col = 0.0;
      for (Eigen::Index j = 0; j < n; ++j) {
        if (j == i) continue;
        row += s(i, j) * d(j) / d(i);
        col += s(j, i) * d(i) / d(j);
      }
      if (row == 0.0 || col == 0.0) continue;
      double f = 1.0;
      while (col < row / 2.0) {
        col *= 2.0;
        row /= 2.0;
        f *= 2.0;
      }
      while (col > row * 2.0) {
        col /= 2.0;
        row *= 2.0;
        f /= 2.0;
      }
      if (f != 1.0) {
        d(i) *= f;
        changed = true;
      }
    }
    if (!changed) break;
  }
  return d;
}

bool verify_common_lyapunov(const std::vector<Matrix>& vertices, const Matrix& p, double rho,
                            CommonLyapunovResult& into) {
  const double eps = std::numeric_limits<double>::epsilon();
  const auto n = static_cast<double>(p.rows());
  if (!p.allFinite() || (p - p.transpose()).cwiseAbs().maxCoeff() > 0.0) return false;
  const Eigen::SelfAdjointEigenSolver<Matrix> pe(p, Eigen::EigenvaluesOnly);
  into.p_min_eigenvalue = pe.eigenvalues()(0);
  into.p_max_eigenvalue = pe.eigenvalues()(p.rows() - 1);
  // Eigenvalues are accurate to about n eps ||M|| (backward stability): demand more than that.
  if (!(into.p_min_eigenvalue > 16.0 * n * eps * into.p_max_eigenvalue)) return false;
  double slack = std::numeric_limits<double>::infinity();
  for (const Matrix& a : vertices) {
    const Matrix apa = a.transpose() * p * a;
    const Matrix m = rho * rho * p - 0.5 * (apa + apa.transpose());
    const double lmin = Eigen::SelfAdjointEigenSolver<Matrix>(m, Eigen::EigenvaluesOnly).eigenvalues()(0);
    const double scale = rho * rho * into.p_max_eigenvalue + apa.norm();
    if (!(lmin > 16.0 * n * eps * scale)) return false;
    slack = std::min(slack, lmin / into.p_max_eigenvalue);
  }
  into.relative_slack = slack;
  return true;
}

namespace {

// Index of (i, j), i >= j, in DSDP's packed symmetric storage (lower triangle by rows).
int packed(int i, int j) { return i >= j ? i * (i + 1) / 2 + j : j * (j + 1) / 2 + i; }

// One feasibility problem at fixed rho, in DSDP's dual form max b'y s.t. C - sum A_k y_k >= 0.
// y = (upper-triangle entries of P, t); maximise t subject to
//   rho^2 P - A_i' P A_i - t I >= 0 (each vertex),  P - t I >= 0,  I - P >= 0.
// t > 0 means a strictly feasible P; the normalisation I >= P keeps the problem bounded.
class LyapunovFeasibility {
 public:
  LyapunovFeasibility(const std::vector<Matrix>& vertices, double rho, int max_iterations)
      : a_(vertices), n_(static_cast<int>(vertices.front().rows())), m_(n_ * (n_ + 1) / 2 + 1) {
    if (DSDPCreate(m_, &dsdp_) != 0) throw DesignError("DSDP: cannot create a solver");
    DSDPSetDualObjective(dsdp_, m_, 1.0);
    const int blocks = static_cast<int>(a_.size()) + 2;
    DSDPCreateSDPCone(dsdp_, blocks, &cone_);
    for (int b = 0; b < blocks; ++b) SDPConeSetBlockSize(cone_, b, n_);
    for (std::size_t v = 0; v < a_.size(); ++v) add_vertex_block(static_cast<int>(v), rho);
    add_bound_blocks(static_cast<int>(a_.size()));
    DSDPSetMaxIts(dsdp_, max_iterations);
    DSDPSetGapTolerance(dsdp_, 1e-6);
    DSDPSetStandardMonitor(dsdp_, 0);
  }
  ~LyapunovFeasibility() { DSDPDestroy(dsdp_); }
  LyapunovFeasibility(const LyapunovFeasibility&) = delete;
  LyapunovFeasibility& operator=(const LyapunovFeasibility&) = delete;

  /// Solves; returns P (symmetric) or an empty matrix when DSDP failed outright.
  Matrix solve() {
    if (DSDPSetup(dsdp_) != 0 || DSDPSolve(dsdp_) != 0) return Matrix();
    std::vector<double> y(static_cast<std::size_t>(m_));
    if (DSDPGetY(dsdp_, y.data(), m_) != 0) return Matrix();
    Matrix p(n_, n_);
    int k = 0;
    for (int r = 0; r < n_; ++r)
      for (int c = r; c < n_; ++c, ++k) p(r, c) = p(c, r) = y[static_cast<std::size_t>(k)];
    t_ = y.back();
    return p;
  }
  double t() const { return t_; }

 private:
  // Block v: rho^2 P - A' P A - t I; the coefficient of y_k = P_rc is -(rho^2 E_rc - A' E_rc A).
  void add_vertex_block(int v, double rho) {
    const Matrix& a = a_[static_cast<std::size_t>(v)];
    int k = 1;
    for (int r = 0; r < n_; ++r)
      for (int c = r; c < n_; ++c, ++k) {
        // A' E_rc A = a_r' a_c + a_c' a_r with a_r the r-th row of A (one term when r == c).
        Matrix m = a.row(r).transpose() * a.row(c);
        m = r == c ? Matrix(m) : Matrix(m + m.transpose());
        m(r, c) -= rho * rho;
        if (r != c) m(c, r) -= rho * rho;
        std::vector<double>& val = store(static_cast<std::size_t>(n_ * (n_ + 1) / 2));
        for (int i = 0; i < n_; ++i)
          for (int j = 0; j <= i; ++j) val[static_cast<std::size_t>(packed(i, j))] = m(i, j);
        SDPConeSetADenseVecMat(cone_, v, k, n_, 1.0, val.data(), static_cast<int>(val.size()));
      }
    SDPConeSetIdentity(cone_, v, m_, n_, 1.0);
  }
  // Blocks lo: P - t I (coefficient of P_rc is -E_rc), lo + 1: I - P (coefficient +E_rc).
  void add_bound_blocks(int lo) {
    int k = 1;
    for (int r = 0; r < n_; ++r)
      for (int c = r; c < n_; ++c, ++k) {
        index_.push_back(packed(c, r));
        const int* ind = &index_.back();
        SDPConeSetASparseVecMat(cone_, lo, k, n_, -1.0, 0, ind, &one_, 1);
        SDPConeSetASparseVecMat(cone_, lo + 1, k, n_, 1.0, 0, ind, &one_, 1);
      }
    SDPConeSetIdentity(cone_, lo, m_, n_, 1.0);
    SDPConeSetIdentity(cone_, lo + 1, 0, n_, 1.0);
  }
  // DSDP keeps pointers to the data: every array lives as long as the solver.
  std::vector<double>& store(std::size_t size) {
    data_.emplace_back(size, 0.0);
    return data_.back();
  }

  const std::vector<Matrix>& a_;
  int n_, m_;
  DSDP dsdp_ = nullptr;
  SDPCone cone_ = nullptr;
  std::deque<std::vector<double>> data_;
  std::deque<int> index_;
  const double one_ = 1.0;
  double t_ = 0.0;
};

double max_spectral_radius(const std::vector<Matrix>& vertices) {
  double r = 0.0;
  for (const Matrix& a : vertices) r = std::max(r, a.eigenvalues().cwiseAbs().maxCoeff());
  return r;
}

}  // namespace

CommonLyapunovResult common_quadratic_lyapunov(const std::vector<Matrix>& vertices,
                                               const CommonLyapunovOptions& options) {
  if (auto e = options.validate()) throw DesignError("common_quadratic_lyapunov: " + *e);
  if (vertices.empty()) throw DesignError("common_quadratic_lyapunov: no closed-loop matrices");
  for (const Matrix& a : vertices)
    if (a.rows() != vertices.front().rows() || a.cols() != a.rows() || a.rows() == 0 || !a.allFinite())
      throw DesignError("common_quadratic_lyapunov: the closed-loop matrices must be square, finite and of one size");
  CommonLyapunovResult best;
  best.rho_lower = max_spectral_radius(vertices);
  if (best.rho_lower >= options.rho_max) return best;
  // Coordinates in which a common P is close to the identity, so that the SDP's margin t is
  // not lost in rounding: z = T x with T = L' D^-1, D the balancing scale and L L' = P0 the sum
  // of the balanced vertices' own Lyapunov matrices. P = T' P_s T in the original coordinates.
  const Vector d = balancing_scale(vertices);
  const Eigen::Index n = vertices.front().rows();
  Matrix p0 = Matrix::Zero(n, n);
  for (const Matrix& a : vertices)
    p0 += lyapunov_sum(d.cwiseInverse().asDiagonal() * a * d.asDiagonal(), Matrix::Identity(n, n));
  const Eigen::LLT<Matrix> llt(0.5 * (p0 + p0.transpose()));
  Matrix t = d.cwiseInverse().asDiagonal();
  if (llt.info() == Eigen::Success && p0.allFinite()) t = Matrix(llt.matrixL()).transpose() * t;
  const Matrix t_inv = t.inverse();
  std::vector<Matrix> scaled;
  for (const Matrix& a : vertices) scaled.push_back(t * a * t_inv);
  double margin = 0.0;  // the SDP's t at the last solve (negative: infeasible there)
  auto attempt = [&](double rho) {
    ++best.sdp_solves;
    LyapunovFeasibility problem(scaled, rho, options.max_sdp_iterations);
    const Matrix ps = problem.solve();
    if (ps.size() == 0) {
      best.last_outcome = SdpOutcome::solver_failed;
      margin = 0.0;
      return false;
    }
    margin = problem.t();
    Matrix p = t.transpose() * ps * t;
    p = (0.5 * (p + p.transpose())).eval();
    CommonLyapunovResult check;
    if (problem.t() <= 0.0 || !verify_common_lyapunov(vertices, p, rho, check)) {
      best.last_outcome = SdpOutcome::infeasible;
      return false;
    }
    // The verified rho's certificate, field by field (alike in shape only to other record fills).
    best.last_outcome = SdpOutcome::feasible;
    best.found = true;
    best.rho = rho;
    best.p = p;
    best.p_min_eigenvalue = check.p_min_eigenvalue;
    best.p_max_eigenvalue = check.p_max_eigenvalue;
    best.relative_slack = check.relative_slack;
    return true;
  };
  // First the loosest rho: no common P there means none anywhere below. Then the bracket
  // [lo infeasible, hi verified] shrinks by a secant step on the SDP's margin t(rho), kept
  // inside the middle 80 % of the bracket (so it shrinks at least by 10 % a step), or by
  // bisection while only one end has a margin.
  double hi = options.rho_max * (1.0 - 1e-6), lo = best.rho_lower;
  if (!attempt(hi)) return best;
  double t_hi = margin, t_lo = 0.0;
  bool have_lo = false;
  while (hi - lo > options.rho_tolerance) {
    double next = 0.5 * (lo + hi);
    if (have_lo && t_hi > t_lo) {
      const double w = hi - lo;
      next = std::clamp(hi - t_hi * w / (t_hi - t_lo), lo + 0.1 * w, hi - 0.1 * w);
    }
    if (attempt(next)) {
      hi = next;
      t_hi = margin;
    } else {
      lo = next;
      t_lo = std::min(margin, 0.0);
      have_lo = true;
    }
  }
  return best;
}

}  // namespace armpc
