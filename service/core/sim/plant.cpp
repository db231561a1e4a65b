#include "core/sim/plant.hpp"

#include <cmath>

namespace armpc::sim {

DifferenceEquation::DifferenceEquation(Polynomial numerator, Polynomial denominator)
    : b_(std::move(numerator)), a_(std::move(denominator)) {
  if (a_.empty() || a_[0] == 0.0) throw DesignError("difference equation: denominator must start nonzero");
  const double a0 = a_[0];
  for (double& v : a_) v /= a0;
  for (double& v : b_) v /= a0;
  u_hist_.assign(b_.size(), 0.0);
  y_hist_.assign(a_.size(), 0.0);
}

double DifferenceEquation::peek(double u) const {
  double y = b_.empty() ? 0.0 : b_[0] * u;
  for (std::size_t i = 1; i < b_.size(); ++i) y += b_[i] * u_hist_[i - 1];
  for (std::size_t i = 1; i < a_.size(); ++i) y -= a_[i] * y_hist_[i - 1];
  return y;
}

double DifferenceEquation::step(double u) {
  const double y = peek(u);
  for (std::size_t i = u_hist_.size(); i-- > 1;) u_hist_[i] = u_hist_[i - 1];
  if (!u_hist_.empty()) u_hist_[0] = u;
  for (std::size_t i = y_hist_.size(); i-- > 1;) y_hist_[i] = y_hist_[i - 1];
  if (!y_hist_.empty()) y_hist_[0] = y;
  return y;
}

void DifferenceEquation::reset(double u0, double y0) {
  std::fill(u_hist_.begin(), u_hist_.end(), u0);
  std::fill(y_hist_.begin(), y_hist_.end(), y0);
}

const char* to_string(DisturbanceShape s) { return name_in(kDisturbanceShapeNames, s, "unknown"); }

double OutputDisturbance::value(long k) const {
  if (k < start) return 0.0;
  switch (shape) {
    case DisturbanceShape::step: return amplitude;
    case DisturbanceShape::ramp: return amplitude * double(k - start);
    case DisturbanceShape::pulse: return k < start + duration ? amplitude : 0.0;
  }
  return 0.0;
}

TransferFunctionPlant::TransferFunctionPlant(TransferMatrix plant, std::vector<OutputDisturbance> disturbances,
                                             std::vector<NoiseSpec> noise, unsigned seed)
    : tm_(std::move(plant)), disturbances_(std::move(disturbances)), noise_specs_(std::move(noise)), rng_(seed) {
  if (auto e = tm_.validate()) throw DesignError("plant: " + *e);
  for (int i = 0; i < tm_.ny; ++i)
    for (int j = 0; j < tm_.nu; ++j) {
      const auto& ch = tm_.channel(i, j);
      const Polynomial b = ch.delayed_numerator();
      if (b[0] != 0.0)
        throw DesignError("plant: channel (" + std::to_string(i + 1) + "," + std::to_string(j + 1) +
                          ") has direct feedthrough; a sampled plant with its hold is strictly proper");
      channels_.emplace_back(b, ch.denominator);
    }
  for (const auto& d : disturbances_)
    if (d.output < 0 || d.output >= tm_.ny) throw DesignError("plant: disturbance output out of range");
  for (const auto& n : noise_specs_) {
    if (n.output < 0 || n.output >= tm_.ny) throw DesignError("plant: noise output out of range");
    if (!(n.variance >= 0.0)) throw DesignError("plant: noise variance must be >= 0");
    noise_filters_.emplace_back(n.numerator, n.denominator);
  }
  u_prev_ = Vector::Zero(tm_.nu);
  dm_.ny = tm_.ny;
  d_ = Vector::Zero(0);
  y_ = Vector::Zero(tm_.ny);
  y_det_ = Vector::Zero(tm_.ny);
}

namespace {
// Every channel of `tm` at rest under the constant inputs `level`: its output at the DC gain
// B(1)/A(1) times its input (0 for a channel with A(1) = 0, an integrator).
void reset_at_rest(const TransferMatrix& tm, std::vector<DifferenceEquation>& channels, const Vector& level) {
  for (int i = 0; i < tm.ny; ++i)
    for (int j = 0; j < tm.nu; ++j) {
      const auto& ch = tm.channel(i, j);
      double sb = 0, sa = 0;
      for (double v : ch.numerator) sb += v;
      for (double v : ch.denominator) sa += v;
      channels[static_cast<std::size_t>(i * tm.nu + j)].reset(level(j), sa != 0.0 ? sb / sa * level(j) : 0.0);
    }
}
}  // namespace

void TransferFunctionPlant::reset(const Vector& u0) {
  reset_at_rest(tm_, channels_, u0);
  reset_at_rest(dm_, d_channels_, d_);
  u_prev_ = u0;
  k_ = 0;
  measured_ = false;
}

void TransferFunctionPlant::set_disturbance_paths(TransferMatrix paths) {
  if (auto e = paths.validate()) throw DesignError("plant: measured-disturbance paths: " + *e);
  if (paths.ny != tm_.ny)
    throw DesignError("plant: measured-disturbance paths have " + std::to_string(paths.ny) + " outputs, the plant " +
                      std::to_string(tm_.ny));
  dm_ = std::move(paths);
  d_channels_.clear();
  for (int i = 0; i < dm_.ny; ++i)
    for (int j = 0; j < dm_.nu; ++j) {
      const auto& ch = dm_.channel(i, j);
      d_channels_.emplace_back(ch.delayed_numerator(), ch.denominator);
    }
  d_ = Vector::Zero(dm_.nu);
}

void TransferFunctionPlant::set_measured_disturbance(const Vector& d) {
  if (d.size() != dm_.nu)
    throw DesignError("plant: " + std::to_string(d.size()) + " measured disturbances given, the plant has " +
                      std::to_string(dm_.nu));
  if (measured_) throw DesignError("plant: d(k) must be set before y(k) is measured");
  d_ = d;
}

const Vector& TransferFunctionPlant::measure() {
  if (measured_) return y_;
  // Strictly proper channels: y(k) depends on inputs up to u(k-1) only, so the value of u(k)
  // passed to peek() does not matter.
  for (int i = 0; i < tm_.ny; ++i) {
    double y = 0.0;
    for (int j = 0; j < tm_.nu; ++j) y += channels_[static_cast<std::size_t>(i * tm_.nu + j)].peek(0.0);
    for (int j = 0; j < dm_.nu; ++j) y += d_channels_[static_cast<std::size_t>(i * dm_.nu + j)].peek(d_(j));
    y_det_(i) = y;
  }
  y_ = y_det_;
  for (const auto& d : disturbances_) y_(d.output) += d.value(k_);
  for (std::size_t n = 0; n < noise_specs_.size(); ++n) {
    const double e = std::sqrt(noise_specs_[n].variance) * normal_(rng_);
    y_(noise_specs_[n].output) += noise_filters_[n].step(e);
  }
  measured_ = true;
  return y_;
}

void TransferFunctionPlant::apply(const Vector& u) {
  if (!measured_) measure();
  for (int i = 0; i < tm_.ny; ++i)
    for (int j = 0; j < tm_.nu; ++j) channels_[static_cast<std::size_t>(i * tm_.nu + j)].step(u(j));
  for (int i = 0; i < dm_.ny; ++i)
    for (int j = 0; j < dm_.nu; ++j) d_channels_[static_cast<std::size_t>(i * dm_.nu + j)].step(d_(j));
  u_prev_ = u;
  ++k_;
  measured_ = false;
}

}  // namespace armpc::sim
