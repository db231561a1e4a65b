// armpc-supervisor auto against a real armpc-service and armpc-plant (real time, Ts = 0.1 s):
// an output ramp disturbance makes the one-step prediction residual proportional to the ramp's
// slope (the type-I predictor holds the model residual A(z^-1) d constant: the error is
// A(1) = 0.83 times the slope for this model). The slopes are chosen around the hysteresis band
// [residual_leave, residual_enter] = [0.006, 0.018]:
//   k   0.. 49  no ramp        residual ~ noise (0.0014)  nominal, alpha 1
//   k  50.. 99  slope 0.01     0.0084, inside the band    no alarm (below enter)
//   k 100..149  slope 0.03     0.025, above enter         alarm: alpha -> 0 at the rate limit
//   k 150..199  slope 0.01     0.0084, inside the band    still alarm (above leave): no chattering
//   k 200..     constant       residual ~ noise           calm for calm_time, then alpha -> 1
// Checked on the Moves the service published (the alpha each sample actually used), on every
// Tuning the supervisor wrote (rate limit on their own stamps) and on the Status samples.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <regex>

#include "dds/qos.hpp"
#include "dds/sample_endpoints.hpp"
#include "runtime_test_support.hpp"

using namespace armpc;
using namespace armpc::testing;

#ifdef ARMPC_SUPERVISOR_EXE
namespace {

// The thesis plant (8.78) with its time constants scaled by 1/10: at Ts = 0.1 s the same
// discrete plant as at Ts = 1.
const char* model_yaml = R"(
    model:
      transfer_function: {num_s: [1], den_s: [0.015, 0.23, 0.9, 1]}
      mu: 10
      n: auto
)";

std::string loops_yaml() {
  return std::string("loops:\n  - loop_id: auto\n    sample_time: 0.1\n") + model_yaml +
         armpc::testing::siso_controllers_yaml +
         "    alpha: 1.0\n"
         "    timeouts: {max_sample_age: 1.0, hold_after_missing: 20}\n"
         "    certification: {require: false}\n";
}

std::string simulation_yaml(long samples) {
  return "sample_time: 0.1\nsamples: " + std::to_string(samples) +
         "\nseed: 3\n"
         "plant:\n  transfer_function: {num_s: [1], den_s: [0.015, 0.23, 0.9, 1]}\n"
         "model: {transfer_function: same_as_plant, mu: 10, n: auto}\n"
         "controllers:\n"
         "  - {id: conservative, prediction_horizon: 10, control_horizon: 1, move_weight: [1.0]}\n"
         "  - {id: aggressive, prediction_horizon: 10, control_horizon: 2, move_weight: [0.05]}\n"
         "setpoint: [{k: 5, r: [1.0]}]\n"
         "alpha: [{k: 0, value: 1.0}]\n"  // the loop's own alpha: the plant publishes no Tuning
         "disturbances:\n"
         "  - {shape: ramp, output: 1, start: 50, amplitude: 0.01}\n"
         "  - {shape: ramp, output: 1, start: 100, amplitude: 0.02}\n"
         "  - {shape: ramp, output: 1, start: 150, amplitude: -0.02}\n"
         "  - {shape: ramp, output: 1, start: 200, amplitude: -0.01}\n"
         "noise: [{output: 1, variance: 1.0e-6}]\n";
}

dds::Qos deep(dds::Qos q) {
  dds_qset_history(q.get(), DDS_HISTORY_KEEP_LAST, 4096);
  return q;
}

// What a supervisor under test did, as the wire shows it (deep histories: nothing missed): the
// alpha each Move used, by measurement seq (k + 1), and the Tunings its requester sent.
struct SupervisedWire {
  explicit SupervisedWire(std::string requester_name) : requester(std::move(requester_name)) {}
  std::string requester;
  dds::Participant participant;
  dds::Topics topics{participant};
  dds::SampleReader<MoveSample> moves{participant, topics.move, deep(dds::move_qos(std::chrono::seconds(1)))};
  dds::SampleReader<TuningSample> tunings{participant, topics.tuning, deep(dds::tuning_qos())};
  std::map<std::uint64_t, double> move_alpha;
  std::vector<TuningSample> sent;
  void poll() {
    moves.take_each([&](const MoveSample& m, const dds_sample_info_t&) { move_alpha[m.seq] = m.alpha; });
    tunings.take_each([&](const TuningSample& t, const dds_sample_info_t&) {
      if (t.requester == requester) sent.push_back(t);
    });
  }
};

std::size_t count(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (auto p = text.find(what); p != std::string::npos; p = text.find(what, p + 1)) ++n;
  return n;
}

}  // namespace

TEST(SupervisorAuto, AlphaGoesConservativeOnAHighResidualAndBackWhenCalmWithinTheRateLimit) {
  TempDir dir("supervisor-auto");
  const long samples = 300;
  const double max_rate = 0.5;
  ChildProcess service = start_service(dir, loops_yaml(), 100);
  SupervisedWire wire("auto-test");
  dds::SampleReader<StatusSample> statuses(wire.participant, wire.topics.status,
                                           deep(dds::status_qos(std::chrono::seconds(3))));
  const auto& move_alpha = wire.move_alpha;
  const auto& sent = wire.sent;
  std::vector<StatusSample> seen;
  auto poll = [&] {
    wire.poll();
    statuses.take_each([&](const StatusSample& s, const dds_sample_info_t&) {
      if (s.loop_id == "auto") seen.push_back(s);
    });
  };
  ASSERT_TRUE(eventually([&] {
    poll();
    return !seen.empty();
  })) << service.log();

  const std::string policy = dir.write("auto.yaml",
                                       "loops: [auto]\nresidual_enter: 0.018\nresidual_leave: 0.006\n"
                                       "saturation_enter: 0.9\nsaturation_leave: 0.5\ncalm_time: 2.0\n"
                                       "max_rate: 0.2\nmin_step: 0.05\nperiod: 0.05\n");
  // --max-rate on the command line overrides the file's 0.2.
  ChildProcess supervisor({ARMPC_SUPERVISOR_EXE, "auto", "--config", policy, "--max-rate", std::to_string(max_rate),
                           "--requester", "auto-test"},
                          dir.file("supervisor.log"));
  ChildProcess plant(
      {ARMPC_PLANT_EXE, "--loop", "auto", "--simulation", dir.write("sim.yaml", simulation_yaml(samples)), "--mode",
       "realtime", "--csv", dir.file("trace.csv")},
      dir.file("plant.log"));
  while (plant.running()) {
    poll();
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  const int plant_rc = plant.wait(std::chrono::seconds(0));
  EXPECT_TRUE(plant_rc == 0 || plant_rc == 3) << plant.log();  // 3: a late move on a loaded machine
  EXPECT_TRUE(eventually([&] {
    poll();
    return !seen.empty() && seen.back().counters.answered >= static_cast<std::uint64_t>(samples) - 5;
  }));
  EXPECT_EQ(supervisor.stop(), 0) << supervisor.log();
  poll();
  const std::string log = supervisor.log();
  SCOPED_TRACE("--- supervisor\n" + log + "\n--- plant\n" + plant.log());

  // Nearly every Move was seen (they live Ts in the reader, so a stalled test thread may miss a few).
  ASSERT_GE(move_alpha.size(), static_cast<std::size_t>(samples * 9 / 10));
  bool reached_safe = false;
  for (const auto& [seq, alpha] : move_alpha) {
    const long k = static_cast<long>(seq) - 1;
    if (k < 100) {
      EXPECT_EQ(alpha, 1.0) << "k = " << k << ": a residual inside the band raised the alarm";
    }
    if (k >= 100 && k < 150 && alpha == 0.0) reached_safe = true;
    if (k >= 150 && k <= 200) {
      EXPECT_EQ(alpha, 0.0) << "k = " << k << ": the alarm left inside the band";
    }
  }
  EXPECT_TRUE(reached_safe) << "alpha never reached the conservative controller during the steep ramp";
  const auto last = move_alpha.rbegin();
  EXPECT_EQ(last->second, 1.0) << "alpha did not return to nominal by k = " << last->first - 1;

  // Exactly one alarm and one return: no chattering.
  EXPECT_EQ(count(log, "ALARM"), 1u);
  EXPECT_EQ(count(log, "calm ->"), 1u);

  // Every Tuning within the rate limit on its own stamps; down, then up, once.
  ASSERT_GE(sent.size(), 10u);  // 1 -> 0 -> 1 in steps of about min_step (0.05)
  double prev_alpha = 1.0, prev_dir = 0.0;
  int reversals = 0;
  for (std::size_t i = 0; i < sent.size(); ++i) {
    const double da = sent[i].alpha - prev_alpha;
    if (i > 0) {
      const double dt = static_cast<double>(sent[i].source_stamp_ns - sent[i - 1].source_stamp_ns) * 1e-9;
      EXPECT_LE(std::abs(da), max_rate * dt + 1e-9) << "tuning " << i << ": d alpha " << da << " in " << dt << " s";
      EXPECT_GT(sent[i].seq, sent[i - 1].seq);
    }
    if (prev_dir != 0.0 && da * prev_dir < 0.0) ++reversals;
    if (da != 0.0) prev_dir = da;
    prev_alpha = sent[i].alpha;
  }
  EXPECT_EQ(reversals, 1);
  EXPECT_EQ(sent.back().alpha, 1.0);

  // The service's Status: alpha follows at the same rate (allowing 0.3 s of delivery between a
  // Tuning and the Status that first shows it), ends at 1, and applied every Tuning.
  ASSERT_FALSE(seen.empty());
  for (std::size_t i = 1; i < seen.size(); ++i) {
    const double dt = static_cast<double>(seen[i].source_stamp_ns - seen[i - 1].source_stamp_ns) * 1e-9;
    EXPECT_LE(std::abs(seen[i].alpha - seen[i - 1].alpha), max_rate * (dt + 0.3) + 1e-9) << "status " << i;
  }
  EXPECT_EQ(seen.back().alpha, 1.0);
  EXPECT_EQ(seen.back().counters.tunings_applied, sent.size());
  EXPECT_EQ(seen.back().counters.rejected.bad_alpha + seen.back().counters.rejected.reordered, 0u);
  EXPECT_EQ(service.stop(), 0) << service.log();
}

TEST(SupervisorAuto, BadOptionsAreRefusedWithTheReason) {
  TempDir dir("supervisor-auto-bad");
  ChildProcess p({ARMPC_SUPERVISOR_EXE, "auto", "--loop", "x", "--residual-enter", "0.01", "--residual-leave", "0.02"},
                 dir.file("bad.log"));
  EXPECT_EQ(p.wait(std::chrono::seconds(30)), 2);
  EXPECT_NE(p.log().find("residual_enter must be above residual_leave"), std::string::npos) << p.log();
  const std::string file = dir.write("auto.yaml", "loops: [x]\ncalm_tme: 3\n");
  ChildProcess q({ARMPC_SUPERVISOR_EXE, "auto", "--config", file}, dir.file("bad2.log"));
  EXPECT_EQ(q.wait(std::chrono::seconds(30)), 2);
  EXPECT_NE(q.log().find("calm_tme"), std::string::npos) << q.log();
}
#endif

#ifdef ARMPC_SUPERVISOR_EXE
// auto --assessment over DDS: the loop publishes a Performance every 20 intervals of the last 80;
// the supervisor's search decides on assessments whose window lies wholly at the alpha it tried
// (checked against the Moves the service published), logs the distance it read from the wire,
// and its Tunings stay within [safe, nominal] and the rate limit.
TEST(SupervisorAuto, TheAssessmentSearchDecidesOnSettledWindowsOfThePerformanceTopic) {
  TempDir dir("supervisor-auto-assessment");
  const long samples = 380;
  const double max_rate = 1.0;
  const std::string loops = std::string("loops:\n  - loop_id: tuned\n    sample_time: 0.1\n") + model_yaml +
                            armpc::testing::siso_controllers_yaml +
                            "    alpha: 1.0\n    setpoint: 1.0\n"
                            "    timeouts: {max_sample_age: 1.0, hold_after_missing: 20}\n"
                            // The search mechanics, not the noise model: no mismatch flag.
                            "    performance: {window: 80, ar_order: 1, every: 20, mismatch_ratio: 1.0e6}\n";
  ChildProcess service = start_service(dir, loops, 100);
  SupervisedWire wire("assess-test");
  const dds::Topic<armpc_Performance> performance_topic(wire.participant);
  dds::SampleReader<PerformanceSample> performances(wire.participant, performance_topic, deep(dds::performance_qos()));
  auto& move_alpha = wire.move_alpha;
  const auto& sent = wire.sent;
  std::vector<PerformanceSample> assessed;
  auto poll = [&] {
    wire.poll();
    performances.take_each([&](const PerformanceSample& p, const dds_sample_info_t&) { assessed.push_back(p); });
  };
  ChildProcess supervisor({ARMPC_SUPERVISOR_EXE,
                           "auto",
                           "--loop",
                           "tuned",
                           "--assessment",
                           "--assessment-step",
                           "0.4",
                           "--assessment-tolerance",
                           "0",
                           "--max-rate",
                           std::to_string(max_rate),
                           "--min-step",
                           "0.05",
                           "--residual-enter",
                           "10",
                           "--residual-leave",
                           "5",
                           "--period",
                           "0.05",
                           "--requester",
                           "assess-test"},
                          dir.file("supervisor.log"));
  std::string sim = simulation_yaml(samples);
  sim = sim.substr(0, sim.find("disturbances:")) + "noise: [{output: 1, variance: 1.0e-3}]\n";
  ChildProcess plant({ARMPC_PLANT_EXE, "--loop", "tuned", "--simulation", dir.write("sim.yaml", sim), "--mode",
                      "realtime", "--no-schedules"},
                     dir.file("plant.log"));
  while (plant.running()) {
    poll();
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  EXPECT_EQ(supervisor.stop(), 0) << supervisor.log();
  poll();
  const std::string log = supervisor.log();
  SCOPED_TRACE("--- supervisor\n" + log + "\n--- plant\n" + plant.log());

  // Every decision: its distance is one the wire carried, for a window whose Moves all used the
  // alpha the decision names.
  const std::regex decision(R"(assessment: LQG distance (\S+) at alpha (\S+) )");
  int decisions = 0;
  for (std::sregex_iterator it(log.begin(), log.end(), decision), end; it != end; ++it, ++decisions) {
    const double distance = std::stod((*it)[1]), alpha = std::stod((*it)[2]);
    if (decisions == 0) {
      EXPECT_EQ(alpha, 1.0) << "the search starts at the nominal alpha";
    }
    bool found = false;
    for (const auto& p : assessed) {
      char printed[32];
      std::snprintf(printed, sizeof printed, "%.4g", p.lqg_log_distance);
      if (std::stod(printed) != distance) continue;
      bool settled = true;
      for (std::uint64_t seq = p.k - p.window + 1; seq <= p.k; ++seq)
        if (move_alpha.count(seq)) settled &= move_alpha[seq] == alpha;
      found |= settled;
    }
    EXPECT_TRUE(found) << "decision " << decisions << ": no Performance of distance " << distance
                       << " over a window wholly at alpha " << alpha;
  }
  EXPECT_GE(decisions, 2);
  ASSERT_FALSE(sent.empty());
  for (std::size_t i = 0; i < sent.size(); ++i) {
    EXPECT_GE(sent[i].alpha, 0.0);
    EXPECT_LE(sent[i].alpha, 1.0);
    if (i > 0) {
      const double dt = static_cast<double>(sent[i].source_stamp_ns - sent[i - 1].source_stamp_ns) * 1e-9;
      EXPECT_LE(std::abs(sent[i].alpha - sent[i - 1].alpha), max_rate * dt + 1e-9) << "tuning " << i;
    }
  }
  EXPECT_EQ(service.stop(), 0) << service.log();
}
#endif
