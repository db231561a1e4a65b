// LoopController folds the free response, the error vectors and the gain (or the QP's linear
// term) into one linear map of the setpoint and the loop's state at setup (StepMap). Pinned
// here against the explicit per-interval path it replaces: LoopHistory::push,
// FreeResponsePredictor::update / predict, E = 1 (x) r - f, e_inf = r - y_inf, then
// ControllerDesign::unconstrained_moves or linear_term and a solver chain of the same setup.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/control/loop_controller.hpp"
#include "core/model/transfer_function.hpp"
#include "core/qp/move_solver_chain.hpp"
#include "support/plant_fixtures.hpp"
#include "support/tunings.hpp"

using namespace armpc;

namespace {

// The explicit path for one controller of a loop, fed the same samples.
struct Explicit {
  ControllerDesign design;
  LoopHistory history;
  FreeResponsePredictor predictor;
  Vector f, ss, e, einf, moves, q;
  Explicit(const ArmarkovModel& model, const ControllerTuning& t)
      : design(model, t), history(model, 0), predictor(model, t) {
    f = Vector::Zero(design.n2() * design.ny());
    e = f;
    ss = Vector::Zero(design.ny());
    einf = ss;
    moves = Vector::Zero(design.moves_size());
    q = moves;
  }
  void reset(const Vector& y, const Vector& u) {
    history.reset(y, u);
    predictor.reset(history);
  }
  void step(const Vector& y, const Vector& u_prev, const Vector& r) {
    history.push(y, u_prev);
    predictor.update(history);
    predictor.predict(history, f, ss);
    for (int t = 0; t < design.n2(); ++t)
      e.segment(t * design.ny(), design.ny()) = r - f.segment(t * design.ny(), design.ny());
    einf = r - ss;
    design.unconstrained_moves(e, einf, moves);
    design.linear_term(e, einf, q);
  }
};

ArmarkovModel wood_berry(int mu) {
  const TransferMatrix p = armpc::test::wood_berry();
  return armarkov_from_transfer_matrix(p, mu, minimum_residual_order(p));
}

// Three controllers exercising every part of the prediction: plain, steady-state weighting
// with a gamma_inf split, and an observer polynomial with a faded disturbance horizon.
std::vector<ControllerTuning> three_tunings() {
  const ControllerTuning a = armpc::test::controller_tuning("a", 30, 5, 2, 1.0);
  ControllerTuning b = armpc::test::controller_tuning("b", 20, 2, 2, 1.0);
  ControllerTuning c = armpc::test::controller_tuning("c", 25, 3, 2, 1.0);
  b.steady_state_weight = 2.0;
  b.steady_state_weight_2 = 1.5;
  c.observer_polynomial = {{1.0, -0.8}, {1.0, -0.5, 0.06}};
  c.disturbance_horizon = 5;
  c.beyond_disturbance_horizon = DisturbanceBeyondHorizon::fade;
  return {a, b, c};
}

double scale_of(const Vector& v) { return 1.0 + v.cwiseAbs().maxCoeff(); }

}  // namespace

TEST(StepMap, UnconstrainedMovesEqualTheExplicitPath) {
  const ArmarkovModel model = wood_berry(26);
  const auto tunings = three_tunings();
  LoopController loop(LoopDesign{model, tunings, {}, {}});
  std::vector<Explicit> ref;
  for (const auto& t : tunings) ref.emplace_back(loop.design().model, t);
  std::mt19937 rng(9);
  std::normal_distribution<double> nd(0.0, 1.0);
  Vector y = Vector::Zero(2), u = Vector::Zero(2), r(2);
  r << 1.0, -0.5;
  loop.reset(y, u);
  for (auto& e : ref) e.reset(y, u);
  double worst = 0.0, worst_prediction = 0.0;
  Vector next_prediction = y;
  for (int k = 0; k < 300; ++k) {
    y = 0.9 * y + 0.3 * Vector::NullaryExpr(2, [&] { return nd(rng); });
    const Vector u_prev = u;
    const LoopMove& mv = loop.step(y, u_prev, r, 0.4, 0.2);
    for (std::size_t i = 0; i < ref.size(); ++i) {
      ref[i].step(y, u_prev, r);
      worst = std::max(worst, (mv.controller_moves[i] - ref[i].moves).cwiseAbs().maxCoeff() / scale_of(ref[i].moves));
    }
    // y(k) - y(k|k-1), the residual check, from controller 0's f(k+1|k) + S_1 du(k).
    worst_prediction = std::max(worst_prediction, (mv.prediction_error - (y - next_prediction)).cwiseAbs().maxCoeff());
    next_prediction = ref[0].f.head(2) + loop.controller(0).dynamic().topLeftCorner(2, 2) * mv.du;
    u = mv.u + 0.05 * Vector::NullaryExpr(2, [&] { return nd(rng); });  // the plant reports what it applied
    if (k == 150) {                                                     // a re-anchor in the middle
      loop.reset(y, u);
      for (auto& e : ref) e.reset(y, u);
      next_prediction = y;
    }
  }
  EXPECT_LT(worst, 1e-10);
  EXPECT_LT(worst_prediction, 1e-9);
}

TEST(StepMap, ConstrainedLinearTermEqualsTheExplicitPath) {
  const ArmarkovModel model = wood_berry(26);
  const auto tunings = three_tunings();
  MoveLimits limits;
  limits.du_min = Vector::Constant(2, -0.1);
  limits.du_max = Vector::Constant(2, 0.1);
  limits.u_min = Vector::Constant(2, -0.6);
  limits.u_max = Vector::Constant(2, 0.6);
  LoopController loop(LoopDesign{model, tunings, limits, {}});
  std::vector<Explicit> ref;
  std::vector<qp::MoveSolverChain> chains;
  qp::MoveLimits ql;
  ql.du_min = limits.du_min;
  ql.du_max = limits.du_max;
  ql.u_min = limits.u_min;
  ql.u_max = limits.u_max;
  for (const auto& t : tunings) {
    ref.emplace_back(loop.design().model, t);
    qp::MoveSolverChain chain;
    ASSERT_EQ(chain.setup({2, t.control_horizon, 0, 0}, ql, loop.design().solver), qp::MoveSolverError::none);
    ASSERT_EQ(chain.update_hessian(ref.back().design.hessian()), qp::MoveSolverError::none);
    chains.push_back(std::move(chain));
  }
  std::mt19937 rng(4);
  std::normal_distribution<double> nd(0.0, 1.0);
  Vector y = Vector::Zero(2), u = Vector::Zero(2), r(2);
  r << 2.0, -1.0;  // beyond what the input limits reach: the limits bind
  loop.reset(y, u);
  for (auto& e : ref) e.reset(y, u);
  double worst = 0.0;
  int bound = 0;
  for (int k = 0; k < 120; ++k) {
    y = 0.95 * y + 0.1 * Vector::NullaryExpr(2, [&] { return nd(rng); });
    const Vector u_prev = u;
    const LoopMove& mv = loop.step(y, u_prev, r, 0.5, 0.0);
    for (std::size_t i = 0; i < ref.size(); ++i) {
      ref[i].step(y, u_prev, r);
      const qp::MoveSolution& sol = chains[i].solve(ref[i].q, u_prev);
      worst = std::max(worst, (mv.controller_moves[i] - sol.dU).cwiseAbs().maxCoeff() / scale_of(sol.dU));
    }
    if (mv.u.cwiseAbs().maxCoeff() > 0.6 - 1e-9 || mv.du.cwiseAbs().maxCoeff() > 0.1 - 1e-9) ++bound;
    u = mv.u;
  }
  EXPECT_GT(bound, 30) << "the limits must bind, or the constrained path is not exercised";
  EXPECT_LT(worst, 1e-8);
}
