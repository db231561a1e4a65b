// The disturbance (observer) polynomial C(z^-1) of the extended ARMarkov model (thesis 7.1):
//
//   y(k) = -sum A_j y(k-mu-j+1) + sum H_j u(k-j) + sum B_j u(k-mu-j+1) + C(z^-1)/D(z^-1) e(k)
//
// with D = Delta (type-I, regressor option type_I) or D = 1, by the prediction-error steps of
// 7.2, each output i with its own C_i (diagonal disturbance model):
//   step 1: LS of the model assuming white noise (C = 1);
//   step 2: the equation residual on the original data, w_i = C_i e_i (an MA process), gives
//           C_i by a pseudo-linear regression (Durbin / Hannan-Rissanen: a long AR fit gives
//           the innovations e^, then w(k) - e^(k) is regressed on e^(k-1) .. e^(k-nc));
//           roots outside the unit circle are reflected (same spectrum, stable 1/C);
//   step 3: the data are prefiltered by 1/C_i and the model re-estimated by LS (its residual
//           is then white when C_i is right);
//   step 4: steps 2-3 repeat until C and W change less than the tolerance.
#pragma once

#include "core/common.hpp"
#include "core/ident/least_squares.hpp"
#include "core/model/transfer_function.hpp"

namespace armpc::ident {

struct DisturbanceModelOptions {
  LeastSquaresOptions least_squares;  ///< regressor (mu, n, type_I, H_0) and LS settings
  int c_order = 1;                    ///< nc, degree of each C_i
  int max_iterations = 20;            ///< repetitions of steps 2-3
  double tolerance = 1e-6;            ///< on max |change| of C coefficients and of W / max|W|
  int long_ar_order = 0;              ///< AR order of the MA step's innovation estimate; 0: max(20, 5 nc)

  Validation validate() const;
};

struct DisturbanceModelResult {
  ArmarkovModel model;                          ///< plant part from the prefiltered LS of the last step
  Matrix weights;                               ///< W (ny x p)
  std::vector<Polynomial> c_polynomials;        ///< per output [1, c_1 .. c_nc], roots inside the unit circle
  std::vector<LeastSquaresResult> output_fits;  ///< per output: the last prefiltered LS (row i of W, statistics)
  Vector innovation_variance;                   ///< per output, variance of e^ (prefiltered residuals)
  int iterations = 0;
  bool converged = false;
  std::vector<double> loss_history;  ///< sum over outputs of the prefiltered loss per iteration (0: white-noise LS)
};

DisturbanceModelResult estimate_disturbance_model(const Matrix& outputs, const Matrix& inputs,
                                                  const DisturbanceModelOptions& options);

/// MA(order) polynomial [1, c_1 .. c_order] of a residual sequence w = C e by Durbin's method
/// (pseudo-linear regression on long-AR innovations); roots reflected into the unit circle.
Polynomial estimate_moving_average(const Vector& residual, int order, int long_ar_order = 0);

/// x / C(z^-1) row-wise with zero initial conditions: x_f(k) = x(k) - sum c_j x_f(k-j).
Matrix filter_inverse(const Polynomial& c, const Matrix& signals);

/// Reflect the roots of c (in z) with |z| > 1 to 1/conj(z) and pull |z| >= max_radius to it;
/// keeps c[0] = 1.
Polynomial minimum_phase(const Polynomial& c, double max_radius = 0.995);

}  // namespace armpc::ident
