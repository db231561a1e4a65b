// Batch ARMarkov least squares (thesis 2.28, MIMO 2.32) with the statistics of chapter 4:
// residual variance (4.28)-(4.30), parameter covariance (4.27), standard errors and the
// t-based confidence bounds (4.42)-(4.44) of every Markov parameter.
//
// Solved by a column-pivoting Householder QR of the stacked, column-equilibrated regressor
// matrix; the information matrix Phi'Phi is never formed or inverted. Its inverse (needed for
// the covariance) comes from the triangular factor: (Phi'Phi)^-1 = D^-1 P R^-1 R^-T P' D^-1.
#pragma once

#include "core/common.hpp"
#include "core/ident/regressor.hpp"
#include "core/model/armarkov_model.hpp"

namespace armpc::ident {

struct LeastSquaresOptions {
  RegressorOptions regressor;
  /// Two-sided level of the confidence bounds (4.44), in (0, 1).
  double confidence_level = 0.95;
  /// A pivot |R_jj| below rank_tolerance * |R_00| of the column-equilibrated regressor counts
  /// as zero (rank deficiency).
  double rank_tolerance = 1e-10;

  Validation validate() const;
};

struct LeastSquaresResult {
  ArmarkovModel model;
  Matrix weights;  ///< W (ny x p), (2.21)/(2.33)
  RegressorLayout layout;
  Eigen::Index samples = 0;  ///< regression rows N used (samples first_sample .. end)
  Eigen::Index first_sample = 0;
  int parameters = 0;  ///< p per output row

  Matrix residuals;            ///< N x ny prediction errors eps(k) (2.25), row r is sample first_sample + r
  Vector sse;                  ///< per output, sum eps_i^2 (4.28)
  double loss = 0.0;           ///< J = (1/N) sum eps' eps (2.31) (the SISO (2.26) is half of this)
  Matrix residual_covariance;  ///< Lambda = eps' eps / (N - p), ny x ny (4.30 per output on the diagonal)
  Matrix information_inverse;  ///< (Phi' Phi)^-1, p x p (so cov of row i of W = Lambda_ii * this, 4.27)
  Matrix standard_errors;      ///< ny x p, sqrt(Lambda_ii C_jj)
  double t_quantile = 0.0;     ///< t_{alpha/2, N-p} used for the bounds (4.44)
  double confidence_level = 0.95;

  std::vector<Matrix> markov_standard_errors;  ///< per H_j (ny x nu); zero for a forced H_0
  std::vector<Matrix> markov_lower;            ///< H_j - t se (4.44)
  std::vector<Matrix> markov_upper;            ///< H_j + t se

  /// Covariance of row `output` of W (p x p): lambda_i^2 (Phi'Phi)^-1 (4.27, 4.30).
  Matrix parameter_covariance(int output) const;
};

/// ARMarkov LS on a record: Y (ny x N), U (nu x N). Throws DesignError on bad options or data,
/// too few samples, or a rank-deficient regressor; the message names a non-exciting input or
/// output when that is the cause, otherwise gives the rank and the size.
LeastSquaresResult estimate_armarkov(const Matrix& outputs, const Matrix& inputs, const LeastSquaresOptions& options);

/// The same solve on a regression already built (e.g. from prefiltered data).
LeastSquaresResult solve_regression(const Regression& regression, const LeastSquaresOptions& options);

/// Rows x ny fitted values Phi W' of a regression under weights W.
Matrix regression_prediction(const Regression& regression, const Matrix& weights);

/// Quantile of Student's t distribution with `dof` degrees of freedom: t with P(T <= t) = p.
double student_t_quantile(double p, double dof);
/// Its distribution function P(T <= t).
double student_t_cdf(double t, double dof);

}  // namespace armpc::ident
