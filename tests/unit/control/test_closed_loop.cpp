// Closed loops of the thesis examples: offset-free tracking and disturbance rejection.
#include <gtest/gtest.h>

#include "core/sim/closed_loop.hpp"
#include "support/plant_fixtures.hpp"

using namespace armpc;

namespace {
using armpc::test::thesis_plant;

// Samples after `from` until |r - y| stays below tol for the rest of [from, to).
long settle_samples(const sim::ClosedLoopTrace& tr, int out, long from, long to, double tol) {
  long last_bad = from - 1;
  for (long k = from; k < to; ++k)
    if (std::abs(tr.r(out, k) - tr.y(out, k)) >= tol) last_bad = k;
  return last_bad + 1 - from;
}
}  // namespace

TEST(ThesisExample, SisoOffsetFreeTrackingAndDisturbanceRejection) {
  sim::ClosedLoopScenario s;
  s.plant = thesis_plant();
  s.loop.model = armarkov_from_transfer_matrix(s.plant, 10, 3);
  ControllerTuning t;  // N2 = 10, M = 1, Q = I, lambda = 0 (Example 6.1/8.1)
  t.prediction_horizon = 10;
  t.control_horizon = 1;
  s.loop.controllers = {t};
  s.samples = 200;
  s.setpoint.points = {{10, Vector::Constant(1, 1.0)}, {50, Vector::Constant(1, 0.5)}};
  s.disturbances = {{sim::DisturbanceShape::step, 0, 100, 1.0, 1}};
  const auto tr = sim::run_closed_loop(s);
  // Each step of size 1 or 0.5 and the unit disturbance: error below 2 % of the step in 30 samples.
  EXPECT_LE(settle_samples(tr, 0, 10, 50, 0.02 * 1.0), 30);
  EXPECT_LE(settle_samples(tr, 0, 50, 100, 0.02 * 0.5), 30);
  EXPECT_LE(settle_samples(tr, 0, 100, 200, 0.02 * 1.0), 30);
  EXPECT_NEAR(tr.y(0, 199), 0.5, 1e-6);  // offset-free
}

TEST(ThesisExample, Mimo2x2TracksBothSetpoints) {
  // Wood-Berry-like 2x2 plant sampled at Ts = 1 (first-order channels with delays).
  const TransferMatrix p = armpc::test::wood_berry();
  sim::ClosedLoopScenario s;
  s.plant = p;
  s.loop.model = armarkov_from_transfer_matrix(p, 26, minimum_residual_order(p));
  ControllerTuning t;
  t.prediction_horizon = 30;
  t.control_horizon = 5;
  t.move_weight = Vector::Constant(2, 1.0);
  s.loop.controllers = {t};
  s.samples = 300;
  Vector r1(2), r2(2);
  r1 << 1.0, 0.0;
  r2 << 1.0, -1.0;
  s.setpoint.points = {{10, r1}, {150, r2}};
  const auto tr = sim::run_closed_loop(s);
  EXPECT_NEAR(tr.y(0, 149), 1.0, 1e-3);
  EXPECT_NEAR(tr.y(1, 149), 0.0, 1e-3);
  EXPECT_NEAR(tr.y(0, 299), 1.0, 1e-3);
  EXPECT_NEAR(tr.y(1, 299), -1.0, 1e-3);
}

TEST(ThesisExample, ConstrainedLimitsHoldAndReachableSetpointsAreReached) {
  // |du| <= 0.2, 0 <= u <= 1.5: the solver chain answers every interval.
  sim::ClosedLoopScenario s;
  s.plant = thesis_plant();
  s.loop.model = armarkov_from_transfer_matrix(s.plant, 10, 3);
  ControllerTuning c0, c1;
  c0.id = "conservative";
  c0.control_horizon = 1;
  c0.steady_state_weight = 1.0;
  c1.id = "aggressive";
  c1.control_horizon = 3;
  s.loop.controllers = {c0, c1};
  s.loop.limits = {
      Vector::Constant(1, -0.2), Vector::Constant(1, 0.2), Vector::Constant(1, 0.0), Vector::Constant(1, 1.5), {}, {}};
  s.samples = 300;
  s.setpoint.points = {{10, Vector::Constant(1, 1.0)}, {80, Vector::Constant(1, 2.0)}, {160, Vector::Constant(1, 0.5)}};
  s.alpha.points = {{0, 0.0}, {40, 0.6}, {200, 1.0}};
  s.disturbances = {{sim::DisturbanceShape::step, 0, 230, 0.3, 1}};
  const auto tr = sim::run_closed_loop(s);
  double u_prev = 0.0;
  for (long k = 0; k < s.samples; ++k) {
    ASSERT_TRUE(std::isfinite(tr.u(0, k)));
    EXPECT_GE(tr.u(0, k), -1e-9) << k;
    EXPECT_LE(tr.u(0, k), 1.5 + 1e-9) << k;
    EXPECT_LE(std::abs(tr.u(0, k) - u_prev), 0.2 + 1e-9) << k;
    u_prev = tr.u(0, k);
  }
  EXPECT_NEAR(tr.y(0, 79), 1.0, 1e-3);   // reachable
  EXPECT_NEAR(tr.u(0, 159), 1.5, 1e-9);  // r = 2 is not: the input rests on its limit
  EXPECT_NEAR(tr.y(0, 159), 1.5, 1e-3);  // and the output at the gain times the limit
  EXPECT_NEAR(tr.y(0, 229), 0.5, 1e-3);
  EXPECT_NEAR(tr.y(0, 299), 0.5, 1e-3);  // after the disturbance, offset-free
}
