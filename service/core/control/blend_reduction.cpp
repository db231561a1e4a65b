#include "core/control/blend_reduction.hpp"

#include <Eigen/SVD>
#include <algorithm>

namespace armpc {
namespace {

// Orthonormal basis of the range of m (singular values above tol).
Matrix range_basis(const Matrix& m, double tol) {
  if (m.cols() == 0) return Matrix(m.rows(), 0);
  const Eigen::JacobiSVD<Matrix> svd(m, Eigen::ComputeThinU);
  Eigen::Index r = 0;
  while (r < svd.singularValues().size() && svd.singularValues()(r) > tol) ++r;
  return svd.matrixU().leftCols(r);
}

// Orthonormal basis of the smallest A-invariant subspace containing range(b) (Krylov, with
// re-orthogonalisation).
Matrix invariant_span(const Matrix& a, const Matrix& b, double tol) {
  Matrix q = range_basis(b, tol), last = q;
  while (last.cols() > 0 && q.cols() < a.rows()) {
    Matrix w = a * last;
    for (int pass = 0; pass < 2; ++pass) w -= q * (q.transpose() * w);
    last = range_basis(w, tol);
    Matrix grown(a.rows(), q.cols() + last.cols());
    grown << q, last;
    q = grown;
  }
  return q;
}

// Orthonormal basis of the orthogonal complement of range(q) (q orthonormal).
Matrix complement(const Matrix& q) {
  const Eigen::Index n = q.rows();
  if (q.cols() == 0) return Matrix::Identity(n, n);
  const Eigen::HouseholderQR<Matrix> qr(q);
  const Matrix full = qr.householderQ() * Matrix::Identity(n, n);
  return full.rightCols(n - q.cols());
}

}  // namespace

BlendReduction reduce_blend(const std::vector<Matrix>& vertices) {
  const Matrix& a0 = vertices.front();
  const Eigen::Index n = a0.rows();
  double scale = 0.0;
  for (const Matrix& a : vertices) scale = std::max(scale, a.norm());
  const double tol = 1e-10 * std::max(scale, 1e-300);
  Matrix cols(n, 0), rows(0, n);
  for (std::size_t i = 1; i < vertices.size(); ++i) {
    const Matrix d = vertices[i] - a0;
    Matrix c2(n, cols.cols() + n), r2(rows.rows() + n, n);
    c2 << cols, d;
    r2 << rows, d;
    cols = c2;
    rows = r2;
  }
  // Controllable part C (invariant under every A_i: they differ by maps into range D).
  const Matrix qc = invariant_span(a0, cols, tol), qu = complement(qc);
  // Inside C, the unobservable part N through the rows of D (also invariant under every A_i).
  const Matrix ac = qc.transpose() * a0 * qc;
  const Matrix hc = rows * qc;
  const Matrix qo = invariant_span(ac.transpose(), hc.transpose(), tol);  // observable part
  const Matrix qn = complement(qo);                                       // unobservable, in C
  BlendReduction r;
  r.top = qn.cols();
  r.varying_size = qo.cols();
  r.bottom = qu.cols();
  r.basis.resize(n, n);
  r.basis << qc * qn, qc * qo, qu;
  for (const Matrix& a : vertices) {
    const Matrix z = r.basis.transpose() * a * r.basis;
    r.varying.push_back(z.block(r.top, r.top, r.varying_size, r.varying_size));
  }
  const Matrix z0 = r.basis.transpose() * a0 * r.basis;
  r.fixed_top = z0.topLeftCorner(r.top, r.top);
  r.fixed_bottom = z0.bottomRightCorner(r.bottom, r.bottom);
  return r;
}

}  // namespace armpc
