#include "runtime/trend.hpp"

#include <algorithm>

namespace armpc::runtime {

TrendRecorder::TrendRecorder(const std::string& loop_id, int ny, int nu, std::uint32_t decimation)
    : decimation_(decimation) {
  sample_.loop_id = loop_id;
  sample_.r.assign(static_cast<std::size_t>(ny), 0.0);
  sample_.y.assign(static_cast<std::size_t>(ny), 0.0);
  sample_.u.assign(static_cast<std::size_t>(nu), 0.0);
  sample_.du.assign(static_cast<std::size_t>(nu), 0.0);
  sample_.controllers.reserve(max_controllers_per_move);
}

const TrendSample* TrendRecorder::on_answer(const MeasurementSample& measurement, const MoveSample& move,
                                            const Vector& setpoint) {
  if (decimation_ == 0) return nullptr;
  if (countdown_ > 0) {
    --countdown_;
    return nullptr;
  }
  countdown_ = decimation_ - 1;
  TrendSample& t = sample_;
  ++t.seq;
  t.source_stamp_ns = move.source_stamp_ns;
  t.k = move.seq;
  // Sizes were fixed at construction from the loop's ny and nu, which every accepted
  // measurement and every move have: copy within them (never a reallocation).
  std::copy_n(setpoint.data(), std::min<std::size_t>(t.r.size(), static_cast<std::size_t>(setpoint.size())),
              t.r.begin());
  std::copy_n(measurement.y.begin(), std::min(t.y.size(), measurement.y.size()), t.y.begin());
  std::copy_n(move.u.begin(), std::min(t.u.size(), move.u.size()), t.u.begin());
  std::copy_n(move.du.begin(), std::min(t.du.size(), move.du.size()), t.du.begin());
  t.alpha = move.alpha;
  t.alpha1 = move.alpha1;
  t.controllers.assign(move.controllers.begin(),
                       move.controllers.begin() +
                           static_cast<std::ptrdiff_t>(std::min(move.controllers.size(), max_controllers_per_move)));
  t.state = move.state;
  return &t;
}

}  // namespace armpc::runtime
