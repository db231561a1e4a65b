// The samples a plant or a supervisor writes, built in one line: the test names what differs
// (loop, seq, values, who asks) and the builder fills the rest as a real writer would.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "dds/entity.hpp"
#include "wire/messages.hpp"

namespace armpc::testing {

// A sample of any topic addressed to `loop` at `seq` and stamped `source_stamp_ns`, its values
// default.
template <class Sample>
Sample addressed(const std::string& loop, std::uint64_t seq, std::int64_t source_stamp_ns) {
  Sample s;
  s.loop_id = loop;
  s.seq = seq;
  s.source_stamp_ns = source_stamp_ns;
  return s;
}

// A plant's Measurement of `loop` at `seq`, stamped now on the DDS clock, quality good, no
// measured disturbance.
inline MeasurementSample measurement(const std::string& loop, std::uint64_t seq, std::vector<double> y,
                                     std::vector<double> u_applied) {
  auto m = addressed<MeasurementSample>(loop, seq, dds::now_ns());
  m.y = std::move(y);
  m.u_applied = std::move(u_applied);
  return m;
}

// A supervisor's Tuning of `loop` to `alpha`. The stamp is the caller's: the ordering tests
// send stamp 0 (older in time than any other) on purpose.
inline TuningSample tuning(const std::string& loop, std::uint64_t seq, double alpha, const std::string& requester,
                           std::int64_t source_stamp_ns) {
  auto t = addressed<TuningSample>(loop, seq, source_stamp_ns);
  t.requester = requester;
  t.alpha = alpha;
  return t;
}

// A supervisor's constant reference r for `loop`; the stamp as for tuning().
inline SetpointSample setpoint(const std::string& loop, std::uint64_t seq, std::vector<double> r,
                               std::int64_t source_stamp_ns) {
  auto s = addressed<SetpointSample>(loop, seq, source_stamp_ns);
  s.r = std::move(r);
  return s;
}

}  // namespace armpc::testing
