// The Trend samples of one loop (idl/armpc.idl, Trend): every `decimation`-th answered
// interval, what an operator plots (r, y, u, du, alpha, the answering solver path, the state).
// The constructor sizes the sample for the loop's ny and nu; on_answer() fills it in place
// and allocates nothing, so it can run on the per-sample path beside the Move.
#pragma once

#include <cstdint>
#include <string>

#include "core/common.hpp"
#include "wire/messages.hpp"

namespace armpc::runtime {

class TrendRecorder {
 public:
  /// decimation 0: the loop publishes no Trend.
  TrendRecorder(const std::string& loop_id, int ny, int nu, std::uint32_t decimation);

  /// After `move` answered `measurement` with `setpoint` in force: the Trend sample when this
  /// interval is one to publish (the first, then every decimation-th), else nullptr. The
  /// sample is valid until the next call.
  const TrendSample* on_answer(const MeasurementSample& measurement, const MoveSample& move, const Vector& setpoint);

  std::uint32_t decimation() const { return decimation_; }

 private:
  TrendSample sample_;
  std::uint32_t decimation_ = 1;
  std::uint32_t countdown_ = 0;  // answered intervals until the next Trend
};

}  // namespace armpc::runtime
