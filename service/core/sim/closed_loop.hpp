// Closed-loop simulation without a network: plant + LoopController in lock-step, with
// setpoint and alpha schedules. Used by `armpc simulate`, the tests and the DDS equivalence test.
#pragma once

#include "core/control/loop_controller.hpp"
#include "core/sim/plant.hpp"

namespace armpc::sim {

/// Piecewise-constant schedule: value from sample `k` on (entries sorted by k).
template <typename T>
struct Schedule {
  std::vector<std::pair<long, T>> points;
  T at(long k, const T& before) const {
    T v = before;
    for (const auto& [when, value] : points)
      if (when <= k) v = value;
    return v;
  }
};

struct ClosedLoopScenario {
  TransferMatrix plant;
  std::vector<OutputDisturbance> disturbances;
  std::vector<NoiseSpec> noise;
  unsigned seed = 1;
  LoopDesign loop;
  long samples = 200;
  Vector u0;                  ///< initial input (steady); zeros when empty
  Schedule<Vector> setpoint;  ///< r(k); zeros before the first point (with loop.reference_preview
                              ///< the controller sees it ahead: r(k+1..k+N) at sample k)
  Schedule<double> alpha;     ///< alpha(k); 0 before the first point
  Schedule<double> failsafe;  ///< fail-safe weight (three controllers)
  /// Measured disturbances (nd = loop.model.nd(); none when nd = 0): how each reaches the
  /// plant's outputs (ny x nd), and its signal d(k): the sum of these shapes (`output` names the
  /// disturbance, 0-based) and, when given, the samples' column k (nd rows; held after the last).
  TransferMatrix disturbance_paths;
  std::vector<OutputDisturbance> measured_disturbances;
  Matrix measured_disturbance_samples;
  /// False: the controller is not given d (it sees d = 0, so its model's d blocks add nothing:
  /// plain feedback), the plant is driven by the same d. For J with and without feed-forward.
  bool feed_forward = true;
  /// d(k) of the signals above (nd entries).
  Vector measured_disturbance(long k) const;
  Validation validate() const;
};

/// One row per sample k: r(k), y(k), u(k), du(k), alpha(k).
struct ClosedLoopTrace {
  std::vector<long> k;
  Matrix r, y, u, du;  ///< columns are samples
  Matrix d;            ///< measured disturbances d(k) (nd rows; none without)
  std::vector<double> alpha, failsafe;
  /// Per sample, how each controller's move was found (solver path, status, iterations, time).
  std::vector<std::vector<ControllerSolveReport>> reports;
};

ClosedLoopTrace run_closed_loop(const ClosedLoopScenario& scenario);

}  // namespace armpc::sim
