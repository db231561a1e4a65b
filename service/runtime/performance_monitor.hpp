// A loop's live performance assessment in the service (thesis chapter 10; the mathematics is
// core/analysis/loop_assessment.hpp). Setup computes the design's LQG benchmark with the model
// as the plant and sizes a sliding window of performance.window intervals; record() puts each
// answered interval's y - r and du into it without allocating (the per-sample path); every
// performance.every intervals assess() copies the window out in time order and runs the
// assessment, on the worker's tick, between two samples, never inside one.
#pragma once

#include <cstdint>
#include <optional>

#include "config/loop_config.hpp"
#include "core/analysis/loop_assessment.hpp"
#include "wire/messages.hpp"

namespace armpc::runtime {

class PerformanceMonitor {
 public:
  /// Throws DesignError when the design's benchmark cannot be computed.
  explicit PerformanceMonitor(const config::LoopConfig& config);

  /// After a Move answered a measurement with `setpoint` in force.
  void record(const MeasurementSample& measurement, const MoveSample& move, const Vector& setpoint);
  /// A full window and performance.every intervals since the last assessment.
  bool due() const { return filled_ >= window_ && since_ >= every_; }
  /// The assessment of the window as it is now (resets due()). Allocates: call off the
  /// per-sample path. Throws DesignError when the window's data cannot be assessed (e.g. a
  /// constant error).
  const PerformanceSample& assess(std::int64_t now_ns);

  const analysis::DesignBenchmark& design() const { return design_; }
  const std::vector<int>& delays() const { return delays_; }

 private:
  analysis::DesignBenchmark design_;
  analysis::LoopAssessmentOptions options_;
  std::vector<int> delays_;
  // The model's unitary interactor for the multivariable index; empty for one output, or when
  // the Markov blocks have no interactor of full row rank (then only per-output indices).
  std::optional<analysis::UnitaryInteractor> interactor_;
  Eigen::Index window_ = 0;
  std::uint64_t every_ = 1;
  Matrix error_, du_;  // ring buffers, ny x window and nu x window
  Eigen::Index next_ = 0, filled_ = 0;
  std::uint64_t since_ = 0;
  std::uint64_t last_k_ = 0;
  std::size_t low_ = 0, high_ = 0;  // the blend of the last recorded interval
  double alpha_ = 0.0;
  bool surface_ = false;
  Matrix error_ordered_, du_ordered_;
  PerformanceSample sample_;
};

}  // namespace armpc::runtime
