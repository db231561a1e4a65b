// armpc-service + armpc-plant as real processes over loopback DDS: the lock-step closed loop
// gives the trajectory of `armpc simulate` (and of run_closed_loop, which it calls) on the same
// configuration (the wire adds nothing),
// every measurement is answered exactly once, and one plant process drives two loops.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "config/simulation_config.hpp"
#include "core/sim/closed_loop.hpp"
#include "dds/qos.hpp"
#include "dds/sample_endpoints.hpp"
#include "../../support/csv.hpp"
#include "runtime_test_support.hpp"

using namespace armpc;
using namespace armpc::testing;

namespace {

// Same plant, model and controllers as the loop; schedules for setpoint and alpha (the plant
// publishes them and waits for the service to apply them), a disturbance and noise.
std::string siso_simulation_yaml(long samples) {
  return "sample_time: 1.0\nsamples: " + std::to_string(samples) +
         "\nseed: 7\n"
         "plant:\n  transfer_function: {num_s: [1], den_s: [15, 23, 9, 1]}\n" +
         std::string(armpc::testing::siso_model_yaml)
             .replace(std::string(armpc::testing::siso_model_yaml).find("    model:"), 10, "model:") +
         "controllers:\n"
         "  - {id: conservative, prediction_horizon: 10, control_horizon: 1, move_weight: [1.0]}\n"
         "  - {id: aggressive, prediction_horizon: 10, control_horizon: 2, move_weight: [0.05]}\n"
         "setpoint: [{k: 5, r: [1.0]}, {k: 60, r: [0.5]}]\n"
         "alpha: [{k: 30, value: 0.3}, {k: 70, value: 1.0}, {k: 100, value: 0.0}]\n"
         "disturbances: [{shape: step, output: 1, start: 90, amplitude: 0.2}]\n"
         "noise: [{output: 1, variance: 0.0001}]\n";
}

std::vector<std::string> service_args(const std::string& config) {
  return {ARMPC_SERVICE_EXE, "--config", config, "--status-period-ms", "200", "--workers", "2"};
}

}  // namespace

TEST(PlantLockstep, ClosedLoopOverDdsEqualsTheSimulation) {
  TempDir dir("plant-lockstep");
  const long samples = 130;
  const std::string loops = dir.write("loops.yaml", armpc::testing::siso_loops_yaml("siso"));
  const std::string simfile = dir.write("sim.yaml", siso_simulation_yaml(samples));
  ChildProcess service(service_args(loops), dir.file("service.log"));
  ChildProcess plant({ARMPC_PLANT_EXE, "--loop", "siso", "--simulation", simfile, "--csv", dir.file("trace.csv"),
                      "--mode", "lockstep", "--timeout", "5"},
                     dir.file("plant.log"));
  ASSERT_EQ(plant.wait(std::chrono::seconds(150)), 0) << plant.log() << "\n--- service\n" << service.log();

  const auto expected = sim::run_closed_loop(config::load_simulation(simfile).scenario);
  const Csv got = read_csv(dir.file("trace.csv"));
  ASSERT_EQ(got.rows.size(), static_cast<std::size_t>(samples)) << plant.log();
  double max_diff = 0.0;
  for (long k = 0; k < samples; ++k) {
    const auto& row = got.rows[static_cast<std::size_t>(k)];
    EXPECT_EQ(row[got.col("k")], static_cast<double>(k));
    max_diff = std::max(max_diff, std::abs(row[got.col("y1")] - expected.y(0, k)));
    max_diff = std::max(max_diff, std::abs(row[got.col("u1")] - expected.u(0, k)));
    max_diff = std::max(max_diff, std::abs(row[got.col("du1")] - expected.du(0, k)));
    max_diff = std::max(max_diff, std::abs(row[got.col("r1")] - expected.r(0, k)));
    EXPECT_EQ(row[got.col("alpha")], expected.alpha[static_cast<std::size_t>(k)]) << "k = " << k;
  }
  EXPECT_LE(max_diff, 1e-12);
  // The run did something: it tracked the setpoint at alpha = 1 before the disturbance.
  EXPECT_NEAR(expected.y(0, 89), 0.5, 0.05);

  // The same file through the offline tool, `armpc simulate`: its trace is the plant's.
  ChildProcess simulate({ARMPC_CLI_EXE, "simulate", simfile, "--csv", dir.file("simulate.csv"), "--quiet"},
                        dir.file("simulate.log"));
  ASSERT_EQ(simulate.wait(std::chrono::seconds(60)), 0) << simulate.log();
  const std::vector<std::string> columns = {"k", "r1", "y1", "u1", "du1", "alpha"};
  const auto offline = read_csv_columns(dir.file("simulate.csv"), columns);
  const auto over_dds = read_csv_columns(dir.file("trace.csv"), columns);
  double max_diff_cli = 0.0;
  for (const auto& c : columns) {
    ASSERT_EQ(offline.at(c).size(), static_cast<std::size_t>(samples)) << c;
    for (long k = 0; k < samples; ++k) {
      const auto kk = static_cast<std::size_t>(k);
      max_diff_cli = std::max(max_diff_cli, std::abs(offline.at(c)[kk] - over_dds.at(c)[kk]));
    }
  }
  std::printf("lock-step over DDS against armpc simulate: %ld samples, max |difference| %.3g (y, u, du, r, alpha)\n",
              samples, max_diff_cli);
  EXPECT_LE(max_diff_cli, 1e-12);

  // Every measurement answered exactly once: the service's own accounting.
  dds::Participant participant;
  dds::Topics topics(participant);
  dds::SampleReader<StatusSample> statuses(participant, topics.status, dds::status_qos(std::chrono::seconds(3)));
  StatusSample st;
  ASSERT_TRUE(eventually([&] {
    statuses.take_each([&](const StatusSample& s, const dds_sample_info_t&) {
      if (s.loop_id == "siso") st = s;
    });
    return st.counters.answered == static_cast<std::uint64_t>(samples);
  })) << service.log();
  EXPECT_EQ(st.counters.accepted, static_cast<std::uint64_t>(samples));
  EXPECT_EQ(st.counters.samples_lost, 0u);
  EXPECT_EQ(st.counters.rejected.duplicate + st.counters.rejected.reordered + st.counters.rejected.stale, 0u);
  EXPECT_EQ(st.counters.tunings_applied, 3u);    // 0.3, 1.0, 0.0; none at k = 0 (alpha already 0)
  EXPECT_EQ(st.counters.setpoints_applied, 3u);  // k = 0 (zero), 5, 60
  EXPECT_EQ(service.stop(), 0) << service.log();
}

TEST(PlantLockstep, OnePlantProcessDrivesTwoLoopsOfOneService) {
  TempDir dir("plant-two");
  const long samples = 40;
  std::string loops = armpc::testing::siso_loops_yaml("a");
  loops += "  - loop_id: b\n    sample_time: 1.0\n" + std::string(armpc::testing::siso_model_yaml) +
           armpc::testing::siso_controllers_yaml +
           "    alpha: 1.0\n    timeouts: {max_sample_age: 30.0, hold_after_missing: 30}\n";
  const std::string loops_file = dir.write("loops.yaml", loops);
  const std::string simfile = dir.write("sim.yaml", siso_simulation_yaml(130));
  const std::string plant_file =
      dir.write("plant.yaml",
                "mode: lockstep\ntimeout: 5\nloops:\n"
                "  - {loop_id: a, simulation: sim.yaml, csv: a.csv, samples: 40}\n"
                "  - {loop_id: b, simulation: sim.yaml, csv: b.csv, schedules: false, samples: 40}\n");
  ChildProcess service(service_args(loops_file), dir.file("service.log"));
  ChildProcess plant({ARMPC_PLANT_EXE, "--config", plant_file}, dir.file("plant.log"));
  ASSERT_EQ(plant.wait(std::chrono::seconds(150)), 0) << plant.log() << "\n--- service\n" << service.log();
  const Csv a = read_csv(dir.file("a.csv")), b = read_csv(dir.file("b.csv"));
  ASSERT_EQ(a.rows.size(), static_cast<std::size_t>(samples));
  ASSERT_EQ(b.rows.size(), static_cast<std::size_t>(samples));
  // a follows the schedules; b runs at its configured alpha 1 with r = 0 (no schedules).
  EXPECT_EQ(a.rows[10][a.col("r1")], 1.0);
  EXPECT_EQ(b.rows[10][b.col("r1")], 0.0);
  EXPECT_EQ(b.rows[10][b.col("alpha")], 1.0);
  const auto expected = sim::run_closed_loop(config::load_simulation(simfile).scenario);
  double max_diff = 0.0;
  for (long k = 0; k < samples; ++k)
    max_diff = std::max(max_diff, std::abs(a.rows[static_cast<std::size_t>(k)][a.col("y1")] - expected.y(0, k)));
  EXPECT_LE(max_diff, 1e-12);
  EXPECT_EQ(service.stop(), 0) << service.log();
}

// --no-schedules overrides a plant file's loops (their `schedules` defaults to true): without it
// the plant published its alpha 0 at k = 0 over a supervisor's order given meanwhile.
TEST(PlantLockstep, NoSchedulesOnTheCommandLineOverridesThePlantFile) {
  TempDir dir("plant-noschedules");
  const std::string loops_file = dir.write("loops.yaml", armpc::testing::siso_loops_yaml("a"));
  dir.write("sim.yaml", siso_simulation_yaml(130));
  const std::string plant_file = dir.write(
      "plant.yaml",
      "mode: lockstep\ntimeout: 5\nloops:\n  - {loop_id: a, simulation: sim.yaml, csv: a.csv, samples: 40}\n");
  ChildProcess service(service_args(loops_file), dir.file("service.log"));
  ChildProcess plant({ARMPC_PLANT_EXE, "--config", plant_file, "--no-schedules"}, dir.file("plant.log"));
  ASSERT_EQ(plant.wait(std::chrono::seconds(150)), 0) << plant.log() << "\n--- service\n" << service.log();
  const Csv a = read_csv(dir.file("a.csv"));
  ASSERT_EQ(a.rows.size(), 40u);
  // The file's schedules would give r = 1 from k = 5 and alpha 0.3 from k = 30.
  EXPECT_EQ(a.rows[10][a.col("r1")], 0.0);
  EXPECT_EQ(a.rows[35][a.col("alpha")], 0.0);
  EXPECT_EQ(service.log().find("from 'armpc-plant'"), std::string::npos) << service.log();
  EXPECT_EQ(service.stop(), 0) << service.log();
}

TEST(PlantLockstep, MissingServiceIsReportedNotHung) {
  TempDir dir("plant-noservice");
  const std::string simfile = dir.write("sim.yaml", siso_simulation_yaml(130));
  ChildProcess plant(
      {ARMPC_PLANT_EXE, "--loop", "nobody", "--simulation", simfile, "--samples", "10", "--timeout", "0.2"},
      dir.file("plant.log"));
  // No service: the plant gives up waiting for a Status (30 s) with exit code 1.
  EXPECT_EQ(plant.wait(std::chrono::seconds(60)), 1) << plant.log();
  EXPECT_NE(plant.log().find("no Status"), std::string::npos) << plant.log();
}

TEST(PlantLockstep, AStartWithoutTheServiceMatchedIsNamedInTheLog) {
  TempDir dir("plant-unmatched");
  const std::string simfile = dir.write("sim.yaml", siso_simulation_yaml(130));
  // A Status of the loop and nothing else: no Measurement reader, no Move writer, no writer
  // counted. The plant waits its 30 s, then starts and says what it did not find.
  dds::Participant participant;
  dds::Topics topics(participant);
  // The plant reader's liveliness lease is 3 s: a writer must offer no longer.
  dds::SampleWriter<StatusSample> statuses(participant, topics.status, dds::status_qos(std::chrono::seconds(2)));
  StatusSample st;
  st.loop_id = "unmatched";
  st.state = LoopState::running;
  ChildProcess plant(
      {ARMPC_PLANT_EXE, "--loop", "unmatched", "--simulation", simfile, "--samples", "2", "--timeout", "0.2"},
      dir.file("plant.log"));
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (plant.running() && std::chrono::steady_clock::now() < deadline) {
    ++st.seq;
    statuses.write(st);
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
  }
  ASSERT_NE(plant.wait(std::chrono::seconds(5)), -1) << plant.log();
  EXPECT_NE(plant.log().find("starting after 30 s without every endpoint of the service matched"), std::string::npos)
      << plant.log();
}
