// Two processes over the loopback network: this test plays the plant, a helper process
// (echo_peer) the service. Processes are always ended by their PID.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <string>

#include "dds/qos.hpp"
#include "dds/sample_endpoints.hpp"
#include "dds/status.hpp"
#include "../../support/process.hpp"
#include "dds_test_support.hpp"

namespace {

using namespace std::chrono_literals;
using namespace armpc;
using namespace armpc::dds;
using namespace armpc::dds::testing;

using armpc::testing::ChildProcess;

constexpr auto ts = 100ms;

struct TwoProcesses : ::testing::Test {
  // The echo peer, a child of this test ended by its PID, its output in the test's directory.
  ChildProcess echo_peer(const std::string& log) const { return ChildProcess({ARMPC_DDS_ECHO_PEER}, dir.file(log)); }
  armpc::testing::TempDir dir{"two-process"};
  Participant participant;
  Topics topics{participant};
  SampleWriter<MeasurementSample> measurements{participant, topics.measurement, measurement_qos(ts)};
  SampleReader<MoveSample> moves{participant, topics.move, move_qos(ts)};
};

TEST_F(TwoProcesses, EveryMeasurementIsAnsweredInLockStep) {
  ChildProcess peer = echo_peer("peer.log");
  ASSERT_TRUE(peer.running()) << peer.log();
  ASSERT_TRUE(measurements.writer().wait_for_readers(1, 20s)) << "the peer process was not discovered";
  ASSERT_TRUE(wait_for_writers(moves.reader(), 1, 20s));

  MeasurementSample m;
  m.loop_id = unique_loop_id("two-process");
  m.y = {0.0, 0.0};
  m.u_applied = {0.0, 0.0};
  const int steps = 100;
  for (int k = 1; k <= steps; ++k) {
    m.seq = static_cast<std::uint64_t>(k);
    m.source_stamp_ns = now_ns();
    m.u_applied = {0.01 * k, -0.01 * k};
    measurements.write(m);
    MoveSample answer;
    bool answered = false;
    ASSERT_TRUE(eventually([&] {
      moves.take_each([&](const MoveSample& mv, const dds_sample_info_t&) {
        if (mv.seq == m.seq) {
          answer = mv;
          answered = true;
        }
      });
      return answered;
    })) << "no move for seq "
        << k;
    EXPECT_EQ(answer.loop_id, m.loop_id);
    EXPECT_EQ(answer.u, m.u_applied);
    EXPECT_EQ(answer.measurement_stamp_ns, m.source_stamp_ns);
  }

  kill(peer.pid(), SIGTERM);
  const int status = peer.wait(10s);  // the exit code, 128 + signal, or -1 while running
  ASSERT_NE(status, -1) << "the peer ignored SIGTERM";
  EXPECT_EQ(status, 0) << peer.log();
  // A clean exit says goodbye: the match goes away without waiting for a lease.
  EXPECT_TRUE(eventually([&] { return measurements.writer().publication_matched().current_count == 0; }, 10s));
}

TEST_F(TwoProcesses, AKilledPeerIsDetectedWithinTheParticipantLease) {
  StatusCounter counter(moves.reader());
  ChildProcess peer = echo_peer("peer.log");
  ASSERT_TRUE(peer.running()) << peer.log();
  ASSERT_TRUE(wait_for_writers(moves.reader(), 1, 20s));
  ASSERT_TRUE(eventually([&] { return moves.reader().liveliness_changed().alive_count == 1; }, 10s));

  kill(peer.pid(), SIGKILL);
  ASSERT_NE(peer.wait(10s), -1);
  // No goodbye from a killed process: loopback.xml's 5 s participant lease must expire.
  // Allow three leases for a loaded machine.
  EXPECT_TRUE(eventually([&] { return moves.reader().liveliness_changed().alive_count == 0; }, 15s));
  EXPECT_TRUE(eventually([&] { return moves.reader().subscription_matched().current_count == 0; }, 15s));
  EXPECT_TRUE(eventually([&] { return counter.counts().alive_writers == 0; }, 5s));
}

// The discovery tag of loopback.xml (ARMPC_DDS_TAG) separates two test runs that share a
// domain id: a peer with another tag is never discovered, so its echo never arrives.
TEST_F(TwoProcesses, APeerWithAnotherDiscoveryTagIsNeverSeen) {
  const char* own = std::getenv("ARMPC_DDS_TAG");
  ASSERT_NE(own, nullptr) << "run through ctest, which sets ARMPC_DDS_TAG per build tree";
  const std::string saved = own;
  setenv("ARMPC_DDS_TAG", (saved + "-other").c_str(), 1);
  ChildProcess stranger = echo_peer("stranger.log");
  setenv("ARMPC_DDS_TAG", saved.c_str(), 1);
  ASSERT_TRUE(stranger.running()) << stranger.log();
  // Discovery on loopback takes well under a second (SPDP every 1 s); a same-tag peer is
  // matched within that time in the tests above. Give the stranger five SPDP periods.
  EXPECT_FALSE(eventually([&] { return measurements.writer().publication_matched().current_count > 0; }, 5s))
      << "a participant with another discovery tag was matched";
  EXPECT_EQ(moves.reader().subscription_matched().current_count, 0u);

  ChildProcess peer = echo_peer("peer.log");
  ASSERT_TRUE(peer.running()) << peer.log();
  EXPECT_TRUE(measurements.writer().wait_for_readers(1, 20s)) << "the same-tag peer was not discovered";
  EXPECT_EQ(measurements.writer().publication_matched().current_count, 1u) << "the stranger matched too";
}

}  // namespace
