#include "core/analysis/loop_analysis.hpp"

#include <cmath>

#include "core/analysis/response_metrics.hpp"

namespace armpc::analysis {

std::vector<LoopMatrices> controller_loops(const sim::ClosedLoopScenario& scenario) {
  if (auto e = scenario.validate()) throw DesignError(*e);
  const Realization plant = plant_realization(scenario.plant);
  std::vector<LoopMatrices> loops;
  for (const ControllerTuning& t : scenario.loop.controllers)
    loops.push_back(loop_matrices(plant, scenario.loop.model, ControllerDesign(scenario.loop.model, t)));
  return loops;
}

SimulatedPerformance simulated_performance(const sim::ClosedLoopScenario& scenario, double alpha,
                                           double cost_input_weight) {
  sim::ClosedLoopScenario s = scenario;
  s.alpha.points = {{0, alpha}};
  s.failsafe.points.clear();
  const sim::ClosedLoopTrace tr = sim::run_closed_loop(s);
  SimulatedPerformance p;
  p.finite = tr.y.allFinite() && tr.u.allFinite();
  p.cost_j = performance_cost(tr.r, tr.y, tr.u, cost_input_weight);
  p.var_u = row_variance(tr.u).sum();
  p.var_du = row_variance(tr.du).sum();
  std::vector<long> boundaries;
  for (const auto& d : s.disturbances) boundaries.push_back(d.start);
  const Vector r_before = Vector::Zero(s.plant.ny);
  const auto steps = setpoint_step_metrics(tr.r, tr.y, boundaries, &r_before);
  if (!steps.empty()) {
    p.rise_time = steps.front().rise_time;
    p.settling_time = steps.front().settling_time;
    p.overshoot_percent = steps.front().overshoot_percent;
  }
  return p;
}

std::vector<AlphaSweepPoint> alpha_sweep(const sim::ClosedLoopScenario& scenario, const AlphaSweepOptions& o) {
  if (scenario.loop.controllers.size() < 2) throw DesignError("alpha sweep: the loop needs two controllers");
  const std::vector<LoopMatrices> loops = controller_loops(scenario);
  std::vector<AlphaSweepPoint> sweep;
  const int n = std::max(2, o.points);
  for (int i = 0; i < n; ++i) {
    AlphaSweepPoint p;
    p.alpha = double(i) / double(n - 1);
    const LoopMatrices l = blended_loop(loops[0], loops[1], p.alpha);  // K_a (11.3)
    p.spectral_radius = spectral_radius(l.a_cl);
    p.rho_rb = robustness_bound(l, Mismatch::unstructured, o.frequency);
    p.rho_rb_thesis = robustness_bound(l.a_cl_thesis, o.frequency);
    p.rho_gain = robustness_bound(l, Mismatch::gain, o.frequency);
    if (p.spectral_radius < 1.0) p.variances = closed_loop_variances(l, o.noise);
    if (o.simulate) p.simulated = simulated_performance(scenario, p.alpha, o.cost_input_weight);
    sweep.push_back(std::move(p));
  }
  return sweep;
}

std::vector<SteadyStateWeightPoint> steady_state_weight_sweep(const sim::ClosedLoopScenario& scenario,
                                                              const std::vector<double>& gamma_inf,
                                                              const SteadyStateWeightSweepOptions& o) {
  if (auto e = scenario.validate()) throw DesignError(*e);
  if (o.controller >= scenario.loop.controllers.size())
    throw DesignError("steady-state weight sweep: the loop has no controller " + std::to_string(o.controller));
  const Realization plant = plant_realization(scenario.plant);
  std::vector<SteadyStateWeightPoint> sweep;
  for (double g : gamma_inf) {
    if (!(g >= 0.0) || !std::isfinite(g))
      throw DesignError("steady-state weight sweep: gamma_inf must be finite and >= 0, got " + std::to_string(g));
    ControllerTuning t = scenario.loop.controllers[o.controller];
    t.steady_state_weight = g;
    t.steady_state_weight_2 = -1.0;  // gamma_inf2 = gamma_inf
    const LoopMatrices l = loop_matrices(plant, scenario.loop.model, ControllerDesign(scenario.loop.model, t));
    SteadyStateWeightPoint p;
    p.gamma_inf = g;
    p.spectral_radius = spectral_radius(l.a_cl);
    p.rho_rb = robustness_bound(l.a_cl, o.frequency);
    p.rho_rb_thesis = robustness_bound(l.a_cl_thesis, o.frequency);
    if (o.simulate) {
      sim::ClosedLoopScenario alone = scenario;
      alone.loop.controllers = {t};
      p.simulated = simulated_performance(alone, 0.0, o.cost_input_weight);
    }
    sweep.push_back(std::move(p));
  }
  return sweep;
}

}  // namespace armpc::analysis
