// Plant simulation for closed-loop studies: discrete MIMO transfer-function plants with input
// delays, scheduled output disturbances (step, ramp, pulse) and noise through a filter.
#pragma once

#include <random>

#include "core/common.hpp"
#include "core/enum_names.hpp"
#include "core/model/transfer_function.hpp"

namespace armpc::sim {

/// One difference equation a(z^-1) y = b(z^-1) u, stepped sample by sample.
class DifferenceEquation {
 public:
  DifferenceEquation() = default;
  DifferenceEquation(Polynomial numerator, Polynomial denominator);
  /// y(k) from the inputs up to u(k) (u(k) only matters when numerator[0] != 0).
  double step(double u);
  void reset(double u0, double y0);
  /// Output the equation would give at time k if u(k) = u; does not advance.
  double peek(double u) const;

 private:
  Polynomial b_, a_;
  std::vector<double> u_hist_, y_hist_;  // u(k-1).., y(k-1)..
};

enum class DisturbanceShape { step, ramp, pulse };
inline constexpr std::array<EnumName<DisturbanceShape>, 3> kDisturbanceShapeNames{
    {{DisturbanceShape::step, "step"}, {DisturbanceShape::ramp, "ramp"}, {DisturbanceShape::pulse, "pulse"}}};
const char* to_string(DisturbanceShape s);

/// Additive output disturbance: from sample `start` on, `amplitude` (step), `amplitude` per
/// sample (ramp), or `amplitude` for `duration` samples (pulse), on `output` (0-based).
struct OutputDisturbance {
  DisturbanceShape shape = DisturbanceShape::step;
  int output = 0;
  long start = 0;
  double amplitude = 0.0;
  long duration = 1;
  double value(long k) const;
};

/// White Gaussian noise e ~ N(0, variance) through num(z^-1)/den(z^-1), added to `output`.
struct NoiseSpec {
  int output = 0;
  double variance = 0.0;
  Polynomial numerator{1.0};
  Polynomial denominator{1.0};
};

/// A MIMO plant y = G(z) u + disturbances + noise, in lock-step: measure() gives y(k) (the plant
/// is strictly proper, so it depends on u up to k-1), apply(u) sets u(k) and advances to k+1.
class TransferFunctionPlant {
 public:
  TransferFunctionPlant(TransferMatrix plant, std::vector<OutputDisturbance> disturbances = {},
                        std::vector<NoiseSpec> noise = {}, unsigned seed = 1);

  int ny() const { return tm_.ny; }
  int nu() const { return tm_.nu; }
  long k() const { return k_; }
  /// Start at a steady operating point with input u0 applied for ever (and the measured
  /// disturbances steady at their current value, zero unless set).
  void reset(const Vector& u0);
  /// Measured disturbances d (feed-forward studies): how each reaches the outputs, an ny x nd
  /// transfer matrix whose channels may act within the sample (d(k) is measured with y(k)).
  void set_disturbance_paths(TransferMatrix paths);
  int nd() const { return dm_.nu; }
  /// d(k) for the coming measure() (nd entries), held until set again.
  void set_measured_disturbance(const Vector& d);
  const Vector& measured_disturbance() const { return d_; }
  const Vector& measure();
  void apply(const Vector& u);
  /// Noise-free, disturbance-free output of the last measure().
  const Vector& deterministic_output() const { return y_det_; }
  /// u(k-1): the input the plant applied over the last interval (what it reports).
  const Vector& applied_input() const { return u_prev_; }

 private:
  TransferMatrix tm_;
  std::vector<DifferenceEquation> channels_;    // row-major ny x nu
  TransferMatrix dm_;                           // ny x nd measured-disturbance paths (nd = 0: none)
  std::vector<DifferenceEquation> d_channels_;  // row-major ny x nd
  Vector d_;
  std::vector<OutputDisturbance> disturbances_;
  std::vector<NoiseSpec> noise_specs_;
  std::vector<DifferenceEquation> noise_filters_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
  Vector u_prev_, y_, y_det_;
  bool measured_ = false;
  long k_ = 0;
};

}  // namespace armpc::sim
