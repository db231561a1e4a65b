// armpc-supervisor against a real armpc-service: set is acknowledged through Status, refused
// orders exit 4 with the reason, a schedule is applied in order, and a second supervisor
// process continues the seq (it is not ignored as older). Two supervisors racing on one loop
// and a monitor recording it: the last Tuning by seq wins and all of them see it.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>

#include "dds/qos.hpp"
#include "dds/sample_endpoints.hpp"
#include "config/config_node.hpp"
#include "config/loop_config.hpp"
#include "runtime/loop_runtime.hpp"
#include "../../support/csv.hpp"
#include "runtime_test_support.hpp"
#include "service_peer.hpp"

using namespace armpc;
using namespace armpc::testing;

#ifdef ARMPC_SUPERVISOR_EXE
namespace {
double status_alpha(dds::SampleReader<StatusSample>& r, const std::string& loop, double& last) {
  r.take_each([&](const StatusSample& s, const dds_sample_info_t&) {
    if (s.loop_id == loop) last = s.alpha;
  });
  return last;
}
int run(const std::vector<std::string>& args, const TempDir& dir, const std::string& log) {
  ChildProcess p(args, dir.file(log));
  const int rc = p.wait(std::chrono::seconds(60));
  if (rc != 0) std::fprintf(stderr, "%s\n", p.log().c_str());
  return rc;
}
}  // namespace

TEST(Supervisor, SetScheduleAndRefusal) {
  TempDir dir("supervisor");
  std::string loops = armpc::testing::siso_loops_yaml("free");
  loops += "  - loop_id: strict\n    sample_time: 1.0\n" + std::string(armpc::testing::siso_model_yaml) +
           armpc::testing::siso_controllers_yaml + "    certification: {require: switching, sdp_max_states: 0}\n";
  ChildProcess service = start_service(dir, loops);
  dds::Participant participant;
  dds::Topics topics(participant);
  dds::SampleReader<StatusSample> statuses(participant, topics.status, dds::status_qos(std::chrono::seconds(3)));
  double alpha = -1.0;

  EXPECT_EQ(
      run({ARMPC_SUPERVISOR_EXE, "set", "--loop", "free", "--alpha", "0.4", "--requester", "op-1"}, dir, "s1.log"), 0);
  EXPECT_TRUE(eventually([&] { return status_alpha(statuses, "free", alpha) == 0.4; }));
  // A second supervisor process: its seq continues from the topic's history, so it wins.
  EXPECT_EQ(
      run({ARMPC_SUPERVISOR_EXE, "set", "--loop", "free", "--alpha", "0.9", "--requester", "op-2"}, dir, "s2.log"), 0);
  EXPECT_TRUE(eventually([&] { return status_alpha(statuses, "free", alpha) == 0.9; }));
  EXPECT_NE(service.log().find("op-2"), std::string::npos);

  // Without the SDP the strict loop's pair is certified 'frozen' only and the loop requires
  // 'switching' (see the LoopRuntime tests): blending is refused, the limits are not.
  const int refused = run({ARMPC_SUPERVISOR_EXE, "set", "--loop", "strict", "--alpha", "0.5"}, dir, "s3.log");
  EXPECT_EQ(refused, 4) << armpc::testing::read_text(dir.file("s3.log"));
  EXPECT_NE(armpc::testing::read_text(dir.file("s3.log")).find("not-permitted"), std::string::npos);
  EXPECT_EQ(run({ARMPC_SUPERVISOR_EXE, "set", "--loop", "strict", "--alpha", "1"}, dir, "s4.log"), 0);

  const std::string sched = dir.write(
      "schedule.yaml", "entries:\n  - {at: 0.0, loop: free, alpha: 0.2}\n  - {at: 0.3, loop: free, alpha: 0.7}\n");
  EXPECT_EQ(run({ARMPC_SUPERVISOR_EXE, "schedule", sched}, dir, "s5.log"), 0);
  EXPECT_TRUE(eventually([&] { return status_alpha(statuses, "free", alpha) == 0.7; }));
  EXPECT_NE(armpc::testing::read_text(dir.file("s5.log")).find("alpha 0.2"), std::string::npos);

  const std::string bad = dir.write("bad.yaml", "entries:\n  - {at: 1.0, loop: free, alpha: 1.5}\n");
  EXPECT_EQ(run({ARMPC_SUPERVISOR_EXE, "schedule", bad}, dir, "s6.log"), 2);
  EXPECT_EQ(service.stop(), 0) << service.log();
}

// `setpoint LOOP r1,..`: applied (the next move aims at it, as an in-process loop with that
// setpoint computes), a wrong size refused with the reason (exit 4), a bad number exit 2.
TEST(Supervisor, SetpointVerbIsAppliedOrRefusedWithTheReason) {
  TempDir dir("supervisor-setpoint");
  const std::string loops = armpc::testing::siso_loops_yaml("sp");
  ChildProcess service = start_service(dir, loops);
  armpc::testing::Peer peer;
  ASSERT_TRUE(peer.connected("sp")) << service.log();
  EXPECT_EQ(run({ARMPC_SUPERVISOR_EXE, "setpoint", "sp", "1.5"}, dir, "p1.log"), 0);
  EXPECT_NE(armpc::testing::read_text(dir.file("p1.log")).find("applied"), std::string::npos);
  ASSERT_TRUE(peer.status_where("sp", [](const StatusSample& s) { return s.counters.setpoints_applied == 1; }));

  runtime::LoopRuntime reference(
      config::parse_loops(config::ConfigNode::load_string(loops, "loops.yaml")["loops"]).at(0));
  SetpointSample r;
  r.loop_id = "sp";
  r.seq = 1;
  r.r = {1.5};
  ASSERT_EQ(reference.on_setpoint(r, dds::now_ns()), runtime::Outcome::applied);
  peer.send("sp", 1, 0.0, 0.0);
  const auto mv = peer.move_for("sp", 1);
  ASSERT_TRUE(mv) << service.log();
  MeasurementSample m;
  m.loop_id = "sp";
  m.seq = 1;
  m.source_stamp_ns = dds::now_ns();
  m.y = {0.0};
  m.u_applied = {0.0};
  ASSERT_EQ(reference.on_measurement(m, m.source_stamp_ns), runtime::Outcome::move);
  EXPECT_EQ(mv->du, reference.move().du);
  EXPECT_GT(mv->du.at(0), 0.0) << "toward the new setpoint";

  const int wrong = run({ARMPC_SUPERVISOR_EXE, "setpoint", "sp", "1,2"}, dir, "p2.log");
  EXPECT_EQ(wrong, 4);
  EXPECT_NE(armpc::testing::read_text(dir.file("p2.log")).find("dimension"), std::string::npos)
      << armpc::testing::read_text(dir.file("p2.log"));
  EXPECT_EQ(run({ARMPC_SUPERVISOR_EXE, "setpoint", "sp", "1,x"}, dir, "p3.log"), 2);
  EXPECT_NE(armpc::testing::read_text(dir.file("p3.log")).find("entry 2 of r"), std::string::npos);
  EXPECT_EQ(service.stop(), 0) << service.log();
}

// `limits LOOP --u-max ..`: applied (Status counters.limits_applied), a limit the loop was not
// configured with refused with the reason (4), a bad number 2.
TEST(Supervisor, LimitsVerbIsAppliedOrRefusedWithTheReason) {
  TempDir dir("supervisor-limits");
  const std::string loops = armpc::testing::siso_loops_yaml("lim", "    limits: {du_min: -0.5, du_max: 0.5}\n");
  ChildProcess service = start_service(dir, loops);
  armpc::testing::Peer peer;
  ASSERT_TRUE(peer.connected("lim")) << service.log();
  EXPECT_EQ(run({ARMPC_SUPERVISOR_EXE, "limits", "lim", "--u-max", "0.5", "--du-min", "-.inf", "--requester", "op-7"},
                dir, "l1.log"),
            0);
  ASSERT_TRUE(peer.status_where("lim", [](const StatusSample& s) { return s.counters.limits_applied == 1; }));
  EXPECT_NE(service.log().find("op-7"), std::string::npos);
  const int refused = run({ARMPC_SUPERVISOR_EXE, "limits", "lim", "--y-max", "2"}, dir, "l2.log");
  EXPECT_EQ(refused, 4);
  EXPECT_NE(armpc::testing::read_text(dir.file("l2.log")).find("was not configured"), std::string::npos)
      << armpc::testing::read_text(dir.file("l2.log"));
  EXPECT_EQ(run({ARMPC_SUPERVISOR_EXE, "limits", "lim", "--u-max", "0.5,a"}, dir, "l3.log"), 2);
  EXPECT_EQ(run({ARMPC_SUPERVISOR_EXE, "limits", "lim"}, dir, "l4.log"), 2);
  EXPECT_EQ(service.stop(), 0) << service.log();
}

TEST(Supervisor, DemoLoopsBlendAtHalf) {
  // The shipped demo loops file as it is: alpha 0.5 on both loops is applied with certification
  // required (the default, frozen). demo-siso's pair is certified 'switching' (a common
  // Lyapunov function), so its blend goes at once; demo-2x2's is certified 'frozen' (the exact
  // segment test on its rank-2 change), so its alpha ramps at the rate limit while the loop
  // runs: a plant simulates both loops in real time, as the networked demo does.
  TempDir dir("supervisor-demo");
  const char* source = std::getenv("ARMPC_SOURCE_DIR");
  ASSERT_NE(source, nullptr);
  const std::string examples = std::string(source) + "/deploy/examples/";
  const std::string demo = examples + "demo-loops.yaml";
  const std::string text = armpc::testing::read_text(demo);
  ASSERT_EQ(text.find("require: false"), std::string::npos);
  ASSERT_EQ(text.find("require: none"), std::string::npos);
  ChildProcess service({ARMPC_SERVICE_EXE, "--config", demo, "--status-period-ms", "200"}, dir.file("service.log"));
  const std::string plant_file =
      dir.write("plant.yaml", "mode: realtime\nloops:\n  - {loop_id: demo-siso, simulation: " + examples +
                                  "demo-siso.yaml, samples: 2000}\n  - {loop_id: demo-2x2, simulation: " + examples +
                                  "demo-2x2.yaml, samples: 2000}\n");
  dds::Participant participant;
  dds::Topics topics(participant);
  dds::SampleReader<StatusSample> statuses(participant, topics.status, dds::status_qos(std::chrono::seconds(3)));
  std::map<std::string, StatusSample> last;
  auto alpha_of = [&](const std::string& loop) {
    statuses.take_each([&](const StatusSample& s, const dds_sample_info_t&) { last[s.loop_id] = s; });
    return last.count(loop) ? last[loop].alpha : -1.0;
  };
  // The service certifies both blends before it publishes a Status (seconds of CPU for the 2x2
  // pair, more on a loaded machine): the supervisor's 30 s wait starts once the loops are up.
  ASSERT_TRUE(
      eventually([&] { return alpha_of("demo-siso") >= 0.0 && alpha_of("demo-2x2") >= 0.0; }, std::chrono::seconds(90)))
      << service.log();
  // The plant after them: it waits 30 s for a service, and on a loaded machine the design
  // alone took 39 s (the plant had given up, and the 2x2 loop's alpha, which ramps per sample,
  // never moved).
  ChildProcess plant({ARMPC_PLANT_EXE, "--config", plant_file, "--no-schedules"}, dir.file("plant.log"));
  for (const std::string loop : {"demo-siso", "demo-2x2"}) {
    EXPECT_EQ(run({ARMPC_SUPERVISOR_EXE, "set", "--loop", loop, "--alpha", "0.5", "--wait", "30"}, dir, loop + ".log"),
              0)
        << armpc::testing::read_text(dir.file(loop + ".log"));
    EXPECT_TRUE(eventually([&] { return alpha_of(loop) == 0.5; }, std::chrono::seconds(60)))
        << loop << " alpha " << alpha_of(loop) << "\n"
        << service.log();
  }
  // Status carries each blend's certificate level and rho.
  ASSERT_EQ(last.count("demo-2x2"), 1u);
  EXPECT_EQ(last["demo-siso"].certificate_level, CertificateLevel::switching);
  EXPECT_EQ(last["demo-2x2"].certificate_level, CertificateLevel::frozen);
  EXPECT_GT(last["demo-2x2"].certificate_rho, 0.5);
  EXPECT_LT(last["demo-2x2"].certificate_rho, 1.0);
  EXPECT_NE(armpc::testing::read_text(dir.file("demo-2x2.log")).find("ramping"), std::string::npos);
#ifdef ARMPC_MONITOR_EXE
  // armpc-monitor watch shows the level and rho in each loop's row.
  ChildProcess monitor({ARMPC_MONITOR_EXE, "watch", "--duration", "2", "--period-ms", "500"}, dir.file("monitor.log"));
  EXPECT_EQ(monitor.wait(std::chrono::seconds(30)), 0) << monitor.log();
  char rho[32];
  std::snprintf(rho, sizeof rho, "frozen %.4f", last["demo-2x2"].certificate_rho);
  const std::string table = monitor.log();
  EXPECT_NE(table.find("certificate"), std::string::npos) << table;
  const auto row = table.rfind("demo-2x2 ");
  ASSERT_NE(row, std::string::npos) << table;
  EXPECT_NE(table.substr(row, table.find('\n', row) - row).find(rho), std::string::npos) << table;
  EXPECT_NE(table.find("switching 0."), std::string::npos) << table;
#endif
  const std::string log = service.log();
  EXPECT_NE(log.find("loop demo-siso: tuning seq"), std::string::npos) << log;
  EXPECT_NE(log.find("certification required (frozen); (0,1): switching, rho"), std::string::npos) << log;
  EXPECT_NE(log.find("certification required (frozen); (0,1): frozen, rho"), std::string::npos) << log;
  EXPECT_EQ(service.stop(), 0) << log;
}

#ifdef ARMPC_MONITOR_EXE
TEST(Supervisor, TwoSupervisorsAndAMonitorOnOneLoopAllSeeTheLastTuningBySeq) {
  TempDir dir("supervisor-race");
  ChildProcess service({ARMPC_SERVICE_EXE, "--config", dir.write("loops.yaml", armpc::testing::siso_loops_yaml("race")),
                        "--status-period-ms", "100"},
                       dir.file("service.log"));
  dds::Participant participant;
  dds::Topics topics(participant);
  dds::SampleReader<StatusSample> statuses(participant, topics.status, dds::status_qos(std::chrono::seconds(3)));
  dds::Qos deep = dds::tuning_qos();
  dds_qset_history(deep.get(), DDS_HISTORY_KEEP_LAST, 64);
  dds::SampleReader<TuningSample> tunings(participant, topics.tuning, deep);
  double alpha = -1.0;
  ASSERT_TRUE(eventually([&] { return status_alpha(statuses, "race", alpha) == 0.0; })) << service.log();
  const std::string csv = dir.file("monitor.csv");
  ChildProcess monitor({ARMPC_MONITOR_EXE, "record", "--csv", csv}, dir.file("monitor.log"));

  // Both at once: whichever Tuning has the higher seq must win, in whatever order they arrive.
  ChildProcess a(
      {ARMPC_SUPERVISOR_EXE, "set", "--loop", "race", "--alpha", "0.25", "--requester", "op-a", "--watch", "2"},
      dir.file("a.log"));
  ChildProcess b(
      {ARMPC_SUPERVISOR_EXE, "set", "--loop", "race", "--alpha", "0.75", "--requester", "op-b", "--watch", "2"},
      dir.file("b.log"));
  const int rc_a = a.wait(std::chrono::seconds(60)), rc_b = b.wait(std::chrono::seconds(60));
  std::map<std::string, TuningSample> sent;
  tunings.take_each([&](const TuningSample& t, const dds_sample_info_t&) { sent[t.requester] = t; });
  ASSERT_EQ(sent.count("op-a"), 1u) << a.log();
  ASSERT_EQ(sent.count("op-b"), 1u) << b.log();
  const TuningSample& win = sent["op-a"].seq > sent["op-b"].seq ? sent["op-a"] : sent["op-b"];
  const bool a_wins = &win == &sent["op-a"];
  const std::string won = a_wins ? "0.25" : "0.75";
  SCOPED_TRACE("winner " + win.requester + " seq " + std::to_string(win.seq) + "\n--- a\n" + a.log() + "\n--- b\n" +
               b.log());
  // The winner's order was applied; the other was applied first and replaced (0), refused as
  // older (4), or seen superseded (5).
  EXPECT_EQ(a_wins ? rc_a : rc_b, 0);
  const int rc_loser = a_wins ? rc_b : rc_a;
  EXPECT_TRUE(rc_loser == 0 || rc_loser == 4 || rc_loser == 5) << rc_loser;
  // The service and this test see the winner's alpha.
  EXPECT_TRUE(eventually([&] { return status_alpha(statuses, "race", alpha) == win.alpha; }));
  EXPECT_NE(service.log().find("tuning seq " + std::to_string(win.seq) + " from '" + win.requester + "' applied"),
            std::string::npos);
  // Both supervisors watched the loop and ended on the winner's alpha.
  EXPECT_NE(a.log().find("final alpha " + won), std::string::npos);
  EXPECT_NE(b.log().find("final alpha " + won), std::string::npos);
  // The monitor's last row is the winner's alpha.
  EXPECT_EQ(monitor.stop(), 0) << monitor.log();
  const armpc::testing::TextCsv rec = armpc::testing::read_text_csv(csv);
  const std::vector<std::string>* last = nullptr;
  for (const auto& row : rec.rows)
    if (row[rec.col("loop")] == "race") last = &row;
  ASSERT_NE(last, nullptr) << monitor.log();
  EXPECT_EQ(std::stod((*last)[rec.col("alpha")]), win.alpha);
  EXPECT_EQ(service.stop(), 0) << service.log();
}

TEST(Supervisor, ANormalSetThatEndsIsNoSupervisorLoss) {
  // The fail-safe policy makes a wrong "supervisor lost" visible: alpha would go to 0. After
  // `set` exits (its Tuning writer deleted) and well past the Tuning liveliness lease, the loop
  // keeps the ordered alpha and its Status shows no loss; a supervisor killed afterwards is
  // still a loss.
  TempDir dir("supervisor-ends");
  const std::string loops =
      armpc::testing::siso_loops_yaml("ends", "    supervisor: {on_liveliness_lost: failsafe, failsafe_alpha: 0}\n");
  ChildProcess service = start_service(dir, loops);
  dds::Participant participant;
  dds::Topics topics(participant);
  dds::SampleReader<StatusSample> statuses(participant, topics.status, dds::status_qos(std::chrono::seconds(3)));
  StatusSample last;
  auto latest = [&] {
    statuses.take_each([&](const StatusSample& s, const dds_sample_info_t&) {
      if (s.loop_id == "ends") last = s;
    });
    return last;
  };
  ASSERT_EQ(run({ARMPC_SUPERVISOR_EXE, "set", "--loop", "ends", "--alpha", "0.4", "--requester", "op"}, dir, "s1.log"),
            0);
  const std::uint64_t heartbeat = latest().heartbeat;
  // Three leases (dds::tuning_liveliness_lease) of Status heartbeats after the exit.
  EXPECT_TRUE(eventually([&] { return latest().heartbeat >= heartbeat + 30; }, std::chrono::seconds(30)));
  EXPECT_EQ(latest().alpha, 0.4) << service.log();
  EXPECT_EQ(last.last_error.find("lost"), std::string::npos) << last.last_error;
  EXPECT_EQ(service.log().find("lost"), std::string::npos) << service.log();
  EXPECT_NE(service.log().find("supervisor 'op' ended"), std::string::npos) << service.log();

  ChildProcess killed(
      {ARMPC_SUPERVISOR_EXE, "set", "--loop", "ends", "--alpha", "0.8", "--requester", "op-2", "--watch", "60"},
      dir.file("s2.log"));
  ASSERT_TRUE(eventually([&] { return latest().alpha == 0.8; })) << killed.log() << service.log();
  ::kill(killed.pid(), SIGKILL);
  EXPECT_TRUE(eventually([&] { return latest().last_error.find("lost") != std::string::npos; })) << service.log();
  EXPECT_TRUE(eventually([&] { return latest().alpha == 0.0; })) << service.log();
  EXPECT_EQ(service.stop(), 0) << service.log();
}
#endif
#endif
