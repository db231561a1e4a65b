// Discrete MIMO transfer-function matrices and their exact conversion to ARMarkov form
// (thesis 2.11-2.18; row-wise common denominators for MIMO).
#pragma once

#include "core/common.hpp"
#include "core/model/armarkov_model.hpp"

namespace armpc {

/// Polynomial in z^-1: p[0] + p[1] z^-1 + ...
using Polynomial = std::vector<double>;

Polynomial poly_multiply(const Polynomial& a, const Polynomial& b);
/// First `terms` coefficients of the power series num/den (den[0] != 0).
Polynomial poly_series(const Polynomial& num, const Polynomial& den, int terms);

/// One channel: G(z) = z^-delay * num(z^-1) / den(z^-1). den[0] must be nonzero (normalized to 1
/// by normalized()). A sampled plant with its hold has num[0] = 0 or delay >= 1.
struct DiscreteTransferFunction {
  Polynomial numerator{0.0};
  Polynomial denominator{1.0};
  int delay = 0;

  Validation validate() const;
  DiscreteTransferFunction normalized() const;
  /// Impulse response h_0 .. h_{length-1}.
  std::vector<double> impulse_response(int length) const;
  /// Numerator with the delay folded in: z^-delay num.
  Polynomial delayed_numerator() const;
};

/// ny x nu matrix of channels, row-major: channel(i, j) maps input j to output i.
struct TransferMatrix {
  int ny = 0;
  int nu = 0;
  std::vector<DiscreteTransferFunction> channels;

  const DiscreteTransferFunction& channel(int i, int j) const { return channels[static_cast<std::size_t>(i * nu + j)]; }
  DiscreteTransferFunction& channel(int i, int j) { return channels[static_cast<std::size_t>(i * nu + j)]; }
  Validation validate() const;
};

/// Zero-order-hold discretization of a continuous SISO transfer function num(s)/den(s)
/// (coefficients in descending powers of s), sample time ts, extra whole-sample dead time.
DiscreteTransferFunction c2d_zero_order_hold(const std::vector<double>& num_s, const std::vector<double>& den_s,
                                             double ts, int delay_samples = 0);

/// Row i's common denominator a_i(z^-1) and the numerators b_ij over it, so that
/// a_i(z^-1) y_i(k) = sum_j b_ij(z^-1) u_j(k). Identical channel denominators are shared,
/// not multiplied twice.
struct RowForm {
  Polynomial denominator;
  std::vector<Polynomial> numerators;  ///< one per input, delays folded in
};
RowForm common_denominator_row(const TransferMatrix& tm, int row);

/// Smallest residual order n for which the exact conversion with mu Markov blocks exists:
/// max over rows of max(deg a_i, deg b_ij) (2.17).
int minimum_residual_order(const TransferMatrix& tm);

/// Exact ARMarkov form of tm with mu Markov blocks and residual order n (2.11-2.18): row i is
/// multiplied by the first mu terms of 1/a_i, which clears lags 1..mu-1 of the denominator.
/// Throws DesignError naming the row when n is too small for the exact form.
ArmarkovModel armarkov_from_transfer_matrix(const TransferMatrix& tm, int mu, int n);

/// Impulse response blocks of tm (ny x nu each), for checking conversions.
std::vector<Matrix> impulse_response(const TransferMatrix& tm, int length);

}  // namespace armpc
