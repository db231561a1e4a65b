// Fault scenarios 12-14 (docs/testing.md, the fault suite): a supervisor that dies (the Tuning writer's liveliness is
// lost: the loop keeps alpha or goes fail-safe, as its supervisor.on_liveliness_lost says),
// solver failures injected into the chain (armpc-service --inject-solver-failure, test only:
// the fallback chain answers), and bad Tuning / unknown loop ids (rejected, counted, logged
// with the requester).
#include <limits>

#include "fault_test_support.hpp"

using namespace armpc;
using namespace armpc::fault_testing;

namespace {

// Scenario 12 with the given policy: the supervisor sets alpha 0.7 and is killed (SIGKILL)
// while a paced lock-step plant runs; returns the rows and the final Status.
ScenarioRun supervisor_dies(const std::string& tag, const std::string& policy) {
  FaultLoopService scenario(tag, 200, "    supervisor: {on_liveliness_lost: " + policy + "}\n");
  auto& [dir, loops, sim, watch, service] = scenario;
  const std::string schedule = dir.write("schedule.yaml",
                                         "entries:\n  - {at: 0, loop: f, alpha: 0.7}\n"
                                         "  - {at: 3600, loop: f, alpha: 0.7}\n");
  EXPECT_TRUE(scenario.up()) << service.log();
  ChildProcess supervisor({ARMPC_SUPERVISOR_EXE, "schedule", schedule, "--requester", "fault-supervisor"},
                          dir.file("supervisor.log"));
  EXPECT_TRUE(eventually([&] { return watch.latest("f").alpha == 0.7; })) << supervisor.log() << service.log();
  // Paced (every sample 20 ms late): the plant outlives the liveliness lease; stopped below.
  const auto args =
      plant_args(sim, dir.file("faults.csv"), "5000", {"--timeout", "5", "--no-schedules", "--delay", "0.02"});
  ChildProcess plant(args, dir.file("plant.log"));
  EXPECT_TRUE(eventually([&] { return rows_logged(dir.file("faults.csv")) >= 30; }, std::chrono::seconds(60)))
      << plant.log();
  ::kill(supervisor.pid(), SIGKILL);
  EXPECT_EQ(supervisor.wait(std::chrono::seconds(10)), 128 + SIGKILL);
  const auto killed = std::chrono::steady_clock::now();
  // The liveliness event reaches the loop within a few leases (2 s each).
  EXPECT_TRUE(eventually([&] { return watch.latest("f").last_error.find("lost") != std::string::npos; },
                         std::chrono::seconds(30)))
      << service.log();
  const double detect_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - killed).count();
  std::printf("supervisor loss seen after %.2f s\n", detect_s);
  const long seen_at = rows_logged(dir.file("faults.csv"));
  EXPECT_TRUE(
      eventually([&] { return rows_logged(dir.file("faults.csv")) >= seen_at + 30; }, std::chrono::seconds(60)));
  EXPECT_EQ(plant.stop(), 0) << plant.log();
  return scenario.finish();
}

}  // namespace

TEST(FaultScenario, S12_SupervisorDiesFailsafePolicy) {
  const ScenarioRun r = supervisor_dies("s12f", "failsafe");
  EXPECT_NE(r.service_log.find("supervisor 'fault-supervisor' lost (Tuning writer liveliness); policy failsafe"),
            std::string::npos)
      << r.service_log;
  EXPECT_EQ(r.status.alpha, 0.0) << "two controllers go to failsafe_alpha (default 0)";
  // The trace: alpha 0.7 while the supervisor lived, then 0 for good.
  bool switched = false;
  long before = 0, after = 0;
  for (const auto& row : r.rows) {
    if (!row.move()) continue;
    if (row.alpha == 0.0) switched = true, ++after;
    else {
      EXPECT_FALSE(switched) << "alpha went back to " << row.alpha << " at k = " << row.k;
      EXPECT_EQ(row.alpha, 0.7);
      ++before;
    }
  }
  EXPECT_GE(before, 30);
  EXPECT_GE(after, 30);
  check_counters(r.rows, r.status);
  check_trace(r.rows);
}

TEST(FaultScenario, S12_SupervisorDiesKeepPolicy) {
  const ScenarioRun r = supervisor_dies("s12k", "keep");
  EXPECT_NE(r.service_log.find("supervisor 'fault-supervisor' lost (Tuning writer liveliness); policy keep"),
            std::string::npos)
      << r.service_log;
  EXPECT_EQ(r.status.alpha, 0.7);
  for (const auto& row : r.rows)
    if (row.move()) {
      EXPECT_EQ(row.alpha, 0.7) << "k = " << row.k;
    }
  check_counters(r.rows, r.status);
  check_trace(r.rows);
}

namespace {

ScenarioRun with_failed_stages(const std::string& tag, const std::string& stages) {
  FaultLoopService scenario(tag, 80, "", {"--inject-solver-failure", stages});
  EXPECT_TRUE(scenario.up()) << scenario.service.log();
  ChildProcess plant(plant_args(scenario.sim, scenario.dir.file("faults.csv"), "80"), scenario.dir.file("plant.log"));
  EXPECT_EQ(plant.wait(std::chrono::seconds(150)), 0) << plant.log() << scenario.service.log();
  return scenario.finish();
}

// The solver paths of one move ("nlopt/clip" -> {nlopt, clip}).
std::vector<std::string> paths(const FaultRow& r) {
  std::vector<std::string> out;
  std::stringstream s(r.path);
  for (std::string p; std::getline(s, p, '/');) out.push_back(p);
  return out;
}

}  // namespace

TEST(FaultScenario, S13_SolverFailureFallsBackToNlopt) {
  const ScenarioRun r = with_failed_stages("s13n", "shortcut,active-set,ipopt");
  ASSERT_EQ(r.rows.size(), 80u);
  EXPECT_NE(r.service_log.find("TEST ONLY: solver stages shortcut, active-set, ipopt"), std::string::npos);
  long nlopt = 0, clipped_moves = 0;
  for (const auto& row : r.rows) {
    ASSERT_TRUE(row.move()) << "k = " << row.k;
    const auto p = paths(row);
    ASSERT_EQ(p.size(), 2u) << row.path;
    bool clipped = false;
    for (const auto& stage : p) {
      EXPECT_TRUE(stage == "nlopt" || stage == "clip") << "k = " << row.k << " solved by " << stage;
      nlopt += stage == "nlopt";
      clipped = clipped || stage == "clip";
    }
    clipped_moves += clipped;
  }
  EXPECT_GE(nlopt, 140) << "NLopt, the next stage, answers nearly every interval";
  EXPECT_EQ(r.status.counters.solver_fallbacks, static_cast<std::uint64_t>(clipped_moves));
  EXPECT_EQ(r.status.counters.accepted, 80u);
  EXPECT_EQ(r.status.counters.answered, 80u);
  check_trace(r.rows);
}

TEST(FaultScenario, S13_EverySolverFailsTheClipStageAnswers) {
  const ScenarioRun r = with_failed_stages("s13c", "shortcut,active-set,ipopt,nlopt");
  ASSERT_EQ(r.rows.size(), 80u);
  for (const auto& row : r.rows) {
    ASSERT_TRUE(row.move()) << "k = " << row.k;
    for (const auto& stage : paths(row)) EXPECT_EQ(stage, "clip") << "k = " << row.k;
  }
  EXPECT_EQ(r.status.counters.solver_fallbacks, 80u) << "every interval is a clip fallback, and counted";
  EXPECT_EQ(r.status.counters.answered, 80u);
  // Clipped moves are never NaN and never outside the limits.
  check_trace(r.rows);
}

TEST(FaultScenario, S14_BadAlphaAndUnknownLoopIdsAreRejectedAndAudited) {
  FaultLoopService run("s14", 100);
  auto& [dir, loops, sim, watch, service] = run;
  ASSERT_TRUE(run.up()) << service.log();
  const auto args = plant_args(sim, dir.file("faults.csv"), "100", {"--timeout", "5", "--delay", "0.02"});
  ChildProcess plant(args, dir.file("plant.log"));
  ASSERT_TRUE(eventually([&] { return rows_logged(dir.file("faults.csv")) >= 10; }, std::chrono::seconds(60)));

  // While the loop runs: alpha outside [0, 1] (and NaN) for the hosted loop, and samples for a
  // loop id nobody hosts.
  dds::SampleWriter<TuningSample> tunings(watch.participant(), watch.topics().tuning, dds::tuning_qos());
  dds::SampleWriter<MeasurementSample> measurements(watch.participant(), watch.topics().measurement,
                                                    dds::measurement_qos(std::chrono::milliseconds(100)));
  std::uint64_t seq = 0;
  for (double alpha : {1.5, -0.2, std::numeric_limits<double>::quiet_NaN()}) {
    tunings.write(armpc::testing::tuning("f", ++seq, alpha, "rogue-operator", dds::now_ns()));
    ASSERT_TRUE(eventually([&] { return watch.latest("f").counters.rejected.bad_alpha == seq; })) << service.log();
  }
  tunings.write(armpc::testing::tuning("ghost", 1, 0.5, "ghost-operator", 0));
  measurements.write(armpc::testing::measurement("ghost", 1, {0.0}, {0.0}));
  ASSERT_TRUE(eventually([&] { return watch.latest("ghost").counters.rejected.unknown_loop == 2; })) << service.log();

  ASSERT_EQ(plant.wait(std::chrono::seconds(150)), 0) << plant.log();
  const StatusSample st = watch.after("f", dds::now_ns());
  const StatusSample gh = watch.latest("ghost");
  EXPECT_EQ(gh.state, LoopState::faulted);
  EXPECT_EQ(gh.last_reject_reason, RejectReason::unknown_loop);
  // The hosted loop: nothing applied, alpha unchanged, its plant undisturbed.
  EXPECT_EQ(st.counters.rejected.bad_alpha, 3u);
  EXPECT_EQ(st.counters.tunings_applied, 0u);
  EXPECT_EQ(st.alpha, 0.0);
  EXPECT_EQ(st.last_reject_reason, RejectReason::bad_alpha);
  const auto rows = read_fault_log(dir.file("faults.csv"));
  ASSERT_EQ(rows.size(), 100u);
  for (const auto& row : rows) {
    EXPECT_TRUE(row.move());
    EXPECT_EQ(row.alpha, 0.0);
  }
  EXPECT_EQ(st.counters.accepted, 100u);
  EXPECT_EQ(st.counters.answered, 100u);
  check_trace(rows);
  // Audited: every refused Tuning is in the service log with who asked (refused Tunings and
  // Setpoints are logged every time), and an unknown id once per id and topic.
  EXPECT_EQ(service.stop(), 0);
  const std::string log = service.log();
  std::size_t rogue = 0;
  for (auto p = log.find("tuning from rogue-operator: alpha"); p != std::string::npos;
       p = log.find("tuning from rogue-operator: alpha", p + 1))
    ++rogue;
  EXPECT_EQ(rogue, 3u) << log;
  EXPECT_NE(log.find("tuning from 'ghost-operator' for loop id 'ghost', which this service does not host"),
            std::string::npos)
      << log;
  EXPECT_NE(log.find("measurement for loop id 'ghost'"), std::string::npos) << log;
}
