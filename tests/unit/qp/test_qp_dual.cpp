// The dual active-set stage (Goldfarb-Idnani): random problems up to 60 variables against
// Ipopt (its raw interior point, no polish, so nothing is shared with the stage) and an
// independent KKT check written in the test; degenerate problems (redundant rows, weakly
// active rows, ties) against the exhaustive enumeration, within the iteration bound of the
// method's termination proof; and the warm start measured against the cold one.
#include "core/qp/move_solver_chain.hpp"
#include "support/random_qp.hpp"
#include "support/sanitizer.hpp"
#include "unit/qp/chain_test_support.hpp"
#include "unit/qp/qp_reference.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <random>

namespace {

using namespace armpc::qp;
using qp_test::kInf;
using qp_test::only;
using qp_test::to_limits;

struct Problem : armpc::test::RandomHardQp {
  qp_test::DenseProblem dense() const { return qp_test::hard_problem(P, q, lim, u_prev, nu, M); }
};

// Half random SPD, half MPC-like Hessians; finite rate limits, a tenth of the absolute ones open.
Problem random_problem(std::mt19937& rng, int nu, int M) {
  armpc::test::RandomHardQpShape shape;
  shape.mix_mpc_hessian = true;
  shape.optimum_scale = 1.5;
  shape.rate_base = 0.2;
  shape.rate_span = 1.0;
  shape.box_unbounded_share = 0.1;
  shape.box_base = 0.3;
  shape.box_span = 2.0;
  return Problem{armpc::test::random_hard_qp(rng, nu, M, shape)};
}

// Ipopt alone, raw: tight tolerance, no polish (the polish runs the dual stage's own code).
MoveSolverOptions ipopt_raw() {
  MoveSolverOptions o = only(stage_bit(Stage::ipopt));
  o.polish = false;
  o.ipopt_tolerance = 1e-12;
  o.ipopt_max_iterations = 500;
  o.tune_heap = false;
  return o;
}

Eigen::VectorXd ipopt_answer(const Problem& p) {
  MoveSolverChain chain;
  EXPECT_EQ(chain.setup(MoveProblemDims{p.nu, p.M, 0, 0}, to_limits(p.lim), ipopt_raw()), MoveSolverError::none);
  EXPECT_EQ(chain.update_hessian(p.P), MoveSolverError::none);
  const MoveSolution& s = chain.solve(p.q, p.u_prev);
  EXPECT_EQ(s.stage, Stage::ipopt) << to_string(s.report(Stage::ipopt).status);
  return s.dU;
}

TEST(QpDual, RandomProblemsUpTo60VariablesAgreeWithIpopt) {
  std::mt19937 rng(60606u);
  const int trials = armpc::test::kSanitized ? 12 : 48;
  int binding = 0, max_active = 0, warm_saved = 0;
  for (int trial = 0; trial < trials; ++trial) {
    const int nu = 1 + trial % 4;
    const int n_target = 4 + (56 * trial) / (trials - 1);  // 4 .. 60 variables
    const int M = std::max(1, n_target / nu);
    SCOPED_TRACE("trial " + std::to_string(trial) + ", nu " + std::to_string(nu) + ", M " + std::to_string(M));
    Problem p = random_problem(rng, nu, M);

    MoveSolverChain chain;
    ASSERT_EQ(chain.setup(MoveProblemDims{nu, M, 0, 0}, to_limits(p.lim), only(stage_bit(Stage::active_set))),
              MoveSolverError::none);
    ASSERT_EQ(chain.update_hessian(p.P), MoveSolverError::none);
    const MoveSolution& s = chain.solve(p.q, p.u_prev);
    ASSERT_EQ(s.stage, Stage::active_set) << "the dual stage declined";
    EXPECT_EQ(s.status, SolveStatus::solved);
    const Eigen::VectorXd ip = ipopt_answer(p);
    EXPECT_LT((s.dU - ip).lpNorm<Eigen::Infinity>(), 1e-8);
    EXPECT_LT(qp_test::kkt_violation(p.dense(), s.dU), 1e-8);
    const int active = static_cast<int>(chain.active_set().count_active());
    binding += active > 0;
    max_active = std::max(max_active, active);

    // The next interval: a perturbed problem, warm (the shifted set) and cold (empty set).
    std::normal_distribution<double> N(0.0, 0.05);
    for (int t = 0; t < p.n(); ++t) p.q[t] *= 1.0 + N(rng);
    const int cold_iterations = [&] {
      MoveSolverOptions o = only(stage_bit(Stage::active_set));
      o.warm_start_active_set = false;
      MoveSolverChain cold;
      EXPECT_EQ(cold.setup(MoveProblemDims{nu, M, 0, 0}, to_limits(p.lim), o), MoveSolverError::none);
      EXPECT_EQ(cold.update_hessian(p.P), MoveSolverError::none);
      const MoveSolution& c = cold.solve(p.q, p.u_prev);
      EXPECT_EQ(c.stage, Stage::active_set);
      return c.report(Stage::active_set).iterations;
    }();
    const MoveSolution& w = chain.solve(p.q, p.u_prev);
    ASSERT_EQ(w.stage, Stage::active_set) << "the warm-started dual stage declined";
    EXPECT_LT((w.dU - ipopt_answer(p)).lpNorm<Eigen::Infinity>(), 1e-8);
    EXPECT_LT(qp_test::kkt_violation(p.dense(), w.dU), 1e-8);
    warm_saved += w.report(Stage::active_set).iterations < cold_iterations;
  }
  EXPECT_GE(binding, trials * 9 / 10) << "most problems must have binding limits";
  EXPECT_GE(max_active, 20);
  std::printf(
      "[ qp ] %d of %d problems binding, max %d active rows; the warm start took fewer "
      "iterations than the cold one on %d\n",
      binding, trials, max_active, warm_saved);
}

// The termination proof's bound: every full step raises the dual objective strictly, so the
// working sets at the ends of the major iterations are distinct subsets of the rows with a
// side each and at most nx rows; each major iteration is one full step plus at most nx
// partial steps (each drops a row). Iterations <= 1 + (nx + 1) * sum_{k<=nx} C(rows, k) 2^k.
double iteration_bound(int rows, int nx) {
  double sets = 0.0, binom = 1.0;
  for (int k = 0; k <= std::min(rows, nx); ++k) {
    sets += binom * std::pow(2.0, k);
    binom = binom * (rows - k) / (k + 1);
  }
  return 1.0 + (nx + 1) * sets;
}

TEST(QpDual, DegenerateProblemsTerminateWithinTheBound) {
  // Three families, 60 problems each, n <= 6 (the enumeration is exhaustive):
  //  redundant: u_prev at u_max and du_max = 0 on an input, so its rate rows and absolute
  //             rows coincide at the optimum (many more rows at their bound than needed);
  //  weakly active: the unconstrained optimum placed exactly on a bound (multiplier zero);
  //  ties: P = I and equal targets, so several rows are violated by exactly the same amount.
  std::mt19937 rng(31337u);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  int worst = 0;
  for (int family = 0; family < 3; ++family)
    for (int trial = 0; trial < 60; ++trial) {
      SCOPED_TRACE("family " + std::to_string(family) + ", trial " + std::to_string(trial));
      const int nu = 1 + trial % 2, M = 1 + trial % 3;
      Problem p = random_problem(rng, nu, M);
      if (family == 0) {
        p.lim.u_max[0] = p.u_prev[0];
        p.lim.du_max[0] = 0.0;
        p.q.setConstant(-3.0);  // pushes every move up against the coinciding rows
      } else if (family == 1) {
        Eigen::VectorXd x_star = Eigen::VectorXd::Zero(p.n());
        x_star[0] = p.lim.du_max[0];  // exactly on the rate limit
        if (p.n() > 1) x_star[1] = 0.5 * p.lim.du_min[1 % nu];
        p.q = -p.P * x_star;
      } else {
        p.P = Eigen::MatrixXd::Identity(p.n(), p.n());
        for (int i = 0; i < nu; ++i) {
          p.lim.du_max[i] = 0.3;
          p.lim.du_min[i] = -0.3;
          p.lim.u_max[i] = p.u_prev[i] + 0.6;
        }
        p.q.setConstant(U(rng) < 0.5 ? -1.0 : 1.0);
      }
      const qp_test::Reference ref = qp_test::Enumerator(p.dense()).solve();
      ASSERT_TRUE(ref.found);
      for (const bool warm : {false, true}) {
        MoveSolverOptions o = only(stage_bit(Stage::active_set));
        o.warm_start_active_set = warm;
        o.active_set_max_iterations = 100000;
        MoveSolverChain chain;
        ASSERT_EQ(chain.setup(MoveProblemDims{nu, M, 0, 0}, to_limits(p.lim), o), MoveSolverError::none);
        ASSERT_EQ(chain.update_hessian(p.P), MoveSolverError::none);
        if (warm) {
          // A deliberately poor start: every rate row at its upper bound.
          armpc::qp::ActiveSet g = chain.make_active_set();
          for (int t = 0; t < p.n(); ++t) g.side[t] = armpc::qp::kAtUpper;
          ASSERT_EQ(chain.seed_active_set(g), MoveSolverError::none);
        }
        const MoveSolution& s = chain.solve(p.q, p.u_prev);
        ASSERT_EQ(s.stage, Stage::active_set) << "declined (warm " << warm << ")";
        EXPECT_LT((s.dU - ref.x).lpNorm<Eigen::Infinity>(), 1e-9);
        const int it = s.report(Stage::active_set).iterations;
        // rows: the chain's rate rows and absolute rows of blocks 1.. (block 0's is merged).
        EXPECT_LE(it, iteration_bound(2 * p.n() - nu, p.n()));
        // And a regression guard far below it: these small problems need a handful of
        // changes; a stage that wandered or cycled (and was rescued by the cap) would not.
        EXPECT_LE(it, 1 + 4 * (2 * p.n()));
        worst = std::max(worst, it);
      }
    }
  std::printf("[ qp ] degenerate problems: at most %d iterations\n", worst);
}

}  // namespace
