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
  const int nd = loop.model.nd();
  if (nd == 0) {
    if (!measured_disturbances.empty() || measured_disturbance_samples.size())
      return std::string("measured disturbances given but the model has none (no disturbance blocks)");
    return std::nullopt;
  }
  if (disturbance_paths.ny != plant.ny || disturbance_paths.nu != nd)
    return "the model has " + std::to_string(nd) + " measured disturbance(s): the plant needs " +
           std::to_string(plant.ny) + "x" + std::to_string(nd) + " disturbance paths, got " +
           std::to_string(disturbance_paths.ny) + "x" + std::to_string(disturbance_paths.nu);
  if (auto e = disturbance_paths.validate()) return "disturbance paths: " + *e;
  for (const auto& d : measured_disturbances)
    if (d.output < 0 || d.output >= nd)
      return "measured disturbance index " + std::to_string(d.output + 1) + " out of range";
  if (measured_disturbance_samples.size() && measured_disturbance_samples.rows() != nd)
    return "measured-disturbance samples need " + std::to_string(nd) + " rows";
  if (!measured_disturbance_samples.allFinite()) return std::string("measured-disturbance samples must be finite");
  return std::nullopt;
}

Vector ClosedLoopScenario::measured_disturbance(long k) const {
  Vector d = Vector::Zero(loop.model.nd());
  if (measured_disturbance_samples.cols() > 0)
    d = measured_disturbance_samples.col(std::min<Eigen::Index>(k, measured_disturbance_samples.cols() - 1));
  for (const auto& s : measured_disturbances) d(s.output) += s.value(k);
  return d;
}

ClosedLoopTrace run_closed_loop(const ClosedLoopScenario& s) {
  if (auto e = s.validate()) throw DesignError(*e);
  const int ny = s.plant.ny, nu = s.plant.nu;
  TransferFunctionPlant plant(s.plant, s.disturbances, s.noise, s.seed);
  LoopController loop(s.loop);
  const int nd = s.loop.model.nd();
  if (nd) plant.set_disturbance_paths(s.disturbance_paths);
  const Vector u0 = s.u0.size() ? s.u0 : Vector::Zero(nu);
  // What the controller is told of d: the measurement, or (without feed-forward) nothing.
  auto told = [&](const Vector& d) { return s.feed_forward ? d : Vector::Zero(nd); };
  if (nd) plant.set_measured_disturbance(s.measured_disturbance(0));
  plant.reset(u0);
  loop.reset(plant.measure(), u0, told(plant.measured_disturbance()));
  ClosedLoopTrace tr;
  tr.r.resize(ny, s.samples);
  tr.y.resize(ny, s.samples);
  tr.u.resize(nu, s.samples);
  tr.du.resize(nu, s.samples);
  tr.d.resize(nd, s.samples);
  const Vector zero_r = Vector::Zero(ny);
  // With a preview the controller sees the schedule ahead, r(k+1..k+N); without, r(k) held.
  Vector preview(loop.reference_steps() * ny);
  for (long k = 0; k < s.samples; ++k) {
    if (nd && k > 0) plant.set_measured_disturbance(s.measured_disturbance(k));
    const Vector& y = plant.measure();
    const Vector d = told(plant.measured_disturbance());
    const Vector r = s.setpoint.at(k, zero_r);
    const double a = s.alpha.at(k, 0.0), fs = s.failsafe.at(k, 0.0);
    if (s.loop.reference_preview)
      for (int t = 0; t < loop.reference_steps(); ++t) preview.segment(t * ny, ny) = s.setpoint.at(k + 1 + t, zero_r);
    const LoopMove& mv = loop.step(y, plant.applied_input(), d, s.loop.reference_preview ? preview : r, a, fs);
    tr.k.push_back(k);
    tr.r.col(k) = r;
    tr.y.col(k) = y;
    tr.u.col(k) = mv.u;
    tr.du.col(k) = mv.du;
    tr.d.col(k) = plant.measured_disturbance();
    tr.alpha.push_back(a);
    tr.failsafe.push_back(fs);
    tr.reports.push_back(mv.reports);
    plant.apply(mv.u);
  }
  return tr;
}

}  // namespace armpc::sim
