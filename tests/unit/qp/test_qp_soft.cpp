// Soft output limits y_min - s <= f + Gy dU <= y_max + s, s >= 0, with the exact penalty
// rho * sum(s) + (w/2) s's: every stage against the exhaustive enumeration over (dU, s), and
// exactness (s = 0, same move as the hard problem) when the soft limits can be met.
#include "core/qp/move_solver_chain.hpp"
#include "unit/qp/chain_test_support.hpp"
#include "unit/qp/qp_reference.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <random>

namespace {

using namespace armpc::qp;

// The extended problem written independently: x = [dU; s].
qp_test::DenseProblem soft_problem(const qp_test::DenseProblem& hard, const Eigen::MatrixXd& Gy,
                                   const Eigen::VectorXd& f, const Eigen::VectorXd& y_min, const Eigen::VectorXd& y_max,
                                   double rho, double w) {
  const int n = static_cast<int>(hard.H.rows());
  const int ns = static_cast<int>(Gy.rows());
  const int mh = static_cast<int>(hard.C.rows());
  qp_test::DenseProblem d;
  d.H = Eigen::MatrixXd::Zero(n + ns, n + ns);
  d.H.topLeftCorner(n, n) = hard.H;
  d.H.bottomRightCorner(ns, ns) = w * Eigen::MatrixXd::Identity(ns, ns);
  d.c.resize(n + ns);
  d.c << hard.c, Eigen::VectorXd::Constant(ns, rho);
  d.C = Eigen::MatrixXd::Zero(mh + 3 * ns, n + ns);
  d.lo.resize(mh + 3 * ns);
  d.hi.resize(mh + 3 * ns);
  d.C.topLeftCorner(mh, n) = hard.C;
  d.lo.head(mh) = hard.lo;
  d.hi.head(mh) = hard.hi;
  for (int r = 0; r < ns; ++r) {
    d.C.block(mh + r, 0, 1, n) = Gy.row(r);  // Gy dU - s <= y_max - f
    d.C(mh + r, n + r) = -1.0;
    d.lo[mh + r] = -qp_test::kInf;
    d.hi[mh + r] = y_max[r] - f[r];
    d.C.block(mh + ns + r, 0, 1, n) = Gy.row(r);  // Gy dU + s >= y_min - f
    d.C(mh + ns + r, n + r) = 1.0;
    d.lo[mh + ns + r] = y_min[r] - f[r];
    d.hi[mh + ns + r] = qp_test::kInf;
    d.C(mh + 2 * ns + r, n + r) = 1.0;  // s >= 0
    d.lo[mh + 2 * ns + r] = 0.0;
    d.hi[mh + 2 * ns + r] = qp_test::kInf;
  }
  return d;
}

TEST(QpSoft, EveryStageMatchesEnumerationWithSoftRows) {
  std::mt19937 rng(4242u);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  std::normal_distribution<double> N(0.0, 1.0);
  const MoveSolverOptions defaults;
  int violated = 0, nlopt_runs = 0, nlopt_solved = 0;
  for (int trial = 0; trial < 120; ++trial) {
    SCOPED_TRACE("trial " + std::to_string(trial));
    const int nu = 1 + trial % 2, M = (nu == 1) ? 1 + trial % 3 : 1, n = nu * M;
    const int ns = 1 + trial % 2;
    const Eigen::MatrixXd P = qp_test::random_spd(rng, n);
    Eigen::VectorXd x_star(n);
    for (int t = 0; t < n; ++t) x_star[t] = 1.2 * N(rng);
    const Eigen::VectorXd q = -P * x_star;
    qp_test::Limits lim;
    lim.du_min = Eigen::VectorXd::Constant(nu, -1.0);
    lim.du_max = Eigen::VectorXd::Constant(nu, 1.0);
    lim.u_min = Eigen::VectorXd::Constant(nu, -1.5);
    lim.u_max = Eigen::VectorXd::Constant(nu, 1.5);
    const Eigen::VectorXd u_prev = Eigen::VectorXd::Zero(nu);
    Eigen::MatrixXd Gy(ns, n);
    for (int r = 0; r < ns; ++r)
      for (int t = 0; t < n; ++t) Gy(r, t) = N(rng);
    Eigen::VectorXd f(ns), y_min(ns), y_max(ns);
    for (int r = 0; r < ns; ++r) {
      f[r] = 0.5 * N(rng);
      // Narrow bands around a random level: sometimes met, sometimes not within the limits.
      const double mid = 1.5 * N(rng);
      y_min[r] = mid - 0.1 - 0.3 * U(rng);
      y_max[r] = mid + 0.1 + 0.3 * U(rng);
    }
    const qp_test::DenseProblem hard = qp_test::hard_problem(P, q, lim, u_prev, nu, M);
    const qp_test::DenseProblem ext =
        soft_problem(hard, Gy, f, y_min, y_max, defaults.soft_l1_weight, defaults.soft_l2_weight);
    const qp_test::Reference ref = qp_test::Enumerator(ext).solve();
    ASSERT_TRUE(ref.found);
    violated += ref.x.tail(ns).maxCoeff() > 1e-9 ? 1 : 0;

    const MoveProblemDims dims{nu, M, ns, 0};
    MoveLimits l = qp_test::to_limits(dims, lim);
    l.y_min = y_min;
    l.y_max = y_max;
    MoveSolverChain chain;
    ASSERT_EQ(chain.setup(dims, l), MoveSolverError::none);
    ASSERT_EQ(chain.update_hessian(P), MoveSolverError::none);
    ASSERT_EQ(chain.set_soft_output_matrix(Gy), MoveSolverError::none);
    for (std::uint32_t stages : {armpc::qp::kAllStages, stage_bit(Stage::ipopt), stage_bit(Stage::nlopt)}) {
      SCOPED_TRACE("stages " + std::to_string(stages));
      MoveSolverOptions o;
      o.stages = stages;
      ASSERT_EQ(chain.update_options(o), MoveSolverError::none);
      chain.reset_active_set();
      const MoveSolution& s = chain.solve(q, u_prev, f);
      if (stages == stage_bit(Stage::nlopt)) {
        // SLSQP converges poorly on the rho = 1e5 penalty (its BFGS model starts from I while
        // the slack gradient is 1e5); it often stops at a point whose polish does not verify. What it must never do is
        // call a wrong answer solved: an unverified point is solved_inaccurate, a failure goes to the clip.
        ++nlopt_runs;
        if (s.status != SolveStatus::solved) {
          EXPECT_TRUE(s.status == SolveStatus::solved_inaccurate || s.stage == Stage::clip);
          continue;
        }
        ++nlopt_solved;
      }
      ASSERT_NE(s.stage, Stage::clip) << to_string(s.report(Stage::ipopt).status);
      EXPECT_EQ(s.status, SolveStatus::solved);
      // Slacks are of the order 1 and rho = 1e5: relative 1e-8 on the move, absolute on s.
      EXPECT_LT((s.dU - ref.x.head(n)).lpNorm<Eigen::Infinity>(), 1e-8);
      EXPECT_LT((s.slack - ref.x.tail(ns)).lpNorm<Eigen::Infinity>(), 1e-8);
      EXPECT_LT(s.report(s.stage).kkt_residual, 1e-9);
    }
  }
  // Regression floor, not a target: 40 of 120 verified while the polish was a few primal
  // active-set changes from SLSQP's point; the polish is now the dual active-set method from
  // that point, which reaches the optimum from any start (measured 120 of 120).
  EXPECT_GE(nlopt_solved, nlopt_runs * 3 / 4) << nlopt_solved << " of " << nlopt_runs;
  std::printf("[ qp ] soft rows: %d of 120 need slack; NLopt alone verified %d of %d\n", violated, nlopt_solved,
              nlopt_runs);
  EXPECT_GE(violated, 20) << "some problems must need positive slacks";
  EXPECT_GE(120 - violated, 20) << "some problems must meet the soft limits";
}

TEST(QpSoft, PenaltyIsExactWhenTheSoftLimitsCanBeMet) {
  // Soft limits that the hard optimum satisfies with room: slacks zero and the move equals
  // the hard problem's optimum, not merely close to it.
  std::mt19937 rng(77u);
  std::normal_distribution<double> N(0.0, 1.0);
  const int nu = 2, M = 2, n = 4, ns = 3;
  const Eigen::MatrixXd P = qp_test::random_spd(rng, n);
  Eigen::VectorXd x_star(n);
  x_star << 1.5, -0.2, 0.9, 0.1;
  const Eigen::VectorXd q = -P * x_star;
  qp_test::Limits lim;
  lim.du_min = Eigen::Vector2d(-0.5, -0.5);
  lim.du_max = Eigen::Vector2d(0.5, 0.5);
  lim.u_min = Eigen::Vector2d(-1.0, -1.0);
  lim.u_max = Eigen::Vector2d(1.0, 1.0);
  const Eigen::VectorXd u_prev = Eigen::Vector2d(0.1, 0.0);
  const qp_test::Reference hard = qp_test::Enumerator(qp_test::hard_problem(P, q, lim, u_prev, nu, M)).solve();
  ASSERT_TRUE(hard.found);
  Eigen::MatrixXd Gy(ns, n);
  for (int r = 0; r < ns; ++r)
    for (int t = 0; t < n; ++t) Gy(r, t) = N(rng);
  const Eigen::VectorXd f = Eigen::Vector3d(0.3, -0.2, 0.1);
  const Eigen::VectorXd y_at = f + Gy * hard.x;
  const MoveProblemDims dims{nu, M, ns, 0};
  MoveLimits l = qp_test::to_limits(dims, lim);
  l.y_min = y_at.array() - 0.05;
  l.y_max = y_at.array() + 0.05;
  MoveSolverChain chain;
  ASSERT_EQ(chain.setup(dims, l), MoveSolverError::none);
  ASSERT_EQ(chain.update_hessian(P), MoveSolverError::none);
  ASSERT_EQ(chain.set_soft_output_matrix(Gy), MoveSolverError::none);
  const MoveSolution& s = chain.solve(q, u_prev, f);
  ASSERT_EQ(s.status, SolveStatus::solved);
  EXPECT_LT((s.dU - hard.x).lpNorm<Eigen::Infinity>(), 1e-10);
  EXPECT_EQ(s.slack.lpNorm<Eigen::Infinity>(), 0.0);
  // Tighten one side past the hard optimum: that row becomes active (s stays 0 while the
  // move can still meet it) and the answer changes.
  l.y_max[0] = y_at[0] - 0.02;
  ASSERT_EQ(chain.update_limits(l), MoveSolverError::none);
  const MoveSolution& s2 = chain.solve(q, u_prev, f);
  ASSERT_EQ(s2.status, SolveStatus::solved);
  EXPECT_LE(f[0] + Gy.row(0).dot(s2.dU), l.y_max[0] + s2.slack[0] + 1e-9);
  EXPECT_GT((s2.dU - hard.x).lpNorm<Eigen::Infinity>(), 1e-4);
  // NaN in the free response: invalid_input and the hold move.
  Eigen::VectorXd fbad = f;
  fbad[1] = std::numeric_limits<double>::quiet_NaN();
  const MoveSolution& s3 = chain.solve(q, u_prev, fbad);
  EXPECT_EQ(s3.status, SolveStatus::invalid_input);
  EXPECT_EQ(s3.dU.lpNorm<Eigen::Infinity>(), 0.0);
  EXPECT_TRUE(s3.slack.allFinite());
}

}  // namespace
