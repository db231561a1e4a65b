#include "runtime/performance_monitor.hpp"

#include <cmath>

namespace armpc::runtime {

namespace {
std::optional<analysis::UnitaryInteractor> interactor_of(const std::vector<Matrix>& markov_blocks) {
  if (markov_blocks.empty() || markov_blocks.front().rows() < 2) return std::nullopt;
  try {
    return analysis::unitary_interactor(markov_blocks);
  } catch (const DesignError&) {
    return std::nullopt;  // rank-deficient within mu blocks: the per-output indices still hold
  }
}
}  // namespace

PerformanceMonitor::PerformanceMonitor(const config::LoopConfig& config)
    : design_(analysis::design_benchmark(config.design.model, config.design.controllers, config.performance.noise,
                                         config.performance.lqg_curve)),
      options_(config.performance.assessment),
      delays_(analysis::output_delays(config.design.model.markov_blocks)),
      interactor_(interactor_of(config.design.model.markov_blocks)),
      window_(static_cast<Eigen::Index>(config.performance.window)),
      every_(config.performance.every_intervals()) {
  const Eigen::Index ny = config.design.model.ny(), nu = config.design.model.nu();
  error_ = Matrix::Zero(ny, window_);
  du_ = Matrix::Zero(nu, window_);
  error_ordered_ = Matrix::Zero(ny, window_);
  du_ordered_ = Matrix::Zero(nu, window_);
  sample_.loop_id = config.loop_id;
  sample_.window = static_cast<std::uint32_t>(window_);
  sample_.harris_index.assign(static_cast<std::size_t>(ny), 0.0);
  sample_.harris_half_width.assign(static_cast<std::size_t>(ny), 0.0);
}

void PerformanceMonitor::record(const MeasurementSample& m, const MoveSample& move, const Vector& setpoint) {
  for (Eigen::Index i = 0; i < error_.rows(); ++i) error_(i, next_) = m.y[static_cast<std::size_t>(i)] - setpoint(i);
  for (Eigen::Index j = 0; j < du_.rows(); ++j) du_(j, next_) = move.du[static_cast<std::size_t>(j)];
  next_ = (next_ + 1) % window_;
  filled_ = std::min(filled_ + 1, window_);
  ++since_;
  last_k_ = move.seq;
  // The blend in force: one controller, or the pair and alpha; a tuning surface has no pair.
  surface_ = move.controllers.size() > 2;
  low_ = move.controllers.empty() ? 0 : move.controllers.front().controller;
  high_ = move.controllers.size() == 2 ? move.controllers[1].controller : low_;
  alpha_ = move.controllers.size() == 2 ? move.alpha : 0.0;
}

const PerformanceSample& PerformanceMonitor::assess(std::int64_t now_ns) {
  since_ = 0;
  // Oldest first: the ring from next_ on, then from 0.
  const Eigen::Index tail = window_ - next_;
  error_ordered_.leftCols(tail) = error_.rightCols(tail);
  error_ordered_.rightCols(next_) = error_.leftCols(next_);
  du_ordered_.leftCols(tail) = du_.rightCols(tail);
  du_ordered_.rightCols(next_) = du_.leftCols(next_);
  const analysis::LoopAssessment a = analysis::assess_loop(error_ordered_, du_ordered_, delays_, design_, low_, high_,
                                                           alpha_, options_, interactor_ ? &*interactor_ : nullptr);
  PerformanceSample& s = sample_;
  ++s.seq;
  s.source_stamp_ns = now_ns;
  s.k = last_k_;
  for (std::size_t i = 0; i < a.outputs.size(); ++i) {
    s.harris_index[i] = a.outputs[i].index;
    s.harris_half_width[i] = a.outputs[i].half_width;
  }
  s.harris_multivariable = a.multivariable.has_value();
  s.harris_multivariable_index = a.multivariable ? a.multivariable->index : 0.0;
  s.var_y = a.measured.var_y;
  s.var_du = a.measured.var_du;
  s.lqg_log_distance = a.distance.log_distance;
  // Nothing non-finite goes on the wire: "outside the curve" and "no prediction" are 0 and a flag.
  s.lqg_variance_ratio = std::isfinite(a.distance.variance_ratio) ? a.distance.variance_ratio : 0.0;
  s.predicted = a.predicted && !surface_;
  s.predicted_var_y = s.predicted ? a.predicted->sum_y() : 0.0;
  s.predicted_var_du = s.predicted ? a.predicted->sum_du() : 0.0;
  s.model_mismatch = s.predicted && a.mismatch;
  return s;
}

}  // namespace armpc::runtime
