// A loop design against the LQG benchmark (thesis 10.5) as far as the design alone tells it:
// the trade-off curve and every controller's predicted point (stationary var(y), var(du) under
// the noise model, exact by Lyapunov) with its distance to the curve. `armpc analyze` prints
// these for a simulation file's plant; armpc-service computes them at configuration time with
// the loop's model as the plant, the reference its measured point is compared with.
#pragma once

#include <optional>
#include <vector>

#include "core/analysis/lqg_benchmark.hpp"
#include "core/control/tuning.hpp"

namespace armpc::analysis {

struct ControllerBenchmark {
  std::optional<LoopVariances> variances;  ///< empty when the closed loop is unstable
  std::optional<CurveDistance> distance;   ///< of (sum var du, sum var y) to the curve
};

/// Each loop's point and distance to `curve` (stable loops only).
std::vector<ControllerBenchmark> controller_benchmarks(const std::vector<LoopMatrices>& loops, const LqgCurve& curve,
                                                       const NoiseModel& noise);

struct DesignBenchmark {
  LqgCurve curve;                                ///< designed and evaluated on the model, Q of controller 0
  std::vector<LoopMatrices> loops;               ///< each controller's closed loop with the model as the plant
  std::vector<ControllerBenchmark> controllers;  ///< in the design's order
  NoiseModel noise;
};

/// The benchmark of controllers designed on `model`, with the model's minimal realization as
/// the plant. Throws DesignError when a Riccati equation or a Lyapunov solve fails.
DesignBenchmark design_benchmark(const ArmarkovModel& model, const std::vector<ControllerTuning>& tunings,
                                 const NoiseModel& noise, const LqgCurveOptions& options = {});

}  // namespace armpc::analysis
