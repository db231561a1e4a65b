// The ARMarkov regressor (thesis 2.19, MIMO 2.30) and its differenced type-I form (6.4).
//
//   y(k) = W phi(k) + e(k),   W = [-A_1 .. -A_n, H_0 .. H_{mu-1}, B_1 .. B_n]      (2.20), (2.21)
//   phi(k) = [y(k-mu)' .. y(k-mu-n+1)', u(k)' .. u(k-mu-n+1)']'                     (2.30)
//
// H_0 multiplies u(k): a sampled plant with its hold has none, so by default H_0 is forced to
// zero and u(k) is left out of phi. In the type-I form (6.4) every entry of phi and the target
// are differenced (Delta = 1 - z^-1) and y(k-1) enters with the fixed coefficient 1 (6.6):
//   Delta y(k) = W phi_Delta(k) + e(k)   <=>   y(k) = y(k-1) + W phi_Delta(k) + e(k).
// Data: one row per signal, one column per sample (Y: ny x N, U: nu x N).
#pragma once

#include "core/common.hpp"
#include "core/model/armarkov_model.hpp"

namespace armpc::ident {

struct RegressorOptions {
  int mu = 1;                        ///< Markov blocks H_0 .. H_{mu-1} (mu = 1: ARX)
  int n = 0;                         ///< residual order (n = 0: truncated FIR)
  bool type_I = false;               ///< differenced form (6.4) for data with steps / trends
  bool include_feedthrough = false;  ///< estimate H_0; default forces H_0 = 0 (sampled plants)

  Validation validate() const;
};

/// Where each block of W sits in phi (columns of the regressor matrix).
struct RegressorLayout {
  int ny = 0, nu = 0, mu = 1, n = 0;
  bool include_feedthrough = false;
  bool type_I = false;

  static RegressorLayout of(const RegressorOptions& options, int ny, int nu);
  /// Number of parameters per output row: n ny + (mu + n - [H_0 forced]) nu.
  int parameters() const;
  /// Longest lag in phi: mu + n - 1 (the memory of the model).
  int memory() const { return mu + n - 1; }
  /// First sample k whose regressor is fully inside the data (one later in the type-I form).
  int first_sample() const { return memory() + (type_I ? 1 : 0); }
  /// Smallest input lag in phi: 0 when H_0 is estimated, else 1.
  int first_input_lag() const { return include_feedthrough ? 0 : 1; }
  /// Column of the first entry of y(k - mu - j + 1), j = 1..n (block A_j).
  int output_block_column(int j) const { return (j - 1) * ny; }
  /// Column of the first entry of u(k - lag), lag = first_input_lag() .. memory()
  /// (lag < mu: H_lag; lag >= mu: B_{lag - mu + 1}).
  int input_block_column(int lag) const { return n * ny + (lag - first_input_lag()) * nu; }
};

/// The stacked regression Phi theta = T over samples first_sample .. N-1: row r of
/// `regressors` is phi(first_sample + r)', row r of `targets` is y(first_sample + r)'
/// (Delta y in the type-I form). W' = theta, so W = solution'.
struct Regression {
  Matrix regressors;  ///< rows x p
  Matrix targets;     ///< rows x ny
  Eigen::Index first_sample = 0;
  RegressorLayout layout;
};

/// Differenced signals Delta x(k) = x(k) - x(k-1); column 0 is set to zero (not used by the
/// type-I regression, which starts one sample later).
Matrix difference(const Matrix& signals);

/// Builds the regression after check_data(); throws DesignError for bad options, NaN/Inf
/// (naming signal and sample), mismatched lengths, or too few samples for the regressor
/// (fewer rows than parameters + 1).
Regression build_regression(const Matrix& outputs, const Matrix& inputs, const RegressorOptions& options);

/// phi(k) from signals that are already in the regression's variables (differenced for the
/// type-I form); k >= layout.memory(). Writes into `phi` (size p), allocates nothing.
void fill_regressor(const Eigen::Ref<const Matrix>& outputs, const Eigen::Ref<const Matrix>& inputs, Eigen::Index k,
                    const RegressorLayout& layout, Eigen::Ref<Vector> phi);

/// W (ny x p) -> ArmarkovModel (H_0 = 0 when forced); the inverse of weights_from_model.
ArmarkovModel model_from_weights(const Matrix& weights, const RegressorLayout& layout);
/// ArmarkovModel -> W (ny x p); throws DesignError when the model's dimensions differ from the
/// layout or H_0 != 0 while the layout forces it to zero.
Matrix weights_from_model(const ArmarkovModel& model, const RegressorLayout& layout);

/// Human-readable name of regressor column c ("y2(k-10)", "u1(k-3)", "Delta u1(k)").
std::string regressor_column_name(const RegressorLayout& layout, int column);

}  // namespace armpc::ident
