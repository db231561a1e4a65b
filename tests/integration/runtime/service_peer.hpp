// This test's side of the wire for tests that run armpc-service as a process: a plant and a
// supervisor in one participant (Measurement and Tuning/Setpoint writers, Move and Status readers).
#pragma once

#include <algorithm>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "dds/qos.hpp"
#include "dds/sample_endpoints.hpp"
#include "runtime/loop_runtime.hpp"
#include "../../support/samples.hpp"
#include "runtime_test_support.hpp"

namespace armpc::testing {

constexpr auto ts = std::chrono::seconds(1);

// This test's side of the wire: a plant and a supervisor in one participant.
struct Peer {
  dds::Participant participant;
  dds::Topics topics{participant};
  dds::SampleWriter<MeasurementSample> measurements{participant, topics.measurement, dds::measurement_qos(ts)};
  dds::SampleReader<MoveSample> moves{participant, topics.move, dds::move_qos(ts)};
  dds::SampleReader<StatusSample> statuses{participant, topics.status, dds::status_qos(std::chrono::seconds(3))};
  dds::SampleWriter<TuningSample> tunings{participant, topics.tuning, dds::tuning_qos()};
  dds::SampleWriter<SetpointSample> setpoints{participant, topics.setpoint, dds::setpoint_qos()};
  std::map<std::string, StatusSample> last_status;
  std::map<std::string, dds_instance_handle_t> status_writer;  // of the last status per loop
  std::vector<dds_instance_handle_t> ignored_writers;          // e.g. of a service that has stopped
  std::vector<MoveSample> received;

  void poll() {
    statuses.take_each([&](const StatusSample& s, const dds_sample_info_t& info) {
      if (std::find(ignored_writers.begin(), ignored_writers.end(), info.publication_handle) != ignored_writers.end())
        return;
      last_status[s.loop_id] = s;
      status_writer[s.loop_id] = info.publication_handle;
    });
    moves.take_each([&](const MoveSample& m, const dds_sample_info_t&) { received.push_back(m); });
  }
  template <class Pred>
  bool status_where(const std::string& loop, Pred pred,
                    std::chrono::milliseconds bound = std::chrono::milliseconds(20000)) {
    return eventually(
        [&] {
          poll();
          auto it = last_status.find(loop);
          return it != last_status.end() && pred(it->second);
        },
        bound);
  }
  // Waits until the service hosting `loop` is up and both directions of the loop are matched
  // with the worker hosting it (the endpoints its Status writer names).
  bool connected(const std::string& loop) {
    return status_where(loop, [](const StatusSample&) { return true; }) && eventually([&] {
             poll();
             return dds::service_endpoints_matched(statuses.reader().handle(), status_writer[loop],
                                                   measurements.writer().handle(), moves.reader().handle());
           });
  }
  void send(const std::string& loop, std::uint64_t seq, double y, double u) {
    send(loop, seq, std::vector<double>{y}, std::vector<double>{u});
  }
  void send(const std::string& loop, std::uint64_t seq, const std::vector<double>& y, const std::vector<double>& u) {
    measurements.write(measurement(loop, seq, y, u));
  }
  std::optional<MoveSample> move_for(const std::string& loop, std::uint64_t seq) {
    std::optional<MoveSample> found;
    eventually([&] {
      poll();
      for (const auto& m : received)
        if (m.loop_id == loop && m.seq == seq) found = m;
      return found.has_value();
    });
    return found;
  }
  // Lock-step: writes the plant's measurement and waits for its Move.
  std::optional<MoveSample> step(const MeasurementSample& m) {
    measurements.write(m);
    return move_for(m.loop_id, m.seq);
  }
  void tune(const std::string& loop, std::uint64_t seq, double alpha, const std::string& who) {
    tunings.write(tuning(loop, seq, alpha, who, dds::now_ns()));
  }
};

#ifdef ARMPC_SERVICE_EXE
// A test that drives armpc-service: its directory, the service on `loops_yaml` (Status every
// `status_period_ms`) and this test's Peer.
struct ServiceUnderTest {
  ServiceUnderTest(const std::string& tag, const std::string& loops_yaml, int status_period_ms = 200)
      : dir(tag), service(start_service(dir, loops_yaml, status_period_ms)) {}
  TempDir dir;
  ChildProcess service;
  Peer peer;
};
#endif

// An operator's Limits writer beside a Peer, on its participant.
struct LimitsPeer {
  dds::Topic<armpc_Limits> topic;
  dds::SampleWriter<LimitsSample> writer;
  explicit LimitsPeer(Peer& peer) : topic(peer.participant), writer(peer.participant, topic, dds::limits_qos()) {}
  bool matched() {
    return eventually([&] { return writer.writer().publication_matched().current_count >= 1; });
  }
};

// A Limits sample of the operator's for `loop`, stamped now, changing nothing yet.
inline LimitsSample limits_sample(const std::string& loop, std::uint64_t seq) {
  auto l = addressed<LimitsSample>(loop, seq, dds::now_ns());
  l.requester = "operator";
  return l;
}

// Lock-step against an in-process twin: the service's Move for the plant's measurement `m`, every
// du equal (to 1e-12) to the move of `reference` fed the same sample. No Move, or a twin that does
// not move, is a failure and returns nothing (the caller asserts).
inline std::optional<MoveSample> move_like_reference(Peer& peer, const ChildProcess& service,
                                                     runtime::LoopRuntime& reference, const MeasurementSample& m) {
  const auto mv = peer.step(m);
  if (!mv) {
    ADD_FAILURE() << "no move for seq " << m.seq << "\n" << service.log();
    return std::nullopt;
  }
  if (reference.on_measurement(m, m.source_stamp_ns) != runtime::Outcome::move) {
    ADD_FAILURE() << "the in-process loop did not move at seq " << m.seq;
    return std::nullopt;
  }
  for (std::size_t j = 0; j < reference.move().du.size(); ++j)
    EXPECT_NEAR(mv->du.at(j), reference.move().du.at(j), 1e-12) << "seq " << m.seq << ", du[" << j << "]";
  return mv;
}

}  // namespace armpc::testing
