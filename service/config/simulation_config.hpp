// Simulation files for `armpc simulate`: a transfer-function plant, a model and 1-3 controllers
// (the same keys as a loop), schedules for setpoint, alpha and fail-safe weight, disturbances
// and noise. docs/configuration.md lists every key.
#pragma once

#include <string>
#include <vector>

#include "config/loop_config.hpp"
#include "core/sim/closed_loop.hpp"

namespace armpc::config {

struct SimulationConfig {
  std::string file;  ///< the file it was read from
  std::string description;
  double sample_time = 0.0;          ///< Ts
  sim::ClosedLoopScenario scenario;  ///< validated; ready for run_closed_loop
  ModelConfig model;                 ///< how the controller model was given
  /// lambda of the performance cost J (6.35): J = sum (r-y)'(r-y) + lambda u'u. Default 0.
  double cost_input_weight = 0.0;
  /// Where the controllers are: a design that fails when the simulation runs is refused there.
  SourceLocation controllers_source;
};

/// Every check the file's keys need on their own and together; the loop is not designed here
/// (that happens once, where it runs: run_simulation).
SimulationConfig parse_simulation(const ConfigNode& root);
SimulationConfig load_simulation(const std::string& path);
/// run_closed_loop on the scenario, which designs its loop once; a design that fails is a
/// ConfigError at the file's controllers ("the controller design failed: ...").
sim::ClosedLoopTrace run_simulation(const SimulationConfig& sc);

/// Event schedules: a constant, or a list of {k, <value_key>} entries with strictly increasing k
/// in [0, samples).
sim::Schedule<double> parse_scalar_schedule(const ConfigNode& node, const char* value_key, double min, double max,
                                            long samples);
sim::Schedule<Vector> parse_vector_schedule(const ConfigNode& node, const char* value_key, int size,
                                            const std::string& what, long samples);

}  // namespace armpc::config
