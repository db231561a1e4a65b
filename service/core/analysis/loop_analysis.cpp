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
    p.rho_gain = robustness_bound(l, Mismatch::gain, o.frequency);
    if (p.spectral_radius < 1.0) p.variances = closed_loop_variances(l, o.noise);
    if (o.simulate) p.simulated = simulated_performance(scenario, p.alpha, o.cost_input_weight);
    sweep.push_back(std::move(p));
  }
  return sweep;
}

}  // namespace armpc::analysis
