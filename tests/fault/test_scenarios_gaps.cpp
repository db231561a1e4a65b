// Fault scenarios 9-11 (docs/testing.md, the fault suite): silences and dead processes. A frozen plant sends the loop
// to holding and it resumes bumplessly; a plant killed and restarted (a new writer, seq from
// 1) is accepted and re-anchored; a service killed with SIGKILL and started again resumes from
// the durable Tuning (transient-local, kept by the supervisor's writer) and the measurements.
// The processes are ended by PID (RAII), also when an assertion fails.
#include "fault_test_support.hpp"

using namespace armpc;
using namespace armpc::fault_testing;

TEST(FaultScenario, S09_FrozenPlantHoldsThenResumesBumplessly) {
  FaultLoopService run("s09", 120);
  auto& [dir, loops, sim, watch, service] = run;
  ASSERT_TRUE(run.up()) << service.log();
  // Silent for 15 intervals (1.5 s) from sample 40: far beyond hold_after_missing (5) + 1.
  const auto args =
      plant_args(sim, dir.file("faults.csv"), "120", {"--timeout", "5", "--freeze-at", "40", "--freeze-samples", "15"});
  ChildProcess plant(args, dir.file("plant.log"));
  ASSERT_EQ(plant.wait(std::chrono::seconds(150)), 0) << plant.log() << service.log();
  const StatusSample st = watch.after("f", dds::now_ns());
  const auto rows = read_fault_log(dir.file("faults.csv"));
  ASSERT_EQ(rows.size(), 120u);
  EXPECT_EQ(count_fault(rows, "freeze"), 15);
  EXPECT_TRUE(watch.saw_state("f", LoopState::holding)) << "no Status said holding during the silence";
  EXPECT_NE(service.log().find("running -> holding"), std::string::npos) << service.log();
  // The first sample after the silence is answered by a running loop, within the rate limit.
  const FaultRow& resume = rows[55];
  EXPECT_EQ(resume.fault, "none");
  ASSERT_TRUE(resume.move());
  EXPECT_EQ(resume.state, "running");
  EXPECT_LE(std::abs(resume.du), du_max + 1e-9);
  EXPECT_EQ(resume.seq, rows[39].seq + 1) << "a frozen plant uses no seq";
  check_counters(rows, st);
  EXPECT_EQ(check_trace(rows), 2);  // the first move and the resume
  EXPECT_EQ(service.stop(), 0);
}

TEST(FaultScenario, S10_PlantRestart) {
  FaultLoopService run("s10", 200);
  auto& [dir, loops, sim, watch, service] = run;
  ASSERT_TRUE(run.up()) << service.log();
  // The first plant is paced (every sample 20 ms late, well under the age limit) so that it is
  // still running when it is killed.
  const auto first_args = plant_args(sim, dir.file("first.csv"), "2000", {"--delay", "0.02", "--timeout", "5"});
  ChildProcess first(first_args, dir.file("first.log"));
  ASSERT_TRUE(eventually([&] { return rows_logged(dir.file("first.csv")) >= 50; }, std::chrono::seconds(60)))
      << first.log() << service.log();
  kill_hard(first);
  const auto rows1 = read_fault_log(dir.file("first.csv"));
  // The restart takes longer than the loop's patience: the silent writer sends it to holding
  // (while the old writer counts as active, another one is refused as not-permitted).
  ASSERT_TRUE(eventually([&] { return watch.latest("f").state == LoopState::holding; })) << service.log();
  // A new plant process: a new writer whose seq starts again at 1.
  ChildProcess second(plant_args(sim, dir.file("second.csv"), "60"), dir.file("second.log"));
  ASSERT_EQ(second.wait(std::chrono::seconds(120)), 0) << second.log() << service.log();
  const StatusSample st = watch.after("f", dds::now_ns());
  const auto rows2 = read_fault_log(dir.file("second.csv"));
  ASSERT_EQ(rows2.size(), 60u);
  EXPECT_EQ(rows2.front().seq, 1u);
  EXPECT_TRUE(watch.saw_state("f", LoopState::holding))
      << "the silent first plant should have sent the loop to holding";
  long moves1 = 0, moves2 = 0;
  for (const auto& r : rows1) moves1 += r.move();
  for (const auto& r : rows2) moves2 += r.move();
  EXPECT_EQ(moves2, 60);
  // The killed plant may have died between the service's answer and its own log line.
  EXPECT_GE(st.counters.accepted, static_cast<std::uint64_t>(moves1 + moves2));
  EXPECT_LE(st.counters.accepted, static_cast<std::uint64_t>(moves1 + moves2 + 1));
  EXPECT_EQ(st.counters.answered, st.counters.accepted);
  EXPECT_EQ(st.counters.rejected.total(), 0u);
  EXPECT_EQ(st.counters.samples_lost, 0u) << "a new writer's sequence is not a gap";
  EXPECT_EQ(st.counters.solver_fallbacks, 0u);
  check_trace(rows1);
  check_trace(rows2);
  EXPECT_EQ(rows2.front().state, "running");
  EXPECT_LE(std::abs(rows2.front().du), du_max + 1e-9);
  EXPECT_EQ(service.stop(), 0);
}

TEST(FaultScenario, S11_ServiceKilledAndRestartedResumesFromDurableTuning) {
  TempDir dir("s11");
  const std::string loops = dir.write("loops.yaml", fault_loops_yaml());
  const std::string sim = dir.write("sim.yaml", fault_simulation_yaml(200));
  // A supervisor that stays up: alpha 0.6 now, its next entry an hour away.
  const std::string schedule = dir.write("schedule.yaml",
                                         "entries:\n  - {at: 0, loop: f, alpha: 0.6}\n"
                                         "  - {at: 3600, loop: f, alpha: 0.6}\n");
  StatusWatch watch;
  auto service = std::make_unique<ChildProcess>(service_args(loops), dir.file("service1.log"));
  ASSERT_TRUE(eventually([&] { return watch.seen("f"); })) << service->log();
  ChildProcess supervisor({ARMPC_SUPERVISOR_EXE, "schedule", schedule, "--requester", "fault-supervisor"},
                          dir.file("supervisor.log"));
  ASSERT_TRUE(eventually([&] { return watch.latest("f").alpha == 0.6; })) << supervisor.log() << service->log();
  // A durable setpoint too, from the test's own writer (transient-local, alive all along).
  dds::SampleWriter<SetpointSample> setpoints(watch.participant(), watch.topics().setpoint, dds::setpoint_qos());
  setpoints.write(armpc::testing::setpoint("f", 1, {0.8}, dds::now_ns()));
  ASSERT_TRUE(eventually([&] { return watch.latest("f").counters.setpoints_applied == 1; })) << service->log();

  // Paced lock-step plant without its own schedules; a short answer timeout rides the outage.
  const auto args =
      plant_args(sim, dir.file("faults.csv"), "250", {"--no-schedules", "--timeout", "0.3", "--delay", "0.02"});
  ChildProcess plant(args, dir.file("plant.log"));
  ASSERT_TRUE(eventually([&] { return rows_logged(dir.file("faults.csv")) >= 60; }, std::chrono::seconds(60)))
      << plant.log() << service->log();
  const std::string log1 = service->log();
  kill_hard(*service);
  const std::int64_t killed = dds::now_ns();
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  service = std::make_unique<ChildProcess>(service_args(loops), dir.file("service2.log"));
  EXPECT_EQ(plant.wait(std::chrono::seconds(150)), 3) << "moves were missing during the outage\n" << plant.log();
  const StatusSample st = watch.after("f", dds::now_ns());
  const auto rows = read_fault_log(dir.file("faults.csv"));
  ASSERT_EQ(rows.size(), 250u);

  // The outage: the first sample without an answer, then the first move of the new service.
  std::size_t outage = 0, resume = 0;
  while (outage < rows.size() && rows[outage].move()) ++outage;
  ASSERT_LT(outage, rows.size()) << "no outage seen";
  resume = outage;
  while (resume < rows.size() && !rows[resume].move()) ++resume;
  ASSERT_LT(resume, rows.size()) << "the restarted service never answered\n" << service->log();
  EXPECT_GT(st.source_stamp_ns, killed);
  EXPECT_EQ(rows[resume].state, "running");
  EXPECT_LE(std::abs(rows[resume].du), du_max + 1e-9) << "first move after the restart";
  // The new service took alpha and the setpoint from the durable samples.
  EXPECT_EQ(st.alpha, 0.6);
  EXPECT_GE(st.counters.tunings_applied, 1u);
  EXPECT_GE(st.counters.setpoints_applied, 1u);
  long answered_after = 0, alpha_ok = 0;
  for (std::size_t i = resume; i < rows.size(); ++i)
    if (rows[i].move()) {
      ++answered_after;
      alpha_ok += rows[i].alpha == 0.6;
    }
  EXPECT_GE(alpha_ok, answered_after - 5) << "moves after the restart run at the durable alpha";
  EXPECT_EQ(rows.back().alpha, 0.6);
  // The second service's own accounting: all it accepted it answered, and the plant got them.
  EXPECT_EQ(st.counters.accepted, static_cast<std::uint64_t>(answered_after));
  EXPECT_EQ(st.counters.answered, st.counters.accepted);
  EXPECT_EQ(st.counters.solver_fallbacks, 0u);
  check_trace(rows);
  EXPECT_EQ(service->stop(), 0) << service->log();
}

// The scenarios poll the plant's fault log while it is written (rows_logged): a reader can see
// part of the plant's last write. That unfinished line once reached std::stod ("stod" about one
// run in ten of S10 and S11); it is not a row.
TEST(FaultLog, AnUnfinishedLastLineIsNotARow) {
  TempDir dir("fault-log");
  const std::string header = "k,seq,fault,delay_s,copies,answer,state,path,alpha,y1,u1,du1\n";
  const std::string rows = "0,1,none,0,1,move,running,shortcut,0,0.5,0.1,0.1\n1,2,drop,0,0,none,,,0,0.6,0.1,0\n";
  for (const std::string partial : {"2,3,none,0,1,mo", "2,3,none,0,1,move,running,shortcut,0,0.7,0.", "2"}) {
    const std::string path = dir.write("faults.csv", header + rows + partial);
    const auto read = read_fault_log(path);
    ASSERT_EQ(read.size(), 2u) << partial;
    EXPECT_EQ(read[1].seq, 2u);
    EXPECT_EQ(read[1].fault, "drop");
    EXPECT_EQ(rows_logged(path), 2);
  }
  // Once the line is finished, it counts.
  const std::string done = dir.write("faults.csv", header + rows + "2,3,none,0,1,move,running,shortcut,0,0.7,0.1,0\n");
  ASSERT_EQ(read_fault_log(done).size(), 3u);
  EXPECT_DOUBLE_EQ(read_fault_log(done)[2].y, 0.7);
}
