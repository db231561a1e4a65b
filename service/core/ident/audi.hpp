// AUDI order selection for the residual model of the ARMarkov model (thesis chapter 3).
//
// The AUDI idea (Niu et al.; 3.2-3.4): arrange the regressor so that the models of every order
// are nested, append the current output to form the augmented data vector, and decompose the
// augmented data product moment matrix S = [Phi T]'[Phi T] (3.18) once; the triangular factor
// then holds the loss and the parameters of every order (Remarks 3.1-3.3). For batch data the
// thesis recommends decomposing S (Remark 3.3); here the same triangular factor is obtained
// without forming S, by one Householder QR of the augmented data matrix [Phi_aug | T]
// (R'R = S; R = Xi^(1/2) L' of S = L Xi L' (3.9)).
//
// Augmented arrangement (3.14), ordered so that order m uses the leading columns:
//   [u(k) .. u(k-mu+1) | u(k-mu) y(k-mu) | u(k-mu-1) y(k-mu-1) | .. | u(k-mu-nmax+1) y(..) | y(k)]
//   (u(k) only when H_0 is estimated; all entries differenced in the type-I form (6.4))
// The loss of order m is the squared length of the target columns below row p_m of R; the
// order-m parameters are the back-substitution R[0:p_m, 0:p_m] theta = R[0:p_m, target].
// Every order is fitted over the same samples (those the largest order can use), so the
// losses are comparable; order 0 is the FIR of the mu Markov blocks alone.
#pragma once

#include "core/common.hpp"
#include "core/ident/regressor.hpp"
#include "core/model/armarkov_model.hpp"

namespace armpc::ident {

struct AudiOptions {
  int mu = 1;                        ///< Markov blocks, fixed over the orders (3.3)
  int max_order = 4;                 ///< n_max: residual orders 0 .. n_max are evaluated
  bool type_I = false;               ///< differenced form (6.4)
  bool include_feedthrough = false;  ///< estimate H_0 (default forced zero)
  /// Suggested order (the knee of the loss curve, Figures 3.1 / 3.2): the smallest full-rank m
  /// whose remaining loss reduction J_m - J_nmax is at most knee_fraction of the whole
  /// reduction J_0 - J_nmax.
  double knee_fraction = 0.05;
  /// |R_jj| (of a unit-norm column) below this marks the column as dependent on the earlier ones.
  double rank_tolerance = 1e-10;

  Validation validate() const;
};

struct AudiLossRow {
  int order = 0;               ///< residual order m
  int parameters = 0;          ///< p_m per output row
  Vector sse;                  ///< per output, sum of squared residuals J_m (3.11)
  double loss = 0.0;           ///< sum over outputs of sse / samples
  Matrix residual_covariance;  ///< eps'eps / samples (ny x ny)
  double fpe = 0.0;            ///< Akaike's final prediction error loss (N + p ny) / (N - p ny)
  double aic = 0.0;            ///< N ln det(residual_covariance) + 2 p ny (-inf for an exact fit)
  bool full_rank = true;       ///< false when a column up to p_m depends on the earlier ones
};

struct AudiResult {
  std::vector<AudiLossRow> losses;  ///< orders 0 .. n_max
  int suggested_order = 0;
  Eigen::Index samples = 0;  ///< rows of the augmented data matrix
  Eigen::Index first_sample = 0;
  AudiOptions options;
  int ny = 0, nu = 0;

  Matrix factor;        ///< R of the column-equilibrated augmented data, (p_max + ny) square
  Vector column_scale;  ///< norms of the regressor columns (the equilibration)

  /// Columns of the augmented regressor used by order m.
  int parameters(int order) const;
  /// Order-m weights W in the standard layout (2.21) of RegressorLayout{mu, order}, from the
  /// same factor. Throws DesignError for an order outside 0..n_max or a rank-deficient order.
  Matrix weights(int order) const;
  ArmarkovModel model(int order) const;
  RegressorLayout layout(int order) const;
};

/// One factorization of the augmented data; throws DesignError on bad options or data, or too
/// few samples for the largest order.
AudiResult audi_order_selection(const Matrix& outputs, const Matrix& inputs, const AudiOptions& options);

}  // namespace armpc::ident
