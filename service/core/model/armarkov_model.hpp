// The MIMO ARMarkov model (thesis 2.18, 2.29; docs/design.md section 4):
//
//   y(k) = - sum_{j=1..n} A_j y(k-mu-j+1) + sum_{j=0..mu-1} H_j u(k-j) + sum_{j=1..n} B_j u(k-mu-j+1)
//
// so the regressor is (2.19)/(2.30): [y(k-mu) .. y(k-mu-n+1), u(k) .. u(k-mu-n+1)]. mu Markov
// blocks carry the fast dynamics exactly; the order-n residual carries the slow tail. mu = 1 is
// ARX (GPC), n = 0 is a truncated FIR (DMC).
//
// Measured disturbances d (nd of them, feed-forward) enter like inputs, with blocks of their own
// on the same lags: + sum_{j=0..mu-1} Hd_j d(k-j) + sum_{j=1..n} Bd_j d(k-mu-j+1). d(k) is
// measured with y(k), so Hd_0 (a disturbance acting within the sample) is allowed.
#pragma once

#include "core/common.hpp"

namespace armpc {

struct ArmarkovModel {
  std::vector<Matrix> markov_blocks;  ///< H_0 .. H_{mu-1}, each ny x nu (H_0: direct feedthrough)
  std::vector<Matrix> ar_blocks;      ///< A_1 .. A_n, each ny x ny (residual denominator)
  std::vector<Matrix> input_blocks;   ///< B_1 .. B_n, each ny x nu (residual numerator)
  /// Measured disturbances (empty: none): Hd_0 .. Hd_{mu-1} and Bd_1 .. Bd_n, each ny x nd.
  std::vector<Matrix> disturbance_markov_blocks;
  std::vector<Matrix> disturbance_input_blocks;

  int ny() const { return markov_blocks.empty() ? 0 : static_cast<int>(markov_blocks[0].rows()); }
  int nu() const { return markov_blocks.empty() ? 0 : static_cast<int>(markov_blocks[0].cols()); }
  int mu() const { return static_cast<int>(markov_blocks.size()); }
  int n() const { return static_cast<int>(ar_blocks.size()); }
  /// Number of measured disturbances (0: none).
  int nd() const {
    return disturbance_markov_blocks.empty() ? 0 : static_cast<int>(disturbance_markov_blocks[0].cols());
  }

  /// Lag of the output multiplied by A_j (j = 1..n): y(k - output_lag(j)).
  int output_lag(int j) const { return mu() + j - 1; }
  /// Lag of the input multiplied by B_j (j = 1..n): u(k - input_lag(j)).
  int input_lag(int j) const { return mu() + j - 1; }
  /// Longest lag the model looks back on (outputs and inputs).
  int memory() const { return mu() + n() - 1; }

  /// Dimensions and finiteness; empty when the model can be used.
  Validation validate() const;
  /// True when H_0 != 0 (a controller design must reject it: the move could not be computed
  /// before the output it affects is measured).
  bool has_feedthrough(double tol = 0.0) const;
};

/// Impulse response blocks h_0 .. h_{length-1} (ny x nu each): the first mu are the Markov
/// blocks, the rest come from running the model (2.12).
std::vector<Matrix> impulse_response(const ArmarkovModel& model, int length);

/// Step response blocks S_0 .. S_{length-1}, S_i = sum_{j<=i} h_j (6.14).
std::vector<Matrix> step_response(const ArmarkovModel& model, int length);

/// How far the model is from integrating: sigma_min(I + sum A_j) / (1 + sum ||A_j||_2), a
/// relative measure that is 0 when A(z^-1) has a root at z = 1 (a pole at z = 1: no steady state)
/// and round-off small (~1e-16) for an integrator sampled in floating point.
double steady_state_conditioning(const ArmarkovModel& model);
/// Below this conditioning the steady state is treated as singular (an integrating output);
/// a slow stable pole at z = 1 - eps has a conditioning of about eps / (1 + sum ||A_j||).
inline constexpr double kSingularSteadyState = 1e-9;
/// True when the model has no usable steady state (conditioning below kSingularSteadyState).
bool has_singular_steady_state(const ArmarkovModel& model);

/// Steady-state gain from the integrator-free state-space form, (8.60)-(8.61):
/// H (I - Phi_1)^{-1} theta_1 (sign convention of this code: G(1) = H (I - Phi)^{-1} theta).
Matrix steady_state_gain_state_space(const ArmarkovModel& model);

/// Steady-state gain from the transfer function at z = 1, (8.62):
/// (I + sum A_j)^{-1} (sum H_j + sum B_j). Both forms throw DesignError when the steady state is
/// singular or nearly so (has_singular_steady_state).
Matrix steady_state_gain(const ArmarkovModel& model);

/// Output of the model over an input sequence (columns are samples), zero initial conditions.
Matrix simulate(const ArmarkovModel& model, const Matrix& inputs);
/// The same driven also by the measured disturbances (nd rows, as many columns as inputs).
Matrix simulate(const ArmarkovModel& model, const Matrix& inputs, const Matrix& disturbances);

/// A model of y from [u; d] (nu + nd input columns, e.g. identified with the disturbances as
/// extra exogenous inputs, or converted from one transfer matrix) split into the input blocks of
/// the first `nu` columns and the measured-disturbance blocks of the rest.
ArmarkovModel split_measured_disturbances(const ArmarkovModel& joint, int nu);
/// The model of y from [u; d] as one input matrix (the inverse of split_measured_disturbances).
ArmarkovModel joint_inputs(const ArmarkovModel& model);

}  // namespace armpc
