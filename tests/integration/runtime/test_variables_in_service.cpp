// Variables in and out of service and live weight changes over DDS, with armpc-service as a
// process and the plant simulated here in lock-step: a 2x2 Wood-Berry loop loses its y2 sensor
// for 50 samples and keeps y1 at its setpoint, then y2 returns; an operator takes u2 out of
// service (held) and back; a weight change is designed off the sampling thread and swapped in,
// an uncertified one refused. Every Move on the wire is checked against a computation here.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <map>

#include "config/config_node.hpp"
#include "config/loop_config.hpp"
#include "core/sim/plant.hpp"
#include "dds/qos.hpp"
#include "runtime/loop_runtime.hpp"
#include "runtime_test_support.hpp"
#include "service_peer.hpp"
#include "../../support/plant_fixtures.hpp"

using namespace armpc;
using namespace armpc::testing;

namespace {

config::LoopConfig loop_config(const std::string& text) {
  return config::parse_loops(config::ConfigNode::load_string(text, "loops.yaml")["loops"]).at(0);
}

std::vector<double> as_std(const Vector& v) { return {v.data(), v.data() + v.size()}; }

using armpc::test::wood_berry;

std::string wood_berry_yaml(const std::string& id, const std::string& extra) {
  return R"(loops:
  - loop_id: )" +
         id + "\n    sample_time: 1.0" + armpc::testing::wood_berry_model_yaml + R"(    controllers:
      - {id: only, prediction_horizon: 30, control_horizon: 3, move_weight: 1}
    limits: {du_min: -0.5, du_max: 0.5}
    setpoint: [1.0, 0.0]
    timeouts: {max_sample_age: 30.0, hold_after_missing: 30}
    certification: {require: none}
)" + extra;
}

// Every Move of `loop` arrived exactly once for seqs 1..n.
void expect_each_answered_once(Peer& peer, const std::string& loop, std::size_t n) {
  peer.poll();
  std::map<std::uint64_t, int> answers;
  for (const MoveSample& m : peer.received)
    if (m.loop_id == loop) ++answers[m.seq];
  EXPECT_EQ(answers.size(), n);
  for (const auto& [seq, count] : answers) EXPECT_EQ(count, 1) << "seq " << seq;
}

}  // namespace

// y2's sensor fails (NaN) for samples 100..149 while a step disturbance of +0.3 hits y1 at 102:
// the loop keeps running on y1 alone (Status: y2 out, once, for 50 + return_after - 1 intervals;
// the monitor shows it), y1 back inside 1 +- 0.02 before y2 returns; y2 returns after 5 good
// samples without a bump (every move inside the rate limit). The moves on the wire equal those of
// two LoopControllers driven here: the full design, and from sample 100 to y2's return the
// design with y2's rows deleted, continuing the same history with y2 held at its last value.
TEST(VariablesInService, A2x2LoopLosesY2For50SamplesAndKeepsControllingY1) {
  const std::string text = wood_berry_yaml("cv", "    output_service: {return_after: 5}\n");
  auto&& [dir, service, peer] = ServiceUnderTest("svc-y2-out", text);
  ASSERT_TRUE(peer.connected("cv")) << service.log();
  const config::LoopConfig lc = loop_config(text);
  LoopController full(lc.design), reduced(without_outputs(lc.design, 0b10));
  sim::TransferFunctionPlant plant(wood_berry());
  plant.reset(Vector::Zero(2));
  const Vector r = lc.setpoint;
  const int lose = 100, regain = 150, return_after = 5, samples = 230;
  std::vector<double> y1;
  bool monitor_checked = false;
  LoopController* active = &full;
  Vector y_held = Vector::Zero(2);  // the outputs the last sample stepped with
  for (int k = 0; k < samples; ++k) {
    Vector y = plant.measure();
    if (k >= 102) y(0) += 0.3;  // an unmeasured disturbance on y1 while y2 is out
    y1.push_back(y(0));
    MeasurementSample m =
        measurement("cv", static_cast<std::uint64_t>(k) + 1, as_std(y), as_std(plant.applied_input()));
    if (k >= lose && k < regain) m.y[1] = std::numeric_limits<double>::quiet_NaN();
    const auto mv = peer.step(m);
    ASSERT_TRUE(mv) << "seq " << m.seq << "\n" << service.log();
    EXPECT_EQ(mv->state, LoopState::running) << "seq " << m.seq;
    // The computation here: which design, and y2 from the model while its sensor is out.
    LoopController* next = k >= lose && k < regain + return_after - 1 ? &reduced : &full;
    if (k == 0) full.reset(y, plant.applied_input());
    if (next != active) {
      ASSERT_TRUE(next->continue_from(*active));
    }
    Vector y_used = y;
    if (k >= lose && k < regain) y_used(1) = y_held(1);
    y_held = y_used;
    active = next;
    const Vector du = active->step(y_used, plant.applied_input(), r, 0.0).du;
    for (std::size_t j = 0; j < 2; ++j) {
      EXPECT_NEAR(mv->du.at(j), du(static_cast<Eigen::Index>(j)), 1e-9) << "seq " << m.seq;
      EXPECT_LE(std::abs(mv->du.at(j)), 0.5 + 1e-12) << "seq " << m.seq;
    }
    plant.apply(Eigen::Map<const Vector>(mv->u.data(), 2));
    if (k == 130 && !monitor_checked) {
      ASSERT_TRUE(peer.status_where("cv", [](const StatusSample& s) { return s.outputs_out_of_service == 0b10; }))
          << service.log();
      ChildProcess monitor({ARMPC_MONITOR_EXE, "watch", "--duration", "1", "--period-ms", "250"},
                           dir.file("monitor.log"));
      EXPECT_EQ(monitor.wait(std::chrono::seconds(20)), 0) << monitor.log();
      EXPECT_NE(monitor.log().find("in/out of service: y2 OUT (out 1x"), std::string::npos) << monitor.log();
      monitor_checked = true;
    }
  }
  std::string trace;
  for (int k = lose; k < regain; ++k) trace += " " + config::format_number(y1[static_cast<std::size_t>(k)]);
  for (int k = regain - 10; k < regain; ++k)
    EXPECT_NEAR(y1[static_cast<std::size_t>(k)], 1.0, 0.02) << "k " << k << trace;
  EXPECT_GT(*std::max_element(y1.begin() + 102, y1.begin() + 110), 1.1) << "the disturbance moved y1 first";
  ASSERT_TRUE(peer.status_where("cv", [&](const StatusSample& s) { return s.counters.answered == samples; }))
      << service.log();
  const StatusSample& s = peer.last_status["cv"];
  EXPECT_EQ(s.outputs_out_of_service, 0u) << "y2 is back";
  EXPECT_EQ(s.output_out_events[1], 1u);
  EXPECT_EQ(s.output_out_events[0], 0u);
  EXPECT_EQ(s.output_out_samples[1], static_cast<std::uint64_t>(regain - lose + return_after - 1));
  EXPECT_EQ(s.counters.rejected.total(), 0u) << "no sample refused: " << s.last_error;
  expect_each_answered_once(peer, "cv", samples);
}

// Both outputs bad: nothing left to control, the sample is refused (as a NaN always was); a
// SISO loop's only output likewise.
TEST(VariablesInService, NoOutputLeftRefusesTheSample) {
  runtime::LoopRuntime loop(loop_config(wood_berry_yaml("none-left", "")));
  MeasurementSample m;
  m.loop_id = "none-left";
  m.seq = 1;
  m.source_stamp_ns = dds::now_ns();
  m.y = {0.0, 0.0};
  m.u_applied = {0.0, 0.0};
  ASSERT_EQ(loop.on_measurement(m, m.source_stamp_ns), runtime::Outcome::move);
  m.seq = 2;
  m.y = {std::nan(""), std::numeric_limits<double>::infinity()};
  EXPECT_EQ(loop.on_measurement(m, m.source_stamp_ns), runtime::Outcome::rejected);
  EXPECT_EQ(loop.last_reject_reason(), RejectReason::nonfinite);
  EXPECT_NE(loop.last_error().find("y[0] (y1)"), std::string::npos) << loop.last_error();
  EXPECT_EQ(loop.outputs_out_of_service(), 0u) << "a refused sample changes nothing";
  const std::uint64_t full_design = loop.design_generation();
  m.seq = 3;
  m.y = {0.0, std::nan("")};
  EXPECT_EQ(loop.on_measurement(m, m.source_stamp_ns), runtime::Outcome::move);
  EXPECT_EQ(loop.outputs_out_of_service(), 0b10u);
  // It steps with the reduced design now: the worker's look-ahead plan of the loop is stale.
  EXPECT_NE(loop.design_generation(), full_design);
  EXPECT_EQ(loop.status(dds::now_ns()).output_out_events[1], 1u);
}

// u2 out of service by the operator (Limits.input_in_service) at sample 10, back at 50: u2 stays
// exactly where it was while u1 keeps controlling; Status counts it; both inputs out holds the
// loop (Move state holding, du = 0). Each move equals the in-process loop's with the same commands.
TEST(VariablesInService, AnInputOutOfServiceIsHeldWhileTheOtherControls) {
  const std::string text = wood_berry_yaml("mv-state", "");
  auto&& [dir, service, peer] = ServiceUnderTest("svc-u2-out", text);
  LimitsPeer limits(peer);
  ASSERT_TRUE(peer.connected("mv-state")) << service.log();
  ASSERT_TRUE(limits.matched());
  runtime::LoopRuntime reference(loop_config(text));
  sim::TransferFunctionPlant plant(wood_berry());
  plant.reset(Vector::Zero(2));
  auto in_service = [&](std::uint64_t seq, std::vector<bool> flags) {
    LimitsSample l = limits_sample("mv-state", seq);
    l.input_in_service = std::move(flags);
    limits.writer.write(l);
    ASSERT_TRUE(peer.status_where("mv-state", [&](const StatusSample& s) { return s.counters.limits_applied == seq; }))
        << service.log();
    ASSERT_EQ(reference.on_limits(l, dds::now_ns()), runtime::Outcome::applied) << reference.last_error();
  };
  const int out = 10, both = 40, back = 50, samples = 70;
  std::vector<Vector> u;
  for (int k = 0; k < samples; ++k) {
    if (k == out) in_service(1, {true, false});
    if (k == out) {
      ASSERT_TRUE(peer.status_where("mv-state", [](const StatusSample& s) { return s.inputs_out_of_service == 0b10; }));
      EXPECT_EQ(peer.last_status["mv-state"].input_out_events[1], 1u);
    }
    if (k == both) in_service(2, {false, false});
    if (k == both + 3) in_service(3, {true, false});
    if (k == back) in_service(4, {true, true});
    const std::uint64_t seq = static_cast<std::uint64_t>(k) + 1;
    const auto mv = move_like_reference(
        peer, service, reference, measurement("mv-state", seq, as_std(plant.measure()), as_std(plant.applied_input())));
    ASSERT_TRUE(mv);
    EXPECT_EQ(mv->state, k >= both && k < both + 3 ? LoopState::holding : LoopState::running) << "k " << k;
    u.push_back(Eigen::Map<const Vector>(mv->u.data(), 2));
    plant.apply(u.back());
  }
  double u1_travel = 0.0, u2_after_back = 0.0;
  for (int k = out; k < back; ++k) {
    EXPECT_EQ(u[static_cast<std::size_t>(k)](1), u[static_cast<std::size_t>(out - 1)](1)) << "k " << k << ": u2 held";
    if (k >= both && k < both + 3) {
      EXPECT_EQ(u[static_cast<std::size_t>(k)](0), u[static_cast<std::size_t>(both - 1)](0));
    }
    u1_travel =
        std::max(u1_travel, std::abs(u[static_cast<std::size_t>(k)](0) - u[static_cast<std::size_t>(out - 1)](0)));
  }
  for (int k = back; k < samples; ++k)
    u2_after_back =
        std::max(u2_after_back, std::abs(u[static_cast<std::size_t>(k)](1) - u[static_cast<std::size_t>(back - 1)](1)));
  EXPECT_GT(u1_travel, 1e-3) << "u1 keeps controlling";
  EXPECT_GT(u2_after_back, 1e-3) << "u2 back in service moves again";
  ASSERT_TRUE(peer.status_where("mv-state", [&](const StatusSample& s) { return s.counters.answered == samples; }));
  EXPECT_EQ(peer.last_status["mv-state"].inputs_out_of_service, 0u);
  EXPECT_EQ(peer.last_status["mv-state"].input_out_events[0], 1u);
  EXPECT_EQ(peer.last_status["mv-state"].input_out_events[1], 1u) << "u2 stayed out while u1 went out and back";
  // A wrong count is refused, naming the field; nothing changed.
  LimitsSample bad = limits_sample("mv-state", 5);
  bad.input_in_service = {false};
  limits.writer.write(bad);
  ASSERT_TRUE(peer.status_where("mv-state", [](const StatusSample& s) { return s.last_reject_seq == 5; }))
      << service.log();
  EXPECT_NE(peer.last_status["mv-state"].last_error.find("input_in_service has 1 entries"), std::string::npos)
      << peer.last_status["mv-state"].last_error;
  EXPECT_EQ(peer.last_status["mv-state"].inputs_out_of_service, 0u);
  expect_each_answered_once(peer, "mv-state", samples);
}

namespace {

std::string two_controller_yaml(const std::string& id, double aggressive_move_weight) {
  return R"(loops:
  - loop_id: )" +
         id + "\n    sample_time: 1.0" + armpc::testing::thesis_siso_model_yaml("3") + R"(    controllers:
      - {id: conservative, prediction_horizon: 10, control_horizon: 1, move_weight: 1.0}
      - {id: aggressive, prediction_horizon: 10, control_horizon: 2, move_weight: )" +
         config::format_number(aggressive_move_weight) + R"(}
    limits: {du_min: -0.5, du_max: 0.5, u_min: -5, u_max: 5}
    alpha: 0.5
    setpoint: 1.0
    timeouts: {max_sample_age: 30.0, hold_after_missing: 30}
    certification: {require: switching}
)";
}

}  // namespace

// The aggressive controller's move weight 0.1 -> 0.01 at sample 20 of a run blended at alpha 0.5
// (pair certified switching, required): designed and certified off the sampling thread, swapped
// in between two intervals; from then on every move equals that of a loop configured with 0.01
// from the start (fed the same samples), every move inside the rate limit from the last applied
// input. At sample 40, 0.001 would leave the pair certified 'frozen' only: refused with that
// reason in Status, nothing changed (the moves stay those of 0.01). No sample missed or doubled.
TEST(VariablesInService, ALiveWeightChangeIsSwappedInAndAnUncertifiedOneRefused) {
  const std::string text = two_controller_yaml("weights", 0.1);
  auto&& [dir, service, peer] = ServiceUnderTest("svc-weights", text, 100);
  LimitsPeer limits(peer);
  ASSERT_TRUE(peer.connected("weights")) << service.log();
  ASSERT_TRUE(limits.matched());
  runtime::LoopRuntime before(loop_config(text)), after(loop_config(two_controller_yaml("weights", 0.01)));
  sim::TransferFunctionPlant plant(armpc::test::thesis_plant());
  plant.reset(Vector::Zero(1));
  auto weights = [&](std::uint64_t seq, double w) {
    LimitsSample l = limits_sample("weights", seq);
    l.weights_controller = 1;
    l.move_weight = {w};
    limits.writer.write(l);
  };
  const int change = 20, refused = 40, samples = 60;
  double largest_difference_before = 0.0;
  for (int k = 0; k < samples; ++k) {
    if (k == change) {
      weights(1, 0.01);
      ASSERT_TRUE(peer.status_where("weights", [](const StatusSample& s) { return s.weights_applied == 1; }))
          << service.log();
    }
    if (k == refused) {
      weights(2, 0.001);
      ASSERT_TRUE(peer.status_where("weights", [](const StatusSample& s) { return s.weights_refused == 1; }))
          << service.log();
      const StatusSample& s = peer.last_status["weights"];
      EXPECT_EQ(s.last_reject_seq, 2u);
      EXPECT_EQ(s.last_reject_reason, RejectReason::not_permitted);
      EXPECT_NE(s.last_error.find("certified 'frozen'"), std::string::npos) << s.last_error;
      EXPECT_NE(s.last_error.find("requires 'switching'"), std::string::npos) << s.last_error;
      EXPECT_EQ(s.weights_applied, 1u);
    }
    const MeasurementSample m = measurement("weights", static_cast<std::uint64_t>(k) + 1, as_std(plant.measure()),
                                            as_std(plant.applied_input()));
    const auto mv = peer.step(m);
    ASSERT_TRUE(mv) << "seq " << m.seq << "\n" << service.log();
    ASSERT_EQ(before.on_measurement(m, m.source_stamp_ns), runtime::Outcome::move);
    ASSERT_EQ(after.on_measurement(m, m.source_stamp_ns), runtime::Outcome::move);
    const double expected = k < change ? before.move().du.at(0) : after.move().du.at(0);
    EXPECT_NEAR(mv->du.at(0), expected, 1e-9) << "seq " << m.seq;
    EXPECT_LE(std::abs(mv->du.at(0)), 0.5 + 1e-12) << "seq " << m.seq;
    if (k < change)
      largest_difference_before =
          std::max(largest_difference_before, std::abs(before.move().du.at(0) - after.move().du.at(0)));
    plant.apply(Vector::Constant(1, mv->u.at(0)));
  }
  EXPECT_GT(largest_difference_before, 1e-3) << "the two designs must move differently";
  expect_each_answered_once(peer, "weights", samples);
}

// The same change in process: on_limits starts the redesign, the loop keeps stepping the old
// design until it is done; a wrong size, a negative weight and a controller the loop does not
// have are refused at once; a Limits sample while a redesign is pending is refused.
TEST(VariablesInService, WeightChangesAreValidatedAtOnceAndSwappedWhenDesigned) {
  runtime::LoopRuntime loop(loop_config(two_controller_yaml("w", 0.1)));
  LimitsSample l = limits_sample("w", 1);
  l.weights_controller = 2;
  l.move_weight = {0.01};
  EXPECT_EQ(loop.on_limits(l, dds::now_ns()), runtime::Outcome::rejected);
  EXPECT_EQ(loop.last_reject_reason(), RejectReason::bad_controller);
  l.weights_controller = 1;
  l.move_weight = {-1.0};
  EXPECT_EQ(loop.on_limits(l, dds::now_ns()), runtime::Outcome::rejected);
  EXPECT_NE(loop.last_error().find("move_weight[0] = -1"), std::string::npos) << loop.last_error();
  l.move_weight.clear();
  l.output_weight = {1e308};  // finite, but G'QG is not: refused when designed, nothing changed
  ASSERT_EQ(loop.on_limits(l, dds::now_ns()), runtime::Outcome::applied) << loop.last_error();
  loop.wait_for_redesign();
  EXPECT_NE(loop.last_error().find("refused, nothing changed"), std::string::npos) << loop.last_error();
  EXPECT_EQ(loop.status(dds::now_ns()).weights_refused, 1u);
  EXPECT_EQ(loop.controller().design().controllers[1].output_weight.size(), 0);
  l.seq = 2;
  l.output_weight.clear();
  l.move_weight = {0.01, 0.01};
  EXPECT_EQ(loop.on_limits(l, dds::now_ns()), runtime::Outcome::rejected);
  EXPECT_EQ(loop.last_reject_reason(), RejectReason::dimension);
  l.move_weight = {0.01};
  l.du_max = {0.2};
  EXPECT_EQ(loop.on_limits(l, dds::now_ns()), runtime::Outcome::rejected) << "weights and limits in one sample";
  l.du_max.clear();
  ASSERT_EQ(loop.on_limits(l, dds::now_ns()), runtime::Outcome::applied) << loop.last_error();
  EXPECT_TRUE(loop.redesign_pending());
  LimitsSample other = limits_sample("w", 3);
  other.du_max = {0.2};
  EXPECT_EQ(loop.on_limits(other, dds::now_ns()), runtime::Outcome::rejected);
  EXPECT_NE(loop.last_error().find("still being designed"), std::string::npos) << loop.last_error();
  loop.wait_for_redesign();
  EXPECT_FALSE(loop.redesign_pending());
  EXPECT_EQ(loop.status(dds::now_ns()).weights_applied, 1u);
  EXPECT_EQ(loop.controller().design().controllers[1].move_weight(0), 0.01);
  EXPECT_EQ(loop.certificates().at(0).level(), CertificateLevel::switching);
}

// output_service in a loops file: return_after a count of at least one; an unknown key or a bad
// value is an error naming the file, the line and the key.
TEST(VariablesInService, OutputServiceConfigurationIsValidatedWithFileLineAndKey) {
  EXPECT_EQ(loop_config(wood_berry_yaml("cfg", "    output_service: {return_after: 25}\n")).output_service.return_after,
            25);
  EXPECT_EQ(loop_config(wood_berry_yaml("cfg", "")).output_service.return_after, 10);
  for (const std::string& bad : {std::string("    output_service: {return_after: 0}\n"),
                                 std::string("    output_service: {return_after: 2.5}\n"),
                                 std::string("    output_service: {come_back_after: 3}\n")}) {
    try {
      loop_config(wood_berry_yaml("cfg", bad));
      ADD_FAILURE() << "accepted: " << bad;
    } catch (const config::ConfigError& e) {
      const std::string what = e.what();
      EXPECT_EQ(what.rfind("loops.yaml:18: loops[0].output_service.", 0), 0u) << what;
    }
  }
}
