#include "core/analysis/minimum_variance.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include <Eigen/SVD>

#include "core/ident/least_squares.hpp"

namespace armpc::analysis {

namespace {

struct Estimate {
  double variance = 0.0, mv_variance = 0.0;
  double index() const { return mv_variance / variance; }
};

// AR(p) by least squares on the mean-removed series, then sigma_mv^2 from 1/A's first d terms.
Estimate estimate(const Eigen::Ref<const Vector>& e_raw, int delay, int p) {
  const Vector e = e_raw.array() - e_raw.mean();
  const Eigen::Index n = e.size();
  const double variance = e.squaredNorm() / static_cast<double>(n);
  if (!(variance > 0.0)) throw DesignError("minimum-variance index: the error series is constant");
  const Eigen::Index rows = n - p;
  Matrix phi(rows, p);
  for (int j = 0; j < p; ++j) phi.col(j) = e.segment(p - 1 - j, rows);
  const Vector target = e.tail(rows);
  const Vector a = phi.colPivHouseholderQr().solve(target);  // e(k) = sum_j a_j e(k-j) + a(k)
  const double innovation = (target - phi * a).squaredNorm() / static_cast<double>(rows - p);
  // psi: impulse response of 1 / (1 - sum a_j q^-j), psi_0 = 1.
  Vector psi = Vector::Zero(delay);
  psi(0) = 1.0;
  for (int i = 1; i < delay; ++i)
    for (int j = 1; j <= std::min(i, p); ++j) psi(i) += a(j - 1) * psi(i - j);
  return {variance, innovation * psi.squaredNorm()};
}

}  // namespace

Validation MinimumVarianceOptions::validate() const {
  if (ar_order < 1 || ar_order > 200) return "ar_order must be in [1, 200], got " + std::to_string(ar_order);
  if (batches < 2 || batches > 100) return "batches must be in [2, 100], got " + std::to_string(batches);
  return std::nullopt;
}

MinimumVarianceIndex minimum_variance_index(const Eigen::Ref<const Vector>& error, int delay,
                                            const MinimumVarianceOptions& options) {
  if (auto e = options.validate()) throw DesignError("minimum-variance index: " + *e);
  if (delay < 1)
    throw DesignError("minimum-variance index: the delay must be at least 1 sample, got " + std::to_string(delay));
  if (error.size() < options.min_samples())
    throw DesignError("minimum-variance index: " + std::to_string(error.size()) + " samples, at least " +
                      std::to_string(options.min_samples()) + " needed (10 p per batch)");
  if (!error.allFinite()) throw DesignError("minimum-variance index: the error series is not finite");
  const Estimate whole = estimate(error, delay, options.ar_order);
  const Eigen::Index batch = error.size() / options.batches;
  Vector per_batch(options.batches);
  for (int b = 0; b < options.batches; ++b)
    per_batch(b) = estimate(error.segment(b * batch, batch), delay, options.ar_order).index();
  const double mean = per_batch.mean();
  const double spread = std::sqrt((per_batch.array() - mean).square().sum() / (options.batches - 1));
  MinimumVarianceIndex r;
  r.index = whole.index();
  r.variance = whole.variance;
  r.mv_variance = whole.mv_variance;
  r.half_width =
      ident::student_t_quantile(0.975, options.batches - 1) * spread / std::sqrt(static_cast<double>(options.batches));
  return r;
}

std::vector<int> output_delays(const std::vector<Matrix>& markov_blocks, double zero_tolerance) {
  if (markov_blocks.empty()) return {};
  const Eigen::Index ny = markov_blocks.front().rows();
  std::vector<int> delays(static_cast<std::size_t>(ny), static_cast<int>(markov_blocks.size()));
  for (Eigen::Index i = 0; i < ny; ++i)
    for (std::size_t j = 0; j < markov_blocks.size(); ++j)
      if (markov_blocks[j].row(i).cwiseAbs().maxCoeff() > zero_tolerance) {
        delays[static_cast<std::size_t>(i)] = std::max(1, static_cast<int>(j));
        break;
      }
  return delays;
}

UnitaryInteractor unitary_interactor(const std::vector<Matrix>& markov_blocks, double rank_tolerance) {
  if (markov_blocks.empty()) throw DesignError("unitary interactor: no Markov blocks");
  std::vector<Matrix> t = markov_blocks;  // D(q) T(q) so far, coefficient j of q^-j
  const Eigen::Index ny = t.front().rows();
  double scale = 0.0;
  for (const auto& h : t) scale = std::max(scale, h.norm());
  if (!(scale > 0.0) || !std::isfinite(scale))
    throw DesignError("unitary interactor: the Markov blocks are zero or not finite");
  std::vector<Matrix> d{Matrix::Identity(ny, ny)};
  for (std::size_t step = 0; step < markov_blocks.size(); ++step) {
    const Eigen::JacobiSVD<Matrix> svd(t.front(), Eigen::ComputeFullU);
    Eigen::Index rank = 0;
    for (Eigen::Index i = 0; i < svd.singularValues().size(); ++i)
      rank += svd.singularValues()(i) > rank_tolerance * scale;
    if (rank == ny) return {d, t.front()};
    // The rows U' puts last span the left null space of the leading coefficient: shift them.
    const Matrix rotation = svd.matrixU().transpose();
    const Eigen::Index shifted = ny - rank;
    for (auto& c : t) c = rotation * c;
    for (auto& c : d) c = rotation * c;
    for (std::size_t j = 0; j < t.size(); ++j)
      t[j].bottomRows(shifted) =
          j + 1 < t.size() ? Matrix(t[j + 1].bottomRows(shifted)) : Matrix::Zero(shifted, t[j].cols());
    d.push_back(Matrix::Zero(ny, ny));
    for (std::size_t i = d.size() - 1; i > 0; --i) d[i].bottomRows(shifted) = d[i - 1].bottomRows(shifted);
    d[0].bottomRows(shifted).setZero();
  }
  throw DesignError("unitary interactor: the transfer matrix is not of full row rank within its " +
                    std::to_string(markov_blocks.size()) + " Markov blocks");
}

MultivariableMinimumVarianceIndex multivariable_minimum_variance_index(const Matrix& error,
                                                                       const UnitaryInteractor& interactor,
                                                                       const MinimumVarianceOptions& options) {
  if (auto e = options.validate()) throw DesignError("multivariable minimum-variance index: " + *e);
  const int d = interactor.order();
  if (d < 1) throw DesignError("multivariable minimum-variance index: the interactor's order must be at least 1");
  const Eigen::Index ny = error.rows();
  for (const auto& c : interactor.coefficients)
    if (c.rows() != ny || c.cols() != ny)
      throw DesignError("multivariable minimum-variance index: an interactor for " + std::to_string(c.rows()) +
                        " outputs, the error has " + std::to_string(ny));
  const int p = options.ar_order;
  if (error.cols() < options.min_samples() * ny)
    throw DesignError("multivariable minimum-variance index: " + std::to_string(error.cols()) + " samples, at least " +
                      std::to_string(options.min_samples() * ny) + " needed");
  if (!error.allFinite()) throw DesignError("multivariable minimum-variance index: the error is not finite");
  const Matrix e = error.colwise() - error.rowwise().mean();
  const double variance = e.squaredNorm() / static_cast<double>(e.cols());
  if (!(variance > 0.0)) throw DesignError("multivariable minimum-variance index: the error is constant");
  // Vector AR(p) by least squares: e(k)' = sum_j e(k-j)' A_j' + a(k)'.
  const Eigen::Index rows = e.cols() - p;
  Matrix phi(rows, ny * p);
  for (int j = 0; j < p; ++j) phi.middleCols(j * ny, ny) = e.middleCols(p - 1 - j, rows).transpose();
  const Matrix target = e.rightCols(rows).transpose();
  const Matrix b = phi.colPivHouseholderQr().solve(target);
  const Matrix residual = target - phi * b;
  const Matrix sigma_a = residual.transpose() * residual / static_cast<double>(rows - ny * p);
  // Psi_m (m < d): the closed loop's impulse response in its innovations, Psi_0 = I.
  std::vector<Matrix> psi{Matrix::Identity(ny, ny)};
  for (int m = 1; m < d; ++m) {
    Matrix next = Matrix::Zero(ny, ny);
    for (int j = 1; j <= std::min(m, p); ++j)
      next += b.middleRows((j - 1) * ny, ny).transpose() * psi[static_cast<std::size_t>(m - j)];
    psi.push_back(next);
  }
  // F_j, j < d: the terms of q^-d D(q) Psi(q^-1) no controller changes (Psi_{j-d+i} for D_i).
  MultivariableMinimumVarianceIndex r;
  r.mv_covariance = Matrix::Zero(ny, ny);
  for (int j = 0; j < d; ++j) {
    Matrix f = Matrix::Zero(ny, ny);
    for (int i = d - j; i <= d; ++i)
      f += interactor.coefficients[static_cast<std::size_t>(i)] * psi[static_cast<std::size_t>(j - d + i)];
    r.mv_covariance += f * sigma_a * f.transpose();
  }
  r.variance = variance;
  r.mv_variance = r.mv_covariance.trace();
  r.index = r.mv_variance / variance;
  return r;
}

}  // namespace armpc::analysis
