// Measured-disturbance feed-forward: the disturbance blocks Hd, Bd of the model carry a measured
// d into every controller's free response, held at d(k) over the horizon. Pinned against a
// direct simulation of the transfer-function plant driven by u and d (no ARMarkov code on that
// side), against the explicit per-interval path for the folded step map, and by its purpose:
// on a simulated plant the same disturbance costs less with the feed-forward than without.
#include <gtest/gtest.h>

#include <random>

#include "core/analysis/response_metrics.hpp"
#include "core/control/loop_controller.hpp"
#include "core/model/transfer_function.hpp"
#include "core/sim/closed_loop.hpp"
#include "support/plant_fixtures.hpp"
#include "support/tunings.hpp"

using namespace armpc;

namespace {

// 2x2 plant (Wood-Berry gains and delays, one time constant per row: a well-conditioned exact
// form) and two measured disturbances: d1 through the row's lag with a delay, d2 acting within
// the sample on y1 (b_0 != 0) and through a second-order lag on y2.
struct Plant {
  TransferMatrix inputs{2, 2, {}}, disturbances{2, 2, {}};
};
Plant two_by_two() {
  Plant p;
  p.inputs.channels = {
      c2d_zero_order_hold({12.8}, {16.7, 1.0}, 1.0, 1), c2d_zero_order_hold({-18.9}, {16.7, 1.0}, 1.0, 3),
      c2d_zero_order_hold({6.6}, {14.4, 1.0}, 1.0, 7), c2d_zero_order_hold({-19.4}, {14.4, 1.0}, 1.0, 3)};
  DiscreteTransferFunction within{{0.5, 0.2}, {1.0, -0.6}, 0};
  p.disturbances.channels = {c2d_zero_order_hold({3.8}, {16.7, 1.0}, 1.0, 2), within,
                             c2d_zero_order_hold({4.9}, {14.4, 1.0}, 1.0, 1),
                             c2d_zero_order_hold({1.0}, {20.0, 9.0, 1.0}, 1.0)};
  return p;
}

// The exact ARMarkov form of y from [u; d]: one transfer matrix with the disturbances as extra
// columns (row-wise common denominators), split into input and disturbance blocks.
ArmarkovModel model_of(const Plant& p, int mu) {
  TransferMatrix joint{p.inputs.ny, p.inputs.nu + p.disturbances.nu, {}};
  for (int i = 0; i < joint.ny; ++i) {
    for (int j = 0; j < p.inputs.nu; ++j) joint.channels.push_back(p.inputs.channel(i, j));
    for (int j = 0; j < p.disturbances.nu; ++j) joint.channels.push_back(p.disturbances.channel(i, j));
  }
  return split_measured_disturbances(armarkov_from_transfer_matrix(joint, mu, minimum_residual_order(joint)),
                                     p.inputs.nu);
}

double scale_of(const Vector& v) { return 1.0 + v.cwiseAbs().maxCoeff(); }

}  // namespace

TEST(FeedForward, SplitModelReproducesThePlantDrivenByUAndD) {
  const Plant p = two_by_two();
  const ArmarkovModel m = model_of(p, 8);
  ASSERT_EQ(m.nd(), 2);
  ASSERT_FALSE(m.validate());
  EXPECT_GT(m.disturbance_markov_blocks[0].cwiseAbs().maxCoeff(), 0.4) << "d2 acts within the sample: Hd_0 != 0";
  // joint_inputs undoes the split: H and B of [u; d] side by side again.
  const ArmarkovModel joint = joint_inputs(m);
  ASSERT_EQ(joint.nu(), 4);
  ASSERT_EQ(joint.nd(), 0);
  for (int j = 0; j < m.mu(); ++j) {
    EXPECT_EQ(joint.markov_blocks[j].leftCols(2), m.markov_blocks[j]);
    EXPECT_EQ(joint.markov_blocks[j].rightCols(2), m.disturbance_markov_blocks[j]);
  }
  for (int j = 0; j < m.n(); ++j) EXPECT_EQ(joint.input_blocks[j].rightCols(2), m.disturbance_input_blocks[j]);
  const ArmarkovModel resplit = split_measured_disturbances(joint, 2);
  for (int j = 0; j < m.n(); ++j) EXPECT_EQ(resplit.disturbance_input_blocks[j], m.disturbance_input_blocks[j]);
  std::mt19937 rng(3);
  std::normal_distribution<double> g(0.0, 1.0);
  const int T = 120;
  const Matrix u = Matrix::NullaryExpr(2, T, [&] { return g(rng); }),
               d = Matrix::NullaryExpr(2, T, [&] { return g(rng); });
  sim::TransferFunctionPlant plant(p.inputs);
  plant.set_disturbance_paths(p.disturbances);
  plant.reset(Vector::Zero(2));
  // The model's one-step output from the plant's own past (the residual x(k) of 7.9) is y(k)
  // exactly; the same past without d misses d's effect. (A long free run of an exact ARMarkov
  // form amplifies rounding through its cancelled extra poles: the one-step form does not.)
  LoopHistory with(m, 0), without(m, 0);
  with.reset(Vector::Zero(2), Vector::Zero(2), Vector::Zero(2));
  without.reset(Vector::Zero(2), Vector::Zero(2), Vector::Zero(2));
  double worst = 0.0, missed = 0.0;
  for (int k = 0; k < T; ++k) {
    plant.set_measured_disturbance(d.col(k));
    const Vector y = plant.measure();
    with.push(y, plant.applied_input(), d.col(k));
    without.push(y, plant.applied_input(), Vector::Zero(2));
    worst = std::max(worst, with.residual().cwiseAbs().maxCoeff() / scale_of(y));
    missed = std::max(missed, without.residual().cwiseAbs().maxCoeff());
    plant.apply(u.col(k));
  }
  EXPECT_LT(worst, 1e-9);
  EXPECT_GT(missed, 0.5);
  // And the direct simulation of the model driven by u and d over the first samples.
  const Matrix ym = simulate(m, u.leftCols(30), d.leftCols(30));
  sim::TransferFunctionPlant again(p.inputs);
  again.set_disturbance_paths(p.disturbances);
  again.reset(Vector::Zero(2));
  double worst_run = 0.0;
  for (int k = 0; k < 30; ++k) {
    again.set_measured_disturbance(d.col(k));
    worst_run = std::max(worst_run, (again.measure() - ym.col(k)).cwiseAbs().maxCoeff());
    again.apply(u.col(k));
  }
  EXPECT_LT(worst_run, 1e-8);
}

// y(k+1..k+N2|k) with u held at u(k-1) and d held at d(k) is what the plant itself does when
// driven that way from its true state: exact data, so the residual (and x^f) are zero.
TEST(FeedForward, FreeResponseEqualsTheSimulatedPlantWithDHeld) {
  const Plant p = two_by_two();
  const ArmarkovModel m = model_of(p, 6);
  const ControllerTuning t = armpc::test::controller_tuning("C0", 25, 3, 2, 1.0);
  LoopHistory history(m, 0);
  FreeResponsePredictor predictor(m, t);
  history.reset(Vector::Zero(2), Vector::Zero(2), Vector::Zero(2));
  predictor.reset(history);
  sim::TransferFunctionPlant plant(p.inputs);
  plant.set_disturbance_paths(p.disturbances);
  plant.reset(Vector::Zero(2));
  std::mt19937 rng(11);
  std::normal_distribution<double> g(0.0, 1.0);
  Vector f(t.prediction_horizon * 2), ss(2), u = Vector::Zero(2);
  double worst = 0.0;
  int checked = 0;
  for (int k = 0; k < 90; ++k) {
    const Vector d = Vector::NullaryExpr(2, [&] { return g(rng); });
    plant.set_measured_disturbance(d);
    const Vector y = plant.measure();
    history.push(y, plant.applied_input(), d);
    predictor.update(history);
    if (k >= 30 && k % 10 == 0) {  // past the initial transient of the lags
      predictor.predict(history, f, ss);
      sim::TransferFunctionPlant ahead = plant;  // the plant's own state, continued
      const Vector u_held = plant.applied_input();
      Vector simulated = f;
      for (int i = 0; i < t.prediction_horizon; ++i) {
        ahead.apply(u_held);  // d(k) stays set: held
        simulated.segment(2 * i, 2) = ahead.measure();
      }
      worst = std::max(worst, (f - simulated).cwiseAbs().maxCoeff() / scale_of(simulated));
      ++checked;
    }
    u = Vector::NullaryExpr(2, [&] { return 0.3 * g(rng); });
    plant.apply(u);
  }
  ASSERT_EQ(checked, 6);
  EXPECT_LT(worst, 1e-9);
  // The held d enters: the same history with d(k) = 0 predicts differently.
  LoopHistory shifted = history;
  Matrix dl = history.disturbances_by_lag();
  dl.col(0).setZero();
  shifted.set_lags(history.outputs_by_lag(), history.inputs_by_lag(), dl);
  Vector f0(f.size()), ss0(2);
  predictor.predict(history, f, ss);
  predictor.predict(shifted, f0, ss0);
  EXPECT_GT((f - f0).cwiseAbs().maxCoeff(), 0.1);
}

// The folded step map (LoopController::step) against the explicit path with d: push with d,
// update, predict, E = r - f, unconstrained moves; with an observer polynomial too, so the
// residual's d terms pass through the filter fold.
TEST(FeedForward, StepMapEqualsTheExplicitPathWithMeasuredDisturbances) {
  const Plant p = two_by_two();
  const ArmarkovModel m = model_of(p, 10);
  const ControllerTuning a = armpc::test::controller_tuning("a", 20, 4, 2, 0.5);
  ControllerTuning b = armpc::test::controller_tuning("b", 15, 2, 2, 0.5);
  b.steady_state_weight = 1.0;
  b.observer_polynomial = {{1.0, -0.7}, {1.0, -0.4}};
  LoopController loop(LoopDesign{m, {a, b}, {}, {}});
  ASSERT_EQ(loop.nd(), 2);
  struct Explicit {
    ControllerDesign design;
    LoopHistory history;
    FreeResponsePredictor predictor;
    Vector f, ss, e, einf, moves;
  };
  std::vector<Explicit> ref;
  for (const auto& t : {a, b}) {
    ControllerDesign d(loop.design().model, t);
    const Eigen::Index n = d.n2() * d.ny();
    ref.push_back({d, LoopHistory(loop.design().model, 0), FreeResponsePredictor(loop.design().model, t),
                   Vector::Zero(n), Vector::Zero(2), Vector::Zero(n), Vector::Zero(2), Vector::Zero(d.moves_size())});
  }
  std::mt19937 rng(5);
  std::normal_distribution<double> g(0.0, 1.0);
  Vector y = Vector::Zero(2), u = Vector::Zero(2), r(2), d0(2);
  r << 0.5, -0.2;
  d0 << 0.3, -0.1;
  loop.reset(y, u, d0);
  for (auto& e : ref) {
    e.history.reset(y, u, d0);
    e.predictor.reset(e.history);
  }
  double worst = 0.0;
  for (int k = 0; k < 150; ++k) {
    y = 0.9 * y + 0.2 * Vector::NullaryExpr(2, [&] { return g(rng); });
    const Vector d = Vector::NullaryExpr(2, [&] { return g(rng); });
    const Vector u_prev = u;
    const LoopMove& mv = loop.step(y, u_prev, d, r, 0.3);
    for (std::size_t i = 0; i < ref.size(); ++i) {
      Explicit& e = ref[i];
      e.history.push(y, u_prev, d);
      e.predictor.update(e.history);
      e.predictor.predict(e.history, e.f, e.ss);
      for (int t = 0; t < e.design.n2(); ++t) e.e.segment(2 * t, 2) = r - e.f.segment(2 * t, 2);
      e.einf = r - e.ss;
      e.design.unconstrained_moves(e.e, e.einf, e.moves);
      worst = std::max(worst, (mv.controller_moves[i] - e.moves).cwiseAbs().maxCoeff() / scale_of(e.moves));
    }
    u = mv.u;
  }
  EXPECT_LT(worst, 1e-9);
}

// Without a new d, step() holds the last one: the same as passing it again.
TEST(FeedForward, StepWithoutDHoldsTheLastMeasurement) {
  const Plant p = two_by_two();
  const ArmarkovModel m = model_of(p, 6);
  const ControllerTuning t = armpc::test::controller_tuning("C0", 15, 2, 2, 1.0);
  LoopController held(LoopDesign{m, {t}, {}, {}}), given(LoopDesign{m, {t}, {}, {}});
  Vector y(2), u = Vector::Zero(2), r = Vector::Zero(2), d(2);
  y << 0.1, -0.2;
  d << 1.0, -0.5;
  held.reset(y, u);
  given.reset(y, u);
  held.step(y, u, d, r, 0.0);
  given.step(y, u, d, r, 0.0);
  const Vector du_held = held.step(y, u, r, 0.0).du;
  const Vector du_given = given.step(y, u, d, r, 0.0).du;
  EXPECT_LT((du_held - du_given).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_GT(du_held.cwiseAbs().maxCoeff(), 1e-3) << "d must move the loop, or the comparison says nothing";
}

// The purpose: a measured step disturbance on the thesis plant (8.78), the same d with and
// without feed-forward. With it the controller acts as d arrives, before y shows the effect.
TEST(FeedForward, CostWithFeedForwardIsBelowCostWithout) {
  sim::ClosedLoopScenario s;
  s.plant = armpc::test::thesis_plant();
  Plant p;
  p.inputs = s.plant;
  p.disturbances = {
      1, 1, {c2d_zero_order_hold({0.8}, {8.0, 6.0, 1.0}, 1.0)}};  // d reaches y through 0.8/((2s+1)(4s+1))
  s.loop.model = model_of(p, 10);
  s.disturbance_paths = p.disturbances;
  ControllerTuning t;
  t.prediction_horizon = 15;
  t.control_horizon = 3;
  t.move_weight = Vector::Constant(1, 0.1);
  s.loop.controllers = {t};
  s.loop.limits = {
      Vector::Constant(1, -0.5), Vector::Constant(1, 0.5), Vector::Constant(1, -5.0), Vector::Constant(1, 5.0), {}, {}};
  s.samples = 150;
  s.setpoint.points = {{0, Vector::Constant(1, 0.0)}};
  s.measured_disturbances = {{sim::DisturbanceShape::step, 0, 40, 1.0, 1}};
  const sim::ClosedLoopTrace with = sim::run_closed_loop(s);
  s.feed_forward = false;
  const sim::ClosedLoopTrace without = sim::run_closed_loop(s);
  ASSERT_EQ(with.d(0, 60), 1.0);
  ASSERT_EQ(without.d(0, 60), 1.0) << "the plant sees the same disturbance in both runs";
  const double j_ff = analysis::performance_cost(with.r, with.y, with.u, 0.0);
  const double j_noff = analysis::performance_cost(without.r, without.y, without.u, 0.0);
  EXPECT_GT(j_noff, 0.5) << "the disturbance must disturb, or the comparison says nothing";
  EXPECT_LT(j_ff, 0.5 * j_noff) << "J with feed-forward " << j_ff << ", without " << j_noff;
  // Both reject the step in the end (offset-free); the feed-forward moves first: at the sample d
  // arrives, before y has moved.
  EXPECT_NEAR(with.y(0, 149), 0.0, 1e-3);
  EXPECT_NEAR(without.y(0, 149), 0.0, 1e-3);
  EXPECT_LT(with.du(0, 40), -1e-3);
  EXPECT_EQ(without.du(0, 40), 0.0);
}
