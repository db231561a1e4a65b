#include "core/analysis/response_metrics.hpp"

#include <algorithm>
#include <cmath>
#include <string>

namespace armpc::analysis {

std::vector<SetpointStep> setpoint_steps(const Matrix& r, const Vector* before) {
  if (before && before->size() != r.rows()) throw DesignError("setpoint_steps: `before` needs one entry per row of r");
  std::vector<SetpointStep> steps;
  for (Eigen::Index k = 0; k < r.cols(); ++k)
    for (Eigen::Index i = 0; i < r.rows(); ++i) {
      if (k == 0 && !before) continue;
      const double prev = k == 0 ? (*before)(i) : r(i, k - 1);
      if (r(i, k) != prev) steps.push_back({static_cast<int>(i), static_cast<long>(k), prev, r(i, k)});
    }
  return steps;
}

StepMetrics step_metrics(const Matrix& y, const SetpointStep& step, long end, const StepMetricsOptions& o) {
  if (step.output < 0 || step.output >= y.rows()) throw DesignError("step_metrics: output out of range");
  if (step.k < 0 || end > y.cols() || end <= step.k) throw DesignError("step_metrics: empty or out-of-range window");
  if (step.to == step.from) throw DesignError("step_metrics: a step needs to != from");
  StepMetrics m;
  m.step = step;
  m.end = end;
  const double size = step.to - step.from;
  auto progress = [&](long k) { return (y(step.output, k) - step.from) / size; };
  // First crossing of fraction f, interpolated linearly between the samples around it.
  auto crossing = [&](double f) -> std::optional<double> {
    for (long k = step.k; k < end; ++k) {
      const double p = progress(k);
      if (p >= f) {
        if (k == step.k) return static_cast<double>(k);
        const double p0 = progress(k - 1);
        return static_cast<double>(k - 1) + (f - p0) / (p - p0);
      }
    }
    return std::nullopt;
  };
  const auto low = crossing(o.rise_low), high = crossing(o.rise_high);
  if (low && high) m.rise_time = *high - *low;
  long last_outside = step.k - 1;
  double peak = 0.0;
  for (long k = step.k; k < end; ++k) {
    const double p = progress(k);
    if (std::abs(p - 1.0) > o.settling_band) last_outside = k;
    peak = std::max(peak, p - 1.0);
  }
  if (last_outside < end - 1) m.settling_time = last_outside + 1 - step.k;
  m.overshoot_percent = 100.0 * peak;
  return m;
}

std::vector<StepMetrics> setpoint_step_metrics(const Matrix& r, const Matrix& y, const std::vector<long>& boundaries,
                                               const Vector* r_before, const StepMetricsOptions& options) {
  if (r.rows() != y.rows() || r.cols() != y.cols()) throw DesignError("setpoint_step_metrics: r and y differ in size");
  const auto steps = setpoint_steps(r, r_before);
  std::vector<StepMetrics> out;
  for (const auto& s : steps) {
    long end = r.cols();
    for (const auto& other : steps)
      if (other.k > s.k) end = std::min(end, other.k);
    for (long b : boundaries)
      if (b > s.k) end = std::min(end, b);
    out.push_back(step_metrics(y, s, end, options));
  }
  return out;
}

Vector row_variance(const Matrix& x) {
  if (x.cols() == 0) return Vector::Zero(x.rows());
  const Vector mean = x.rowwise().mean();
  return (x.colwise() - mean).array().square().rowwise().sum() / static_cast<double>(x.cols());
}

namespace {
void check_cost_trace(const char* what, const Matrix& r, const Matrix& y, const Matrix& u) {
  if (r.rows() != y.rows() || r.cols() != y.cols() || u.cols() != y.cols())
    throw DesignError(std::string(what) + ": r, y and u must cover the same samples");
}
}  // namespace

double performance_cost(const Matrix& r, const Matrix& y, const Matrix& u, double lambda) {
  check_cost_trace("performance_cost", r, y, u);
  const Eigen::Index n = y.cols() - 1;  // i = 1 .. N-1 (6.35)
  if (n <= 0) return 0.0;
  return (r.leftCols(n) - y.rightCols(n)).squaredNorm() + lambda * u.rightCols(n).squaredNorm();
}

double same_sample_cost(const Matrix& r, const Matrix& y, const Matrix& u, double lambda) {
  check_cost_trace("same_sample_cost", r, y, u);
  return (r - y).squaredNorm() + lambda * u.squaredNorm();
}

}  // namespace armpc::analysis
