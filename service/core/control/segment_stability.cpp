#include "core/control/segment_stability.hpp"

#include "core/control/blend_reduction.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <complex>

namespace armpc {
namespace {

using Complex = std::complex<double>;

// A root is "on the circle" when the nearest eigenvalue of A(alpha) is this close to |z| = 1
// after polishing; the roots themselves come from eigenproblems, accurate to ~1e-12 here.
constexpr double kOnCircle = 1e-7;

double radius(const Matrix& a) { return a.rows() == 0 ? 0.0 : a.eigenvalues().cwiseAbs().maxCoeff(); }

// Real eigenvalues alpha of the pencil (a, b) (a v = alpha b v) in [0, 1], finite ones only.
// From the real generalized Schur form directly (what GeneralizedEigenSolver does inside): its
// info() asserts instead of reporting a QZ that did not converge, which aborted a Debug build.
// A 2x2 diagonal block of S is a complex pair: no real root.
void real_pencil_roots(const Matrix& a, const Matrix& b, std::vector<double>& out) {
  if (a.rows() == 0) return;
  const Eigen::RealQZ<Matrix> qz(a, b, false);
  if (qz.info() != Eigen::Success) throw DesignError("segment test: the QZ iteration did not converge");
  const Matrix& s = qz.matrixS();
  const Matrix& t = qz.matrixT();
  const Eigen::Index n = s.rows();
  for (Eigen::Index i = 0; i < n; ++i) {
    if (i + 1 < n && s(i + 1, i) != 0.0) {
      ++i;  // the pair's second row
      continue;
    }
    const double num = s(i, i), den = t(i, i);
    if (std::abs(den) <= 1e-13 * std::abs(num)) continue;  // infinite
    const double root = num / den;
    if (root >= -1e-6 && root <= 1.0 + 1e-6) out.push_back(root);
  }
}

// Real alpha in [0, 1] with (I - alpha B) v = 0: alpha = 1 / mu for the real eigenvalues mu >= 1
// of B (a standard eigenproblem: no QZ needed when the pencil's first matrix is I).
void real_inverse_eigenvalue_roots(const Matrix& b, std::vector<double>& out) {
  if (b.rows() == 0) return;
  const Eigen::EigenSolver<Matrix> es(b, false);
  if (es.info() != Eigen::Success) throw DesignError("segment test: the eigenvalue iteration did not converge");
  for (const Complex mu : es.eigenvalues()) {
    if (std::abs(mu.imag()) > 1e-6 * (1.0 + std::abs(mu.real()))) continue;
    if (mu.real() >= 1.0 - 1e-6) out.push_back(1.0 / mu.real());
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

// X with A X A' - X = C, through the complex Schur form A = U T U^H: column j of Y = U^H X U
// solves the triangular (conj(T_jj) T - I) y_j = (U^H C U)_j - T sum_{l>j} conj(T_jl) y_l.
// Needs every |lambda_i lambda_j| < 1 (A stable).
class SteinSolver {
 public:
  explicit SteinSolver(const Matrix& a) : schur_(Eigen::MatrixXcd(a.cast<Complex>())) {
    if (schur_.info() != Eigen::Success) throw DesignError("segment test: the Schur form did not converge");
  }
  Matrix solve(const Matrix& c) const {
    const Eigen::MatrixXcd& t = schur_.matrixT();
    const Eigen::MatrixXcd& u = schur_.matrixU();
    const Eigen::Index n = t.rows();
    const Eigen::MatrixXcd ct = u.adjoint() * c.cast<Complex>() * u;
    Eigen::MatrixXcd y(n, n), m(n, n);
    for (Eigen::Index j = n - 1; j >= 0; --j) {
      Eigen::VectorXcd rhs = ct.col(j);
      const Eigen::Index rest = n - 1 - j;
      if (rest > 0) rhs -= t * (y.rightCols(rest) * t.row(j).tail(rest).adjoint());
      m = std::conj(t(j, j)) * t;
      m.diagonal().array() -= 1.0;
      y.col(j) = m.triangularView<Eigen::Upper>().solve(rhs);
    }
    return (u * y * u.adjoint()).real();
  }

 private:
  Eigen::ComplexSchur<Eigen::MatrixXcd> schur_;
};

// D = G E with G (n x r), E (r x n) from the SVD, r the singular values above the reduction's
// tolerance (what blend_reduction treats as zero).
void low_rank_factors(const Matrix& d, double scale, Matrix& g, Matrix& e) {
  const Eigen::JacobiSVD<Matrix> svd(d, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Vector& sv = svd.singularValues();
  Eigen::Index r = 0;
  while (r < sv.size() && sv(r) > 1e-10 * scale) ++r;
  const Vector root = sv.head(r).cwiseSqrt();
  g = svd.matrixU().leftCols(r) * root.asDiagonal();
  e = root.asDiagonal() * svd.matrixV().leftCols(r).transpose();
}

Eigen::Index bialternate_pencil_size(Eigen::Index n, Eigen::Index rank) {
  return rank <= 1 ? n * (n - 1) / 2 : n * (n - 1);
}
Eigen::Index low_rank_pencil_size(Eigen::Index n, Eigen::Index rank) { return n * rank + rank * (rank - 1); }

// Complex-pair candidates by the bialternate product: (M0 + alpha M1 + alpha^2 M2) v = 0 with
// M0 = A0(.)A0 - I, M1 = 2 A0(.)D, M2 = D(.)D; companion [0 I; -M0 -M1] z = alpha [I 0; 0 M2] z.
void bialternate_pair_roots(const Matrix& a0, const Matrix& d, std::vector<double>& out) {
  const Matrix m2 = bialternate_product(d, d), m1 = 2.0 * bialternate_product(a0, d);
  const Eigen::Index m = m2.rows();
  const Matrix m0 = bialternate_product(a0, a0) - Matrix::Identity(m, m);
  if (m2.cwiseAbs().maxCoeff() <= 1e-14 * (m1.cwiseAbs().maxCoeff() + m0.cwiseAbs().maxCoeff())) {
    // rank(D) = 1 (one input): the quadratic term vanishes, a pencil of size m suffices.
    real_pencil_roots(m0, -m1, out);
    return;
  }
  Matrix a(2 * m, 2 * m), b = Matrix::Identity(2 * m, 2 * m);
  a << Matrix::Zero(m, m), Matrix::Identity(m, m), -m0, -m1;
  b.bottomRightCorner(m, m) = m2;
  real_pencil_roots(a, b, out);
}

// The same candidates for D = G E of rank r. On antisymmetric X, A(alpha) X A(alpha)' - X =
// M0 X + alpha (U G' - G U') + alpha^2 G S G' with U = A0 X E' (n x r) and S = E X E' (r x r,
// antisymmetric): with w = [vec U; strict lower part s of S] and X = -M0^-1 (alpha L1 U +
// alpha^2 L2 S), w + alpha P1 u + alpha P2 (alpha s) = 0, P = restriction of M0^-1 L. As a
// pencil in z = [w; alpha s]: z = alpha B z, B = [[-P1, -P2], [pick s, 0]].
void low_rank_pair_roots(const Matrix& a0, const Matrix& g, const Matrix& e, std::vector<double>& out) {
  const Eigen::Index n = a0.rows(), r = g.cols(), nus = n * r, ns = r * (r - 1) / 2, k = nus + ns;
  const SteinSolver stein(a0);
  Matrix b = Matrix::Zero(k + ns, k + ns);
  // Column `col` of B's top rows: minus the restriction of M0^-1 c.
  auto restriction = [&](const Matrix& c, Eigen::Index col) {
    const Matrix x = stein.solve(c);
    const Matrix u = a0 * x * e.transpose(), s = e * x * e.transpose();
    b.col(col).head(nus) = -Eigen::Map<const Vector>(u.data(), nus);
    Eigen::Index row = nus;
    for (Eigen::Index p = 1; p < r; ++p)
      for (Eigen::Index q = 0; q < p; ++q) b(row++, col) = -s(p, q);
  };
  for (Eigen::Index col = 0; col < nus; ++col) {
    const Eigen::Index i = col % n, p = col / n;  // U = e_i f_p': L1 U = e_i g_p' - g_p e_i'
    Matrix c = Matrix::Zero(n, n);
    c.row(i) += g.col(p).transpose();
    c.col(i) -= g.col(p);
    restriction(c, col);
  }
  Eigen::Index col = k;
  for (Eigen::Index p = 1; p < r; ++p)
    for (Eigen::Index q = 0; q < p; ++q, ++col) {
      restriction(g.col(p) * g.col(q).transpose() - g.col(q) * g.col(p).transpose(), col);  // L2 of S_pq
      b(col, nus + (col - k)) = 1.0;  // alpha s_pq = alpha * (w's s_pq)
    }
  real_inverse_eigenvalue_roots(b, out);
}

// The crossings of the blend of a0 and a1 themselves (the varying block of a reduced pair).
SegmentStability segment_crossings(const Matrix& a0, const Matrix& a1, SegmentMethod method, double scale) {
  const Eigen::Index n = a0.rows();
  const Matrix d = a1 - a0, eye = Matrix::Identity(n, n);
  SegmentStability s;
  s.varying_states = n;
  if (n == 0) {
    s.stable = true;
    s.method = SegmentMethod::bialternate;
    return s;
  }
  if (!(radius(a0) < 1.0)) {  // unstable at alpha = 0 (and the low-rank route needs A0 stable)
    s.unstable_from = 0.0;
    return s;
  }
  Matrix g, e;
  low_rank_factors(d, scale, g, e);
  s.change_rank = g.cols();
  const Eigen::Index bialternate = bialternate_pencil_size(n, s.change_rank);
  const Eigen::Index low_rank = low_rank_pencil_size(n, s.change_rank);
  s.method = method != SegmentMethod::automatic ? method
             : low_rank < bialternate           ? SegmentMethod::low_rank
                                                : SegmentMethod::bialternate;
  s.pencil_size = s.method == SegmentMethod::low_rank ? low_rank : bialternate;
  if (s.pencil_size > kMaxSegmentPencil)
    throw DesignError("segment test not run: the blend moves " + std::to_string(n) + " states with a change of rank " +
                      std::to_string(s.change_rank) + " (pencil " + std::to_string(s.pencil_size) + " > " +
                      std::to_string(kMaxSegmentPencil) + ")");
  std::vector<double> candidates;
  if (s.method == SegmentMethod::low_rank) {
    // Eigenvalue +1 or -1: (I_r + alpha E (A0 -+ I)^-1 G) v = 0.
    for (double sign : {1.0, -1.0}) {
      const Matrix n_r = e * (a0 - sign * eye).partialPivLu().solve(g);
      real_inverse_eigenvalue_roots(-n_r, candidates);
    }
    if (n >= 2 && s.change_rank > 0) low_rank_pair_roots(a0, g, e, candidates);
  } else {
    // Eigenvalue +1 or -1: (A0 -+ I) v = alpha (-D) v.
    real_pencil_roots(a0 - eye, -d, candidates);
    real_pencil_roots(a0 + eye, -d, candidates);
    if (n >= 2) bialternate_pair_roots(a0, d, candidates);
  }
  for (double alpha : candidates) {
    double polished = std::clamp(alpha, 0.0, 1.0);
    if (polish(a0, d, polished) > kOnCircle) continue;  // a product lambda_i lambda_j = 1 off the circle
    s.crossings.push_back(std::clamp(polished, 0.0, 1.0));
  }
  std::sort(s.crossings.begin(), s.crossings.end());
  s.crossings.erase(
      std::unique(s.crossings.begin(), s.crossings.end(), [](double x, double y) { return std::abs(x - y) < 1e-9; }),
      s.crossings.end());
  // Between crossings the radius stays on one side of 1, so A0 (stable) decides; with no
  // crossing every alpha is stable.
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

const char* to_string(SegmentMethod method) {
  switch (method) {
    case SegmentMethod::bialternate: return "bialternate pencil";
    case SegmentMethod::low_rank: return "low-rank pencil (Stein equations)";
    case SegmentMethod::automatic: break;
  }
  return "automatic";
}

SegmentStability frozen_segment_test(const Matrix& a0, const Matrix& a1, SegmentMethod method) {
  if (a0.rows() != a0.cols() || a1.rows() != a0.rows() || a1.cols() != a0.cols() || !a0.allFinite() || !a1.allFinite())
    throw DesignError("segment test: the two closed-loop matrices must be square, finite and of one size");
  // Only the varying block moves; the fixed blocks' eigenvalues are A0's and stay put.
  const BlendReduction r = reduce_blend({a0, a1});
  if (!(std::max(radius(r.fixed_top), radius(r.fixed_bottom)) < 1.0)) {
    SegmentStability s;
    s.unstable_from = 0.0;
    s.varying_states = r.varying_size;
    return s;
  }
  return segment_crossings(r.varying[0], r.varying[1], method, std::max({a0.norm(), a1.norm(), 1e-300}));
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
