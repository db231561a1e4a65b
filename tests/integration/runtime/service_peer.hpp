// This test's side of the wire for tests that run armpc-service as a process: a plant and a
// supervisor in one participant (Measurement and Tuning/Setpoint writers, Move and Status readers).
#pragma once

#include <algorithm>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "dds/qos.hpp"
#include "dds/sample_endpoints.hpp"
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
    MeasurementSample m;
    m.loop_id = loop;
    m.seq = seq;
    m.source_stamp_ns = dds::now_ns();
    m.y = y;
    m.u_applied = u;
    measurements.write(m);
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
  void tune(const std::string& loop, std::uint64_t seq, double alpha, const std::string& who) {
    TuningSample t;
    t.loop_id = loop;
    t.seq = seq;
    t.source_stamp_ns = dds::now_ns();
    t.requester = who;
    t.alpha = alpha;
    tunings.write(t);
  }
};

}  // namespace armpc::testing
