// Fault scenarios 1-8 (docs/testing.md, the fault suite): faults on the measurement path, injected by armpc-plant into
// a lock-step closed loop with armpc-service, both real processes over loopback DDS. Each
// run checks the plant's fault log (its trace: what it injected, what came back, the input it
// applied) against the service's Status counters.
#include "fault_test_support.hpp"

using namespace armpc;
using namespace armpc::fault_testing;

namespace {

// One service, one plant with the given fault options (seeded), until the plant is done.
ScenarioRun run_with_faults(const std::string& tag, const std::vector<std::string>& faults, long samples,
                            const std::string& loop_extra = "") {
  FaultLoopService scenario(tag, samples, loop_extra);
  auto& [dir, loops, sim, watch, service] = scenario;
  EXPECT_TRUE(scenario.up()) << service.log();
  std::vector<std::string> args{ARMPC_PLANT_EXE,
                                "--loop",
                                "f",
                                "--simulation",
                                sim,
                                "--mode",
                                "lockstep",
                                "--timeout",
                                "5",
                                "--fault-log",
                                dir.file("faults.csv"),
                                "--fault-start",
                                "5"};
  args.insert(args.end(), faults.begin(), faults.end());
  ChildProcess plant(args, dir.file("plant.log"));
  ScenarioRun run;
  run.plant_rc = plant.wait(std::chrono::seconds(150));
  const std::int64_t end = dds::now_ns();
  run.status = watch.after("f", end);
  run.rows = read_fault_log(dir.file("faults.csv"));
  run.plant_log = plant.log();
  EXPECT_EQ(service.stop(), 0) << service.log();
  run.service_log = service.log();
  return run;
}

std::string logs(const ScenarioRun& r) { return "--- plant\n" + r.plant_log + "\n--- service\n" + r.service_log; }

}  // namespace

TEST(FaultScenario, S01_Loss10Percent) {
  const ScenarioRun r = run_with_faults("s01", {"--fault-seed", "11", "--drop", "0.1"}, 150);
  ASSERT_EQ(r.plant_rc, 0) << logs(r);
  ASSERT_EQ(r.rows.size(), 150u) << logs(r);
  const long dropped = count_fault(r.rows, "drop");
  EXPECT_GE(dropped, 5);
  EXPECT_LE(dropped, 35);
  check_counters(r.rows, r.status);
  EXPECT_GE(r.status.counters.samples_lost, static_cast<std::uint64_t>(dropped) - 1);  // a last drop leaves no gap
  EXPECT_GE(check_trace(r.rows), 3);
}

TEST(FaultScenario, S02_Loss50PercentInBursts) {
  const ScenarioRun r =
      run_with_faults("s02", {"--fault-seed", "12", "--burst-loss", "0.5", "--burst-length", "6"}, 200);
  ASSERT_EQ(r.plant_rc, 0) << logs(r);
  const long lost = count_fault(r.rows, "burst");
  EXPECT_GE(lost, 50);
  EXPECT_LE(lost, 150);
  // Bursts, not isolated losses: runs of at least three lost samples occur.
  int longest = 0, run = 0;
  for (const auto& row : r.rows) {
    run = row.fault == "burst" ? run + 1 : 0;
    longest = std::max(longest, run);
  }
  EXPECT_GE(longest, 3);
  check_counters(r.rows, r.status);
  EXPECT_GE(check_trace(r.rows), 5);
}

TEST(FaultScenario, S03_DelayBeyondTheSamplingInterval) {
  // 20 % of the samples arrive 0.15 .. 1.35 s (1.5 .. 13.5 Ts) after their stamp: those
  // under the age limit (1 s) are answered late, the others are rejected as stale.
  const ScenarioRun r = run_with_faults(
      "s03", {"--fault-seed", "13", "--delay", "0.15", "--delay-jitter", "1.2", "--delay-probability", "0.2"}, 80);
  ASSERT_EQ(r.plant_rc, 0) << logs(r);
  long late_answered = 0, too_old = 0;
  for (const auto& row : r.rows) {
    if (row.fault != "delay") continue;
    EXPECT_GT(row.delay, ts);
    if (row.move()) ++late_answered;
    else ++too_old;
  }
  EXPECT_GE(late_answered, 2) << logs(r);
  EXPECT_GE(too_old, 1) << logs(r);
  check_counters(r.rows, r.status);
  check_trace(r.rows);
}

TEST(FaultScenario, S04_Duplicates) {
  const ScenarioRun r = run_with_faults("s04", {"--fault-seed", "14", "--duplicate", "0.2"}, 120);
  ASSERT_EQ(r.plant_rc, 0) << logs(r);
  const long dups = count_fault(r.rows, "duplicate");
  EXPECT_GE(dups, 8);
  for (const auto& row : r.rows)
    if (row.fault == "duplicate") {
      EXPECT_EQ(row.copies, 2);
      EXPECT_TRUE(row.move()) << "the first copy is answered, k = " << row.k;
    }
  check_counters(r.rows, r.status);
  EXPECT_EQ(r.status.counters.rejected.duplicate, static_cast<std::uint64_t>(dups));
  EXPECT_EQ(r.status.counters.samples_lost, 0u);
  check_trace(r.rows);
}

TEST(FaultScenario, S05_Reordering) {
  const ScenarioRun r = run_with_faults("s05", {"--fault-seed", "15", "--reorder", "0.15"}, 120);
  ASSERT_EQ(r.plant_rc, 0) << logs(r);
  const long reordered = count_fault(r.rows, "reorder");
  EXPECT_GE(reordered, 5);
  check_counters(r.rows, r.status);
  EXPECT_EQ(r.status.counters.rejected.reordered, static_cast<std::uint64_t>(reordered));
  EXPECT_GE(check_trace(r.rows), 5);
}

TEST(FaultScenario, S06_NanAndInf) {
  const ScenarioRun r = run_with_faults("s06", {"--fault-seed", "16", "--nan", "0.1", "--inf", "0.1"}, 120);
  ASSERT_EQ(r.plant_rc, 0) << logs(r);
  EXPECT_GE(count_fault(r.rows, "nan"), 3);
  EXPECT_GE(count_fault(r.rows, "inf"), 3);
  check_counters(r.rows, r.status);
  EXPECT_GE(check_trace(r.rows), 5);
  EXPECT_NE(r.service_log.find("(nonfinite)"), std::string::npos);
}

// Beyond scenario 6: y1 = 1e200 is finite, so only the loop's measurement_range tells it from a
// reading; refused as out-of-range, answered by a Status, the loop runs on.
TEST(FaultScenario, S06b_FiniteButImpossibleValuesAreOutOfRange) {
  const ScenarioRun r = run_with_faults("s06b", {"--fault-seed", "26", "--spike", "0.1"}, 120,
                                        "    measurement_range: {y_min: -100, y_max: 100}\n");
  ASSERT_EQ(r.plant_rc, 0) << logs(r);
  EXPECT_GE(count_fault(r.rows, "spike"), 5);
  for (const auto& row : r.rows)
    if (row.fault == "spike") {
      EXPECT_EQ(row.answer, "rejected") << "k = " << row.k;
    }
  check_counters(r.rows, r.status);
  EXPECT_GE(check_trace(r.rows), 5);
  EXPECT_NE(r.service_log.find("(out-of-range)"), std::string::npos);
  EXPECT_NE(r.service_log.find("y[0] (y1) = 1e+200 is outside measurement_range [-100, 100]"), std::string::npos)
      << r.service_log;
}

TEST(FaultScenario, S07_WrongDimension) {
  const ScenarioRun r = run_with_faults("s07", {"--fault-seed", "17", "--wrong-length", "0.15"}, 120);
  ASSERT_EQ(r.plant_rc, 0) << logs(r);
  EXPECT_GE(count_fault(r.rows, "wrong-length"), 5);
  check_counters(r.rows, r.status);
  check_trace(r.rows);
  EXPECT_NE(r.service_log.find("(dimension)"), std::string::npos);
}

TEST(FaultScenario, S08_StaleStamps) {
  const ScenarioRun r = run_with_faults("s08", {"--fault-seed", "18", "--stale", "0.15", "--stale-age", "30"}, 120);
  ASSERT_EQ(r.plant_rc, 0) << logs(r);
  EXPECT_GE(count_fault(r.rows, "stale"), 5);
  check_counters(r.rows, r.status);
  check_trace(r.rows);
  EXPECT_NE(r.service_log.find("(stale)"), std::string::npos);
}
