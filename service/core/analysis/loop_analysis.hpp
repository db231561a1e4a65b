// Analysis of a configured loop (a closed-loop scenario): each controller's closed loop with the
// true plant, the alpha sweep between controllers 0 and 1 (performance and robustness per alpha,
// Figures 11.5 and 11.6), and closed-loop performance from simulation (response metrics, J 6.35).
// The matrices describe the unconstrained law (the loop's finite limits, if any, act only in the
// simulation).
#pragma once

#include <optional>

#include "core/analysis/lqg_benchmark.hpp"
#include "core/sim/closed_loop.hpp"

namespace armpc::analysis {

/// Each controller's loop with the scenario's plant (its minimal realization) and the deadbeat
/// observer of the controller model, in the order of scenario.loop.controllers.
std::vector<LoopMatrices> controller_loops(const sim::ClosedLoopScenario& scenario);

/// Performance from a simulation of the scenario at a constant alpha (fail-safe weight 0).
struct SimulatedPerformance {
  double cost_j = 0.0;                ///< J (6.35) with the given input weight
  std::optional<double> rise_time;    ///< of the first setpoint step (samples)
  std::optional<long> settling_time;  ///< of the first setpoint step (samples, 2 % band)
  double overshoot_percent = 0.0;     ///< of the first setpoint step
  double var_u = 0.0, var_du = 0.0;   ///< over the run, summed over inputs
  bool finite = true;
};
SimulatedPerformance simulated_performance(const sim::ClosedLoopScenario& scenario, double alpha,
                                           double cost_input_weight);

struct AlphaSweepOptions {
  int points = 11;  ///< alpha on [0, 1]
  NoiseModel noise;
  FrequencyGridOptions frequency;
  double cost_input_weight = 0.0;  ///< lambda of J (6.35)
  bool simulate = true;            ///< also run the scenario at every alpha
};

struct AlphaSweepPoint {
  double alpha = 0.0;
  double spectral_radius = 0.0;
  RobustnessBound rho_rb;                  ///< unstructured (10.41), plant coordinates (a_cl)
  RobustnessBound rho_rb_thesis;           ///< unstructured (10.41), thesis coordinates (a_cl_thesis, 10.43)
  RobustnessBound rho_gain;                ///< gain mismatch (Table 10.2)
  std::optional<LoopVariances> variances;  ///< empty when the blended loop is unstable
  std::optional<SimulatedPerformance> simulated;
};

/// The sweep over alpha between controllers 0 and 1 of the scenario (needs two or more).
std::vector<AlphaSweepPoint> alpha_sweep(const sim::ClosedLoopScenario& scenario, const AlphaSweepOptions& options);

struct SteadyStateWeightSweepOptions {
  std::size_t controller = 0;  ///< the controller of the scenario that is redesigned
  FrequencyGridOptions frequency;
  double cost_input_weight = 0.0;  ///< lambda of J (6.35)
  bool simulate = true;            ///< also run the scenario with that controller alone
};

struct SteadyStateWeightPoint {
  double gamma_inf = 0.0;
  double spectral_radius = 0.0;   ///< of the loop with the plant (a_cl)
  RobustnessBound rho_rb;         ///< (10.41) in plant coordinates (a_cl)
  RobustnessBound rho_rb_thesis;  ///< (10.41) in the thesis' coordinates (a_cl_thesis, 10.43)
  std::optional<SimulatedPerformance> simulated;
};

/// One controller redesigned at each steady-state weight gamma_inf (gamma_inf2 = gamma_inf, full
/// weighting 8.65), the rest of its tuning kept: the robustness bound in both coordinates, as in
/// Example 11.2 / Table 11.1.
std::vector<SteadyStateWeightPoint> steady_state_weight_sweep(const sim::ClosedLoopScenario& scenario,
                                                              const std::vector<double>& gamma_inf,
                                                              const SteadyStateWeightSweepOptions& options = {});

}  // namespace armpc::analysis
