// One armpc-service hosting 50 loops, one armpc-plant process driving all 50 in real time at
// 10 Hz (Ts = 0.1 s) for 10 s, over the loopback configuration: every measurement answered
// exactly once (the plant's own accounting per loop and the service's Status counters) and no
// measurement deadline (2 Ts) missed.
//
// Both processes run with real-time scheduling (SCHED_RR priority 10, through chrt), as a
// control service is deployed. Measured here (docs/testing.md): the two need about 8 % of one core
// each, but at the default policy on a 2-core machine with some 15 compiler processes runnable,
// a 10 ms sleep overshoots by up to 110 ms (p99.9 66 ms), and a measurement -> move round trip
// crosses five such wake-ups (plant thread, service receive thread, worker, plant receive
// thread, plant thread): every loop then misses the same intervals at once. Under SCHED_RR the
// overshoot stays below 13 ms.
#include <gtest/gtest.h>

#include <fstream>
#include <map>
#include <regex>

#include "dds/qos.hpp"
#include "dds/sample_endpoints.hpp"
#include "runtime_test_support.hpp"

using namespace armpc;
using namespace armpc::testing;

namespace {

constexpr int loops = 50;
constexpr long samples = 100;

std::string loop_id(int i) {
  char b[16];
  std::snprintf(b, sizeof b, "l%02d", i);
  return b;
}

// Small SISO loops, each its own first-order plant (time constants 0.3..0.8 s), with rate limits
// so that the constrained solver chain is in play as well.
std::string loops_yaml() {
  std::string t = "loops:\n";
  for (int i = 0; i < loops; ++i) {
    const double tau = 0.3 + 0.01 * i;
    t += "  - loop_id: " + loop_id(i) +
         "\n    sample_time: 0.1\n"
         "    model:\n      transfer_function: {num_s: [1], den_s: [" +
         std::to_string(tau) +
         ", 1]}\n      mu: 5\n      n: auto\n"
         "    controllers:\n"
         "      - {id: conservative, prediction_horizon: 8, control_horizon: 1, move_weight: [1.0]}\n"
         "      - {id: aggressive, prediction_horizon: 8, control_horizon: 2, move_weight: [0.1]}\n"
         "    limits: {du_min: -0.2, du_max: 0.2, u_min: -3, u_max: 3}\n"
         "    alpha: 0.5\n"
         "    timeouts: {max_sample_age: 1.0, hold_after_missing: 20}\n"
         "    certification: {require: false}\n";
  }
  return t;
}

std::string simulation_yaml(int i) {
  const double tau = 0.3 + 0.01 * i;
  return "sample_time: 0.1\nsamples: " + std::to_string(samples) + "\nseed: " + std::to_string(11 + i) +
         "\nplant:\n  transfer_function: {num_s: [1], den_s: [" + std::to_string(tau) +
         ", 1]}\n"
         "model: {transfer_function: same_as_plant, mu: 5, n: auto}\n"
         "controllers:\n"
         "  - {id: conservative, prediction_horizon: 8, control_horizon: 1, move_weight: [1.0]}\n"
         "  - {id: aggressive, prediction_horizon: 8, control_horizon: 2, move_weight: [0.1]}\n"
         "setpoint: [{k: 5, r: [1.0]}, {k: 50, r: [-0.5]}]\n"
         "alpha: [{k: 0, value: 0.5}]\n"
         "noise: [{output: 1, variance: 1.0e-6}]\n";
}

// chrt -r 10 when this machine allows it (root or CAP_SYS_NICE), else nothing.
std::vector<std::string> realtime_prefix() {
  if (std::system("chrt -r 10 true > /dev/null 2>&1") == 0) return {"/usr/bin/chrt", "-r", "10"};
  std::fprintf(stderr, "chrt -r 10 is not permitted here: the loops run at the default scheduling policy\n");
  return {};
}

std::vector<std::string> operator+(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

}  // namespace

TEST(FiftyLoops, OneServiceOnePlantProcessEveryMeasurementAnsweredOnceNoDeadlineMissed) {
  TempDir dir("fifty");
  std::string plant = "mode: realtime\nloops:\n";
  for (int i = 0; i < loops; ++i) {
    const std::string id = loop_id(i);
    dir.write(id + "-sim.yaml", simulation_yaml(i));
    plant += "  - {loop_id: " + id + ", simulation: " + id + "-sim.yaml, csv: " + id + ".csv}\n";
  }
  const auto rt = realtime_prefix();
  ChildProcess service(
      rt + std::vector<std::string>{ARMPC_SERVICE_EXE, "--config", dir.write("loops.yaml", loops_yaml()), "--workers",
                                    "2", "--status-period-ms", "500"},
      dir.file("service.log"));
  dds::Participant participant;
  dds::Topics topics(participant);
  dds::SampleReader<StatusSample> statuses(participant, topics.status, dds::status_qos(std::chrono::seconds(3)));
  std::map<std::string, StatusSample> last;
  auto poll = [&] {
    statuses.take_each([&](const StatusSample& s, const dds_sample_info_t&) { last[s.loop_id] = s; });
  };
  ASSERT_TRUE(eventually(
      [&] {
        poll();
        return last.size() == static_cast<std::size_t>(loops);
      },
      std::chrono::seconds(60)))
      << last.size() << " loops up\n"
      << service.log();

  ChildProcess plant_process(rt + std::vector<std::string>{ARMPC_PLANT_EXE, "--config", dir.write("plant.yaml", plant)},
                             dir.file("plant.log"));
  const int rc = plant_process.wait(std::chrono::seconds(120));
  const std::string plant_log = plant_process.log();
  ASSERT_EQ(rc, 0) << plant_log << "\n--- service\n" << service.log();

  // The plant's accounting, per loop: all samples measured, each answered by its own move in
  // time (none without a move), and no move it did not wait for (a duplicate or late answer).
  const std::regex summary(R"(loop (l\d\d): (\d+) samples, (\d+) without a move, (\d+) stray moves)");
  std::map<std::string, bool> summarized;
  for (auto it = std::sregex_iterator(plant_log.begin(), plant_log.end(), summary); it != std::sregex_iterator();
       ++it) {
    const auto& m = *it;
    summarized[m[1]] = true;
    EXPECT_EQ(std::stol(m[2]), samples) << m[1];
    EXPECT_EQ(std::stol(m[3]), 0) << m[1];
    EXPECT_EQ(std::stol(m[4]), 0) << m[1];
  }
  EXPECT_EQ(summarized.size(), static_cast<std::size_t>(loops)) << plant_log;
  for (int i = 0; i < loops; ++i) {
    std::ifstream csv(dir.file(loop_id(i) + ".csv"));
    long rows = -1;  // the header
    for (std::string line; std::getline(csv, line);) ++rows;
    EXPECT_EQ(rows, samples) << loop_id(i);
  }

  // The service's accounting: the Status published after the run (a periodic one, 500 ms,
  // well after the last deadline of 2 Ts had its chance to be missed).
  const std::int64_t after = dds::now_ns() + 600'000'000;
  ASSERT_TRUE(eventually(
      [&] {
        poll();
        for (const auto& [id, s] : last)
          if (s.source_stamp_ns < after) return false;
        return true;
      },
      std::chrono::seconds(30)));
  std::uint64_t answered = 0;
  for (const auto& [id, s] : last) {
    SCOPED_TRACE(id);
    EXPECT_EQ(s.counters.accepted, static_cast<std::uint64_t>(samples));
    EXPECT_EQ(s.counters.answered, static_cast<std::uint64_t>(samples));
    const auto& r = s.counters.rejected;
    EXPECT_EQ(r.dimension + r.nonfinite + r.duplicate + r.reordered + r.stale + r.unknown_loop + r.not_permitted +
                  r.out_of_range,
              0u);
    EXPECT_EQ(s.counters.samples_lost, 0u);
    EXPECT_EQ(s.counters.deadline_missed, 0u);
    EXPECT_EQ(s.counters.setpoints_applied, 3u);  // k = 0 (zero), 5, 50
    answered += s.counters.answered;
  }
  EXPECT_EQ(answered, static_cast<std::uint64_t>(loops * samples));
  EXPECT_EQ(service.stop(), 0) << service.log();
}
