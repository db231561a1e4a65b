#include "core/control/segment_stability.hpp"

#include "core/control/blend_reduction.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <complex>

namespace armpc {
namespace {

using Complex = std::complex<double>;

// A root is "on the circle" when the nearest eigenvalue of A(alpha) is this close to |z| = 1
// after polishing; the roots themselves come from eigenproblems, accurate to ~1e-12 here.
constexpr double kOnCircle = 1e-7;
constexpr Eigen::Index kMaxVaryingStates = 32;

double radius(const Matrix& a) { return a.rows() == 0 ? 0.0 : a.eigenvalues().cwiseAbs().maxCoeff(); }

// Real eigenvalues alpha of the pencil (a, b) (a v = alpha b v) in [0, 1], finite ones only.
void real_pencil_roots(const Matrix& a, const Matrix& b, std::vector<double>& out) {
  if (a.rows() == 0) return;
  const Eigen::GeneralizedEigenSolver<Matrix> ges(a, b, false);
  if (ges.info() != Eigen::Success) throw DesignError("segment test: the QZ iteration did not converge");
  const auto num = ges.alphas();
  const auto den = ges.betas();
  for (Eigen::Index i = 0; i < num.size(); ++i) {
    if (std::abs(den(i)) <= 1e-13 * std::abs(num(i))) continue;  // infinite
    const Complex root = num(i) / den(i);
    if (std::abs(root.imag()) > 1e-6 * (1.0 + std::abs(root.real()))) continue;
    if (root.real() >= -1e-6 && root.real() <= 1.0 + 1e-6) out.push_back(root.real());
  }
}

// Polishes a candidate alpha by Newton's method on |lambda(alpha)| - 1 of the eigenvalue
// nearest the circle (d lambda / d alpha = (V^-1 D V)_kk for a simple eigenvalue). Returns the
// distance of that eigenvalue from the circle at the polished alpha.
double polish(const Matrix& a0, const Matrix& d, double& alpha) {
  double best_alpha = alpha, best = INFINITY;
  for (int it = 0; it < 8; ++it) {
    const Eigen::ComplexEigenSolver<Eigen::MatrixXcd> es(Eigen::MatrixXcd((a0 + alpha * d).cast<Complex>()));
    const auto& lambda = es.eigenvalues();
    Eigen::Index k = 0;
    (lambda.cwiseAbs().array() - 1.0).abs().minCoeff(&k);
    const double h = std::abs(lambda(k)) - 1.0;
    if (std::abs(h) < best) {
      best = std::abs(h);
      best_alpha = alpha;
    }
    if (std::abs(h) < 1e-15) break;
    const Eigen::MatrixXcd v = es.eigenvectors();
    const Eigen::PartialPivLU<Eigen::MatrixXcd> lu(v);
    const Complex dl = (lu.solve(d.cast<Complex>() * v.col(k)))(k);
    const double dh = (std::conj(lambda(k)) * dl).real() / std::abs(lambda(k));
    if (!std::isfinite(dh) || dh == 0.0) break;
    alpha -= h / dh;
    if (!(alpha > -0.01 && alpha < 1.01)) break;
  }
  alpha = best_alpha;
  return best;
}

}  // namespace

Matrix bialternate_product(const Matrix& f, const Matrix& g) {
  const Eigen::Index n = f.rows(), m = n * (n - 1) / 2;
  Matrix out(m, m);
  Eigen::Index row = 0;
  for (Eigen::Index p = 1; p < n; ++p)
    for (Eigen::Index q = 0; q < p; ++q, ++row) {
      Eigen::Index col = 0;
      for (Eigen::Index r = 1; r < n; ++r)
        for (Eigen::Index s = 0; s < r; ++s, ++col)
          out(row, col) = 0.5 * (f(p, r) * g(q, s) - f(p, s) * g(q, r) + g(p, r) * f(q, s) - g(p, s) * f(q, r));
    }
  return out;
}

namespace {

// The crossings of the blend of a0 and a1 themselves (the varying block of a reduced pair).
SegmentStability segment_crossings(const Matrix& a0, const Matrix& a1) {
  const Eigen::Index n = a0.rows();
  const Matrix d = a1 - a0, eye = Matrix::Identity(n, n);
  std::vector<double> candidates;
  // Eigenvalue +1 or -1: (A0 -+ I) v = alpha (-D) v.
  real_pencil_roots(a0 - eye, -d, candidates);
  real_pencil_roots(a0 + eye, -d, candidates);
  // A complex pair on the circle: (M0 + alpha M1 + alpha^2 M2) v = 0 with M0 = A0(.)A0 - I,
  // M1 = 2 A0(.)D, M2 = D(.)D; companion form [0 I; -M0 -M1] z = alpha [I 0; 0 M2] z.
  if (n >= 2) {
    const Matrix m2 = bialternate_product(d, d), m1 = 2.0 * bialternate_product(a0, d);
    const Eigen::Index m = m2.rows();
    const Matrix m0 = bialternate_product(a0, a0) - Matrix::Identity(m, m);
    if (m2.cwiseAbs().maxCoeff() <= 1e-14 * (m1.cwiseAbs().maxCoeff() + m0.cwiseAbs().maxCoeff())) {
      // rank(D) = 1 (one input): the quadratic term vanishes, a pencil of size m suffices.
      real_pencil_roots(m0, -m1, candidates);
    } else {
      Matrix a(2 * m, 2 * m), b = Matrix::Identity(2 * m, 2 * m);
      a << Matrix::Zero(m, m), Matrix::Identity(m, m), -m0, -m1;
      b.bottomRightCorner(m, m) = m2;
      real_pencil_roots(a, b, candidates);
    }
  }
  SegmentStability s;
  if (n == 0) {
    s.stable = true;
    return s;
  }
  for (double alpha : candidates) {
    double polished = std::clamp(alpha, 0.0, 1.0);
    if (polish(a0, d, polished) > kOnCircle) continue;  // a product lambda_i lambda_j = 1 off the circle
    s.crossings.push_back(std::clamp(polished, 0.0, 1.0));
  }
  std::sort(s.crossings.begin(), s.crossings.end());
  s.crossings.erase(std::unique(s.crossings.begin(), s.crossings.end(),
                                [](double x, double y) { return std::abs(x - y) < 1e-9; }),
                    s.crossings.end());
  // Between crossings the radius stays on one side of 1, so A0 (and A1, beyond the last)
  // decide; with no crossing and a stable A0 every alpha is stable.
  if (!(radius(a0) < 1.0)) {
    s.unstable_from = 0.0;
    return s;
  }
  if (!s.crossings.empty()) {
    s.unstable_from = s.crossings.front();
    return s;
  }
  // Consistency with the eigenvalues at the far end (a missed root would show here).
  if (!(radius(a1) < 1.0)) throw DesignError("segment test: no crossing found but A1 is unstable (numerical failure)");
  s.stable = true;
  return s;
}

}  // namespace

SegmentStability frozen_segment_test(const Matrix& a0, const Matrix& a1) {
  if (a0.rows() != a0.cols() || a1.rows() != a0.rows() || a1.cols() != a0.cols() || !a0.allFinite() || !a1.allFinite())
    throw DesignError("segment test: the two closed-loop matrices must be square, finite and of one size");
  // Only the varying block moves; the fixed blocks' eigenvalues are A0's and stay put.
  const BlendReduction r = reduce_blend({a0, a1});
  // The complex-pair eigenproblem has size v(v-1) for v varying states: bounded start-up time.
  if (r.varying_size > kMaxVaryingStates)
    throw DesignError("segment test not run: the blend moves " + std::to_string(r.varying_size) + " of " +
                      std::to_string(a0.rows()) + " states (more than " + std::to_string(kMaxVaryingStates) + ")");
  if (!(std::max(radius(r.fixed_top), radius(r.fixed_bottom)) < 1.0)) {
    SegmentStability s;
    s.unstable_from = 0.0;
    return s;
  }
  return segment_crossings(r.varying[0], r.varying[1]);
}

TriangleStability frozen_triangle_test(const Matrix& a0, const Matrix& a1, const Matrix& a2, int grid_step) {
  if (grid_step < 2) throw DesignError("triangle test: grid_step must be >= 2");
  TriangleStability t;
  t.edges = {frozen_segment_test(a0, a1), frozen_segment_test(a0, a2), frozen_segment_test(a1, a2)};
  t.edges_stable = t.edges[0].stable && t.edges[1].stable && t.edges[2].stable;
  t.interior_stable = true;
  const BlendReduction red = reduce_blend({a0, a1, a2});
  const double fixed = std::max(radius(red.fixed_top), radius(red.fixed_bottom));
  const std::vector<Matrix>& v = red.varying;
  for (int i = 1; i < grid_step; ++i)
    for (int j = 1; i + j < grid_step; ++j) {
      const double w1 = double(i) / grid_step, w2 = double(j) / grid_step;
      const double r = std::max(fixed, radius((1.0 - w1 - w2) * v[0] + w1 * v[1] + w2 * v[2]));
      ++t.interior_points;
      t.max_interior_radius = std::max(t.max_interior_radius, r);
      if (!(r < 1.0)) t.interior_stable = false;
    }
  return t;
}

}  // namespace armpc
