// Measured-disturbance feed-forward over DDS, with armpc-service as a process and the thesis
// plant (8.78) simulated here in lock-step with a measured disturbance d entering through its own
// path: a loop whose model carries d's blocks moves as d steps (before the output shows it), a
// loop without them does not, and the feed-forward loop's cost is lower. Every Move of the
// feed-forward loop equals an in-process LoopRuntime's fed the same samples. A Measurement whose
// measured_disturbance has the wrong length, or a NaN, is refused with a reason naming the
// field and the loop, and changes nothing.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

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

// d reaches y through 0.8 / ((2s+1)(4s+1)), ZOH at Ts = 1: the same in the loops file and here.
const char* kDisturbancePath = "{num_s: [0.8], den_s: [8, 6, 1]}";

std::string loops_yaml() {
  const std::string loop = R"(
    sample_time: 1.0
    controllers:
      - {id: only, prediction_horizon: 15, control_horizon: 3, move_weight: 0.1}
    limits: {du_min: -0.5, du_max: 0.5, u_min: -5, u_max: 5}
    setpoint: 0.0
    timeouts: {max_sample_age: 30.0, hold_after_missing: 30}
    certification: {require: none}
)";
  return std::string("loops:\n  - loop_id: ff") + loop +
         "    model:\n      transfer_function: {num_s: [1], den_s: [15, 23, 9, 1]}\n      mu: 10\n      n: auto\n"
         "      disturbance_transfer_function: " +
         kDisturbancePath + "\n    disturbance_names: [feed_flow]\n" + "  - loop_id: noff" + loop +
         "    model:\n      transfer_function: {num_s: [1], den_s: [15, 23, 9, 1]}\n      mu: 10\n      n: auto\n";
}

config::LoopConfig loop_config(const std::string& text, std::size_t i) {
  return config::parse_loops(config::ConfigNode::load_string(text, "loops.yaml")["loops"]).at(i);
}

std::vector<double> as_std(const Vector& v) { return {v.data(), v.data() + v.size()}; }

sim::TransferFunctionPlant plant_with_disturbance() {
  sim::TransferFunctionPlant p(armpc::test::thesis_plant());
  p.set_disturbance_paths({1, 1, {c2d_zero_order_hold({0.8}, {8.0, 6.0, 1.0}, 1.0)}});
  p.reset(Vector::Zero(1));
  return p;
}

MeasurementSample measurement(const std::string& loop, std::uint64_t seq, const Vector& y, const Vector& u,
                              std::vector<double> d) {
  MeasurementSample m;
  m.loop_id = loop;
  m.seq = seq;
  m.source_stamp_ns = dds::now_ns();
  m.y = as_std(y);
  m.u_applied = as_std(u);
  m.measured_disturbance = std::move(d);
  return m;
}

}  // namespace

TEST(FeedForwardDds, MovesAsTheMeasuredDisturbanceStepsAndWrongLengthsAreRefused) {
  const std::string text = loops_yaml();
  auto&& [dir, service, peer] = ServiceUnderTest("svc-ff", text);
  ASSERT_TRUE(peer.connected("ff")) << service.log();
  ASSERT_TRUE(peer.connected("noff")) << service.log();
  runtime::LoopRuntime reference(loop_config(text, 0));
  sim::TransferFunctionPlant with = plant_with_disturbance(), without = plant_with_disturbance();
  const int step_at = 20, samples = 90;
  double j_ff = 0.0, j_noff = 0.0;
  std::vector<double> du_ff, du_noff;
  std::uint64_t seq = 0;
  for (int k = 0; k < samples; ++k) {
    const double d = k >= step_at ? 1.0 : 0.0;  // the same disturbance on both plants
    with.set_measured_disturbance(Vector::Constant(1, d));
    without.set_measured_disturbance(Vector::Constant(1, d));
    ++seq;
    const MeasurementSample mf = measurement("ff", seq, with.measure(), with.applied_input(), {d});
    const MeasurementSample mn = measurement("noff", seq, without.measure(), without.applied_input(), {});
    j_ff += mf.y[0] * mf.y[0];
    j_noff += mn.y[0] * mn.y[0];
    peer.measurements.write(mf);
    peer.measurements.write(mn);
    const auto vf = peer.move_for("ff", seq), vn = peer.move_for("noff", seq);
    ASSERT_TRUE(vf && vn) << "seq " << seq << "\n" << service.log();
    ASSERT_EQ(reference.on_measurement(mf, mf.source_stamp_ns), runtime::Outcome::move);
    EXPECT_NEAR(vf->du.at(0), reference.move().du.at(0), 1e-12) << "seq " << seq;
    du_ff.push_back(vf->du.at(0));
    du_noff.push_back(vn->du.at(0));
    with.apply(Vector::Constant(1, vf->u.at(0)));
    without.apply(Vector::Constant(1, vn->u.at(0)));
  }
  // Before the step both loops rest; at the step the feed-forward loop acts while y (strictly
  // proper path) has not moved yet, and the plain loop cannot.
  for (int k = 0; k < step_at; ++k) EXPECT_EQ(du_ff[static_cast<std::size_t>(k)], 0.0) << "k " << k;
  EXPECT_LT(du_ff[step_at], -1e-3);
  EXPECT_EQ(du_noff[step_at], 0.0);
  EXPECT_LT(j_ff, 0.5 * j_noff) << "sum y^2 with feed-forward " << j_ff << ", without " << j_noff;

  // Wrong lengths and a NaN: refused, with the field and the loop named; nothing changes.
  const StatusSample before = [&] {
    EXPECT_TRUE(peer.status_where("ff", [&](const StatusSample& s) { return s.counters.answered == samples; }));
    return peer.last_status["ff"];
  }();
  ++seq;
  peer.measurements.write(measurement("ff", seq, with.measure(), with.applied_input(), {1.0, 2.0}));
  ASSERT_TRUE(peer.status_where("ff", [](const StatusSample& s) { return s.counters.rejected.dimension == 1; }))
      << service.log();
  std::string why = peer.last_status["ff"].last_error;
  EXPECT_NE(why.find("measured_disturbance"), std::string::npos) << why;
  EXPECT_NE(why.find("loop ff"), std::string::npos) << why;
  EXPECT_NE(why.find("feed_flow"), std::string::npos) << why;
  peer.measurements.write(measurement("noff", seq, without.measure(), without.applied_input(), {1.0}));
  ASSERT_TRUE(peer.status_where("noff", [](const StatusSample& s) { return s.counters.rejected.dimension == 1; }))
      << service.log();
  why = peer.last_status["noff"].last_error;
  EXPECT_NE(why.find("measured_disturbance has 1 values; the loop's model has 0"), std::string::npos) << why;
  EXPECT_NE(why.find("loop noff"), std::string::npos) << why;
  ++seq;
  peer.measurements.write(
      measurement("ff", seq, with.measure(), with.applied_input(), {std::numeric_limits<double>::quiet_NaN()}));
  ASSERT_TRUE(peer.status_where("ff", [](const StatusSample& s) { return s.counters.rejected.nonfinite == 1; }))
      << service.log();
  why = peer.last_status["ff"].last_error;
  EXPECT_NE(why.find("measured_disturbance"), std::string::npos) << why;
  EXPECT_NE(why.find("loop ff"), std::string::npos) << why;
  EXPECT_EQ(peer.last_status["ff"].counters.answered, before.counters.answered) << "a refused sample is not answered";
  // The loop goes on from where it was: the next good sample's move is the in-process loop's,
  // which never saw the refused ones.
  ++seq;
  const MeasurementSample next = measurement("ff", seq, with.measure(), with.applied_input(), {1.0});
  peer.measurements.write(next);
  const auto vf = peer.move_for("ff", seq);
  ASSERT_TRUE(vf) << service.log();
  ASSERT_EQ(reference.on_measurement(next, next.source_stamp_ns), runtime::Outcome::move);
  EXPECT_NEAR(vf->du.at(0), reference.move().du.at(0), 1e-12);
}
