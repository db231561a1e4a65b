// Response metrics of closed-loop traces (docs/design.md section 4, "Analysis"): per setpoint step
// the rise time (10-90 %), the settling time (2 % band) and the overshoot; over a run the
// variances of u and du and the performance cost J of (6.35). Pure functions over traces whose
// columns are samples.
#pragma once

#include <optional>
#include <vector>

#include "core/common.hpp"

namespace armpc::analysis {

/// A setpoint step on one output: r changes from `from` to `to` at sample k.
struct SetpointStep {
  int output = 0;
  long k = 0;
  double from = 0.0;
  double to = 0.0;
};

/// Every sample k where a row of r changes (k >= 1; at k = 0 against `before`, when given).
std::vector<SetpointStep> setpoint_steps(const Matrix& r, const Vector* before = nullptr);

struct StepMetricsOptions {
  double rise_low = 0.1;        ///< rise time from this fraction of the step ...
  double rise_high = 0.9;       ///< ... to this one
  double settling_band = 0.02;  ///< settled when |y - to| <= band |to - from| for good
};

struct StepMetrics {
  SetpointStep step;
  long end = 0;  ///< the window is [step.k, end): up to the next event or the end of the trace
  /// Samples from the low to the high crossing (linear interpolation between samples); empty when
  /// the high fraction is not reached within the window.
  std::optional<double> rise_time;
  /// Samples from the step until y stays inside the band to the end of the window; empty when it
  /// is still outside at the window's last sample.
  std::optional<long> settling_time;
  /// Largest excursion beyond `to`, in % of |to - from| (0 when none).
  double overshoot_percent = 0.0;
};

/// Metrics of the response y (row step.output) to one step over the window [step.k, end).
/// The response is measured relative to the old setpoint: p(k) = (y(k) - from) / (to - from).
StepMetrics step_metrics(const Matrix& y, const SetpointStep& step, long end, const StepMetricsOptions& options = {});

/// step_metrics for every setpoint step of r. A step's window ends at the next setpoint change on
/// any output, at the next of `boundaries` (e.g. disturbance starts), or at the end of the trace.
std::vector<StepMetrics> setpoint_step_metrics(const Matrix& r, const Matrix& y,
                                               const std::vector<long>& boundaries = {},
                                               const Vector* r_before = nullptr,
                                               const StepMetricsOptions& options = {});

/// Variance of each row over the columns (population variance, 1/N).
Vector row_variance(const Matrix& x);

/// Performance cost (6.35) as the thesis counts it, over the samples i = 1 .. N-1 of a trace of N:
///   J = sum_{i>=1} (y_sp(i) - y(i))'(y_sp(i) - y(i)) + lambda u(i)'u(i),  y_sp(i) = r(i-1).
/// armpc's r(k) is the setpoint the controller at k aims y(k+1..k+N2) at, the thesis' y_sp(k+1)
/// (8.13); so each output is paired with the setpoint a controller could have acted on, and the
/// sample at which a setpoint step arrives (which no controller can react to) does not count it.
double performance_cost(const Matrix& r, const Matrix& y, const Matrix& u, double lambda);

/// The same-sample sum over k = 0 .. N-1, sum (r(k) - y(k))'(r(k) - y(k)) + lambda u(k)'u(k):
/// it also counts the arrival sample of every setpoint step (|step|^2 more per step from rest).
double same_sample_cost(const Matrix& r, const Matrix& y, const Matrix& u, double lambda);

}  // namespace armpc::analysis
