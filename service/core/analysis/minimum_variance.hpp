// The minimum-variance (Harris) performance index of one output from routine closed-loop data
// (thesis sections 10.2-10.3: time-series modelling of the output error, then the MV
// benchmark; Harris 1989, Desborough and Harris 1993, Kozub 1996).
//
// With a process delay of d samples, the first d terms of the closed loop's response to the
// disturbance are invariant to any controller: writing the error as the moving average of its
// innovations, e(k) = sum_i psi_i a(k-i) (psi_0 = 1), a minimum-variance controller removes
// every term but those, so
//   sigma_mv^2 = sigma_a^2 (psi_0^2 + ... + psi_{d-1}^2),     eta = sigma_mv^2 / var(e),
// eta in (0, 1], 1 for a loop at minimum variance. psi and sigma_a come from an AR(p) model
// fitted by least squares to the mean-removed error, A(q^-1) e(k) = a(k), psi the impulse
// response of 1 / A.
//
// The confidence bound is from batch means: the window is cut into `batches` equal parts, eta
// is estimated on each, and the half-width is t_{0.975, B-1} times their standard error (a
// direct, assumption-light estimate of the estimator's spread on data like this window's).
#pragma once

#include "core/common.hpp"

namespace armpc::analysis {

struct MinimumVarianceOptions {
  int ar_order = 10;  ///< p of the AR model of the error
  int batches = 8;    ///< for the confidence bound (at least 2)
  /// Shortest window: each batch needs several times p samples for its fit.
  Eigen::Index min_samples() const { return static_cast<Eigen::Index>(batches) * 10 * ar_order; }
  Validation validate() const;
};

struct MinimumVarianceIndex {
  double index = 0.0;        ///< eta = sigma_mv^2 / var(e)
  double variance = 0.0;     ///< var(e), the window's (mean removed)
  double mv_variance = 0.0;  ///< sigma_mv^2
  double half_width = 0.0;   ///< 95 % confidence half-width of index (batch means)
};

/// The index of the error series e (y - r of one output) for a delay of `delay` >= 1 samples.
/// Throws DesignError on invalid options, a delay below 1, fewer than options.min_samples()
/// samples, non-finite data or a constant series.
MinimumVarianceIndex minimum_variance_index(const Eigen::Ref<const Vector>& error, int delay,
                                            const MinimumVarianceOptions& options = {});

/// Each output's delay in samples from the model's Markov blocks H_0, H_1, ... (H_j multiplies
/// u(k-j), 2.18): the first j whose row i is not zero, and at least 1 (a move computed from y(k)
/// reaches y at k + 1 at the earliest). The diagonal of the interactor; for a MIMO plant whose
/// delays couple across outputs this is a per-output benchmark, not the full unitary
/// interactor's (chapter 5). An output no block reaches gets mu.
std::vector<int> output_delays(const std::vector<Matrix>& markov_blocks, double zero_tolerance = 1e-12);

/// The unitary interactor of a transfer matrix T(q) = sum_j H_j q^-j given by its Markov blocks
/// (thesis chapters 3 and 10; Peng and Kinnaert 1992, Huang and Shah 1999, ch. 3): the matrix
/// polynomial D(q) = sum_{i=0}^{d} D_i q^i with lim_{q->inf} D(q) T(q) = K of full row rank and
/// D^T(q^-1) D(q) = I. Its order d is the multivariable delay: what no controller can act on.
/// Built step by step: rotate the rows by an orthogonal matrix so that the left null space of
/// the current leading coefficient takes the last rows, then multiply those rows by q.
struct UnitaryInteractor {
  std::vector<Matrix> coefficients;  ///< D_0 .. D_d (ny x ny), D_i multiplies q^i
  Matrix leading;                    ///< K = lim D(q) T(q) (ny x nu, full row rank)
  int order() const { return static_cast<int>(coefficients.size()) - 1; }
};

/// Throws DesignError when T is not of full row rank within the given blocks (no interactor of
/// an order below their number).
UnitaryInteractor unitary_interactor(const std::vector<Matrix>& markov_blocks, double rank_tolerance = 1e-9);

/// The multivariable minimum-variance index (Huang and Shah 1999): a vector AR(p) model of the
/// error, e(k) = sum_j A_j e(k-j) + a(k), gives the closed loop's impulse response Psi_m
/// (Psi_0 = I) in its innovations a; the first d terms of q^-d D(q) Psi(q^-1),
/// F_j = sum_i D_i Psi_{j-d+i} (j < d), are what no controller changes, and since D is all-pass
/// the minimum variance of e has the trace of theirs:
///   Sigma_mv = sum_{j<d} F_j Sigma_a F_j',     eta = trace(Sigma_mv) / trace(cov(e)),
/// 1 for a loop at minimum variance. With a diagonal interactor and independent outputs the
/// trace is the sum of the outputs' minimum variances (minimum_variance_index).
struct MultivariableMinimumVarianceIndex {
  double index = 0.0;        ///< eta
  double variance = 0.0;     ///< trace cov(e) of the window (means removed)
  double mv_variance = 0.0;  ///< trace Sigma_mv
  Matrix mv_covariance;      ///< Sigma_mv of the interactor-filtered error q^-d D(q) e
};

/// `error` is ny x N (one column per interval). Throws DesignError on invalid options, an
/// interactor of another size, too few samples, non-finite data or a constant series.
MultivariableMinimumVarianceIndex multivariable_minimum_variance_index(const Matrix& error,
                                                                       const UnitaryInteractor& interactor,
                                                                       const MinimumVarianceOptions& options = {});

}  // namespace armpc::analysis
