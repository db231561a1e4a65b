// "Setup allocates, step does not" (docs/design.md section 8) for the runtime's per-sample path: once a
// loop has seen its sample sizes, LoopRuntime::on_measurement (validation, controller step,
// limit guard, the Move) and LoopRuntime::status (the Status with its running metrics) make no
// heap allocation, for an unconstrained loop and for a constrained one whose limits bind
// (shortcut and active-set intervals; Ipopt, a fallback stage, is outside this promise). The
// Trend the service writes beside the Move (TrendRecorder::on_answer) and the performance
// window's record (PerformanceMonitor::record) allocate nothing either.
// No network: the DDS layer's own buffers are Cyclone's.
//
// Counting: tests/support/allocation_counter.hpp (malloc and operator new; under ASan only
// operator new, so the test skips there).
#include <gtest/gtest.h>

#include <cmath>

#include "config/config_node.hpp"
#include "config/loop_config.hpp"
#include "core/sim/plant.hpp"
#include "runtime/loop_runtime.hpp"
#include "runtime/performance_monitor.hpp"
#include "runtime/trend.hpp"
#include "runtime_test_support.hpp"
#include "support/allocation_counter.hpp"
#include "support/plant_fixtures.hpp"

using namespace armpc;
using runtime::LoopRuntime;
using runtime::Outcome;

namespace {

constexpr std::int64_t s = 1'000'000'000;

config::LoopConfig siso_config(const std::string& extra) {
  const auto root = config::ConfigNode::load_string(armpc::testing::siso_loops_yaml("siso", extra), "test.yaml");
  return config::parse_loops(root["loops"]).at(0);
}

struct Counts {
  long measurement = 0, status = 0, moves = 0, trend = 0, performance = 0;
  int trends = 0;              // Trend samples made (decimation 3: the first interval, then every third)
  int constrained_stages = 0;  // intervals answered by shortcut or active set under binding limits
  int bound_active = 0;        // of which the applied move sat on a limit
};

// Closed loop of the runtime with the thesis plant: setpoint steps so that limits bind (with
// `trajectory`, each step a Setpoint trajectory: a ramp over 20 rows to the new value).
Counts run_closed_loop(const config::LoopConfig& config, int warmup, int counted, bool trajectory = false) {
  LoopRuntime rt(config);
  runtime::TrendRecorder trend(config.loop_id, 1, 1, 3);
  config::LoopConfig assessed = config;
  assessed.performance.window = 800;
  runtime::PerformanceMonitor performance(assessed);
  sim::TransferFunctionPlant plant(armpc::test::thesis_plant());
  plant.reset(Vector::Zero(1));
  SetpointSample sp;
  sp.loop_id = "siso";
  sp.r = {0.0};
  MeasurementSample m;
  m.loop_id = "siso";
  m.y.assign(1, 0.0);
  m.u_applied.assign(1, 0.0);
  std::int64_t t = 100 * s;
  Counts c;
  std::uint64_t setpoint_seq = 0;
  for (int k = 0; k < warmup + counted; ++k) {
    if (k % 40 == 0) {  // setpoint steps between interval boundaries (not counted: a config event)
      sp.seq = ++setpoint_seq;
      sp.r[0] = (k / 40) % 2 ? 0.0 : 3.0;
      if (trajectory) {
        sp.trajectory_steps = 20;
        sp.r_trajectory.resize(20);
        for (int i = 0; i < 20; ++i) sp.r_trajectory[static_cast<std::size_t>(i)] = sp.r[0] * (i + 1) / 20.0;
      }
      EXPECT_EQ(rt.on_setpoint(sp, t), Outcome::applied);
    }
    t += s;
    m.seq = static_cast<std::uint64_t>(k + 1);
    m.source_stamp_ns = t;
    m.y[0] = plant.measure()(0);
    m.u_applied[0] = plant.applied_input()(0);
    const bool counting = k >= warmup;
    long mark = test::g_allocations.load();
    const Outcome o = rt.on_measurement(m, t);
    if (counting) c.measurement += test::g_allocations.load() - mark;
    EXPECT_EQ(o, Outcome::move) << rt.last_error();
    mark = test::g_allocations.load();
    const StatusSample& st = rt.status(t);
    if (counting) c.status += test::g_allocations.load() - mark;
    EXPECT_EQ(st.counters.answered, static_cast<std::uint64_t>(k + 1));
    const MoveSample& mv = rt.move();
    mark = test::g_allocations.load();
    const TrendSample* ts = trend.on_answer(m, mv, rt.setpoint());
    if (counting) c.trend += test::g_allocations.load() - mark;
    mark = test::g_allocations.load();
    performance.record(m, mv, rt.setpoint());
    if (counting) c.performance += test::g_allocations.load() - mark;
    EXPECT_EQ(ts != nullptr, k % 3 == 0) << k;
    if (ts) {
      ++c.trends;
      EXPECT_EQ(ts->k, m.seq);
      EXPECT_EQ(ts->seq, static_cast<std::uint64_t>(k / 3 + 1));
      EXPECT_EQ(ts->y[0], m.y[0]);
      EXPECT_EQ(ts->r[0], rt.setpoint()(0));
      EXPECT_EQ(ts->u[0], mv.u[0]);
      EXPECT_EQ(ts->du[0], mv.du[0]);
      EXPECT_EQ(ts->alpha, mv.alpha);
      EXPECT_EQ(ts->controllers.size(), mv.controllers.size());
      EXPECT_EQ(ts->state, mv.state);
    }
    if (counting) {
      ++c.moves;
      for (const auto& cs : mv.controllers)
        if (cs.path == SolverPath::shortcut || cs.path == SolverPath::active_set) ++c.constrained_stages;
      if (std::abs(std::abs(mv.du[0]) - 0.05) < 1e-9 || std::abs(mv.u[0] - 2.0) < 1e-9) ++c.bound_active;
    }
    plant.apply(Vector::Constant(1, mv.u[0]));
  }
  return c;
}

// A run of 160 counted intervals with two controllers and binding limits (`why_bound` says
// which): each interval answered by the shortcut or the active set (two stages a move), and
// neither the measurement nor the Status allocates.
void expect_constrained_hot_path_allocates_nothing(const Counts& c, const char* why_bound) {
  EXPECT_EQ(c.moves, 160);
  EXPECT_EQ(c.constrained_stages, 2 * 160)
      << "a slower stage answered: the count below would not be about the hot path";
  EXPECT_GT(c.bound_active, 20) << why_bound;
  EXPECT_EQ(c.measurement, 0) << "LoopRuntime::on_measurement";
  EXPECT_EQ(c.status, 0) << "LoopRuntime::status";
}

}  // namespace

TEST(RuntimeAllocations, CounterSeesAllocations) {
  if (!test::counts_malloc()) GTEST_SKIP() << "AddressSanitizer owns malloc: Eigen's allocations cannot be counted";
  test::CountAllocations probe;
  Vector v = Vector::Zero(64);
  EXPECT_GT(probe.count(), 0) << v.sum();
}

TEST(RuntimeAllocations, UnconstrainedMeasurementAndStatusAllocateNothing) {
  if (!test::counts_malloc()) GTEST_SKIP() << "AddressSanitizer owns malloc: Eigen's allocations cannot be counted";
  test::CountAllocations all;
  const Counts c = run_closed_loop(siso_config(""), 5, 200);
  EXPECT_EQ(c.moves, 200);
  EXPECT_EQ(c.measurement, 0) << "LoopRuntime::on_measurement";
  EXPECT_EQ(c.status, 0) << "LoopRuntime::status";
  EXPECT_EQ(c.trend, 0) << "TrendRecorder::on_answer";
  EXPECT_EQ(c.trends, (205 + 2) / 3);
  EXPECT_EQ(c.performance, 0) << "PerformanceMonitor::record";
}

TEST(RuntimeAllocations, ConstrainedMeasurementAndStatusAllocateNothing) {
  if (!test::counts_malloc()) GTEST_SKIP() << "AddressSanitizer owns malloc: Eigen's allocations cannot be counted";
  // Tight rate limit and an upper input limit below what the 3.0 setpoint needs: both bind.
  const Counts c =
      run_closed_loop(siso_config("    limits: {du_min: -0.05, du_max: 0.05, u_min: -2, u_max: 2}\n"), 40, 160);
  expect_constrained_hot_path_allocates_nothing(c, "the limits must bind, or this is the unconstrained test again");
  EXPECT_EQ(c.trend, 0) << "TrendRecorder::on_answer";
}

TEST(RuntimeAllocations, OutputLimitsAndPreviewMeasurementAndStatusAllocateNothing) {
  if (!test::counts_malloc()) GTEST_SKIP() << "AddressSanitizer owns malloc: Eigen's allocations cannot be counted";
  // Setpoint trajectories to 3.0 on a loop with a preview, the rate limit and a soft y_max of
  // 2.5 that the trajectory crosses: soft rows in every solve, binding ones in many.
  const Counts c = run_closed_loop(
      siso_config("    reference_preview: true\n    limits: {du_min: -0.05, du_max: 0.05, y_max: 2.5}\n"), 40, 160,
      true);
  expect_constrained_hot_path_allocates_nothing(c, "the rate limit must bind");
}

// A 2x2 loop (Wood-Berry, rate limits) whose y2 sensor fails (NaN) for samples 60..119 and
// whose u1 an operator takes out of service for 140..179: every interval while a variable is out
// (its reduced design stepping) allocates nothing, nor do those after it returned. The samples
// where one goes out or comes back are events (logged) and are not counted.
TEST(RuntimeAllocations, OutputAndInputOutOfServiceMeasurementAndStatusAllocateNothing) {
  if (!test::counts_malloc()) GTEST_SKIP() << "AddressSanitizer owns malloc: Eigen's allocations cannot be counted";
  const std::string text =
      std::string("loops:\n  - loop_id: wb\n    sample_time: 1.0") + armpc::testing::wood_berry_model_yaml +
      "    controllers:\n      - {id: only, prediction_horizon: 30, control_horizon: 3, move_weight: 1}\n"
      "    limits: {du_min: -0.05, du_max: 0.05}\n    setpoint: [1.0, -0.5]\n"
      "    output_service: {return_after: 5}\n    certification: {require: none}\n";
  LoopRuntime rt(config::parse_loops(config::ConfigNode::load_string(text, "test.yaml")["loops"]).at(0));
  const TransferMatrix wb = armpc::test::wood_berry();
  sim::TransferFunctionPlant plant(wb);
  plant.reset(Vector::Zero(2));
  MeasurementSample m;
  m.loop_id = "wb";
  m.y.assign(2, 0.0);
  m.u_applied.assign(2, 0.0);
  LimitsSample l;
  l.loop_id = "wb";
  l.requester = "operator";
  std::int64_t t = 100 * s;
  long measurement = 0, status = 0;
  int counted = 0, reduced = 0, held = 0;
  for (int k = 0; k < 220; ++k) {
    if (k == 140 || k == 180) {  // between intervals: a command, not counted
      l.seq = k == 140 ? 1 : 2;
      l.input_in_service = {k == 180, true};
      ASSERT_EQ(rt.on_limits(l, t), Outcome::applied) << rt.last_error();
    }
    t += s;
    m.seq = static_cast<std::uint64_t>(k + 1);
    m.source_stamp_ns = t;
    const Vector y = plant.measure();
    m.y[0] = y(0);
    m.y[1] = k >= 60 && k < 120 ? std::nan("") : y(1);
    m.u_applied[0] = plant.applied_input()(0);
    m.u_applied[1] = plant.applied_input()(1);
    const bool event = k == 60 || k == 120 + 4 || k < 20;
    long mark = test::g_allocations.load();
    ASSERT_EQ(rt.on_measurement(m, t), Outcome::move) << rt.last_error();
    if (!event) measurement += test::g_allocations.load() - mark;
    mark = test::g_allocations.load();
    const StatusSample& st = rt.status(t);
    if (!event) status += test::g_allocations.load() - mark;
    if (!event) ++counted;
    if (st.outputs_out_of_service == 0b10) ++reduced;
    if (st.inputs_out_of_service == 0b01) ++held;
    plant.apply(Eigen::Map<const Vector>(rt.move().u.data(), 2));
  }
  EXPECT_EQ(reduced, 60 + 4) << "y2 out for its 60 bad samples and 4 of the 5 good ones before it returns";
  EXPECT_EQ(held, 40);
  EXPECT_EQ(counted, 220 - 20 - 2);
  EXPECT_EQ(measurement, 0) << "LoopRuntime::on_measurement";
  EXPECT_EQ(status, 0) << "LoopRuntime::status";
}
