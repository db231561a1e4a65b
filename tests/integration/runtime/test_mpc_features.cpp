// The MPC features an integrator expects, over DDS with armpc-service as a process and the
// thesis plant (8.78) simulated here in lock-step: setpoint preview (a reference trajectory on
// the Setpoint topic) and soft output limits. Every Move on the wire is also checked against an
// in-process LoopRuntime fed the same samples.
#include <gtest/gtest.h>

#include <functional>
#include <map>

#include "config/config_node.hpp"
#include "config/loop_config.hpp"
#include "dds/qos.hpp"
#include "core/sim/plant.hpp"
#include "runtime/loop_runtime.hpp"
#include "runtime_test_support.hpp"
#include "service_peer.hpp"
#include "../../support/plant_fixtures.hpp"

using namespace armpc;
using namespace armpc::testing;

namespace {

config::LoopConfig loop_config(const std::string& text, std::size_t i = 0) {
  return config::parse_loops(config::ConfigNode::load_string(text, "loops.yaml")["loops"]).at(i);
}

using armpc::test::thesis_plant;

std::vector<double> as_std(const Vector& v) { return {v.data(), v.data() + v.size()}; }

// Lock-step run of `samples` intervals of loop `id`: the plant here, the controller in the service.
// Returns y(k); every wire move is compared with `reference` (an in-process LoopRuntime).
// `before(k)` runs before sample k is sent (live changes).
std::vector<double> run_lockstep(Peer& peer, const ChildProcess& service, const std::string& id,
                                 runtime::LoopRuntime& reference, int samples, std::vector<double>* u_out = nullptr,
                                 const std::function<void(int)>& before = {}) {
  sim::TransferFunctionPlant plant(thesis_plant());
  plant.reset(Vector::Zero(1));
  std::vector<double> ys;
  for (int k = 0; k < samples; ++k) {
    if (before) before(k);
    const std::uint64_t seq = static_cast<std::uint64_t>(k) + 1;
    const Vector y = plant.measure();
    ys.push_back(y(0));
    const auto mv =
        move_like_reference(peer, service, reference, measurement(id, seq, as_std(y), as_std(plant.applied_input())));
    if (!mv) return ys;
    if (u_out) u_out->push_back(mv->u.at(0));
    plant.apply(Vector::Constant(1, mv->u.at(0)));
  }
  return ys;
}

SetpointSample trajectory(const std::string& loop, std::uint64_t seq, const std::vector<double>& rows) {
  SetpointSample s = setpoint(loop, seq, {rows.front()}, dds::now_ns());
  s.r_trajectory = rows;
  s.trajectory_steps = static_cast<std::uint32_t>(rows.size());
  return s;
}

}  // namespace

// A trajectory stepping from 0 to 1 at row 10 (held at 1 after its 15 rows): the loop moves
// before the step reaches it (it sees it ahead), ends at the last row, and a loop without
// reference_preview refuses the same trajectory, saying how to accept it.
TEST(MpcFeatures, SetpointPreviewOverDds) {
  const std::string text = armpc::testing::siso_loops_yaml("preview", "    reference_preview: true\n") +
                           armpc::testing::siso_loops_yaml("flat").substr(std::string("loops:\n").size());
  auto&& [dir, service, peer] = ServiceUnderTest("mpc-preview", text);
  ASSERT_TRUE(peer.connected("preview")) << service.log();
  ASSERT_TRUE(peer.status_where("flat", [](const StatusSample&) { return true; })) << service.log();

  std::vector<double> rows(15, 0.0);
  std::fill(rows.begin() + 10, rows.end(), 1.0);
  peer.setpoints.write(trajectory("flat", 1, rows));
  ASSERT_TRUE(peer.status_where("flat", [](const StatusSample& s) { return s.counters.rejected.dimension == 1; }))
      << service.log();
  EXPECT_NE(peer.last_status["flat"].last_error.find("reference_preview: true"), std::string::npos)
      << peer.last_status["flat"].last_error;
  EXPECT_EQ(peer.last_status["flat"].counters.setpoints_applied, 0u);

  const SetpointSample sp = trajectory("preview", 1, rows);
  peer.setpoints.write(sp);
  ASSERT_TRUE(peer.status_where("preview", [](const StatusSample& s) { return s.counters.setpoints_applied == 1; }))
      << service.log();
  runtime::LoopRuntime reference(loop_config(text, 0));
  ASSERT_EQ(reference.on_setpoint(sp, dds::now_ns()), runtime::Outcome::applied);
  std::vector<double> u;
  const std::vector<double> y = run_lockstep(peer, service, "preview", reference, 60, &u);
  ASSERT_EQ(y.size(), 60u);
  // Sample k reads rows k.. (row i is the reference at k + 1 + i from the first sample k = 0):
  // the reference reaches 1 at sample 11; a loop without preview would not move before it.
  EXPECT_GT(u.at(5), 0.01) << "the loop moves ahead of the step";
  EXPECT_NEAR(y.back(), 1.0, 0.02) << "held at the trajectory's last row";
  EXPECT_LT(std::abs(y.at(3)), 0.05);
}

// y_max 0.6 below the setpoint 1: the output approaches the limit and never exceeds it
// (exact model, no disturbance); the rate limit holds on every move.
TEST(MpcFeatures, SoftOutputLimitOverDds) {
  const std::string text = armpc::testing::siso_loops_yaml(
      "ylim", "    limits: {du_min: -0.5, du_max: 0.5, y_max: 0.6, y_max_weight: 1e5}\n    setpoint: 1.0\n");
  auto&& [dir, service, peer] = ServiceUnderTest("mpc-ylim", text);
  ASSERT_TRUE(peer.connected("ylim")) << service.log();
  runtime::LoopRuntime reference(loop_config(text));
  std::vector<double> u;
  const std::vector<double> y = run_lockstep(peer, service, "ylim", reference, 50, &u);
  ASSERT_EQ(y.size(), 50u);
  EXPECT_LE(*std::max_element(y.begin(), y.end()), 0.6 + 1e-6);
  EXPECT_GT(*std::max_element(y.begin(), y.end()), 0.55);
  double prev = 0.0;
  for (double v : u) {
    EXPECT_LE(std::abs(v - prev), 0.5 + 1e-12);
    prev = v;
  }
}

// Live changes during a run, each applied between two intervals and obeyed by the next move:
// the input limits (u_max 0.3 below where u is, du 0.05: u comes down at the new rate limit
// from the last applied input, then stays inside), then a setpoint. Every sample is answered
// exactly once; every move equals the in-process loop's with the same changes.
TEST(MpcFeatures, LiveLimitsAndSetpointDuringARun) {
  const std::string text = armpc::testing::siso_loops_yaml(
      "live", "    limits: {du_min: -0.5, du_max: 0.5, u_min: -5, u_max: 5}\n    setpoint: 1.0\n");
  auto&& [dir, service, peer] = ServiceUnderTest("mpc-live", text);
  LimitsPeer limits(peer);
  ASSERT_TRUE(peer.connected("live")) << service.log();
  ASSERT_TRUE(limits.matched());
  runtime::LoopRuntime reference(loop_config(text));
  const int change = 12, setpoint_change = 40;
  auto before = [&](int k) {
    if (k == change) {
      LimitsSample l = limits_sample("live", 1);
      l.du_min = {-0.05};
      l.du_max = {0.05};
      l.u_max = {0.3};
      limits.writer.write(l);
      ASSERT_TRUE(peer.status_where("live", [](const StatusSample& s) { return s.counters.limits_applied == 1; }))
          << service.log();
      ASSERT_EQ(reference.on_limits(l, dds::now_ns()), runtime::Outcome::applied) << reference.last_error();
    }
    if (k == setpoint_change) {
      const SetpointSample sp = setpoint("live", 1, {-0.2}, dds::now_ns());
      peer.setpoints.write(sp);
      ASSERT_TRUE(peer.status_where("live", [](const StatusSample& s) { return s.counters.setpoints_applied == 1; }));
      ASSERT_EQ(reference.on_setpoint(sp, dds::now_ns()), runtime::Outcome::applied);
    }
  };
  std::vector<double> u;
  const std::vector<double> y = run_lockstep(peer, service, "live", reference, 70, &u, before);
  ASSERT_EQ(u.size(), 70u);
  ASSERT_GT(u.at(change - 1), 0.3 + 0.1) << "the new u_max must cut below where the input is";
  for (int k = change; k < 70; ++k) {
    const double du = u[static_cast<std::size_t>(k)] - u[static_cast<std::size_t>(k - 1)];
    EXPECT_LE(std::abs(du), 0.05 + 1e-12) << "k " << k << ": the new rate limit from the last applied input";
    if (u[static_cast<std::size_t>(k - 1)] > 0.3 + 0.05)
      EXPECT_NEAR(du, -0.05, 1e-12) << "k " << k << ": back at the rate limit";
    else EXPECT_LE(u[static_cast<std::size_t>(k)], 0.3 + 1e-12) << "k " << k;
  }
  EXPECT_LT(u.at(setpoint_change + 1), u.at(setpoint_change - 1)) << "toward the new setpoint -0.2";
  peer.poll();
  std::map<std::uint64_t, int> answers;
  for (const MoveSample& m : peer.received)
    if (m.loop_id == "live") ++answers[m.seq];
  EXPECT_EQ(answers.size(), 70u);
  for (const auto& [seq, n] : answers) EXPECT_EQ(n, 1) << "seq " << seq;
  // Refused, with the reason, changing nothing: a y_max the loop was configured without.
  LimitsSample bad = limits_sample("live", 2);
  bad.y_max = {0.5};
  limits.writer.write(bad);
  ASSERT_TRUE(peer.status_where("live", [](const StatusSample& s) { return s.last_reject_seq == 2; })) << service.log();
  EXPECT_NE(peer.last_status["live"].last_error.find("was not configured"), std::string::npos)
      << peer.last_status["live"].last_error;
  EXPECT_EQ(peer.last_status["live"].counters.limits_applied, 1u);
}

// An MV out of service: the operator sets its rate limits to zero (armpc-supervisor limits
// LOOP --du-min -0.5,0 --du-max 0.5,0): that input stays where it is while the other keeps
// controlling (a 2x2 Wood-Berry loop in lock-step); back in service with its limits restored.
TEST(MpcFeatures, MvOutOfServiceIsHeldWhileTheOtherControls) {
  const std::string text = std::string("loops:\n  - loop_id: mv\n    sample_time: 1.0") +
                           armpc::testing::wood_berry_model_yaml + R"(    controllers:
      - {id: only, prediction_horizon: 30, control_horizon: 3, move_weight: 1}
    limits: {du_min: -0.5, du_max: 0.5}
    setpoint: [1.0, 0.0]
    timeouts: {max_sample_age: 30.0, hold_after_missing: 30}
    certification: {require: none}
)";
  auto&& [dir, service, peer] = ServiceUnderTest("mpc-mv", text);
  LimitsPeer operator_limits(peer);
  ASSERT_TRUE(peer.connected("mv")) << service.log();
  ASSERT_TRUE(operator_limits.matched());
  runtime::LoopRuntime reference(loop_config(text));
  const TransferMatrix wb = armpc::test::wood_berry();
  sim::TransferFunctionPlant plant(wb);
  plant.reset(Vector::Zero(2));
  auto limits = [&](std::uint64_t seq, double du2) {
    LimitsSample l = limits_sample("mv", seq);
    l.du_min = {-0.5, -du2};
    l.du_max = {0.5, du2};
    operator_limits.writer.write(l);
    ASSERT_TRUE(peer.status_where("mv", [&](const StatusSample& s) { return s.counters.limits_applied == seq; }))
        << service.log();
    ASSERT_EQ(reference.on_limits(l, dds::now_ns()), runtime::Outcome::applied) << reference.last_error();
  };
  const int out = 10, back = 50, samples = 70;
  std::vector<Vector> u;
  for (int k = 0; k < samples; ++k) {
    if (k == out) limits(1, 0.0);
    if (k == back) limits(2, 0.5);
    const std::uint64_t seq = static_cast<std::uint64_t>(k) + 1;
    const auto mv = move_like_reference(peer, service, reference,
                                        measurement("mv", seq, as_std(plant.measure()), as_std(plant.applied_input())));
    ASSERT_TRUE(mv);
    u.push_back(Eigen::Map<const Vector>(mv->u.data(), 2));
    plant.apply(u.back());
  }
  double u1_travel = 0.0, u2_after_back = 0.0;
  for (int k = out; k < back; ++k) {
    EXPECT_EQ(u[static_cast<std::size_t>(k)](1), u[static_cast<std::size_t>(out - 1)](1)) << "k " << k << ": u2 held";
    u1_travel =
        std::max(u1_travel, std::abs(u[static_cast<std::size_t>(k)](0) - u[static_cast<std::size_t>(out - 1)](0)));
  }
  for (int k = back; k < samples; ++k)
    u2_after_back =
        std::max(u2_after_back, std::abs(u[static_cast<std::size_t>(k)](1) - u[static_cast<std::size_t>(back - 1)](1)));
  EXPECT_GT(u1_travel, 0.01) << "u1 keeps controlling";
  EXPECT_GT(u2_after_back, 1e-3) << "u2 back in service moves again";
}

// A Limits sample's requester reaches the log and Status: a name that is not an identifier is
// refused before anything else and changes nothing; the same limits from "operator" apply.
TEST(MpcFeatures, LimitsFromARequesterThatIsNoIdentifierAreRefused) {
  const std::string text = armpc::testing::siso_loops_yaml("named", "    limits: {du_min: -0.5, du_max: 0.5}\n");
  runtime::LoopRuntime loop(loop_config(text));
  LimitsSample l = limits_sample("named", 1);
  l.requester = "op\n\x1b[2J";
  l.du_max = {0.1};
  EXPECT_EQ(loop.on_limits(l, dds::now_ns()), runtime::Outcome::rejected);
  EXPECT_EQ(loop.last_reject_reason(), armpc::RejectReason::not_permitted);
  EXPECT_EQ(loop.last_error().find('\x1b'), std::string::npos) << "the requester reached the error unescaped";
  EXPECT_EQ(loop.counters().limits_applied, 0u);
  l.requester = "operator";
  EXPECT_EQ(loop.on_limits(l, dds::now_ns()), runtime::Outcome::applied) << loop.last_error();
  EXPECT_EQ(loop.counters().limits_applied, 1u);
}
