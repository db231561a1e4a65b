// Hot standby (docs/deploy.md, runtime/standby.hpp): the arbitration rule on its own, then real
// processes: a primary and a standby armpc-service on one loop driven by armpc-plant in real
// time; the primary is SIGKILLed (the standby answers the first unanswered measurement within its
// interval, and the trajectory is the one of a service that never failed: bumpless), then started
// again (it tracks; the standby keeps answering: one writer), then the standby is stopped (the
// primary takes the loop back, bumpless too). Every measurement is answered exactly once,
// counted per seq by this test's own Move reader.
#include <gtest/gtest.h>
#include <signal.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>

#include "config/simulation_config.hpp"
#include "core/sim/closed_loop.hpp"
#include "dds/qos.hpp"
#include "dds/sample_endpoints.hpp"
#include "runtime/standby.hpp"
#include "../../support/csv.hpp"
#include "../../support/samples.hpp"
#include "runtime_test_support.hpp"
#include "wire_peer.hpp"

using namespace armpc;
using armpc::runtime::LoopArbiter;
using armpc::runtime::MeasurementId;
using armpc::runtime::Role;
using armpc::runtime::StandbyOptions;
using namespace armpc::testing;

namespace {

constexpr std::int64_t ms = 1'000'000;

// ---------------------------------------------------------------------------------------------
// The rule, without DDS.

TEST(StandbyArbiter, TrackingHoldsTheMoveAndDropsItWhenAnotherServiceAnswers) {
  LoopArbiter a(500 * ms, 10'000 * ms);
  EXPECT_FALSE(a.answering());
  EXPECT_FALSE(a.on_accepted({1, 100}, 0));
  ASSERT_TRUE(a.pending());
  EXPECT_EQ(a.deadline_ns(), 500 * ms);
  EXPECT_FALSE(a.on_peer_move({1, 100}, true, 10 * ms));
  EXPECT_FALSE(a.pending());
  EXPECT_FALSE(a.take_over_due(600 * ms));  // nothing held any more
  EXPECT_FALSE(a.answering());
  EXPECT_EQ(a.counters().answered_by_peer, 1u);
  EXPECT_EQ(a.counters().takeovers, 0u);
}

TEST(StandbyArbiter, AnAnswerToAnotherMeasurementDoesNotCount) {
  LoopArbiter a(500 * ms, 10'000 * ms);
  a.on_accepted({7, 1000}, 0);
  a.on_peer_move({6, 900}, true, 1 * ms);  // the previous sample
  a.on_peer_move({7, 555}, true, 2 * ms);  // seq 7 of another plant (restarted): other stamp
  EXPECT_TRUE(a.pending());
  EXPECT_FALSE(a.take_over_due(499 * ms));
  EXPECT_TRUE(a.take_over_due(500 * ms));
  EXPECT_TRUE(a.answering());
  EXPECT_EQ(a.counters().takeovers, 1u);
  // Answering: every further measurement is answered at once.
  EXPECT_TRUE(a.on_accepted({8, 2000}, 600 * ms));
  EXPECT_FALSE(a.pending());
}

TEST(StandbyArbiter, AnAnswerSeenBeforeTheMeasurementIsRemembered) {
  LoopArbiter a(500 * ms, 10'000 * ms);
  a.on_peer_move({3, 30}, true, 0);
  EXPECT_FALSE(a.on_accepted({3, 30}, 1 * ms));
  EXPECT_FALSE(a.pending());
  EXPECT_EQ(a.counters().answered_by_peer, 1u);
}

TEST(StandbyArbiter, TheNextMeasurementSupersedesAHeldMoveAndTakesOverWhenItsWaitWasOver) {
  LoopArbiter a(500 * ms, 10'000 * ms);
  a.on_accepted({1, 10}, 0);
  EXPECT_FALSE(a.supersede(100 * ms));  // still within the wait: dropped, still tracking
  EXPECT_FALSE(a.pending());
  EXPECT_FALSE(a.answering());
  a.on_accepted({2, 20}, 1000 * ms);
  EXPECT_TRUE(a.supersede(1600 * ms));  // wait over, nobody answered seq 2
  EXPECT_TRUE(a.answering());
  EXPECT_EQ(a.counters().superseded, 2u);
  EXPECT_EQ(a.counters().takeovers, 1u);
}

// Rule 3's discovery grace: before it ends a held move nobody answered is dropped, never
// published (by its wait's end or by the next measurement); a peer's answer still counts; after
// it the service takes over as usual.
TEST(StandbyArbiter, NoTakeoverWithinTheDiscoveryGrace) {
  LoopArbiter a(50 * ms, 10'000 * ms, 1'000 * ms);
  EXPECT_EQ(a.takeover_not_before_ns(), 1'000 * ms);
  EXPECT_FALSE(a.on_accepted({1, 100}, 0));
  EXPECT_FALSE(a.take_over_due(60 * ms));  // wait over, nobody answered: dropped in the grace
  EXPECT_FALSE(a.pending());
  EXPECT_FALSE(a.answering());
  EXPECT_EQ(a.counters().unanswered_in_grace, 1u);
  EXPECT_FALSE(a.on_accepted({2, 200}, 200 * ms));
  EXPECT_FALSE(a.supersede(900 * ms));  // the next measurement, its wait over, still in the grace
  EXPECT_FALSE(a.answering());
  EXPECT_EQ(a.counters().unanswered_in_grace, 2u);
  EXPECT_FALSE(a.on_accepted({3, 300}, 950 * ms));
  EXPECT_FALSE(a.on_peer_move({3, 300}, true, 960 * ms));  // answered by a peer: as outside the grace
  EXPECT_EQ(a.counters().answered_by_peer, 1u);
  EXPECT_FALSE(a.on_accepted({4, 400}, 1'000 * ms));
  EXPECT_TRUE(a.take_over_due(1'050 * ms));  // the grace is over: takeover
  EXPECT_TRUE(a.answering());
  EXPECT_EQ(a.counters().takeovers, 1u);
  EXPECT_EQ(a.counters().unanswered_in_grace, 2u);

  LoopArbiter b(50 * ms, 10'000 * ms, 1'000 * ms);
  EXPECT_FALSE(b.on_accepted({1, 100}, 900 * ms));
  EXPECT_TRUE(b.supersede(1'100 * ms));  // the wait ended in the grace, the next one after it
  EXPECT_TRUE(b.answering());

  StandbyOptions o;
  EXPECT_EQ(o.effective_discovery_grace(), StandbyOptions::default_discovery_grace);
  o.discovery_grace = std::chrono::milliseconds(0);
  EXPECT_TRUE(o.validate().has_value()) << "a grace needs an arbitrated role";
  o.role = Role::primary;
  EXPECT_FALSE(o.validate().has_value());
  EXPECT_EQ(o.effective_discovery_grace().count(), 0);
}

// While another service answers, a tracking service waits (Ts + wait) / 2 for its answer: a
// late answer from a loaded host is not taken for a lost service (the namespace test's double
// answer after the primary's restart). Without a recent peer answer, the short wait.
TEST(StandbyArbiter, WhileAnotherServiceAnswersTheWaitIsLongerButWithinTheInterval) {
  const std::int64_t ts = 200 * ms, wait = ts / 4, window = 3 * ts;
  LoopArbiter a(wait, window, 0, (ts + wait) / 2);
  a.on_accepted({1, 10}, 0);
  EXPECT_EQ(a.deadline_ns(), wait);  // nobody seen answering yet
  a.on_peer_move({1, 10}, true, 10 * ms);
  a.on_accepted({2, 20}, 200 * ms);
  EXPECT_EQ(a.deadline_ns(), 200 * ms + 125 * ms);
  EXPECT_FALSE(a.take_over_due(200 * ms + 60 * ms)) << "a standby answer 60 ms late is no loss";
  EXPECT_FALSE(a.on_peer_move({2, 20}, true, 200 * ms + 60 * ms));
  EXPECT_FALSE(a.answering());
  // The answering service stops: the next measurement is taken over within its interval.
  a.on_accepted({3, 30}, 400 * ms);
  EXPECT_FALSE(a.take_over_due(400 * ms + 124 * ms));
  EXPECT_TRUE(a.take_over_due(400 * ms + 125 * ms));
  EXPECT_LT(125 * ms, ts);
  // Long after the last peer answer: the short wait again.
  LoopArbiter b(wait, window, 0, (ts + wait) / 2);
  b.on_peer_move({1, 10}, true, 0);
  b.on_accepted({9, 90}, window + 1);
  EXPECT_EQ(b.deadline_ns(), window + 1 + wait);
}

TEST(StandbyArbiter, TwoAnsweringServicesTheLessPreferredYields) {
  LoopArbiter a(500 * ms, 10'000 * ms);
  a.on_accepted({1, 10}, 0);
  ASSERT_TRUE(a.take_over_due(500 * ms));
  EXPECT_FALSE(a.on_peer_move({1, 10}, false, 510 * ms));  // a less preferred one: it yields, not us
  EXPECT_TRUE(a.answering());
  EXPECT_TRUE(a.on_peer_move({2, 20}, true, 1510 * ms));  // a preferred one: we yield
  EXPECT_FALSE(a.answering());
  EXPECT_EQ(a.counters().yields, 1u);
}

TEST(StandbyArbiter, StatusIsLeftToTheAnsweringServiceWhileItAnswers) {
  LoopArbiter a(500 * ms, 3000 * ms);
  EXPECT_FALSE(a.status_silent(0));  // nobody else seen: publish (a plant waits for a Status)
  a.on_peer_move({1, 10}, true, 1000 * ms);
  EXPECT_TRUE(a.status_silent(1500 * ms));
  EXPECT_TRUE(a.status_silent(4000 * ms));
  EXPECT_FALSE(a.status_silent(4001 * ms));  // the other service's answers stopped long ago
  a.on_accepted({2, 20}, 5000 * ms);
  a.take_over_due(5500 * ms);
  EXPECT_FALSE(a.status_silent(5600 * ms));  // answering
}

TEST(StandbyOptionsTest, RanksWaitsAndValidation) {
  StandbyOptions o;
  EXPECT_FALSE(o.arbitrated());
  EXPECT_FALSE(o.validate());
  o.rank = 2;
  EXPECT_TRUE(o.validate()) << "a rank without a role";
  o.role = Role::standby;
  o.rank = -1;
  EXPECT_EQ(o.effective_rank(), 1);
  EXPECT_EQ(o.answer_wait_ns(1000 * ms), 500 * ms);  // (1 + 1) * Ts / 4
  EXPECT_FALSE(o.validate_for("siso", 1000 * ms));
  o.role = Role::primary;
  EXPECT_EQ(o.effective_rank(), 0);
  EXPECT_EQ(o.answer_wait_ns(1000 * ms), 250 * ms);
  o.rank = 3;  // 4 * Ts / 4 = Ts: the wait would not end within the interval
  const auto e = o.validate_for("siso", 1000 * ms);
  ASSERT_TRUE(e);
  EXPECT_NE(e->find("loop siso"), std::string::npos) << *e;
  o.answer_slot = std::chrono::milliseconds(100);
  EXPECT_EQ(o.answer_wait_ns(1000 * ms), 400 * ms);
  EXPECT_FALSE(o.validate_for("siso", 1000 * ms));
  o.rank = 100;
  EXPECT_TRUE(o.validate());
}

TEST(StandbyQos, TheRankTravelsInTheMoveWritersUserData) {
  const dds::Qos q = dds::move_writer_qos(std::chrono::seconds(1), 7);
  EXPECT_EQ(dds::standby_rank_of(q.get()), 7);
  const dds::Qos plain = dds::move_qos(std::chrono::seconds(1));
  EXPECT_EQ(dds::standby_rank_of(plain.get()), -1);
}

// ---------------------------------------------------------------------------------------------
// Real processes.

// The thesis SISO plant under a rate limit, pushed by two output disturbances; r = 0 and alpha
// from the loop (no schedules: in real time the plant does not wait for their acknowledgement).
constexpr double du_limit = 0.1;
std::string limits_yaml(const char* indent) {
  return std::string(indent) + "limits: {du_min: [-" + std::to_string(du_limit) + "], du_max: [" +
         std::to_string(du_limit) + "]}\n";
}

std::string simulation_yaml(long samples) {
  std::string model = armpc::testing::siso_model_yaml;
  model.replace(model.find("    model:"), 10, "model:");
  return "sample_time: 1.0\nsamples: " + std::to_string(samples) + "\nseed: 11\n" +
         "plant:\n  transfer_function: {num_s: [1], den_s: [15, 23, 9, 1]}\n" + model +
         "controllers:\n"
         "  - {id: conservative, prediction_horizon: 10, control_horizon: 1, move_weight: [1.0]}\n"
         "  - {id: aggressive, prediction_horizon: 10, control_horizon: 2, move_weight: [0.05]}\n" +
         limits_yaml("") +
         "disturbances: [{shape: step, output: 1, start: 2, amplitude: 1.0}, "
         "{shape: step, output: 1, start: 11, amplitude: -1.5}]\n"
         "noise: [{output: 1, variance: 0.0001}]\n";
}

// Every Move on the loop, with the writer that sent it (a keep-all reader polled by a thread).
class MoveRecorder {
 public:
  struct Answer {
    MoveSample move;
    dds_instance_handle_t writer = 0;
  };

  MoveRecorder() : reader_(participant_, topics_.move, keep_all()) {
    thread_ = std::thread([this] {
      while (!stop_) {
        reader_.take_each([&](const MoveSample& m, const dds_sample_info_t& info) {
          std::lock_guard<std::mutex> lock(mutex_);
          answers_.push_back({m, info.publication_handle});
          if (!rank_.count(info.publication_handle)) {
            if (dds_builtintopic_endpoint_t* ep =
                    dds_get_matched_publication_data(reader_.reader().handle(), info.publication_handle)) {
              rank_[info.publication_handle] = dds::standby_rank_of(ep->qos);
              dds_builtintopic_free_endpoint(ep);
            }
          }
        });
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
      }
    });
  }
  ~MoveRecorder() {
    stop_ = true;
    thread_.join();
  }
  std::vector<Answer> answers() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return answers_;
  }
  // The rank the writer announced (USER_DATA), -1 when none or unknown.
  int rank_of(dds_instance_handle_t writer) const {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = rank_.find(writer);
    return it == rank_.end() ? -1 : it->second;
  }
  std::uint64_t last_seq() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return answers_.empty() ? 0 : answers_.back().move.seq;
  }

 private:
  static dds::Qos keep_all() {
    dds::Qos q = dds::move_qos(std::chrono::seconds(1));
    dds_qset_history(q.get(), DDS_HISTORY_KEEP_ALL, 0);
    return q;
  }
  dds::Participant participant_;
  dds::Topics topics_{participant_};
  dds::SampleReader<MoveSample> reader_;
  mutable std::mutex mutex_;
  std::vector<Answer> answers_;
  std::map<dds_instance_handle_t, int> rank_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

std::vector<std::string> service_args(const std::string& config, const std::string& role) {
  return {ARMPC_SERVICE_EXE, "--config", config, "--role", role, "--status-period-ms", "200"};
}

// Arbitrated services take over no loop in their first discovery grace (rule 3), counted from
// before they log "ready": a plant started earlier would see its first samples unanswered.
void let_discovery_grace_pass() {
  std::this_thread::sleep_for(StandbyOptions::default_discovery_grace + std::chrono::milliseconds(100));
}

TEST(StandbyFailover, PrimaryKilledStandbyTakesOverBumplessPrimaryBackTracksThenTakesBack) {
  TempDir dir("standby");
  const std::string loop = "standby-siso";  // an id no other test uses
  const long samples = 40;
  const std::uint64_t kill_after = 9;       // SIGKILL the primary once it answered this seq
  const std::uint64_t restart_after = 13;   // start it again once the standby answered this seq
  const std::uint64_t handback_after = 29;  // then stop the standby (SIGTERM) once it answered this seq
  const std::string loops = dir.write("loops.yaml", armpc::testing::siso_loops_yaml(loop, limits_yaml("    ")));
  const std::string simfile = dir.write("sim.yaml", simulation_yaml(samples));

  MoveRecorder recorder;
  auto primary = std::make_unique<ChildProcess>(service_args(loops, "primary"), dir.file("primary.log"));
  ChildProcess standby(service_args(loops, "standby"), dir.file("standby.log"));
  ASSERT_TRUE(eventually([&] {
    return primary->log().find("ready") != std::string::npos && standby.log().find("ready") != std::string::npos;
  })) << primary->log()
      << standby.log();
  let_discovery_grace_pass();
  ChildProcess plant({ARMPC_PLANT_EXE, "--loop", loop, "--simulation", simfile, "--csv", dir.file("trace.csv"),
                      "--mode", "realtime", "--no-schedules", "--min-readers", "2"},
                     dir.file("plant.log"));

  ASSERT_TRUE(eventually([&] { return recorder.last_seq() >= kill_after; }, std::chrono::seconds(60)))
      << plant.log() << primary->log();
  kill(primary->pid(), SIGKILL);
  EXPECT_EQ(primary->wait(std::chrono::seconds(10)), 128 + SIGKILL);
  const std::string primary_log = primary->log();

  ASSERT_TRUE(eventually([&] { return recorder.last_seq() >= restart_after; }, std::chrono::seconds(60)))
      << plant.log() << standby.log();
  primary = std::make_unique<ChildProcess>(service_args(loops, "primary"), dir.file("primary-again.log"));
  // The restarted primary tracks (it saw the standby's answers) ...
  EXPECT_TRUE(eventually([&] { return primary->log().find("tracking, another service answers") != std::string::npos; },
                         std::chrono::seconds(60)))
      << primary->log();
  // ... and takes the loop back, bumpless, when the standby is stopped.
  ASSERT_TRUE(eventually([&] { return recorder.last_seq() >= handback_after; }, std::chrono::seconds(60)))
      << plant.log() << standby.log();
  EXPECT_EQ(primary->log().find("TAKEOVER"), std::string::npos) << "took over while the standby answered";
  EXPECT_EQ(standby.stop(), 0) << standby.log();

  ASSERT_EQ(plant.wait(std::chrono::seconds(120)), 0) << plant.log() << "\n--- primary\n"
                                                      << primary_log << "\n--- standby\n"
                                                      << standby.log() << "\n--- primary again\n"
                                                      << primary->log();
  const std::string again_log = primary->log();
  const std::string standby_log = standby.log();
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // the last moves reach the recorder
  const auto answers = recorder.answers();
  const std::string logs = "--- plant\n" + plant.log() + "\n--- primary\n" + primary_log + "\n--- standby\n" +
                           standby_log + "\n--- primary again\n" + again_log;

  // Every measurement answered exactly once, by three writers in turn: the primary up to the
  // kill, the standby up to its stop, the restarted primary after it.
  std::map<std::uint64_t, int> per_seq;
  std::vector<dds_instance_handle_t> writers;
  std::vector<std::uint64_t> first_seq, last_seq;
  for (const auto& a : answers) {
    ASSERT_EQ(a.move.loop_id, loop);
    ++per_seq[a.move.seq];
    if (writers.empty() || writers.back() != a.writer) {
      ASSERT_EQ(std::find(writers.begin(), writers.end(), a.writer), writers.end())
          << "a writer answered again after another one took over\n"
          << logs;
      writers.push_back(a.writer);
      first_seq.push_back(a.move.seq);
      last_seq.push_back(a.move.seq);
    }
    last_seq.back() = a.move.seq;
  }
  bool each_once = true;
  for (std::uint64_t seq = 1; seq <= static_cast<std::uint64_t>(samples); ++seq) {
    EXPECT_EQ(per_seq[seq], 1) << "seq " << seq;
    each_once = each_once && per_seq[seq] == 1;
  }
  EXPECT_TRUE(each_once) << logs;
  EXPECT_EQ(per_seq.size(), static_cast<std::size_t>(samples));
  ASSERT_EQ(writers.size(), 3u) << "the primary, the standby, the primary again\n" << logs;
  // Each handover answers the first measurement the previous writer left unanswered, within its
  // interval (the plant applied it: it exited 0, no move missing).
  EXPECT_GE(last_seq[0], kill_after);
  EXPECT_EQ(first_seq[1], last_seq[0] + 1);
  EXPECT_GE(last_seq[1], handback_after);
  EXPECT_EQ(first_seq[2], last_seq[1] + 1);
  for (const auto& a : answers) {
    if (a.move.seq == first_seq[1] || a.move.seq == first_seq[2]) {
      EXPECT_LT(a.move.source_stamp_ns - a.move.measurement_stamp_ns, 1'000'000'000) << "answered within Ts";
    }
  }
  EXPECT_NE(standby_log.find("TAKEOVER at seq " + std::to_string(first_seq[1])), std::string::npos) << standby_log;
  EXPECT_NE(again_log.find("TAKEOVER at seq " + std::to_string(first_seq[2])), std::string::npos) << again_log;

  // Bumpless, and more: the standby's controller was the primary's, and the restarted primary's
  // was the standby's once its history had filled, so the closed loop across both handovers is
  // the closed loop of one service that never failed.
  const auto expected = sim::run_closed_loop(config::load_simulation(simfile).scenario);
  const Csv got = read_csv(dir.file("trace.csv"));
  ASSERT_EQ(got.rows.size(), static_cast<std::size_t>(samples)) << plant.log();
  double max_diff = 0.0, max_du = 0.0;
  for (long k = 0; k < samples; ++k) {
    const auto& row = got.rows[static_cast<std::size_t>(k)];
    max_diff = std::max(max_diff, std::abs(row[got.col("y1")] - expected.y(0, k)));
    max_diff = std::max(max_diff, std::abs(row[got.col("u1")] - expected.u(0, k)));
    max_du = std::max(max_du, std::abs(row[got.col("du1")]));
  }
  EXPECT_LE(max_diff, 1e-9);
  EXPECT_LE(max_du, du_limit + 1e-12);
  // The run exercised the rate limit right after the first takeover (not a quiet loop handed over).
  const long k_takeover = static_cast<long>(first_seq[1]) - 1;
  bool limit_active = false;
  for (long k = k_takeover; k < std::min(samples, k_takeover + 5); ++k)
    limit_active = limit_active || std::abs(std::abs(expected.du(0, k)) - du_limit) < 1e-9;
  EXPECT_TRUE(limit_active) << "k_takeover " << k_takeover;
  EXPECT_EQ(primary->stop(), 0) << again_log;
}

// Rule 4: two services that both answer (here forced: the same wait of 300 ms, ranks 1 and 2)
// settle on one writer within one sampling interval, and it is the preferred one when both
// answered.
TEST(StandbyFailover, TwoServicesAnsweringAtOnceSettleOnOneWriter) {
  TempDir dir("standby-two");
  const std::string loop = "standby-two";
  const long samples = 60;
  const std::string loops = dir.write("loops.yaml", armpc::testing::siso_loops_yaml(loop, limits_yaml("    ")));
  const std::string simfile = dir.write("sim.yaml", simulation_yaml(samples));
  MoveRecorder recorder;
  ChildProcess a({ARMPC_SERVICE_EXE, "--config", loops, "--role", "standby", "--rank", "2", "--answer-slot-ms", "100"},
                 dir.file("a.log"));
  ChildProcess b({ARMPC_SERVICE_EXE, "--config", loops, "--role", "standby", "--rank", "1", "--answer-slot-ms", "150"},
                 dir.file("b.log"));
  ASSERT_TRUE(eventually([&] {
    return a.log().find("ready") != std::string::npos && b.log().find("ready") != std::string::npos;
  })) << a.log()
      << b.log();
  let_discovery_grace_pass();
  ChildProcess plant({ARMPC_PLANT_EXE, "--loop", loop, "--simulation", simfile, "--csv", dir.file("trace.csv"),
                      "--mode", "lockstep", "--timeout", "5", "--no-schedules", "--min-readers", "2"},
                     dir.file("plant.log"));
  ASSERT_EQ(plant.wait(std::chrono::seconds(120)), 0) << plant.log() << "\n--- a\n"
                                                      << a.log() << "\n--- b\n"
                                                      << b.log();
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const auto answers = recorder.answers();
  const std::string logs = "--- a\n" + a.log() + "\n--- b\n" + b.log();

  std::map<std::uint64_t, std::set<dds_instance_handle_t>> writers_of;
  for (const auto& ans : answers) writers_of[ans.move.seq].insert(ans.writer);
  std::uint64_t last_double = 0;
  for (std::uint64_t seq = 1; seq <= static_cast<std::uint64_t>(samples); ++seq) {
    ASSERT_GE(writers_of[seq].size(), 1u) << "seq " << seq << " unanswered\n" << logs;
    if (writers_of[seq].size() > 1) last_double = seq;
  }
  // Lock-step runs as fast as the answers come, so "soon" is in time: both answered only within
  // one sampling interval of the first measurement (in real time: at most the first sample).
  std::map<std::uint64_t, std::int64_t> stamp_of;
  for (const auto& ans : answers) stamp_of[ans.move.seq] = ans.move.measurement_stamp_ns;
  if (last_double > 0) {
    EXPECT_LT(stamp_of[last_double] - stamp_of[1], 1'000'000'000) << "both answered for longer than Ts\n" << logs;
  }
  ASSERT_LT(last_double, static_cast<std::uint64_t>(samples)) << logs;
  // One writer from then on.
  std::set<dds_instance_handle_t> tail;
  for (std::uint64_t seq = last_double + 1; seq <= static_cast<std::uint64_t>(samples); ++seq)
    tail.insert(writers_of[seq].begin(), writers_of[seq].end());
  ASSERT_EQ(tail.size(), 1u) << logs;
  if (last_double > 0) {  // both answered: the rank-2 service yielded to the rank-1 one
    EXPECT_EQ(recorder.rank_of(*tail.begin()), 1) << logs;
    EXPECT_NE(a.log().find("yields and tracks"), std::string::npos) << logs;
  }
  // The plant applied the first answer of each seq; both services computed the same moves.
  const auto expected = sim::run_closed_loop(config::load_simulation(simfile).scenario);
  const Csv got = read_csv(dir.file("trace.csv"));
  ASSERT_EQ(got.rows.size(), static_cast<std::size_t>(samples));
  double max_diff = 0.0;
  for (long k = 0; k < samples; ++k)
    max_diff = std::max(max_diff, std::abs(got.rows[static_cast<std::size_t>(k)][got.col("u1")] - expected.u(0, k)));
  EXPECT_LE(max_diff, 1e-9);
  std::cout << "double answers up to seq " << last_double << "; the tail's writer has rank "
            << recorder.rank_of(*tail.begin()) << "\n";
  EXPECT_EQ(a.stop(), 0);
  EXPECT_EQ(b.stop(), 0);
}

// Rule 3 over DDS: a primary alone, just started, leaves a measurement unanswered while its
// discovery grace runs (another service may answer that it has not discovered yet) and says so;
// after the grace it takes the loop over at the next measurement.
TEST(StandbyFailover, AJustStartedServiceTakesOverOnlyAfterItsDiscoveryGrace) {
  TempDir dir("standby-grace");
  const std::string loop = "standby-grace";
  const std::string loops = dir.write("loops.yaml", armpc::testing::siso_loops_yaml(loop));
  ChildProcess primary({ARMPC_SERVICE_EXE, "--config", loops, "--role", "primary", "--discovery-grace-ms", "3000"},
                       dir.file("primary.log"));
  ASSERT_TRUE(eventually([&] { return primary.log().find("ready") != std::string::npos; })) << primary.log();
  const auto ready = std::chrono::steady_clock::now();
  EXPECT_NE(primary.log().find("no takeover in the first 3000 ms: discovery grace"), std::string::npos)
      << primary.log();

  WirePeer plant(dds::move_qos(std::chrono::seconds(1)));
  ASSERT_TRUE(plant.matched());
  auto send = [&](std::uint64_t seq) { plant.measurements.write(measurement(loop, seq, {0.1}, {0.0})); };
  auto answered = [&](std::uint64_t seq) {
    bool got = false;
    plant.moves.take_each([&](const MoveSample& mv, const dds_sample_info_t&) {
      if (mv.loop_id == loop && mv.seq == seq) got = true;
    });
    return got;
  };
  send(1);  // its wait (Ts / 4 = 250 ms) ends inside the grace
  EXPECT_FALSE(eventually([&] { return answered(1); }, std::chrono::milliseconds(1000))) << primary.log();
  EXPECT_TRUE(eventually([&] {
    return primary.log().find("seq 1 unanswered by any service seen so far; no takeover in the first 3000 ms") !=
           std::string::npos;
  })) << primary.log();
  ASSERT_LT(std::chrono::steady_clock::now() - ready, std::chrono::milliseconds(2500)) << "too slow to test the grace";

  std::this_thread::sleep_until(ready + std::chrono::milliseconds(3100));
  send(2);
  EXPECT_TRUE(eventually([&] { return answered(2); }, std::chrono::seconds(5))) << primary.log();
  EXPECT_NE(primary.log().find("TAKEOVER at seq 2"), std::string::npos) << primary.log();
  EXPECT_EQ(primary.log().find("TAKEOVER at seq 1"), std::string::npos) << primary.log();
  EXPECT_EQ(primary.stop(), 0) << primary.log();
}

// Rule 5 and liveliness: the standby leaves the loop's Status to the answering primary, and
// publishes it again as soon as the primary's Status writer is lost (its liveliness lease), not
// only after the (hold_after_missing + 1) Ts window (31 s here) with no Move.
TEST(StandbyFailover, StandbyPublishesTheLoopStatusAgainWhenThePrimaryIsLost) {
  TempDir dir("standby-status");
  const std::string loop = "standby-status";
  const std::string loops = dir.write("loops.yaml", armpc::testing::siso_loops_yaml(loop));
  auto args = [&](const char* role) {
    return std::vector<std::string>{
        ARMPC_SERVICE_EXE,       "--config", loops, "--role", role, "--status-period-ms", "200",
        "--liveliness-lease-ms", "800"};
  };
  ChildProcess primary(args("primary"), dir.file("primary.log"));
  ChildProcess standby(args("standby"), dir.file("standby.log"));
  ASSERT_TRUE(eventually([&] {
    return primary.log().find("ready") != std::string::npos && standby.log().find("ready") != std::string::npos;
  })) << primary.log()
      << standby.log();
  let_discovery_grace_pass();

  WirePeer plant(dds::move_qos(std::chrono::seconds(1)));
  dds::SampleReader<StatusSample> statuses(plant.participant, plant.topics.status,
                                           dds::status_qos(std::chrono::seconds(3)));
  std::map<dds_instance_handle_t, std::int64_t> last_status_from;  // writer -> arrival (ns)
  std::size_t instance_notifications = 0;  // disposed / no-writers seen by this plant-side reader
  auto poll_status = [&] {
    instance_notifications += statuses
                                  .take_each([&](const StatusSample& st, const dds_sample_info_t& info) {
                                    if (st.loop_id == loop) last_status_from[info.publication_handle] = dds::now_ns();
                                  })
                                  .notifications;
  };
  // Both services' Measurement readers matched.
  ASSERT_TRUE(plant.matched([&] { return plant.measurements.writer().publication_matched().current_count >= 2; }));
  // Three samples answered by the primary: the standby sees its Moves and goes quiet.
  for (std::uint64_t seq = 1; seq <= 3; ++seq)
    ASSERT_TRUE(plant.step(loop, seq, 0.1 * static_cast<double>(seq), 0.0)) << primary.log() << standby.log();
  ASSERT_TRUE(eventually([&] { return standby.log().find("tracking, another service answers") != std::string::npos; }))
      << standby.log();
  // While the primary is alive, Status of the loop comes from one writer only.
  std::this_thread::sleep_for(std::chrono::milliseconds(1000));
  last_status_from.clear();
  std::this_thread::sleep_for(std::chrono::milliseconds(1000));
  poll_status();
  ASSERT_EQ(last_status_from.size(), 1u) << standby.log();
  // The standby took its Status off the loop without disposing the primary's instance.
  EXPECT_EQ(instance_notifications, 0u);
  const dds_instance_handle_t primary_status = last_status_from.begin()->first;

  kill(primary.pid(), SIGKILL);
  EXPECT_EQ(primary.wait(std::chrono::seconds(10)), 128 + SIGKILL);
  const std::int64_t killed = dds::now_ns();
  // The standby's Status again, well before the 31 s window of rule 5 would have let it.
  EXPECT_TRUE(eventually(
      [&] {
        poll_status();
        for (const auto& [writer, at] : last_status_from)
          if (writer != primary_status && at > killed) return true;
        return false;
      },
      std::chrono::seconds(15)))
      << standby.log();
  for (const auto& [writer, at] : last_status_from)
    if (writer != primary_status)
      std::cout << "standby Status " << static_cast<double>(at - killed) * 1e-9 << " s after the kill\n";
  EXPECT_NE(standby.log().find("liveliness lost"), std::string::npos) << standby.log();
  EXPECT_EQ(standby.stop(), 0) << standby.log();
}

}  // namespace

// Split brain: two services started `--role solo` on one loop. The second one sees the first
// one's Moves (the solo Move writers read the others' too), refuses to answer within one
// sampling interval and says so in its Status; the monitor shows the conflict; the plant never
// applies a move of the second writer (each has its own alpha here, which the moves carry).
TEST(SoloConflict, TheSecondSoloServiceRefusesAndThePlantNeverAppliesItsMoves) {
  TempDir dir("solo-conflict");
  const std::string loop = "solo-conflict";  // an id no other test uses
  const long samples = 60;
  const double ts = 0.25;
  auto at_ts = [&](std::string text) {
    text.replace(text.find("sample_time: 1.0"), 16, "sample_time: " + std::to_string(ts));
    return text;
  };
  const std::string first = dir.write("first.yaml", at_ts(armpc::testing::siso_loops_yaml(loop, "    alpha: 0.0\n")));
  const std::string second = dir.write("second.yaml", at_ts(armpc::testing::siso_loops_yaml(loop, "    alpha: 1.0\n")));
  const std::string simfile = dir.write("sim.yaml", at_ts(simulation_yaml(samples)));

  MoveRecorder recorder;
  ChildProcess a(service_args(first, "solo"), dir.file("a.log"));
  ASSERT_TRUE(eventually([&] { return a.log().find("ready") != std::string::npos; })) << a.log();
  ChildProcess plant({ARMPC_PLANT_EXE, "--loop", loop, "--simulation", simfile, "--csv", dir.file("trace.csv"),
                      "--mode", "realtime", "--no-schedules"},
                     dir.file("plant.log"));
  ASSERT_TRUE(eventually([&] { return recorder.last_seq() >= 8; }, std::chrono::seconds(60))) << plant.log();
  ChildProcess b(service_args(second, "solo"), dir.file("b.log"));
  ASSERT_TRUE(
      eventually([&] { return b.log().find("refuses to answer") != std::string::npos; }, std::chrono::seconds(30)))
      << b.log();
  // The monitor shows the conflict while both run.
  ChildProcess monitor({ARMPC_MONITOR_EXE, "watch", "--duration", "2", "--period-ms", "500"}, dir.file("monitor.log"));
  EXPECT_EQ(monitor.wait(std::chrono::seconds(30)), 0) << monitor.log();
  EXPECT_NE(monitor.log().find("MOVE WRITER CONFLICT"), std::string::npos) << monitor.log();

  const int plant_rc = plant.wait(std::chrono::seconds(120));
  EXPECT_TRUE(plant_rc == 0 || plant_rc == 3) << plant_rc << "\n" << plant.log();
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const std::string logs = "--- a\n" + a.log() + "\n--- b\n" + b.log() + "\n--- plant\n" + plant.log();

  // The first service answered every seq; the second one's moves (alpha 1) span at most two
  // consecutive seqs: its first answers before it saw the other's Moves, then it refused.
  std::set<std::uint64_t> first_seqs, second_seqs;
  for (const auto& ans : recorder.answers()) (ans.move.alpha == 0.0 ? first_seqs : second_seqs).insert(ans.move.seq);
  for (std::uint64_t seq = 1; seq <= static_cast<std::uint64_t>(samples); ++seq)
    EXPECT_TRUE(first_seqs.count(seq)) << "seq " << seq << " not answered by the first service\n" << logs;
  // (A slow machine, ASan: the second one may see the first one's Moves before its own first
  // answer and never answer at all.)
  if (!second_seqs.empty()) {
    EXPECT_LE(*second_seqs.rbegin() - *second_seqs.begin(), 1u)
        << "the second service answered for more than one interval\n"
        << logs;
  }
  // Both say so: the second refuses, the first knows it is the one that answers.
  if (!second_seqs.empty()) {
    EXPECT_NE(a.log().find("this service started first and answers"), std::string::npos) << logs;
  }
  // The plant applied no move of the second writer, and counted each of its answers.
  const Csv trace = read_csv(dir.file("trace.csv"));
  ASSERT_EQ(trace.rows.size(), static_cast<std::size_t>(samples)) << logs;
  for (const auto& row : trace.rows) EXPECT_EQ(row[trace.col("alpha")], 0.0) << "k " << row[0] << "\n" << logs;
  if (second_seqs.empty()) {
    EXPECT_EQ(plant.log().find("moves from a second writer"), std::string::npos) << logs;
  } else {
    const std::string count = std::to_string(second_seqs.size()) + " moves from a second writer";
    EXPECT_NE(plant.log().find(count), std::string::npos) << count << "\n" << logs;
  }
  EXPECT_EQ(a.stop(), 0);
  EXPECT_EQ(b.stop(), 0);
}
