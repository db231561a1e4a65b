// armpc-service as a real process over loopback DDS, driven by this test's own participant:
// exactly one Move per accepted measurement, Status for rejected ones, the alpha blend on the
// wire, Tuning by seq across writers and for a service started later (transient-local),
// unknown loop ids, configuration errors.
#include <gtest/gtest.h>

#include <algorithm>
#include <limits>
#include <map>
#include <optional>
#include <sstream>

#include "config/config_node.hpp"
#include "config/loop_config.hpp"
#include "dds/dds_test_support.hpp"
#include "dds/qos.hpp"
#include "dds/sample_endpoints.hpp"
#include "runtime/loop_runtime.hpp"
#include "runtime_test_support.hpp"
#include "service_peer.hpp"
#include "../../support/samples.hpp"

using namespace armpc;
using namespace armpc::testing;

namespace {

std::vector<std::string> service_args(const std::string& config) {
  return {ARMPC_SERVICE_EXE, "--config", config, "--log-level", "debug", "--status-period-ms", "200"};
}

config::LoopConfig loop_config(const std::string& text, std::size_t i = 0) {
  return config::parse_loops(config::ConfigNode::load_string(text, "loops.yaml")["loops"]).at(i);
}

}  // namespace

TEST(ServiceDds, EveryAcceptedMeasurementIsAnsweredExactlyOnceAndRejectedOnesByStatus) {
  TempDir dir("svc-once");
  const std::string text = armpc::testing::siso_loops_yaml("siso");
  ChildProcess service(service_args(dir.write("loops.yaml", text)), dir.file("service.log"));
  Peer peer;
  ASSERT_TRUE(peer.connected("siso")) << service.log();

  // seq 1..40, with duplicates and one reordered sample injected; lock-step with the answers.
  runtime::LoopRuntime reference(loop_config(text));
  std::uint64_t duplicates = 0, reordered = 0;
  double y = 0.0, u = 0.0;
  for (std::uint64_t seq = 1; seq <= 40; ++seq) {
    peer.send("siso", seq, y, u);
    auto mv = peer.move_for("siso", seq);
    ASSERT_TRUE(mv) << "no move for seq " << seq << "\n" << service.log();
    const MeasurementSample m = measurement("siso", seq, {y}, {u});
    ASSERT_EQ(reference.on_measurement(m, m.source_stamp_ns), runtime::Outcome::move);
    EXPECT_EQ(mv->du, reference.move().du) << "seq " << seq;  // the wire adds nothing
    if (seq % 7 == 0) {
      peer.send("siso", seq, y, u);  // duplicate
      ++duplicates;
      ASSERT_TRUE(peer.status_where(
          "siso", [&](const StatusSample& s) { return s.counters.rejected.duplicate == duplicates; }));
      EXPECT_EQ(peer.last_status["siso"].last_reject_reason, RejectReason::duplicate);
      EXPECT_EQ(peer.last_status["siso"].last_reject_seq, seq);
    }
    if (seq == 20) {
      peer.send("siso", 3, y, u);  // reordered
      ++reordered;
      ASSERT_TRUE(
          peer.status_where("siso", [&](const StatusSample& s) { return s.counters.rejected.reordered == reordered; }));
    }
    u = mv->u[0];
    y = 0.9 * y + 0.1 * u;  // any deterministic response will do
  }
  ASSERT_TRUE(peer.status_where("siso", [](const StatusSample& s) { return s.counters.answered == 40; }));
  const StatusSample st = peer.last_status["siso"];
  EXPECT_EQ(st.counters.accepted, 40u);
  EXPECT_EQ(st.state, LoopState::running);
  // Exactly once: every seq 1..40 has one move, none has two.
  std::map<std::uint64_t, int> per_seq;
  peer.poll();
  for (const auto& m : peer.received) ++per_seq[m.seq];
  EXPECT_EQ(per_seq.size(), 40u);
  for (const auto& [seq, n] : per_seq) EXPECT_EQ(n, 1) << "seq " << seq;
  EXPECT_EQ(service.stop(), 0) << service.log();
}

TEST(ServiceDds, MoveAtAlphaPointThreeIsTheBlendOfTheTwoControllersMoves) {
  TempDir dir("svc-alpha");
  const std::string text = armpc::testing::siso_loops_yaml("siso");
  ChildProcess service(service_args(dir.write("loops.yaml", text)), dir.file("service.log"));
  Peer peer;
  ASSERT_TRUE(peer.connected("siso")) << service.log();
  peer.tune("siso", 1, 0.3, "test-supervisor");
  ASSERT_TRUE(peer.status_where("siso", [](const StatusSample& s) { return s.counters.tunings_applied == 1; }))
      << service.log();
  EXPECT_DOUBLE_EQ(peer.last_status["siso"].alpha, 0.3);
  const SetpointSample sp = setpoint("siso", 1, {1.0}, 0);
  peer.setpoints.write(sp);
  ASSERT_TRUE(peer.status_where("siso", [](const StatusSample& s) { return s.counters.setpoints_applied == 1; }));

  auto cfg = loop_config(text);
  auto only = [&](std::size_t i) {
    auto c = cfg;
    c.design.controllers = {cfg.design.controllers[i]};
    return c;
  };
  runtime::LoopRuntime c0(only(0)), c1(only(1));
  SetpointSample r1 = sp;
  c0.on_setpoint(r1, 0);
  c1.on_setpoint(r1, 0);
  double y = 0.0, u = 0.0;
  for (std::uint64_t seq = 1; seq <= 25; ++seq) {
    peer.send("siso", seq, y, u);
    auto mv = peer.move_for("siso", seq);
    ASSERT_TRUE(mv) << service.log();
    const MeasurementSample m = measurement("siso", seq, {y}, {u});
    ASSERT_EQ(c0.on_measurement(m, m.source_stamp_ns), runtime::Outcome::move);
    ASSERT_EQ(c1.on_measurement(m, m.source_stamp_ns), runtime::Outcome::move);
    const double expected = 0.7 * c0.move().du[0] + 0.3 * c1.move().du[0];
    EXPECT_NEAR(mv->du[0], expected, 1e-12 * (1.0 + std::abs(expected))) << "seq " << seq;
    EXPECT_DOUBLE_EQ(mv->alpha, 0.3);
    ASSERT_EQ(mv->controllers.size(), 2u);
    EXPECT_EQ(mv->controllers[0].controller, 0u);
    EXPECT_EQ(mv->controllers[1].controller, 1u);
    EXPECT_EQ(mv->controllers[0].path, SolverPath::unconstrained);
    EXPECT_EQ(mv->state, LoopState::running);
    EXPECT_GT(mv->total_solve_time_ns, 0);
    u = mv->u[0];
    y = 0.8 * y + 0.2 * u;
  }
  // The move differs from both limits (the blend is not a limit in disguise).
  EXPECT_GT(std::abs(c0.move().du[0] - c1.move().du[0]), 1e-6);
  EXPECT_EQ(service.stop(), 0) << service.log();
}

// Two supervisors: the last by seq wins, whatever order the samples arrive in, and a service
// started afterwards (transient-local Tuning) ends at the same alpha.
TEST(ServiceDds, TuningLastBySeqWinsAcrossWritersAndReachesALateService) {
  TempDir dir("svc-tuning");
  const std::string config = dir.write("loops.yaml", armpc::testing::siso_loops_yaml("siso"));
  Peer peer;
  dds::SampleWriter<TuningSample> second(peer.participant, peer.topics.tuning, dds::tuning_qos());
  // Published before any service runs: a late joiner must still get the current alpha.
  peer.tune("siso", 1, 0.2, "supervisor-a");
  TuningSample b = tuning("siso", 5, 0.8, "supervisor-b", 0);
  second.write(b);
  peer.tune("siso", 2, 0.4, "supervisor-a");  // newer in time, older by seq
  {
    ChildProcess service(service_args(config), dir.file("service1.log"));
    ASSERT_TRUE(peer.status_where("siso", [](const StatusSample& s) {
      return s.alpha == 0.8 && s.counters.tunings_applied >= 1;
    })) << service.log();
    // Live: a newer seq from writer a wins, an older one from b is refused.
    peer.tune("siso", 6, 0.6, "supervisor-a");
    ASSERT_TRUE(peer.status_where("siso", [](const StatusSample& s) { return s.alpha == 0.6; })) << service.log();
    b.seq = 4;
    b.alpha = 0.1;
    second.write(b);
    ASSERT_TRUE(peer.status_where("siso", [](const StatusSample& s) {
      return s.last_reject_reason == RejectReason::reordered && s.last_reject_seq == 4;
    })) << service.log();
    EXPECT_DOUBLE_EQ(peer.last_status["siso"].alpha, 0.6);
    EXPECT_NE(service.log().find("supervisor-a"), std::string::npos);  // logged with who asked
    EXPECT_EQ(service.stop(), 0) << service.log();
  }
  // The writers' last samples are now seq 6 (a, 0.6) and seq 4 (b, 0.1): a service started now
  // must apply 0.6 whichever arrives first.
  peer.poll();
  peer.ignored_writers.push_back(peer.status_writer["siso"]);
  peer.last_status.clear();
  ChildProcess late(service_args(config), dir.file("service2.log"));
  ASSERT_TRUE(peer.status_where("siso", [](const StatusSample& s) { return s.alpha == 0.6 && s.heartbeat >= 2; }))
      << late.log();
  ASSERT_TRUE(peer.connected("siso"));
  peer.send("siso", 1, 0.0, 0.0);
  auto mv = peer.move_for("siso", 1);
  ASSERT_TRUE(mv) << late.log();
  EXPECT_DOUBLE_EQ(mv->alpha, 0.6);
  EXPECT_EQ(late.stop(), 0) << late.log();
}

// The measurement deadline (2 Ts, DDS deadline QoS) is watched per loop: a loop whose plant
// falls silent counts its missed deadlines in Status, a loop fed in time on the same reader none.
TEST(ServiceDds, MissedMeasurementDeadlinesAreCountedPerLoop) {
  TempDir dir("svc-deadline");
  std::string text = "loops:\n";
  for (const char* id : {"quiet", "busy"})
    text += std::string("  - loop_id: ") + id + "\n    sample_time: 0.1\n" + armpc::testing::siso_model_yaml +
            armpc::testing::siso_controllers_yaml +
            "    timeouts: {max_sample_age: 5.0, hold_after_missing: 1000}\n    certification: {require: false}\n";
  ChildProcess service(service_args(dir.write("loops.yaml", text)), dir.file("service.log"));
  Peer peer;
  dds::SampleWriter<MeasurementSample> fast(peer.participant, peer.topics.measurement,
                                            dds::measurement_qos(std::chrono::milliseconds(100)));
  ASSERT_TRUE(peer.status_where("quiet", [](const StatusSample&) { return true; })) << service.log();
  ASSERT_TRUE(eventually([&] { return fast.writer().publication_matched().current_count >= 1; }));
  MeasurementSample m;
  m.y = {0.0};
  m.u_applied = {0.0};
  auto send = [&](const char* loop, std::uint64_t seq) {
    m.loop_id = loop;
    m.seq = seq;
    m.source_stamp_ns = dds::now_ns();
    fast.write(m);
  };
  std::uint64_t seq = 0;
  send("quiet", 1);
  // busy every 50 ms (a quarter of its deadline) for 1.5 s; quiet never again.
  const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(1500);
  while (std::chrono::steady_clock::now() < end) {
    send("busy", ++seq);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  m.loop_id = "busy";
  fast.dispose(m);  // a plant that is done: no deadline is watched for a disposed instance
  ASSERT_TRUE(peer.status_where("quiet", [](const StatusSample& s) { return s.counters.deadline_missed >= 3; }))
      << peer.last_status["quiet"].counters.deadline_missed << "\n"
      << service.log();
  ASSERT_TRUE(peer.status_where("busy", [&](const StatusSample& s) { return s.counters.accepted == seq; }));
  EXPECT_EQ(peer.last_status["busy"].counters.deadline_missed, 0u);
  EXPECT_NE(service.log().find("loop quiet: "), std::string::npos);
  EXPECT_EQ(service.stop(), 0) << service.log();
}

TEST(ServiceDds, UnknownLoopIdIsAnsweredByStatus) {
  TempDir dir("svc-unknown");
  ChildProcess service(service_args(dir.write("loops.yaml", armpc::testing::siso_loops_yaml("siso"))),
                       dir.file("service.log"));
  Peer peer;
  ASSERT_TRUE(peer.connected("siso")) << service.log();
  peer.send("nosuchloop", 1, 0.0, 0.0);
  ASSERT_TRUE(peer.status_where("nosuchloop", [](const StatusSample& s) {
    return s.last_reject_reason == RejectReason::unknown_loop && s.counters.rejected.unknown_loop == 1;
  })) << service.log();
  EXPECT_EQ(peer.last_status["nosuchloop"].state, LoopState::faulted);
  EXPECT_EQ(service.stop(), 0) << service.log();
}

TEST(ServiceDds, ConfigurationErrorExitsWithCodeTwoNamingKeyAndLine) {
  TempDir dir("svc-config");
  std::string text = armpc::testing::siso_loops_yaml("siso");
  text.replace(text.find("sample_time: 1.0"), 16, "sample_time: -1.0");
  ChildProcess service(service_args(dir.write("loops.yaml", text)), dir.file("service.log"));
  EXPECT_EQ(service.wait(std::chrono::seconds(30)), 2) << service.log();
  const std::string log = service.log();
  EXPECT_NE(log.find("loops.yaml:3"), std::string::npos) << log;
  EXPECT_NE(log.find("sample_time"), std::string::npos) << log;
}

TEST(ServiceDds, StopsCleanlyOnSigint) {
  TempDir dir("svc-sigint");
  ChildProcess service(service_args(dir.write("loops.yaml", armpc::testing::siso_loops_yaml("siso"))),
                       dir.file("service.log"));
  Peer peer;
  ASSERT_TRUE(peer.connected("siso")) << service.log();
  kill(service.pid(), SIGINT);
  EXPECT_EQ(service.wait(std::chrono::seconds(10)), 0) << service.log();
  EXPECT_NE(service.log().find("stopped"), std::string::npos);
}

// ---------------------------------------------------------------------------------------------
// Hostile peers: crafted samples from a hand-written writer on the domain.

namespace {

std::string unique_id(const char* what) { return armpc::dds::testing::unique_loop_id(what); }

// The hostile tests' own supervisor, stamping now.
TuningSample tuning(const std::string& loop, std::uint64_t seq, double alpha) {
  return armpc::testing::tuning(loop, seq, alpha, "hostile-test", dds::now_ns());
}
SetpointSample setpoint(const std::string& loop, std::uint64_t seq, double r) {
  return armpc::testing::setpoint(loop, seq, {r}, dds::now_ns());
}

// A service with one SISO loop of a unique id (`extra` appended to it), and this test's peer.
struct ServedLoop {
  explicit ServedLoop(const char* tag, const std::string& extra = "")
      : dir(tag),
        loop(unique_id(tag)),
        service(service_args(dir.write("loops.yaml", armpc::testing::siso_loops_yaml(loop, extra))),
                dir.file("service.log")) {}
  TempDir dir;
  std::string loop;
  ChildProcess service;
  Peer peer;
};

// Every state the monitor's table showed for `loop`, in order.
std::vector<std::string> states_shown(const std::string& table, const std::string& loop) {
  std::vector<std::string> states;
  std::istringstream in(table);
  for (std::string line; std::getline(in, line);) {
    std::istringstream row(line);
    std::string id, state;
    if (row >> id >> state && id == loop) states.push_back(state);
  }
  return states;
}

}  // namespace

TEST(ServiceDds, OneMeasurementWithAHugeSeqIsRefusedAndTheLoopGoesOn) {
  auto&& [dir, loop, service, peer] = ServedLoop("seqjump");
  ASSERT_TRUE(peer.connected(loop)) << service.log();
  for (std::uint64_t seq = 1; seq <= 5; ++seq) {
    peer.send(loop, seq, 0.0, 0.0);
    ASSERT_TRUE(peer.move_for(loop, seq)) << "seq " << seq << "\n" << service.log();
  }
  // One sample at seq 1000000 and one at UINT64_MAX: each refused, neither becomes the loop's last.
  std::uint64_t jumps = 0;
  for (std::uint64_t crafted : {std::uint64_t{1000000}, std::numeric_limits<std::uint64_t>::max()}) {
    peer.send(loop, crafted, 0.0, 0.0);
    ++jumps;
    ASSERT_TRUE(peer.status_where(loop, [&](const StatusSample& s) { return s.counters.rejected.seq_jump == jumps; }))
        << service.log();
    EXPECT_EQ(peer.last_status[loop].last_reject_reason, RejectReason::seq_jump);
    EXPECT_EQ(peer.last_status[loop].last_reject_seq, crafted);
  }
  for (std::uint64_t seq = 6; seq <= 10; ++seq) {
    peer.send(loop, seq, 0.0, 0.0);
    ASSERT_TRUE(peer.move_for(loop, seq)) << "seq " << seq << " after the crafted ones\n" << service.log();
  }
  ASSERT_TRUE(peer.status_where(loop, [](const StatusSample& s) { return s.counters.answered == 10; }));
  const StatusCounters& c = peer.last_status[loop].counters;
  EXPECT_EQ(c.rejected.reordered, 0u);
  EXPECT_EQ(c.samples_lost, 0u);  // a refused jump is no gap
  EXPECT_EQ(peer.last_status[loop].state, LoopState::running);
  EXPECT_EQ(service.stop(), 0) << service.log();
}

TEST(ServiceDds, TuningAndSetpointWithSeqUint64MaxAreRefusedAndLaterOnesApplied) {
  auto&& [dir, loop, service, peer] = ServedLoop("cmdjump");
  ASSERT_TRUE(peer.connected(loop)) << service.log();
  const std::uint64_t max = std::numeric_limits<std::uint64_t>::max();
  peer.tunings.write(tuning(loop, max, 1.0));
  ASSERT_TRUE(peer.status_where(loop, [](const StatusSample& s) { return s.counters.rejected.seq_jump == 1; }))
      << service.log();
  EXPECT_EQ(peer.last_status[loop].alpha, 0.0);
  peer.setpoints.write(setpoint(loop, max, 2.0));
  ASSERT_TRUE(peer.status_where(loop, [](const StatusSample& s) { return s.counters.rejected.seq_jump == 2; }))
      << service.log();
  EXPECT_EQ(peer.last_status[loop].counters.setpoints_applied, 0u);
  // The clients' numbering (next_command_seq: the clock in us) is applied afterwards.
  peer.tunings.write(tuning(loop, next_command_seq(0, dds::now_ns()), 0.5));
  ASSERT_TRUE(peer.status_where(loop, [](const StatusSample& s) { return s.counters.tunings_applied == 1; }))
      << service.log();
  EXPECT_EQ(peer.last_status[loop].alpha, 0.5);
  peer.setpoints.write(setpoint(loop, next_command_seq(0, dds::now_ns()), 1.5));
  ASSERT_TRUE(peer.status_where(loop, [](const StatusSample& s) { return s.counters.setpoints_applied == 1; }))
      << service.log();
  // A plain counter (seq 1000000, far below the clock) is plausible: last by seq still wins.
  peer.tunings.write(tuning(loop, 1000000, 1.0));
  ASSERT_TRUE(peer.status_where(loop, [](const StatusSample& s) { return s.counters.rejected.reordered == 1; }));
  EXPECT_EQ(service.stop(), 0) << service.log();
}

// USER_DATA fields: "KEY=VALUE" joined by " "; a value runs to the next " armpc-" field.
TEST(ServiceDds, UserDataFieldsAreFoundByTheirKeys) {
  const std::string two = "armpc-plant=line plant armpc-loop=line1";
  EXPECT_EQ(dds::user_data_field(two, "armpc-plant"), "line plant");
  EXPECT_EQ(dds::user_data_field(two, "armpc-loop"), "line1");
  EXPECT_EQ(dds::user_data_field(two, "armpc-rank"), std::nullopt);
  EXPECT_EQ(dds::user_data_field("xarmpc-loop=a", "armpc-loop"), std::nullopt);
  EXPECT_EQ(dds::user_data_field("armpc-endpoints=0a 0b", "armpc-endpoints"), "0a 0b");
  const dds::Qos q = dds::measurement_writer_qos(ts, "p", "line1");
  EXPECT_EQ(dds::user_data_field(q.get(), "armpc-plant"), "p");
  EXPECT_EQ(dds::user_data_field(q.get(), "armpc-loop"), "line1");
  EXPECT_EQ(dds::user_data_field(dds::measurement_writer_qos(ts, "p").get(), "armpc-loop"), std::nullopt);
}

// Status.plant_writers counts the Measurement writers naming the loop (USER_DATA armpc-loop)
// that the service has discovered: armpc-plant waits for its own before its seq 1, since
// discovery runs both ways and a sample written before the service knows the writer is late.
TEST(ServiceDds, StatusCountsTheDiscoveredPlantWritersThatNameTheLoop) {
  auto&& [dir, loop, service, peer] = ServedLoop("plantw");
  ASSERT_TRUE(peer.connected(loop)) << service.log();
  ASSERT_TRUE(peer.status_where(loop, [](const StatusSample& s) { return s.plant_writers == 0; }));
  {
    // Writers naming another loop, or a loop id that is not an identifier, count for nobody.
    dds::SampleWriter<MeasurementSample> other(peer.participant, peer.topics.measurement,
                                               dds::measurement_writer_qos(ts, "p", "another-loop"));
    dds::SampleWriter<MeasurementSample> garbled(peer.participant, peer.topics.measurement,
                                                 dds::measurement_writer_qos(ts, "p", loop + "\x1b[2J"));
    dds::SampleWriter<MeasurementSample> plant(peer.participant, peer.topics.measurement,
                                               dds::measurement_writer_qos(ts, "p", loop));
    ASSERT_TRUE(peer.status_where(loop, [](const StatusSample& s) { return s.plant_writers == 1; })) << service.log();
    dds::SampleWriter<MeasurementSample> second(peer.participant, peer.topics.measurement,
                                                dds::measurement_writer_qos(ts, "p2", loop));
    ASSERT_TRUE(peer.status_where(loop, [](const StatusSample& s) { return s.plant_writers == 2; })) << service.log();
  }
  // Gone with their participant's writers.
  ASSERT_TRUE(peer.status_where(loop, [](const StatusSample& s) { return s.plant_writers == 0; })) << service.log();
  EXPECT_EQ(service.stop(), 0) << service.log();
}

TEST(ServiceDds, ALoopBoundToItsPlantRefusesEveryOtherWriterAndNamesItInStatus) {
  auto&& [dir, loop, service, peer] = ServedLoop("bound", "    plant: line-plant\n");
  ASSERT_TRUE(peer.connected(loop)) << service.log();
  for (std::uint64_t seq = 1; seq <= 3; ++seq) peer.send(loop, seq, 0.0, 0.0);
  ASSERT_TRUE(peer.status_where(loop, [](const StatusSample& s) { return s.counters.rejected.not_permitted == 3; }))
      << service.log();
  const StatusSample refused = peer.last_status[loop];
  EXPECT_EQ(refused.state, LoopState::waiting);
  EXPECT_EQ(refused.counters.accepted, 0u);
  EXPECT_EQ(refused.refused_writer.size(), 32u) << refused.refused_writer;  // the rogue's GUID
  EXPECT_NE(refused.last_error.find("not the loop's plant 'line-plant'"), std::string::npos) << refused.last_error;

  // The plant: a writer giving the configured name owns the loop from its first sample.
  dds::SampleWriter<MeasurementSample> plant(peer.participant, peer.topics.measurement,
                                             dds::measurement_writer_qos(ts, "line-plant"));
  ASSERT_TRUE(eventually([&] { return plant.writer().publication_matched().current_count >= 1; }));
  MeasurementSample m;
  m.loop_id = loop;
  m.y = {0.0};
  m.u_applied = {0.0};
  for (std::uint64_t seq = 1; seq <= 3; ++seq) {
    m.seq = seq;
    m.source_stamp_ns = dds::now_ns();
    plant.write(m);
    ASSERT_TRUE(peer.move_for(loop, seq)) << "plant seq " << seq << "\n" << service.log();
    peer.send(loop, 100 + seq, 0.0, 0.0);  // the rogue keeps trying: refused every time
  }
  ASSERT_TRUE(peer.status_where(loop, [](const StatusSample& s) { return s.counters.rejected.not_permitted == 6; }));
  EXPECT_EQ(peer.last_status[loop].counters.answered, 3u);

  // A name from the wire with escape and control characters reaches Status only escaped.
  dds::SampleWriter<MeasurementSample> rogue(peer.participant, peer.topics.measurement,
                                             dds::measurement_writer_qos(ts, "evil\x1b]0;x\x07\nname"));
  ASSERT_TRUE(eventually([&] { return rogue.writer().publication_matched().current_count >= 1; }));
  m.seq = 1;
  m.source_stamp_ns = dds::now_ns();
  rogue.write(m);
  ASSERT_TRUE(peer.status_where(loop, [](const StatusSample& s) { return s.counters.rejected.not_permitted == 7; }));
  const StatusSample named = peer.last_status[loop];
  // Escaped, then cut to the Status field's name length: the escape and the newline are text.
  EXPECT_EQ(named.refused_writer.substr(33, 28), "invalid:evil\\x1b]0;x\\x07\\x0a") << named.refused_writer;
  for (const char c : named.refused_writer) EXPECT_TRUE(c >= 0x20 && c < 0x7f) << named.refused_writer;
  for (const std::string* text : {&named.refused_writer, &named.last_error})
    for (char c : *text) EXPECT_GE(static_cast<unsigned char>(c), 0x20) << *text;
  EXPECT_EQ(service.stop(), 0) << service.log();
}

// A requester name is logged and shown in Status: one with a terminal escape and a command is
// refused (not-permitted), changes nothing, and reaches Status only escaped.
TEST(ServiceDds, ATuningWithAHostileRequesterIsRefusedAndShownEscaped) {
  auto&& [dir, loop, service, peer] = ServedLoop("badreq");
  ASSERT_TRUE(peer.connected(loop)) << service.log();
  TuningSample t = tuning(loop, next_command_seq(0, dds::now_ns()), 0.5);
  t.requester = "\x1b[2J$(touch x)";
  peer.tunings.write(t);
  ASSERT_TRUE(peer.status_where(loop, [&](const StatusSample& s) {
    return s.last_reject_seq == t.seq && s.last_reject_reason == RejectReason::not_permitted;
  })) << service.log();
  const StatusSample& st = peer.last_status[loop];
  EXPECT_EQ(st.alpha, 0.0);
  EXPECT_EQ(st.counters.tunings_applied, 0u);
  EXPECT_NE(st.last_error.find("requester \"\\x1b[2J$(touch x)\" must start with a letter"), std::string::npos)
      << st.last_error;
  for (char c : st.last_error) EXPECT_TRUE(c >= 0x20 && c < 0x7f) << static_cast<int>(c);
  // The same order from a well-named requester is applied.
  t.seq += 1;
  t.requester = "operator-1";
  peer.tunings.write(t);
  ASSERT_TRUE(peer.status_where(loop, [](const StatusSample& s) { return s.counters.tunings_applied == 1; }))
      << service.log();
  EXPECT_EQ(peer.last_status[loop].alpha, 0.5);
  EXPECT_EQ(service.stop(), 0) << service.log();
}

// A writer's USER_DATA name is hostile text too: one carrying a terminal escape and a command is
// refused like any other stranger and reaches Status only escaped (printable ASCII).
TEST(ServiceDds, AHostileWriterNameReachesStatusOnlyEscaped) {
  auto&& [dir, loop, service, peer] = ServedLoop("badname", "    plant: line-plant\n");
  ASSERT_TRUE(peer.connected(loop)) << service.log();
  dds::SampleWriter<MeasurementSample> rogue(peer.participant, peer.topics.measurement,
                                             dds::measurement_writer_qos(ts, "p\x1b[2J$(id)"));
  ASSERT_TRUE(eventually([&] { return rogue.writer().publication_matched().current_count >= 1; }));
  rogue.write(measurement(loop, 1, {0.0}, {0.0}));
  ASSERT_TRUE(peer.status_where(loop, [](const StatusSample& s) { return s.counters.rejected.not_permitted == 1; }))
      << service.log();
  const std::string& name = peer.last_status[loop].refused_writer;
  EXPECT_NE(name.find("invalid:p\\x1b[2J$(id)"), std::string::npos) << name;
  for (char c : name) EXPECT_TRUE(c >= 0x20 && c < 0x7f) << static_cast<int>(c);
  EXPECT_EQ(peer.last_status[loop].counters.accepted, 0u);
  EXPECT_EQ(service.stop(), 0) << service.log();
}

TEST(ServiceDds, WarningsForUnknownLoopIdsAreRateLimitedWithACount) {
  auto&& [dir, loop, service, peer] = ServedLoop("flood");
  ASSERT_TRUE(peer.connected(loop)) << service.log();
  const std::string ghost = loop + "-ghost";
  const std::uint64_t n = 2000;
  for (std::uint64_t seq = 1; seq <= n; ++seq) {
    peer.send(ghost, seq, 0.0, 0.0);
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  // The last one has been handled (a keep-last reader may have dropped a few of a burst).
  ASSERT_TRUE(peer.status_where(ghost, [&](const StatusSample& s) { return s.last_reject_seq == n; }))
      << peer.last_status[ghost].counters.rejected.unknown_loop;
  EXPECT_GE(peer.last_status[ghost].counters.rejected.unknown_loop, n / 2);
  const std::string log = service.log();
  std::size_t lines = 0;
  for (std::size_t at = log.find("which this service does not host"); at != std::string::npos;
       at = log.find("which this service does not host", at + 1))
    ++lines;
  EXPECT_GE(lines, 1u);
  EXPECT_LE(lines, 3u) << "one line per 10 s, the run takes a few seconds";
  EXPECT_NE(log.find("samples for this id in all"), std::string::npos) << log;
  EXPECT_EQ(service.stop(), 0) << service.log();
}

TEST(ServiceDds, SeqsBeforeTheFirstAcceptedMeasurementCountAsLost) {
  auto&& [dir, loop, service, peer] = ServedLoop("firstlost");
  ASSERT_TRUE(peer.connected(loop)) << service.log();
  peer.send(loop, 3, 0.0, 0.0);  // seq 1 and 2 never reached the service
  ASSERT_TRUE(peer.move_for(loop, 3)) << service.log();
  ASSERT_TRUE(peer.status_where(loop, [](const StatusSample& s) { return s.counters.samples_lost == 2; }))
      << peer.last_status[loop].counters.samples_lost;
  EXPECT_EQ(service.stop(), 0) << service.log();
}

TEST(ServiceDds, TheMonitorShowsAKilledServicesLoopsAsStale) {
  auto&& [dir, loop, service, peer] = ServedLoop("stale");
  ASSERT_TRUE(peer.connected(loop)) << service.log();
  peer.send(loop, 1, 0.0, 0.0);
  ASSERT_TRUE(peer.move_for(loop, 1)) << service.log();
  ChildProcess monitor(
      {ARMPC_MONITOR_EXE, "watch", "--duration", "8", "--period-ms", "250", "--stale-after-ms", "1500"},
      dir.file("monitor.log"));
  auto shown = [&](const char* state) {
    const auto states = states_shown(monitor.log(), loop);
    return std::find(states.begin(), states.end(), state) != states.end();
  };
  ASSERT_TRUE(eventually([&] { return shown("running"); }, std::chrono::seconds(20))) << monitor.log();
  EXPECT_EQ(monitor.log().find("STALE"), std::string::npos) << monitor.log();
  kill(service.pid(), SIGKILL);
  ASSERT_EQ(service.wait(std::chrono::seconds(10)), 128 + SIGKILL);
  EXPECT_EQ(monitor.wait(std::chrono::seconds(30)), 0) << monitor.log();
  const std::string log = monitor.log();
  EXPECT_TRUE(shown("stale")) << log;
  EXPECT_EQ(states_shown(log, loop).back(), "stale") << log;
  EXPECT_NE(log.find("(the last one said running)"), std::string::npos) << log;
}

// Three workers route each Measurement by its instance handle (dds/instance_routes.hpp): every
// loop's samples reach the worker that hosts it and each is answered once, and a loop id the
// service does not host still reaches a worker that answers it by Status.
TEST(ServiceDds, ThreeWorkersAnswerEachLoopOnceAndAnUnknownIdByStatus) {
  TempDir dir("svc-routes");
  const std::string base = unique_id("route");
  std::string loops = "loops:\n";
  std::vector<std::string> ids;
  for (int i = 0; i < 6; ++i) {
    ids.push_back(base + "-" + std::to_string(i));
    loops += armpc::testing::siso_loops_yaml(ids.back()).substr(std::string("loops:\n").size());
  }
  ChildProcess service(
      {ARMPC_SERVICE_EXE, "--config", dir.write("loops.yaml", loops), "--workers", "3", "--status-period-ms", "200"},
      dir.file("service.log"));
  Peer peer;
  for (const std::string& id : ids) ASSERT_TRUE(peer.connected(id)) << id << "\n" << service.log();
  for (std::uint64_t seq = 1; seq <= 3; ++seq)
    for (const std::string& id : ids) {
      peer.send(id, seq, 0.0, 0.0);
      ASSERT_TRUE(peer.move_for(id, seq)) << id << " seq " << seq << "\n" << service.log();
    }
  const std::string ghost = base + "-ghost";
  peer.send(ghost, 1, 0.0, 0.0);
  ASSERT_TRUE(peer.status_where(ghost, [](const StatusSample& s) { return s.counters.rejected.unknown_loop == 1; }))
      << service.log();
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  peer.poll();
  std::map<std::string, int> answers;
  for (const MoveSample& m : peer.received) ++answers[m.loop_id + " " + std::to_string(m.seq)];
  for (const auto& [key, n] : answers) EXPECT_EQ(n, 1) << key << " answered " << n << " times";
  EXPECT_EQ(answers.size(), ids.size() * 3);
  const std::string log = service.log();
  EXPECT_EQ(log.find("did not verify"), std::string::npos) << "routing by instance handle is in force\n" << log;
  EXPECT_EQ(service.stop(), 0) << log;
}

// Seq 1 at start-up with several workers: a plant whose writer is matched with *some* reader of
// the service may write seq 1 before the reader of its loop's worker has matched it (137 of 300
// loops once missed their seq 1). Each worker's Status writer names its Measurement reader and
// Move writers (USER_DATA armpc-endpoints); the plant waits for exactly those.
TEST(ServiceDds, EachWorkersStatusWriterNamesItsEndpointsAndAPlantStartedAtOnceGetsSeqOneAnswered) {
  TempDir dir("svc-endpoints");
  const std::string a = unique_id("ep-a"), b = a + "-b";  // loop 0 on worker 0, loop 1 on worker 1
  const std::string loops =
      armpc::testing::siso_loops_yaml(a) + armpc::testing::siso_loops_yaml(b).substr(std::string("loops:\n").size());
  const std::string sim = dir.write("sim.yaml", [] {
    std::string model = armpc::testing::siso_model_yaml;
    model.replace(model.find("    model:"), 10, "model:");
    return "sample_time: 1.0\nsamples: 3\nplant:\n  transfer_function: {num_s: [1], den_s: [15, 23, 9, 1]}\n" + model +
           "controllers:\n  - {id: c, prediction_horizon: 10, control_horizon: 1, move_weight: [1.0]}\n";
  }());
  const std::string plant_file =
      dir.write("plant.yaml", "mode: lockstep\ntimeout: 5\nloops:\n  - {loop_id: " + a +
                                  ", simulation: sim.yaml}\n  - {loop_id: " + b + ", simulation: sim.yaml}\n");
  ChildProcess service({ARMPC_SERVICE_EXE, "--config", dir.write("loops.yaml", loops), "--workers", "2"},
                       dir.file("service.log"));
  ChildProcess plant({ARMPC_PLANT_EXE, "--config", plant_file, "--no-schedules"}, dir.file("plant.log"));

  Peer peer;
  std::map<std::string, std::string> endpoints;  // per loop, from its Status writer's discovery data
  ASSERT_TRUE(eventually([&] {
    peer.poll();
    for (const std::string& loop : {a, b}) {
      const auto w = peer.status_writer.find(loop);
      if (w == peer.status_writer.end()) continue;
      dds_builtintopic_endpoint_t* ep = dds_get_matched_publication_data(peer.statuses.reader().handle(), w->second);
      if (ep == nullptr) continue;
      endpoints[loop] = dds::user_data_field(ep->qos, "armpc-endpoints").value_or("");
      dds_builtintopic_free_endpoint(ep);
    }
    return endpoints.size() == 2;
  })) << service.log();
  auto guids = [](const std::string& text) {
    std::vector<std::string> g;
    std::istringstream in(text);
    for (std::string s; in >> s;) g.push_back(s);
    return g;
  };
  const auto ga = guids(endpoints[a]), gb = guids(endpoints[b]);
  ASSERT_EQ(ga.size(), 2u) << endpoints[a];  // one Measurement reader, one Move writer (one Ts)
  ASSERT_EQ(gb.size(), 2u) << endpoints[b];
  EXPECT_NE(ga[0], gb[0]) << "two workers, two Measurement readers";
  EXPECT_TRUE(eventually([&] { return dds::matched_with(peer.measurements.writer().handle(), true, ga[0]); }));
  EXPECT_TRUE(eventually([&] { return dds::matched_with(peer.moves.reader().handle(), false, gb[1]); }));

  ASSERT_EQ(plant.wait(std::chrono::seconds(60)), 0) << plant.log() << "\n--- service\n" << service.log();
  for (const std::string& loop : {a, b})
    EXPECT_NE(plant.log().find("loop " + loop + ": 3 samples, 0 without a move"), std::string::npos) << plant.log();
  EXPECT_EQ(service.stop(), 0) << service.log();
}
