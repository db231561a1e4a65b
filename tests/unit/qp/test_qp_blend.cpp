// Alpha blending under constraints (docs/design.md section 4 "Alpha"): the blend of two (three) constrained
// optima with the same limits satisfies every limit, also when the horizons differ.
#include "core/qp/blend.hpp"
#include "core/qp/move_solver_chain.hpp"
#include "unit/qp/chain_test_support.hpp"
#include "unit/qp/qp_reference.hpp"

#include <gtest/gtest.h>

#include <random>

namespace {

using namespace armpc::qp;

struct Controller {
  MoveSolverChain chain;
  Eigen::MatrixXd P;
  Eigen::VectorXd q;
};

TEST(QpBlend, BlendOfConstrainedControllersSatisfiesEveryLimit) {
  std::mt19937 rng(314159u);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  std::normal_distribution<double> N(0.0, 1.0);
  int binding_pairs = 0;
  for (int trial = 0; trial < 200; ++trial) {
    SCOPED_TRACE("trial " + std::to_string(trial));
    const int nu = 1 + static_cast<int>(U(rng) * 3.0) % 3;
    const int M0 = 1 + static_cast<int>(U(rng) * 5.0) % 5;
    const int M1 = 1 + static_cast<int>(U(rng) * 6.0) % 6;  // horizons may differ
    qp_test::Limits lim;
    lim.du_min.resize(nu);
    lim.du_max.resize(nu);
    lim.u_min.resize(nu);
    lim.u_max.resize(nu);
    Eigen::VectorXd u_prev(nu);
    for (int i = 0; i < nu; ++i) {
      u_prev[i] = 2.0 * U(rng) - 1.0;
      lim.du_min[i] = -(0.1 + U(rng));
      lim.du_max[i] = 0.1 + U(rng);
      lim.u_min[i] = u_prev[i] - (0.1 + 1.5 * U(rng));
      lim.u_max[i] = u_prev[i] + (0.1 + 1.5 * U(rng));
    }
    Controller c[2];
    const int Ms[2] = {M0, M1};
    Eigen::VectorXd plan[2];
    bool binding = true;
    for (int a = 0; a < 2; ++a) {
      const MoveProblemDims d{nu, Ms[a], 0, 0};
      const MoveLimits l = qp_test::to_limits(d, lim);
      ASSERT_EQ(c[a].chain.setup(d, l), MoveSolverError::none);
      c[a].P = qp_test::random_spd(rng, nu * Ms[a]);
      Eigen::VectorXd x_star(nu * Ms[a]);
      for (int t = 0; t < x_star.size(); ++t) x_star[t] = 1.5 * N(rng);
      c[a].q = -c[a].P * x_star;
      ASSERT_EQ(c[a].chain.update_hessian(c[a].P), MoveSolverError::none);
      const auto& s = c[a].chain.solve(c[a].q, u_prev);
      ASSERT_EQ(s.status, SolveStatus::solved);
      binding = binding && s.stage != armpc::qp::Stage::shortcut;
      plan[a] = s.dU;
      ASSERT_TRUE(qp_test::within_limits(plan[a], u_prev, lim, nu, 1e-12));
    }
    binding_pairs += binding ? 1 : 0;
    const int M = std::max(M0, M1);
    Eigen::VectorXd out(nu * M);
    for (int g = 0; g <= 20; ++g) {
      const double alpha = g / 20.0;
      ASSERT_TRUE(armpc::qp::blend_moves(plan[0], plan[1], alpha, nu, out));
      // Independent check of the padded blend and of every limit over the longer horizon.
      for (int t = 0; t < nu * M; ++t) {
        const double a0 = t < plan[0].size() ? plan[0][t] : 0.0;
        const double a1 = t < plan[1].size() ? plan[1][t] : 0.0;
        EXPECT_NEAR(out[t], (1.0 - alpha) * a0 + alpha * a1, 1e-15);
      }
      EXPECT_TRUE(qp_test::within_limits(out, u_prev, lim, nu, 1e-12)) << "alpha " << alpha;
    }
    // The ends reproduce the plans.
    ASSERT_TRUE(armpc::qp::blend_moves(plan[0], plan[1], 0.0, nu, out));
    EXPECT_EQ(out.head(plan[0].size()), plan[0]);
    ASSERT_TRUE(armpc::qp::blend_moves(plan[0], plan[1], 1.0, nu, out));
    EXPECT_EQ(out.head(plan[1].size()), plan[1]);
  }
  EXPECT_GE(binding_pairs, 100) << "most pairs must have both controllers constrained";
}

TEST(QpBlend, ThreeControllerSurfaceIsFeasibleAndHasTheRightCorners) {
  std::mt19937 rng(2718u);
  std::normal_distribution<double> N(0.0, 1.0);
  const int nu = 2;
  const int Ms[3] = {1, 1, 2};  // thesis example 11.4: C1 M=1, C2 M=1 (fail-safe), C3 M=2
  qp_test::Limits lim;
  lim.du_min = Eigen::Vector2d(-0.3, -0.4);
  lim.du_max = Eigen::Vector2d(0.3, 0.2);
  lim.u_min = Eigen::Vector2d(-0.5, -0.5);
  lim.u_max = Eigen::Vector2d(0.4, 0.5);
  const Eigen::VectorXd u_prev = Eigen::Vector2d(0.2, -0.3);
  Eigen::VectorXd plan[3];
  for (int a = 0; a < 3; ++a) {
    MoveSolverChain chain;
    const MoveProblemDims d{nu, Ms[a], 0, 0};
    const MoveLimits l = qp_test::to_limits(d, lim);
    ASSERT_EQ(chain.setup(d, l), MoveSolverError::none);
    const Eigen::MatrixXd P = qp_test::random_spd(rng, nu * Ms[a]);
    Eigen::VectorXd x_star(nu * Ms[a]);
    for (int t = 0; t < x_star.size(); ++t) x_star[t] = N(rng);
    ASSERT_EQ(chain.update_hessian(P), MoveSolverError::none);
    plan[a] = chain.solve(-P * x_star, u_prev).dU;
  }
  Eigen::VectorXd out(nu * 2);
  for (int g1 = 0; g1 <= 10; ++g1)
    for (int g = 0; g <= 10; ++g) {
      ASSERT_TRUE(armpc::qp::blend_surface(plan[0], plan[1], plan[2], g1 / 10.0, g / 10.0, nu, out));
      EXPECT_TRUE(qp_test::within_limits(out, u_prev, lim, nu, 1e-12));
    }
  // alpha = 0: the fail-safe C2 (padded), whatever alpha1.
  ASSERT_TRUE(armpc::qp::blend_surface(plan[0], plan[1], plan[2], 0.7, 0.0, nu, out));
  EXPECT_EQ(out.head(2), plan[1]);
  EXPECT_EQ(out.tail(2), Eigen::Vector2d::Zero());
  // alpha = 1, alpha1 = 1: C3.
  ASSERT_TRUE(armpc::qp::blend_surface(plan[0], plan[1], plan[2], 1.0, 1.0, nu, out));
  EXPECT_EQ(out, plan[2]);
}

TEST(QpBlend, RejectsBadArguments) {
  const Eigen::VectorXd a = Eigen::VectorXd::Ones(4), b = Eigen::VectorXd::Ones(6);
  Eigen::VectorXd out(6);
  EXPECT_FALSE(armpc::qp::blend_moves(a, b, 1.5, 2, out));
  EXPECT_FALSE(armpc::qp::blend_moves(a, b, std::nan(""), 2, out));
  EXPECT_FALSE(armpc::qp::blend_moves(a, b, 0.5, 4, out));  // 6 is not a multiple of 4
  Eigen::VectorXd short_out(4);
  EXPECT_FALSE(armpc::qp::blend_moves(a, b, 0.5, 2, short_out));
  EXPECT_TRUE(armpc::qp::blend_moves(a, b, 0.5, 2, out));
  EXPECT_EQ(armpc::qp::blend_moves(a, b, 0.25, 2).size(), 6);
  EXPECT_EQ(armpc::qp::blend_moves(a, b, -0.25, 2).size(), 0);
}

}  // namespace
