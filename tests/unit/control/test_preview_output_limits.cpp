// Setpoint preview and soft output limits of LoopController, each against a computation
// written here: the dynamic matrix from the plant's own step response (sim::TransferFunctionPlant,
// not the model), the unconstrained optimum by the normal equations, and the constrained
// problems by the exhaustive enumeration of tests/unit/qp/qp_reference.hpp (the hard problem with
// the output limits as hard rows when they can be met, the exact-penalty problem in its own
// variables when they cannot) or an independent KKT check.
#include <gtest/gtest.h>

#include <random>

#include "core/control/loop_controller.hpp"
#include "core/sim/plant.hpp"
#include "unit/qp/qp_reference.hpp"
#include "support/plant_fixtures.hpp"
#include "support/tunings.hpp"

using namespace armpc;

namespace {

using armpc::test::thesis_plant;

// G (N2 x M) of a SISO plant from its simulated unit step response s_1..s_N2.
Matrix dynamic_matrix_from_plant(const TransferMatrix& tm, int n2, int m) {
  sim::TransferFunctionPlant p(tm);
  p.reset(Vector::Zero(1));
  p.measure();
  p.apply(Vector::Ones(1));
  std::vector<double> s(static_cast<std::size_t>(n2) + 1, 0.0);
  for (int t = 1; t <= n2; ++t) {
    s[static_cast<std::size_t>(t)] = p.measure()(0);
    p.apply(Vector::Ones(1));
  }
  Matrix g = Matrix::Zero(n2, m);
  for (int t = 1; t <= n2; ++t)
    for (int j = 0; j < m && j < t; ++j) g(t - 1, j) = s[static_cast<std::size_t>(t - j)];
  return g;
}

ControllerTuning tuning(int n2, int m, double lambda) { return armpc::test::controller_tuning("c", n2, m, 1, lambda); }

LoopDesign siso_design(int n2, int m, double lambda) {
  LoopDesign d{armarkov_from_transfer_matrix(thesis_plant(), 10, 3), {tuning(n2, m, lambda)}, {}, {}};
  return d;
}

MoveLimits rate_limits(double du) {
  MoveLimits l = MoveLimits::unlimited(1);
  l.du_min(0) = -du;
  l.du_max(0) = du;
  return l;
}

OutputLimits output_limits(double lo, double hi, double w_lo = kDefaultOutputLimitWeight,
                           double w_hi = kDefaultOutputLimitWeight) {
  OutputLimits o = OutputLimits::none(1);
  o.y_min(0) = lo;
  o.y_max(0) = hi;
  o.y_min_weight(0) = w_lo;
  o.y_max_weight(0) = w_hi;
  return o;
}

// 1/2 dU'(G'G + lambda I)dU - (G'(R - f))'dU with rate rows |du| <= du_max (absolute rows unbounded).
qp_test::DenseProblem move_problem(const Matrix& g, double lambda, const Vector& r, const Vector& f, double du_max) {
  const int m = static_cast<int>(g.cols());
  qp_test::Limits lim{Vector::Constant(1, -du_max), Vector::Constant(1, du_max), Vector::Constant(1, -qp_test::kInf),
                      Vector::Constant(1, qp_test::kInf)};
  const Matrix p = g.transpose() * g + lambda * Matrix::Identity(m, m);
  const Vector q = -g.transpose() * (r - f);
  return qp_test::hard_problem(p, q, lim, Vector::Zero(1), 1, m);
}

// The output limits as hard rows lo <= f + G dU <= hi.
qp_test::DenseProblem with_hard_outputs(qp_test::DenseProblem d, const Matrix& g, const Vector& f, double lo,
                                        double hi) {
  const Eigen::Index mh = d.C.rows(), n2 = g.rows();
  d.C.conservativeResize(mh + n2, Eigen::NoChange);
  d.lo.conservativeResize(mh + n2);
  d.hi.conservativeResize(mh + n2);
  d.C.bottomRows(n2) = g;
  d.lo.tail(n2) = Vector::Constant(n2, lo) - f;
  d.hi.tail(n2) = Vector::Constant(n2, hi) - f;
  return d;
}

// The exact-penalty problem in its own variables x = [dU; v], one violation v_t >= 0 per
// predicted sample of each finite limit: + w v_t + (l2/2)(w/rho)^2 v_t^2 (MoveSolverOptions:
// the chain's slack of a row scaled by w/rho is (w/rho) v).
qp_test::DenseProblem with_penalised_outputs(const qp_test::DenseProblem& hard, const Matrix& g, const Vector& f,
                                             const OutputLimits& ol, const qp::MoveSolverOptions& opt) {
  const Eigen::Index n = hard.H.rows(), n2 = g.rows(), mh = hard.C.rows();
  struct Side {
    bool upper;
    double bound, weight;
  };
  std::vector<Side> sides;
  if (std::isfinite(ol.y_min(0))) sides.push_back({false, ol.y_min(0), ol.y_min_weight(0)});
  if (std::isfinite(ol.y_max(0))) sides.push_back({true, ol.y_max(0), ol.y_max_weight(0)});
  const Eigen::Index nv = n2 * static_cast<Eigen::Index>(sides.size());
  qp_test::DenseProblem d;
  d.H = Matrix::Zero(n + nv, n + nv);
  d.H.topLeftCorner(n, n) = hard.H;
  d.c = Vector::Zero(n + nv);
  d.c.head(n) = hard.c;
  d.C = Matrix::Zero(mh + 2 * nv, n + nv);
  d.lo = Vector::Constant(mh + 2 * nv, -qp_test::kInf);
  d.hi = Vector::Constant(mh + 2 * nv, qp_test::kInf);
  d.C.topLeftCorner(mh, n) = hard.C;
  d.lo.head(mh) = hard.lo;
  d.hi.head(mh) = hard.hi;
  Eigen::Index v = n, row = mh;
  for (const Side& s : sides)
    for (Eigen::Index t = 0; t < n2; ++t, ++v, ++row) {
      const double c = s.weight / opt.soft_l1_weight;
      d.c(v) = s.weight;
      d.H(v, v) = opt.soft_l2_weight * c * c;
      d.C.row(row).head(n) = g.row(t);
      d.C(row, v) = s.upper ? -1.0 : 1.0;  // y - v <= hi, y + v >= lo
      (s.upper ? d.hi(row) : d.lo(row)) = s.bound - f(t);
      d.C(mh + nv + (v - n), v) = 1.0;  // v >= 0
      d.lo(mh + nv + (v - n)) = 0.0;
    }
  return d;
}

}  // namespace

// A constant trajectory with the preview is the constant setpoint without it: a 2x2 loop of three
// controllers (gamma_inf, an observer polynomial, horizons 30/12/8) in closed loop.
TEST(Preview, ConstantTrajectoryEqualsConstantSetpoint) {
  const TransferMatrix p2 = armpc::test::wood_berry();
  const ArmarkovModel model = armarkov_from_transfer_matrix(p2, 26, minimum_residual_order(p2));
  ControllerTuning a, b, c;
  a.id = "a", b.id = "b", c.id = "c";
  a.prediction_horizon = 30, b.prediction_horizon = 12, c.prediction_horizon = 8;
  a.control_horizon = 5, b.control_horizon = 2, c.control_horizon = 1;
  a.move_weight = b.move_weight = c.move_weight = Vector::Constant(2, 1.0);
  b.steady_state_weight = 1.0;
  c.observer_polynomial = {{1.0, -0.8}, {1.0, -0.5}};
  LoopDesign plain{model, {a, b, c}, MoveLimits::unlimited(2), {}};
  plain.limits.du_min.setConstant(-0.05);
  plain.limits.du_max.setConstant(0.05);
  LoopDesign preview = plain;
  preview.reference_preview = true;
  LoopController lp(plain), lv(preview);
  ASSERT_EQ(lv.reference_steps(), 30);
  sim::TransferFunctionPlant plant(p2);
  plant.reset(Vector::Zero(2));
  Vector r(2);
  r << 1.0, -0.5;
  Vector trajectory(60);
  for (int t = 0; t < 30; ++t) trajectory.segment(2 * t, 2) = r;
  double worst = 0.0;
  for (int k = 0; k < 80; ++k) {
    const Vector y = plant.measure();
    const Vector u_prev = plant.applied_input();
    const LoopMove mp = lp.step(y, u_prev, r, 0.4, 0.2);
    const LoopMove& mv = lv.step(y, u_prev, trajectory, 0.4, 0.2);
    worst = std::max(worst, (mp.du - mv.du).cwiseAbs().maxCoeff());
    plant.apply(mv.u);
  }
  EXPECT_LT(worst, 1e-10);
}

// With a preview the unconstrained move is K (R - f), K = (G'G + lambda I)^-1 G' by the normal
// equations over the plant's step response, R the trajectory (not a constant).
TEST(Preview, UnconstrainedMoveIsTheLeastSquaresMoveOnTheTrajectory) {
  const int n2 = 12, m = 3;
  const double lambda = 0.2;
  LoopDesign d = siso_design(n2, m, lambda);
  d.reference_preview = true;
  LoopController loop(d);
  const Matrix g = dynamic_matrix_from_plant(thesis_plant(), n2, m);
  // From a steady operating point the free response is the current output, held (C = 1).
  const double y0 = 0.3, u0 = 0.2;
  loop.reset(Vector::Constant(1, y0), Vector::Constant(1, u0));
  Vector traj(n2);
  for (int t = 0; t < n2; ++t) traj(t) = t < 4 ? y0 : 1.0 + 0.05 * t;  // a step at k + 5, then a ramp
  const LoopMove& mv = loop.step(Vector::Constant(1, y0), Vector::Constant(1, u0), traj, 0.0);
  const Vector expected = (g.transpose() * g + lambda * Matrix::Identity(m, m))
                              .ldlt()
                              .solve(g.transpose() * (traj - Vector::Constant(n2, y0)));
  EXPECT_LT((mv.controller_moves[0] - expected).cwiseAbs().maxCoeff(), 1e-9)
      << mv.controller_moves[0].transpose() << "\nvs\n"
      << expected.transpose();
  // And the preview is used: the same loop without it sees only traj(0) = y0 and does not move.
  LoopController flat(siso_design(n2, m, lambda));
  flat.reset(Vector::Constant(1, y0), Vector::Constant(1, u0));
  EXPECT_NEAR(flat.step(Vector::Constant(1, y0), Vector::Constant(1, u0), traj.head(1), 0.0).du(0), 0.0, 1e-12);
  EXPECT_GT(std::abs(expected(0)), 1e-3);
}

// Soft limits that can be met hold exactly: the move equals the hard-constrained optimum with the
// output limits as hard rows (enumeration), and in closed loop on the exact plant y never exceeds them.
TEST(OutputLimitsSoft, FeasibleLimitsHoldAsHardRows) {
  const int n2 = 10, m = 3;
  const double lambda = 0.1, du_max = 0.5, y_max = 0.6;
  LoopDesign d = siso_design(n2, m, lambda);
  d.limits = rate_limits(du_max);
  d.output_limits = output_limits(-qp_test::kInf, y_max);
  LoopController loop(d);
  ASSERT_EQ(loop.soft_rows(0), n2);
  const Matrix g = dynamic_matrix_from_plant(thesis_plant(), n2, m);
  const Vector r = Vector::Ones(n2), f = Vector::Zero(n2);
  loop.reset(Vector::Zero(1), Vector::Zero(1));
  const LoopMove& mv = loop.step(Vector::Zero(1), Vector::Zero(1), Vector::Ones(1), 0.0);
  const qp_test::DenseProblem plain = move_problem(g, lambda, r, f, du_max);
  qp_test::Reference unlimited = qp_test::Enumerator(plain).solve();
  ASSERT_TRUE(unlimited.found);
  ASSERT_GT((g * unlimited.x).maxCoeff(), y_max + 1e-3) << "the output limit must bind for this test to mean anything";
  const qp_test::Reference ref = qp_test::Enumerator(with_hard_outputs(plain, g, f, -qp_test::kInf, y_max)).solve();
  ASSERT_TRUE(ref.found);
  EXPECT_LT((mv.controller_moves[0] - ref.x).cwiseAbs().maxCoeff(), 1e-7)
      << mv.controller_moves[0].transpose() << "\nvs\n"
      << ref.x.transpose();
  EXPECT_LE((g * mv.controller_moves[0]).maxCoeff(), y_max + 1e-8);

  sim::TransferFunctionPlant plant(thesis_plant());
  plant.reset(Vector::Zero(1));
  LoopController run(d), free_run(siso_design(n2, m, lambda));
  double worst = -1.0, free_worst = -1.0;
  for (int k = 0; k < 60; ++k) {
    const Vector y = plant.measure();
    worst = std::max(worst, y(0));
    plant.apply(run.step(y, plant.applied_input(), Vector::Ones(1), 0.0).u);
  }
  plant.reset(Vector::Zero(1));
  for (int k = 0; k < 60; ++k) {
    const Vector y = plant.measure();
    free_worst = std::max(free_worst, y(0));
    plant.apply(free_run.step(y, plant.applied_input(), Vector::Ones(1), 0.0).u);
  }
  EXPECT_LE(worst, y_max + 1e-6);
  EXPECT_GT(worst, y_max - 0.05) << "the loop should approach its limit";
  EXPECT_GT(free_worst, 0.9) << "without the limit the output goes to the setpoint";
}

// A limit that cannot be met (y_min 0.5 from 0 with a slow plant and a rate limit) is violated by the
// least weighted amount: the move equals the enumeration of the exact-penalty problem; the hard
// rate limit holds.
TEST(OutputLimitsSoft, InfeasibleLimitIsViolatedByTheLeastWeightedAmount) {
  const int n2 = 4, m = 2;
  const double lambda = 0.1, du_max = 0.5;
  LoopDesign d = siso_design(n2, m, lambda);
  d.limits = rate_limits(du_max);
  d.output_limits = output_limits(0.5, qp_test::kInf, 1e3);
  LoopController loop(d);
  const Matrix g = dynamic_matrix_from_plant(thesis_plant(), n2, m);
  const Vector r = Vector::Ones(n2), f = Vector::Zero(n2);
  loop.reset(Vector::Zero(1), Vector::Zero(1));
  const LoopMove& mv = loop.step(Vector::Zero(1), Vector::Zero(1), Vector::Ones(1), 0.0);
  const qp_test::DenseProblem pen =
      with_penalised_outputs(move_problem(g, lambda, r, f, du_max), g, f, d.output_limits, d.solver);
  const qp_test::Reference ref = qp_test::Enumerator(pen).solve();
  ASSERT_TRUE(ref.found);
  EXPECT_LT((mv.controller_moves[0] - ref.x.head(m)).cwiseAbs().maxCoeff(), 1e-7)
      << mv.controller_moves[0].transpose() << "\nvs\n"
      << ref.x.head(m).transpose();
  EXPECT_GT(ref.x.tail(n2).maxCoeff(), 0.1) << "the limit cannot be met";
  EXPECT_NEAR(mv.controller_moves[0](0), du_max, 1e-9) << "pushed to the rate limit, never past it";
  EXPECT_LE(mv.controller_moves[0].cwiseAbs().maxCoeff(), du_max + 1e-12);
}

// Both limits with different weights (two rows per sample) on random states of a loop in closed
// loop with noise: every move satisfies the KKT conditions of the penalty problem written here
// (independent certificate), and the rate limit always holds.
TEST(OutputLimitsSoft, RandomStatesSatisfyThePenaltyProblemsKkt) {
  const int n2 = 8, m = 3;
  const double lambda = 0.3, du_max = 0.2;
  LoopDesign d = siso_design(n2, m, lambda);
  d.limits = rate_limits(du_max);
  d.output_limits = output_limits(-0.2, 0.7, 2e3, 5e4);
  LoopController loop(d);
  ASSERT_EQ(loop.soft_rows(0), 2 * n2);
  const Matrix g = dynamic_matrix_from_plant(thesis_plant(), n2, m);
  std::mt19937 rng(1616u);
  std::uniform_real_distribution<double> uy(-1.0, 1.5), uu(-1.0, 1.0), ur(-0.5, 1.5);
  int violated = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const double y0 = uy(rng), u0 = uu(rng), r0 = ur(rng);
    loop.reset(Vector::Constant(1, y0), Vector::Constant(1, u0));
    const LoopMove& mv = loop.step(Vector::Constant(1, y0), Vector::Constant(1, u0), Vector::Constant(1, r0), 0.0);
    const Vector f = Vector::Constant(n2, y0), dU = mv.controller_moves[0];
    const qp_test::DenseProblem pen = with_penalised_outputs(
        move_problem(g, lambda, Vector::Constant(n2, r0), f, du_max), g, f, d.output_limits, d.solver);
    Vector x(pen.H.rows());
    const Vector y = f + g * dU;
    x.head(m) = dU;
    for (int t = 0; t < n2; ++t) {
      x(m + t) = std::max(0.0, -0.2 - y(t));
      x(m + n2 + t) = std::max(0.0, y(t) - 0.7);
    }
    violated += x.tail(2 * n2).maxCoeff() > 1e-6 ? 1 : 0;
    EXPECT_LT(qp_test::kkt_violation(pen, x, 1e-7), 1e-5) << "trial " << trial << " y0 " << y0 << " r " << r0;
    EXPECT_LE(dU.cwiseAbs().maxCoeff(), du_max + 1e-12);
  }
  EXPECT_GT(violated, 3) << "some states must start outside the band";
}

// Limits changed between intervals: the next move is the one a loop configured with the new
// limits from the start computes on the same history (the history depends only on the measured
// outputs and applied inputs); invalid or impossible changes are refused and change nothing.
TEST(LiveLimits, UpdatedLoopMovesAsOneConfiguredWithTheNewLimits) {
  const int n2 = 10, m = 3;
  LoopDesign first = siso_design(n2, m, 0.1);
  first.limits = rate_limits(0.5);
  first.output_limits = output_limits(-qp_test::kInf, 0.8);
  LoopDesign second = first;
  second.limits = rate_limits(0.08);
  second.limits.u_max(0) = 0.4;
  second.output_limits.y_max(0) = 0.3;
  LoopController updated(first), configured(second);
  sim::TransferFunctionPlant plant(thesis_plant());
  plant.reset(Vector::Zero(1));
  const Vector r = Vector::Ones(1);
  for (int k = 0; k < 12; ++k) {
    const Vector y = plant.measure();
    configured.step(y, plant.applied_input(), r, 0.0);
    plant.apply(updated.step(y, plant.applied_input(), r, 0.0).u);
  }
  ASSERT_GT(plant.applied_input()(0), 0.4 + 0.08) << "u must start outside the new box";
  EXPECT_FALSE(updated.update_limits(second.limits, second.output_limits.y_min, second.output_limits.y_max));
  double worst = 0.0;
  for (int k = 0; k < 30; ++k) {
    const Vector y = plant.measure();
    const Vector u_prev = plant.applied_input();
    const LoopMove& a = updated.step(y, u_prev, r, 0.0);
    const LoopMove& b = configured.step(y, u_prev, r, 0.0);
    worst = std::max(worst, std::abs(a.du(0) - b.du(0)));
    EXPECT_LE(std::abs(a.du(0)), 0.08 + 1e-12) << "k " << k;
    plant.apply(a.u);
  }
  EXPECT_LT(worst, 1e-9);
  EXPECT_LE(plant.applied_input()(0), 0.4 + 1e-12);

  // A y_min this loop has no soft rows for; a rate range that excludes holding; an unconstrained loop.
  const Vector y_min = Vector::Constant(1, -1.0), y_max = second.output_limits.y_max;
  const auto no_rows = updated.update_limits(second.limits, y_min, y_max);
  ASSERT_TRUE(no_rows);
  EXPECT_NE(no_rows->find("y_min for output 1 was not configured"), std::string::npos) << *no_rows;
  MoveLimits bad = second.limits;
  bad.du_min(0) = 0.1;
  EXPECT_TRUE(updated.update_limits(bad, second.output_limits.y_min, y_max));
  EXPECT_EQ(updated.design().limits.du_min(0), -0.08) << "a refused change changes nothing";
  LoopController free_loop(siso_design(n2, m, 0.1));
  const auto none = free_loop.update_limits(rate_limits(0.1), OutputLimits::none(1).y_min, OutputLimits::none(1).y_max);
  ASSERT_TRUE(none);
  EXPECT_NE(none->find("configured without limits"), std::string::npos) << *none;
}
