// The plant's side of the wire for tests that drive armpc-service themselves: a Measurement
// writer and a Move reader on the test's own participant, lock-step (one sample, wait for its
// Move). Ts 1 s QoS, as the test loops (runtime_test_support.hpp) use; the Move reader's QoS may
// be another (a plant reader of depth 1, or of a longer lifespan).
#pragma once

#include <chrono>
#include <optional>
#include <string>

#include "dds/qos.hpp"
#include "dds/sample_endpoints.hpp"
#include "runtime_test_support.hpp"

namespace armpc::testing {

struct WirePeer {
  explicit WirePeer(const dds::Qos& move_reader = dds::move_reader_qos(std::chrono::seconds(1)))
      : moves(participant, topics.move, move_reader) {}
  dds::Participant participant;
  dds::Topics topics{participant};
  dds::SampleWriter<MeasurementSample> measurements{participant, topics.measurement,
                                                    dds::measurement_qos(std::chrono::seconds(1))};
  dds::SampleReader<MoveSample> moves;

  /// Both directions matched with a service (and `more`, e.g. another reader, when given).
  template <class More>
  bool matched(More&& more) {
    return eventually([&] {
      return measurements.writer().publication_matched().current_count >= 1 &&
             moves.reader().subscription_matched().current_count >= 1 && more();
    });
  }
  bool matched() {
    return matched([] { return true; });
  }

  /// Writes the 1x1 measurement (y, u_applied) of loop/seq and waits for its Move.
  std::optional<MoveSample> step(const std::string& loop, std::uint64_t seq, double y, double u_applied) {
    measurements.write(MeasurementSample{loop, seq, dds::now_ns(), {y}, {u_applied}, {}, Quality::good});
    std::optional<MoveSample> answer;
    eventually([&] {
      moves.take_each([&](const MoveSample& m, const dds_sample_info_t&) {
        if (m.loop_id == loop && m.seq == seq) answer = m;
      });
      return answer.has_value();
    });
    return answer;
  }
};

}  // namespace armpc::testing
