// Models in configuration files, in three forms (docs/configuration.md):
//   (a) ARMarkov parameters:   markov: [H_0 ..], ar: [A_1 ..], input: [B_1 ..]
//   (b) a transfer function:   transfer_function: <channel or rows of channels>, mu, n (or auto),
//       converted exactly (armarkov_from_transfer_matrix); continuous channels by ZOH first
// with measured disturbances (feed-forward) as disturbance_markov/disturbance_input blocks in
// (a) and the model file, disturbance_transfer_function in (b);
//   (c) a model file:          model_file: path.yaml (the format armpc identify writes)
// and the model file itself: read_model_file / write_model_file.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "config/config_node.hpp"
#include "core/ident/model_metadata.hpp"
#include "core/model/armarkov_model.hpp"
#include "core/model/realization.hpp"
#include "core/model/transfer_function.hpp"

namespace armpc::config {

/// What a model file carries besides the blocks: names, Ts, description, noise model and
/// realization (the trends and scales of the type are the identification's, not written).
using ModelMetadata = ident::ModelMetadata;

/// The `format` value model files carry.
inline constexpr const char* kModelFileFormat = "armpc-model-1";

struct ModelFile {
  ArmarkovModel model;
  ModelMetadata metadata;
};

/// A model as a configuration gave it.
enum class ModelForm { markov, transfer_function, model_file };
const char* to_string(ModelForm f);

struct ModelConfig {
  ArmarkovModel model;
  ModelForm form = ModelForm::markov;
  bool from_realization =
      false;  ///< model_file with `use: realization`: the model is its realization's exact ARMarkov form
  TransferMatrix transfer_function;  ///< the transfer matrix converted (form transfer_function only)
  /// The measured disturbances' paths (ny x nd) converted with it (disturbance_transfer_function; nd 0: none).
  TransferMatrix disturbance_transfer_function;
  ModelMetadata metadata;  ///< from the model file (form model_file only); else empty
  std::string model_file;  ///< resolved path (form model_file only)
};

/// One channel, a single channel mapping (1x1), a list of channels (one row), or a list of rows
/// of channels. Continuous channels (num_s/den_s) are discretized with sample_time by ZOH.
TransferMatrix parse_transfer_matrix(const ConfigNode& node, double sample_time);

/// `disturbance_transfer_function`: the measured disturbances' paths to the ny outputs (a row of
/// channels per output, a channel per disturbance; a single output may give one row).
TransferMatrix parse_disturbance_paths(const ConfigNode& node, double sample_time, int ny);

/// The plant of a simulation file given as `model_file: path` (relative to the node's file): the
/// model file's realization as a transfer matrix; ConfigError when it has none or its sample
/// time differs from `sample_time`.
TransferMatrix parse_realization_plant(const ConfigNode& model_file, double sample_time);

/// The `model` mapping in any of the three forms. `sample_time` discretizes continuous channels and
/// must match a model file's. `same_as_plant`, when given, is what `transfer_function:
/// same_as_plant` refers to (simulation files); otherwise that value is an error.
ModelConfig parse_model(const ConfigNode& node, double sample_time, const TransferMatrix* same_as_plant = nullptr);

/// Parse a model file (ConfigError with file:line: key on anything wrong).
ModelFile read_model_file(const std::string& path);
ModelFile parse_model_file(const ConfigNode& root);

/// Write `model` in the model-file format; numbers are written so that they read back exactly.
/// Throws DesignError when the model or metadata is inconsistent, std::runtime_error when the
/// file cannot be written.
void write_model_file(const std::string& path, const ArmarkovModel& model, const ModelMetadata& metadata);
std::string format_model_file(const ArmarkovModel& model, const ModelMetadata& metadata);

/// Why the model cannot be controlled at all (an input that moves no output, an output no input
/// moves: the model identified from a stuck sensor, `markov: [[[0]], [[0]]]`); nullopt otherwise.
std::optional<std::string> inert_signal(const ArmarkovModel& model);

/// Shortest decimal text that reads back as exactly `v` (YAML spelling .inf / -.inf / .nan).
std::string format_number(double v);

}  // namespace armpc::config
