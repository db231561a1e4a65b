// What a model carries besides its blocks: the signals' names, Ts, a description, the
// disturbance model, a minimal realization, and what the data went through before
// identification (trends removed, scales divided out). One type for the model file
// (config::read_model_file / write_model_file) and for the identification
// (make_identified_model).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "core/ident/data.hpp"
#include "core/model/realization.hpp"
#include "core/model/transfer_function.hpp"

namespace armpc::ident {

struct ModelMetadata {
  double sample_time = 0.0;               ///< Ts of the model, seconds (> 0 in a model file and an identified model)
  std::vector<std::string> input_names;   ///< nu names; empty means u1 .. u_nu
  std::vector<std::string> output_names;  ///< ny names; empty means y1 .. y_ny
  std::vector<std::string> disturbance_names;  ///< nd names of the measured disturbances; empty means d1 .. d_nd
  std::string description;                     ///< free text (e.g. how it was identified)
  /// Per output C_i(z^-1) = [1, c_1 .. c_nc] of the disturbance model (thesis 7.1); empty: C = 1.
  std::vector<Polynomial> noise_model;
  /// A minimal state-space model of the same plant (ERA from the identified Markov blocks, 9.9),
  /// for free-run simulation: it has none of the ARMarkov form's extra poles.
  std::optional<Realization> realization;
  /// Removed before identification (kNone / empty: nothing). Not in a model file: the model
  /// file's model is already in deviation variables of plant units.
  Trend input_trend, output_trend;
  Scaling input_scaling, output_scaling;  ///< divided out after detrending; empty scale: ones
};

}  // namespace armpc::ident
