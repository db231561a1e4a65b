// Fall-through and safe degradation of the move-problem chain: forced stage failures, bad
// numbers, an infeasible hard problem (recovery), and an exhausted time budget.
#include "core/qp/move_solver_chain.hpp"
#include "unit/qp/chain_test_support.hpp"
#include "unit/qp/qp_reference.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace {

using namespace armpc::qp;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// A 2-input, M = 3 problem whose unconstrained optimum violates the limits.
struct Fixture {
  int nu = 2, M = 3;
  Eigen::MatrixXd P;
  Eigen::VectorXd q, u_prev;
  qp_test::Limits lim;
  MoveLimits limits;
  Fixture() {
    std::mt19937 rng(99u);
    P = qp_test::random_spd(rng, nu * M);
    Eigen::VectorXd x_star(nu * M);
    x_star << 2.0, -1.5, 0.5, 0.3, -0.4, 0.1;
    q = -P * x_star;
    u_prev = Eigen::Vector2d(0.2, -0.1);
    lim.du_min = Eigen::Vector2d(-0.5, -0.5);
    lim.du_max = Eigen::Vector2d(0.5, 0.5);
    lim.u_min = Eigen::Vector2d(-1.0, -0.6);
    lim.u_max = Eigen::Vector2d(1.0, 1.0);
    limits = qp_test::to_limits(dims(), lim);
  }
  qp_test::Reference reference() const {
    const qp_test::DenseProblem d = qp_test::hard_problem(P, q, lim, u_prev, nu, M);
    return qp_test::Enumerator(d).solve();
  }
  MoveProblemDims dims() const { return MoveProblemDims{nu, M, 0, 0}; }
  // `chain` set up for this problem with options `o`, its Hessian P given.
  void set_up(MoveSolverChain& chain, const MoveSolverOptions& o) const {
    ASSERT_EQ(chain.setup(dims(), limits, o), MoveSolverError::none);
    ASSERT_EQ(chain.update_hessian(P), MoveSolverError::none);
  }
};

TEST(QpFaults, ForcedIpoptFailureFallsThroughToNlopt) {
  Fixture fx;
  const qp_test::Reference ref = fx.reference();
  ASSERT_TRUE(ref.found);
  ASSERT_FALSE(ref.rows.empty()) << "the fixture must have binding limits";
  MoveSolverOptions o;
  // The active set has no guess to start from; one KKT solve is not enough to find the set,
  // so the chain must go past it to the solvers.
  o.active_set_max_iterations = 1;
  o.force_fail = stage_bit(Stage::ipopt);
  MoveSolverChain chain;
  ASSERT_NO_FATAL_FAILURE(fx.set_up(chain, o));
  const MoveSolution& s = chain.solve(fx.q, fx.u_prev);
  EXPECT_EQ(s.report(Stage::shortcut).status, SolveStatus::declined);
  EXPECT_EQ(s.report(Stage::active_set).status, SolveStatus::declined);
  EXPECT_TRUE(s.report(Stage::ipopt).ran);
  EXPECT_TRUE(s.report(Stage::ipopt).forced_failure);
  EXPECT_EQ(s.report(Stage::ipopt).status, SolveStatus::numerical_error);
  ASSERT_EQ(s.stage, Stage::nlopt);
  EXPECT_EQ(s.status, SolveStatus::solved);
  ASSERT_EQ(s.path_length, 4);
  EXPECT_EQ(s.path[0], Stage::shortcut);
  EXPECT_EQ(s.path[1], Stage::active_set);
  EXPECT_EQ(s.path[2], Stage::ipopt);
  EXPECT_EQ(s.path[3], Stage::nlopt);
  EXPECT_LT((s.dU - ref.x).lpNorm<Eigen::Infinity>(), 1e-8);
}

TEST(QpFaults, AllOptimisersFailedGivesClipWithinLimits) {
  Fixture fx;
  MoveSolverOptions o;
  o.force_fail =
      stage_bit(Stage::shortcut) | stage_bit(Stage::active_set) | stage_bit(Stage::ipopt) | stage_bit(Stage::nlopt);
  MoveSolverChain chain;
  ASSERT_NO_FATAL_FAILURE(fx.set_up(chain, o));
  const MoveSolution& s = chain.solve(fx.q, fx.u_prev);
  EXPECT_EQ(s.stage, Stage::clip);
  EXPECT_EQ(s.status, SolveStatus::fallback);
  EXPECT_EQ(s.path_length, 5);
  EXPECT_TRUE(qp_test::within_limits(s.dU, fx.u_prev, fx.lim, fx.nu, 0.0));
  // The clip written out independently: unconstrained move, clipped block by block.
  const Eigen::VectorXd x_unc = fx.P.llt().solve(-fx.q);
  for (int i = 0; i < fx.nu; ++i) {
    double u = fx.u_prev[i];
    for (int j = 0; j < fx.M; ++j) {
      const double lo = std::max(fx.lim.du_min[i], fx.lim.u_min[i] - u);
      const double hi = std::min(fx.lim.du_max[i], fx.lim.u_max[i] - u);
      const double d = std::min(std::max(x_unc[j * fx.nu + i], lo), hi);
      EXPECT_DOUBLE_EQ(s.dU[j * fx.nu + i], d);
      u += d;
    }
  }
}

TEST(QpFaults, NaNInQGivesInvalidInputAndAFiniteHoldMoveWithinLimits) {
  Fixture fx;
  MoveSolverChain chain;
  ASSERT_EQ(chain.setup(fx.dims(), fx.limits), MoveSolverError::none);
  ASSERT_EQ(chain.update_hessian(fx.P), MoveSolverError::none);
  Eigen::VectorXd q = fx.q;
  q[3] = kNaN;
  const MoveSolution& s = chain.solve(q, fx.u_prev);
  EXPECT_EQ(s.status, SolveStatus::invalid_input);
  EXPECT_EQ(s.stage, Stage::clip);
  EXPECT_TRUE(s.dU.allFinite());
  EXPECT_TRUE(qp_test::within_limits(s.dU, fx.u_prev, fx.lim, fx.nu, 0.0));
  EXPECT_EQ(s.dU.lpNorm<Eigen::Infinity>(), 0.0);  // u_prev inside the box: hold
  // Inf in q likewise.
  q[3] = std::numeric_limits<double>::infinity();
  EXPECT_EQ(chain.solve(q, fx.u_prev).status, SolveStatus::invalid_input);
  // NaN in u_prev: exactly zero moves.
  Eigen::VectorXd u = fx.u_prev;
  u[0] = kNaN;
  const MoveSolution& s2 = chain.solve(fx.q, u);
  EXPECT_EQ(s2.status, SolveStatus::invalid_input);
  EXPECT_EQ(s2.dU.lpNorm<Eigen::Infinity>(), 0.0);
  // After good data again the chain answers normally.
  EXPECT_EQ(chain.solve(fx.q, fx.u_prev).status, SolveStatus::solved);
}

TEST(QpFaults, NaNInHessianIsRejectedAndSolveHolds) {
  Fixture fx;
  MoveSolverChain chain;
  ASSERT_EQ(chain.setup(fx.dims(), fx.limits), MoveSolverError::none);
  Eigen::MatrixXd P = fx.P;
  P(2, 1) = kNaN;
  EXPECT_EQ(chain.update_hessian(P), MoveSolverError::non_finite);
  const MoveSolution& s = chain.solve(fx.q, fx.u_prev);
  EXPECT_EQ(s.status, SolveStatus::invalid_input);
  EXPECT_TRUE(s.dU.allFinite());
  EXPECT_EQ(s.dU.lpNorm<Eigen::Infinity>(), 0.0);
}

TEST(QpFaults, InfeasibleHardProblemRecoversAtTheRateLimit) {
  Fixture fx;
  // Input 0 far above its box (needs 5 full rate steps of 0.5), input 1 normal.
  const Eigen::VectorXd u_prev = Eigen::Vector2d(3.4, 0.0);
  for (std::uint32_t stages :
       {armpc::qp::kAllStages, stage_bit(Stage::ipopt), stage_bit(Stage::nlopt), stage_bit(Stage::active_set), 0u}) {
    SCOPED_TRACE("stages mask " + std::to_string(stages));
    MoveSolverOptions o;
    o.stages = stages;
    MoveSolverChain chain;
    ASSERT_NO_FATAL_FAILURE(fx.set_up(chain, o));
    const MoveSolution& s = chain.solve(fx.q, u_prev);
    EXPECT_TRUE(s.recovering);
    EXPECT_EQ(s.status, SolveStatus::infeasible);
    ASSERT_TRUE(s.dU.allFinite());
    for (int j = 0; j < fx.M; ++j) {
      // Input 0: full rate toward the box in every block (it cannot get there within M = 3).
      EXPECT_DOUBLE_EQ(s.dU[j * fx.nu + 0], fx.lim.du_min[0]);
      // Input 1: inside its rate limits always.
      EXPECT_GE(s.dU[j * fx.nu + 1], fx.lim.du_min[1]);
      EXPECT_LE(s.dU[j * fx.nu + 1], fx.lim.du_max[1]);
    }
    // Input 1 obeys its absolute limits.
    double u1 = u_prev[1];
    for (int j = 0; j < fx.M; ++j) {
      u1 += s.dU[j * fx.nu + 1];
      EXPECT_GE(u1, fx.lim.u_min[1] - 1e-12);
      EXPECT_LE(u1, fx.lim.u_max[1] + 1e-12);
    }
    // The optimisers must answer the recovery problem (the active set alone, from an empty
    // guess, may legitimately decline and leave it to the clip).
    if (stages != 0u && stages != stage_bit(Stage::active_set)) {
      EXPECT_NE(s.stage, Stage::clip);
      EXPECT_EQ(s.report(s.stage).status, SolveStatus::solved);
    }
  }
}

TEST(QpFaults, RecoveryReachesTheBoxAndThenObeysIt) {
  Fixture fx;
  fx.M = 3;
  // Input 1 below its box by 0.7: one full step (0.5) then the box is reachable.
  const Eigen::VectorXd u_prev = Eigen::Vector2d(0.0, -1.3);
  MoveSolverChain ch_all, ch_ipopt, ch_nlopt;
  MoveSolverOptions oi, on;
  oi.stages = stage_bit(Stage::ipopt);
  on.stages = stage_bit(Stage::nlopt);
  ASSERT_EQ(ch_all.setup(fx.dims(), fx.limits), MoveSolverError::none);
  ASSERT_EQ(ch_ipopt.setup(fx.dims(), fx.limits, oi), MoveSolverError::none);
  ASSERT_EQ(ch_nlopt.setup(fx.dims(), fx.limits, on), MoveSolverError::none);
  for (MoveSolverChain* c : {&ch_all, &ch_ipopt, &ch_nlopt}) ASSERT_EQ(c->update_hessian(fx.P), MoveSolverError::none);
  const MoveSolution a = ch_all.solve(fx.q, u_prev);
  const MoveSolution b = ch_ipopt.solve(fx.q, u_prev);
  const MoveSolution c = ch_nlopt.solve(fx.q, u_prev);
  for (const MoveSolution* s : {&a, &b, &c}) {
    EXPECT_TRUE(s->recovering);
    EXPECT_EQ(s->status, SolveStatus::infeasible);
    EXPECT_DOUBLE_EQ(s->dU[1], fx.lim.du_max[1]);  // block 0 of input 1: full rate up
    double u1 = u_prev[1] + s->dU[1];
    for (int j = 1; j < fx.M; ++j) {
      const double d = s->dU[j * fx.nu + 1];
      EXPECT_LE(d, fx.lim.du_max[1]);
      EXPECT_GE(d, fx.lim.du_min[1]);
      u1 += d;
      EXPECT_GE(u1, fx.lim.u_min[1] - 1e-12);  // inside the box from block 1 on
      EXPECT_LE(u1, fx.lim.u_max[1] + 1e-12);
    }
  }
  // The recovery problem is convex and solved exactly by each optimiser: they agree.
  EXPECT_LT((a.dU - b.dU).lpNorm<Eigen::Infinity>(), 1e-8);
  EXPECT_LT((a.dU - c.dU).lpNorm<Eigen::Infinity>(), 1e-8);
}

TEST(QpFaults, ExhaustedTimeBudgetStopsTheChainAndClips) {
  Fixture fx;
  MoveSolverOptions o;
  o.time_budget_ns = 1;  // gone before the first stage
  MoveSolverChain chain;
  ASSERT_NO_FATAL_FAILURE(fx.set_up(chain, o));
  const MoveSolution& s = chain.solve(fx.q, fx.u_prev);
  EXPECT_EQ(s.stage, Stage::clip);
  EXPECT_EQ(s.status, SolveStatus::fallback);
  EXPECT_EQ(s.report(Stage::shortcut).status, SolveStatus::time_limit);
  EXPECT_FALSE(s.report(Stage::ipopt).ran);
  EXPECT_TRUE(qp_test::within_limits(s.dU, fx.u_prev, fx.lim, fx.nu, 0.0));
}

}  // namespace
