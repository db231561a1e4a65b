// Recursive ARMarkov least squares with a forgetting factor (thesis 2.36, MIMO 2.5.2):
//
//   L(t)  = P(t-1) phi(t) / (lambda + phi(t)' P(t-1) phi(t))
//   W(t)  = W(t-1) + (y(t) - W(t-1) phi(t)) L(t)'
//   P(t)  = (P(t-1) - L(t) phi(t)' P(t-1)) / lambda
//
// lambda = 1 is the thesis' algorithm with alpha_t constant (alpha_t only scales P, and the
// start-up (2.37) scales with it, so the estimates are the batch ones); lambda < 1 discounts old
// data with memory about 1 / (1 - lambda) samples. Setup allocates (constructor), update() does
// not allocate and does not throw: it reports a rejected step by returning false.
#pragma once

#include "core/common.hpp"
#include "core/ident/least_squares.hpp"
#include "core/ident/regressor.hpp"

namespace armpc::ident {

struct RecursiveLeastSquaresOptions {
  double forgetting_factor = 1.0;  ///< lambda in (0, 1]

  Validation validate() const;
};

class RecursiveLeastSquares {
 public:
  /// Allocates P (p x p), W (ny x p) and the per-update workspace; P = I * 1e6, W = 0 until
  /// initialize() is called.
  RecursiveLeastSquares(int parameters, int outputs, const RecursiveLeastSquaresOptions& options = {});

  /// Start from P(t0) = P0 (symmetric positive definite, p x p) and W(t0) = W0 (ny x p).
  void initialize(const Matrix& P0, const Matrix& W0);
  /// Start from a batch estimate on the first samples (2.37): P = (Phi'Phi)^-1, W = W_batch.
  void initialize_from_batch(const LeastSquaresResult& batch);
  /// Convenience: a filter of the batch's size, initialized from it.
  static RecursiveLeastSquares from_batch(const LeastSquaresResult& batch,
                                          const RecursiveLeastSquaresOptions& options = {});

  /// One step (2.36) with the measured y(t) (ny) and regressor phi(t) (p). Allocation-free.
  /// Returns false and leaves the estimate unchanged when y or phi is non-finite, the sizes
  /// are wrong, or lambda + phi'P phi is not positive (P lost positive definiteness).
  bool update(const Eigen::Ref<const Vector>& y, const Eigen::Ref<const Vector>& phi);

  const Matrix& weights() const { return weights_; }
  const Matrix& covariance() const { return covariance_; }
  /// A-priori prediction error y(t) - W(t-1) phi(t) of the last accepted update.
  const Vector& prediction_error() const { return error_; }
  long updates() const { return updates_; }
  int parameters() const { return static_cast<int>(covariance_.rows()); }
  int outputs() const { return static_cast<int>(weights_.rows()); }
  const RecursiveLeastSquaresOptions& options() const { return options_; }

  /// The current estimate as an ArmarkovModel (allocates; not for the hot path).
  ArmarkovModel model(const RegressorLayout& layout) const { return model_from_weights(weights_, layout); }

 private:
  RecursiveLeastSquaresOptions options_;
  Matrix covariance_;  // P
  Matrix weights_;     // W
  Vector p_phi_;       // P phi
  Vector gain_;        // L
  Vector error_;       // y - W phi
  long updates_ = 0;
};

}  // namespace armpc::ident
