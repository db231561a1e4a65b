// Helper process for the two-process tests: answers every Measurement with a Move that
// carries its seq and u = u_applied (du = 0), until SIGTERM or SIGINT. It inherits
// CYCLONEDDS_URI and ARMPC_DDS_DOMAIN from the test that starts it.
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <exception>

#include "dds/qos.hpp"
#include "dds/sample_endpoints.hpp"

namespace {

volatile std::sig_atomic_t stop_requested = 0;

void request_stop(int) { stop_requested = 1; }

}  // namespace

int main() {
  // Run by hand without the test's environment, it must still stay on the loopback.
  setenv("CYCLONEDDS_URI", "file://" ARMPC_LOOPBACK_XML, 0);
  std::signal(SIGTERM, request_stop);
  std::signal(SIGINT, request_stop);
  try {
    using namespace std::chrono_literals;
    const auto ts = 100ms;
    armpc::dds::Participant participant;
    armpc::dds::Topics topics(participant);
    armpc::dds::SampleReader<armpc::MeasurementSample> measurements(participant, topics.measurement,
                                                                    armpc::dds::measurement_qos(ts));
    armpc::dds::SampleWriter<armpc::MoveSample> moves(participant, topics.move, armpc::dds::move_qos(ts));
    armpc::dds::ReadCondition has_data(measurements.reader());
    armpc::dds::WaitSet waitset(participant);
    waitset.attach(has_data, 1);

    armpc::MoveSample move;
    while (stop_requested == 0) {
      // A short timeout bounds how long a stop request waits: signals do not wake waitsets.
      waitset.wait(50ms);
      measurements.take_each([&](const armpc::MeasurementSample& m, const dds_sample_info_t&) {
        move.loop_id = m.loop_id;
        move.seq = m.seq;
        move.measurement_stamp_ns = m.source_stamp_ns;
        move.source_stamp_ns = armpc::dds::now_ns();
        move.u = m.u_applied;
        move.du.assign(m.u_applied.size(), 0.0);
        move.state = armpc::LoopState::running;
        moves.write(move);
      });
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "echo_peer: %s\n", e.what());
    return 1;
  }
}
