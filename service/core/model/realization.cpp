#include "core/model/realization.hpp"

#include <complex>

#include <Eigen/Eigenvalues>

namespace armpc {

Realization minimal_realization(const ArmarkovModel& model, double tol) {
  // Observer-form realization of y(k) = H_0 u(k) + sum_i (-a_i y(k-i) + b_i u(k-i)), lag i = 1..memory:
  // x_i(k+1) = x_{i+1}(k) - a_i x_1(k) + (b_i - a_i H_0) u(k), y = x_1 + H_0 u.
  const int ny = model.ny(), nu = model.nu(), d = model.memory();
  Matrix a = Matrix::Zero(d * ny, d * ny), b = Matrix::Zero(d * ny, nu), c = Matrix::Zero(ny, d * ny);
  for (int i = 1; i <= d; ++i) {
    const int r = (i - 1) * ny;
    if (i < d) a.block(r, i * ny, ny, ny).setIdentity();
    if (i < model.mu()) b.block(r, 0, ny, nu) += model.markov_blocks[static_cast<std::size_t>(i)];
    const int j = i - model.mu() + 1;
    if (j >= 1 && j <= model.n()) {
      const Matrix& aj = model.ar_blocks[static_cast<std::size_t>(j - 1)];
      a.block(r, 0, ny, ny) -= aj;
      b.block(r, 0, ny, nu) += model.input_blocks[static_cast<std::size_t>(j - 1)] - aj * model.markov_blocks[0];
    }
  }
  if (d > 0) c.leftCols(ny).setIdentity();
  // Orthonormal basis of the controllable subspace by block Krylov iteration with twice-repeated
  // Gram-Schmidt; directions below tol (relative) are dropped.
  const Eigen::Index n = a.rows();
  Matrix basis(n, 0);
  auto absorb = [&](const Matrix& candidates) {
    Matrix fresh(n, 0);
    for (Eigen::Index col = 0; col < candidates.cols(); ++col) {
      Vector v = candidates.col(col);
      const double scale = std::max(1.0, v.norm());
      for (int pass = 0; pass < 2; ++pass) {
        if (basis.cols()) v -= basis * (basis.transpose() * v);
        if (fresh.cols()) v -= fresh * (fresh.transpose() * v);
      }
      if (v.norm() > tol * scale) {
        fresh.conservativeResize(n, fresh.cols() + 1);
        fresh.col(fresh.cols() - 1) = v.normalized();
      }
    }
    basis.conservativeResize(n, basis.cols() + fresh.cols());
    basis.rightCols(fresh.cols()) = fresh;
    return fresh;
  };
  Matrix frontier = absorb(b);
  while (frontier.cols() > 0 && basis.cols() < n) frontier = absorb(a * frontier);
  Realization r;
  r.a = basis.transpose() * a * basis;
  r.b = basis.transpose() * b;
  r.c = c * basis;
  r.d = model.markov_blocks[0];
  return r;
}

Matrix simulate(const Realization& r, const Matrix& inputs) {
  Matrix y(r.c.rows(), inputs.cols());
  Vector x = Vector::Zero(r.a.rows()), next(r.a.rows());
  for (Eigen::Index k = 0; k < inputs.cols(); ++k) {
    y.col(k).noalias() = r.c * x;
    y.col(k).noalias() += r.d * inputs.col(k);
    next.noalias() = r.a * x;
    next.noalias() += r.b * inputs.col(k);
    x = next;
  }
  return y;
}

std::vector<Matrix> markov_blocks(const Realization& r, int length) {
  std::vector<Matrix> h;
  if (length <= 0) return h;
  h.push_back(r.d);
  Matrix ak_b = r.b;  // A^(k-1) B
  for (int k = 1; k < length; ++k) {
    h.push_back(r.c * ak_b);
    ak_b = r.a * ak_b;
  }
  return h;
}

Polynomial characteristic_polynomial(const Matrix& a) {
  std::vector<std::complex<double>> p{1.0};
  if (a.rows() > 0) {
    const Eigen::VectorXcd eig = a.eigenvalues();
    for (Eigen::Index i = 0; i < eig.size(); ++i) {
      p.push_back(0.0);
      for (std::size_t j = p.size() - 1; j > 0; --j) p[j] -= eig(i) * p[j - 1];  // times (1 - lambda z^-1)
    }
  }
  Polynomial out(p.size());
  for (std::size_t j = 0; j < p.size(); ++j) out[j] = p[j].real();  // conjugate pairs: imaginary parts cancel
  return out;
}

double largest_root_modulus(const Polynomial& p) {
  const Eigen::Index n = static_cast<Eigen::Index>(p.size()) - 1;
  if (n < 1) return 0.0;
  Matrix companion = Matrix::Zero(n, n);  // characteristic polynomial z^n + (p_1/p_0) z^(n-1) + ..
  for (Eigen::Index j = 0; j < n; ++j) companion(0, j) = -p[static_cast<std::size_t>(j + 1)] / p[0];
  if (n > 1) companion.bottomLeftCorner(n - 1, n - 1).setIdentity();
  return companion.eigenvalues().cwiseAbs().maxCoeff();
}

TransferMatrix transfer_matrix(const Realization& r) {
  const int ny = static_cast<int>(r.c.rows()), nu = static_cast<int>(r.b.cols());
  const Polynomial den = characteristic_polynomial(r.a);
  const std::size_t terms = den.size();
  const std::vector<Matrix> h = markov_blocks(r, static_cast<int>(terms));
  TransferMatrix tm;
  tm.ny = ny;
  tm.nu = nu;
  for (int i = 0; i < ny; ++i)
    for (int j = 0; j < nu; ++j) {
      DiscreteTransferFunction ch;
      ch.denominator = den;
      ch.numerator.assign(terms, 0.0);
      for (std::size_t k = 0; k < terms; ++k)
        for (std::size_t l = 0; l <= k; ++l) ch.numerator[k] += den[l] * h[k - l](i, j);
      tm.channels.push_back(std::move(ch));
    }
  return tm;
}

}  // namespace armpc
