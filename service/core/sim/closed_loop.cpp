#include "core/sim/closed_loop.hpp"

namespace armpc::sim {

Validation ClosedLoopScenario::validate() const {
  if (auto e = plant.validate()) return "plant: " + *e;
  if (auto e = loop.validate()) return e;
  if (plant.ny != loop.model.ny() || plant.nu != loop.model.nu())
    return "plant is " + std::to_string(plant.ny) + "x" + std::to_string(plant.nu) + " but the model is " +
           std::to_string(loop.model.ny()) + "x" + std::to_string(loop.model.nu());
  if (samples < 1) return std::string("samples must be >= 1");
  if (u0.size() && u0.size() != plant.nu) return std::string("u0 must have nu entries");
  for (const auto& [k, r] : setpoint.points)
    if (r.size() != plant.ny) return "setpoint at k = " + std::to_string(k) + " must have ny entries";
  for (const auto& [k, a] : alpha.points)
    if (!(a >= 0.0 && a <= 1.0)) return "alpha at k = " + std::to_string(k) + " must be in [0, 1]";
  for (const auto& [k, a] : failsafe.points)
    if (!(a >= 0.0 && a <= 1.0)) return "failsafe at k = " + std::to_string(k) + " must be in [0, 1]";
  return std::nullopt;
}

ClosedLoopTrace run_closed_loop(const ClosedLoopScenario& s) {
  if (auto e = s.validate()) throw DesignError(*e);
  const int ny = s.plant.ny, nu = s.plant.nu;
  TransferFunctionPlant plant(s.plant, s.disturbances, s.noise, s.seed);
  LoopController loop(s.loop);
  const Vector u0 = s.u0.size() ? s.u0 : Vector::Zero(nu);
  plant.reset(u0);
  loop.reset(plant.measure(), u0);
  ClosedLoopTrace tr;
  tr.r.resize(ny, s.samples);
  tr.y.resize(ny, s.samples);
  tr.u.resize(nu, s.samples);
  tr.du.resize(nu, s.samples);
  const Vector zero_r = Vector::Zero(ny);
  // With a preview the controller sees the schedule ahead, r(k+1..k+N); without, r(k) held.
  Vector preview(loop.reference_steps() * ny);
  for (long k = 0; k < s.samples; ++k) {
    const Vector& y = plant.measure();
    const Vector r = s.setpoint.at(k, zero_r);
    const double a = s.alpha.at(k, 0.0), fs = s.failsafe.at(k, 0.0);
    if (s.loop.reference_preview)
      for (int t = 0; t < loop.reference_steps(); ++t) preview.segment(t * ny, ny) = s.setpoint.at(k + 1 + t, zero_r);
    const LoopMove& mv = loop.step(y, plant.applied_input(), s.loop.reference_preview ? preview : r, a, fs);
    tr.k.push_back(k);
    tr.r.col(k) = r;
    tr.y.col(k) = y;
    tr.u.col(k) = mv.u;
    tr.du.col(k) = mv.du;
    tr.alpha.push_back(a);
    tr.failsafe.push_back(fs);
    tr.reports.push_back(mv.reports);
    plant.apply(mv.u);
  }
  return tr;
}

}  // namespace armpc::sim
