// Fit and validation of an identified ARMarkov model on (held-out) data.
//
// - Prediction: the model's own predictor (2.24) with measured past outputs,
//     y^(k) = -sum A_j y(k-mu-j+1) + sum H_j u(k-j) + sum B_j u(k-mu-j+1)
//   (type-I form (6.9): y^(k) = y(k-1) + the same on differenced data). For mu = 1 this is the
//   one-step-ahead predictor; for mu > 1 it uses outputs no later than k - mu (the ARMarkov
//   regression is a mu-step-ahead predictor), exactly what the LS criterion (2.26) minimized.
// - Simulation (free run): the model driven by the measured inputs only, started from the
//   measured outputs over its memory; the model's own outputs feed back afterwards.
// Both are scored from the first sample whose regressor lies inside the data, per output:
//   NRMSE % = 100 ||y - y^|| / ||y - mean(y)||,   fit % = 100 - NRMSE % (MATLAB compare).
//
// Note: an ARMarkov denominator has mu - 1 extra roots that (nearly) cancel numerator zeros and
// may lie outside the unit circle for middle mu; a long free run of such a model grows like
// |z|^k. The report flags a run that left the finite range.
#pragma once

#include "core/common.hpp"
#include "core/model/armarkov_model.hpp"
#include "core/model/realization.hpp"

namespace armpc::ident {

struct FitOptions {
  bool type_I = false;  ///< the model relates differenced data (identified with type_I)

  Validation validate() const { return std::nullopt; }
};

struct FitReport {
  Eigen::Index first_sample = 0;  ///< scored samples are first_sample .. N-1
  Matrix prediction;              ///< ny x N; columns before first_sample are the measurements
  Matrix simulation;              ///< ny x N free run; same convention
  Vector prediction_nrmse_percent;
  Vector simulation_nrmse_percent;
  Vector prediction_fit_percent;
  Vector simulation_fit_percent;
  bool simulation_finite = true;  ///< false when the free run overflowed (see the note above)
};

/// Throws DesignError on a model that does not validate, dimensions that differ from the data,
/// NaN/Inf in the data (naming signal and sample) or too few samples for the model's memory.
FitReport evaluate_fit(const ArmarkovModel& model, const Matrix& outputs, const Matrix& inputs,
                       const FitOptions& options = {});

/// Free run of a state-space model of the plant from rest at sample 0 on the measured inputs:
/// columns before `first` are the measurements; a type-I model is anchored to the measured level
/// at sample first - 1 (the offset the differenced data do not see).
Matrix free_run(const Realization& plant, const Matrix& outputs, const Matrix& inputs, Eigen::Index first, bool type_I);

/// 100 ||y - y^|| / ||y - mean(y)|| per row over columns first .. end (infinity when y is
/// constant and y^ differs from it, 0 when both agree).
Vector nrmse_percent(const Matrix& measured, const Matrix& estimated, Eigen::Index first = 0);

}  // namespace armpc::ident
