// Live performance assessment of one loop from a window of its routine closed-loop data
// (thesis chapter 10): the minimum-variance index of every output (minimum_variance.hpp), the
// loop's measured point (var y, var du) on the LQG trade-off plane with its distance to the
// design's curve (design_benchmark.hpp, section 10.5), and the measured variances against the
// ones the design predicts for the blend in force (Lyapunov), flagged as a model mismatch when
// either differs by more than a factor. Pure: the service feeds it copies of its window.
//
// The predicted variances assume the design's noise model (NoiseModel): they are comparable
// with the measured ones only when that model describes the plant's disturbances (its var w and
// measurement noise, e.g. from the identification residuals).
#pragma once

#include "core/analysis/design_benchmark.hpp"
#include "core/analysis/minimum_variance.hpp"

namespace armpc::analysis {

struct LoopAssessmentOptions {
  MinimumVarianceOptions minimum_variance;
  /// Measured over predicted variance (or its inverse) above this is a model mismatch.
  double mismatch_ratio = 3.0;
  Validation validate() const;
};

struct LoopAssessment {
  std::vector<MinimumVarianceIndex> outputs;  ///< per output
  /// The loop's multivariable index (interactor-filtered error, Huang and Shah); empty when no
  /// interactor was given (a single output, or a model without one) or the window is shorter
  /// than ny times the per-output minimum (the vector AR model's ny^2 p coefficients).
  std::optional<MultivariableMinimumVarianceIndex> multivariable;
  TradeoffPoint measured;                  ///< sums over outputs / inputs of the window's variances
  CurveDistance distance;                  ///< of the measured point to the design's LQG curve
  std::optional<LoopVariances> predicted;  ///< of the blend in force (empty: that blend is unstable)
  double ratio_y = 0.0, ratio_du = 0.0;    ///< measured / predicted (sums)
  bool mismatch = false;                   ///< a ratio beyond mismatch_ratio either way
};

/// `error` (ny x N: y - r) and `du` (nu x N) of the window, the outputs' delays, the design and
/// the blend in force (controllers low, high at alpha). Throws DesignError on a window too short
/// for the options, or data that is not finite. With an `interactor` (of the design's model) the
/// multivariable index is computed beside the per-output ones.
LoopAssessment assess_loop(const Matrix& error, const Matrix& du, const std::vector<int>& delays,
                           const DesignBenchmark& design, std::size_t low, std::size_t high, double alpha,
                           const LoopAssessmentOptions& options = {}, const UnitaryInteractor* interactor = nullptr);

}  // namespace armpc::analysis
