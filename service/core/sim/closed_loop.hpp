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
  Vector u0;                        ///< initial input (steady); zeros when empty
  Schedule<Vector> setpoint;        ///< r(k); zeros before the first point (with loop.reference_preview
                                    ///< the controller sees it ahead: r(k+1..k+N) at sample k)
  Schedule<double> alpha;           ///< alpha(k); 0 before the first point
  Schedule<double> failsafe;        ///< fail-safe weight (three controllers)
  Validation validate() const;
};

/// One row per sample k: r(k), y(k), u(k), du(k), alpha(k).
struct ClosedLoopTrace {
  std::vector<long> k;
  Matrix r, y, u, du;  ///< columns are samples
  std::vector<double> alpha, failsafe;
  /// Per sample, how each controller's move was found (solver path, status, iterations, time).
  std::vector<std::vector<ControllerSolveReport>> reports;
};

ClosedLoopTrace run_closed_loop(const ClosedLoopScenario& scenario);

}  // namespace armpc::sim
