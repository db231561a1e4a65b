// An identified model with everything needed to use it on the plant's signals, as one plain
// struct: the offline tool writes it out (YAML), the service reads it back. No I/O here.
//
// Units: the model relates scaled deviation variables, y_s = (y - trend_y) ./ output_scale and
// u_s = (u - trend_u) ./ input_scale. to_engineering_units() turns it into a model of the
// deviations in plant units (H_j -> Sy H_j Su^-1, A_j -> Sy A_j Sy^-1, B_j -> Sy B_j Su^-1).
#pragma once

#include <string>
#include <vector>

#include "core/common.hpp"
#include "core/ident/data.hpp"
#include "core/ident/disturbance.hpp"
#include "core/ident/fit.hpp"
#include "core/ident/least_squares.hpp"
#include "core/ident/model_metadata.hpp"
#include "core/model/armarkov_model.hpp"

namespace armpc::ident {

struct IdentificationStatistics {
  std::string method;  ///< "armarkov-ls", "armarkov-ls+C (7.2)", "audi", "rls"
  int mu = 1, n = 0;
  bool type_I = false;
  bool include_feedthrough = false;
  Eigen::Index samples = 0;    ///< regression rows used
  double loss = 0.0;           ///< J (2.31)
  Matrix residual_covariance;  ///< ny x ny (4.30)
  double confidence_level = 0.95;
  double t_quantile = 0.0;
  std::vector<Matrix> markov_standard_errors;                                       ///< per H_j
  std::vector<Polynomial> c_polynomials;                                            ///< per output; empty: C = 1
  Vector train_prediction_nrmse_percent, train_simulation_nrmse_percent;            ///< empty when not evaluated
  Vector validation_prediction_nrmse_percent, validation_simulation_nrmse_percent;  ///< empty when not evaluated
};

struct IdentifiedModel {
  ArmarkovModel model;
  std::vector<std::string> input_names, output_names;
  double sample_time = 1.0;          ///< Ts in seconds
  Trend input_trend, output_trend;   ///< removed before identification (offset + slope k)
  Vector input_scale, output_scale;  ///< divided out after detrending (ones when unscaled)
  IdentificationStatistics statistics;

  /// Sizes agree with the model, names unique and non-empty, Ts > 0, scales > 0 and finite.
  Validation validate() const;
};

// ModelMetadata (core/ident/model_metadata.hpp): what the data went through before
// identification, and what to call the signals; the identification reads its names, Ts,
// trends and scales.

/// Throws DesignError when the metadata do not fit the model (counts, Ts, scales).
IdentifiedModel make_identified_model(const LeastSquaresResult& fit, const ModelMetadata& meta);
IdentifiedModel make_identified_model(const DisturbanceModelResult& fit, const ModelMetadata& meta);

/// Records training / validation fit figures in the statistics.
void record_fit(IdentifiedModel& identified, const FitReport& train, const FitReport& validation);

/// The model of the deviations in plant units: y - trend_y = G_eng (u - trend_u).
ArmarkovModel to_engineering_units(const ArmarkovModel& scaled, const Vector& output_scale, const Vector& input_scale);

}  // namespace armpc::ident
