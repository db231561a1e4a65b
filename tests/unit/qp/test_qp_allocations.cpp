// "Setup allocates, step does not" (docs/design.md section 8): after setup and a warm-up, solves answered
// by the shortcut or the active-set stage make no heap allocation.
//
// Counting: tests/support/allocation_counter.hpp (malloc and operator new; operator new only
// under ASan).
#include "core/qp/move_solver_chain.hpp"
#include "support/allocation_counter.hpp"
#include "unit/qp/qp_reference.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <functional>
#include <cstdlib>
#include <new>
#include <random>

namespace {

using namespace armpc::qp;

long count_during(const std::function<void()>& body) {
  armpc::test::CountAllocations counter;
  body();
  return counter.count();
}

TEST(QpAllocations, CounterSeesAllocations) {
  // The counter itself must work, or zero below proves nothing.
  const long n = count_during([] {
    auto* p = new int(3);
    delete p;
    Eigen::VectorXd v(50);  // Eigen: malloc (counted only outside ASan builds)
    v.setZero();
  });
  EXPECT_GE(n, armpc::test::counts_malloc() ? 2 : 1);
}

TEST(QpAllocations, ShortcutAndActiveSetSolvesDoNotAllocate) {
  const int nu = 2, M = 5, ny = 2, N2 = 4;
  const MoveProblemDims dims{nu, M, ny * N2, ny};
  std::mt19937 rng(5u);
  const Eigen::MatrixXd P = qp_test::random_spd(rng, nu * M);
  Eigen::MatrixXd Gy(ny * N2, nu * M);
  std::normal_distribution<double> N(0.0, 0.3);
  for (int r = 0; r < Gy.rows(); ++r)
    for (int col = 0; col < Gy.cols(); ++col) Gy(r, col) = N(rng);
  MoveLimits l = MoveLimits::unbounded(dims);
  l.du_min.setConstant(-0.2);
  l.du_max.setConstant(0.2);
  l.u_min.setConstant(-1.0);
  l.u_max.setConstant(1.0);
  l.y_min.setConstant(-50.0);  // loose soft limits: inactive, but the rows are in the problem
  l.y_max.setConstant(50.0);
  MoveSolverChain chain;
  ASSERT_EQ(chain.setup(dims, l), MoveSolverError::none);
  ASSERT_EQ(chain.update_hessian(P), MoveSolverError::none);
  ASSERT_EQ(chain.set_soft_output_matrix(Gy), MoveSolverError::none);

  const Eigen::VectorXd u = Eigen::VectorXd::Zero(nu);
  const Eigen::VectorXd f = Eigen::VectorXd::Zero(ny * N2);
  Eigen::VectorXd x_small = Eigen::VectorXd::Constant(nu * M, 0.01);
  const Eigen::VectorXd q_free = -P * x_small;  // unconstrained optimum feasible
  Eigen::VectorXd x_big = Eigen::VectorXd::Zero(nu * M);
  x_big[0] = 2.0;
  x_big[3] = -1.5;
  const Eigen::VectorXd q_bound = -P * x_big;  // rate limits bind

  // Warm up both paths.
  for (int k = 0; k < 3; ++k) {
    chain.solve(q_free, u, f);
    chain.solve(q_bound, u, f);
  }
  int shortcut = 0, active = 0;
  const long n_short = count_during([&] {
    for (int k = 0; k < 50; ++k) shortcut += chain.solve(q_free, u, f).stage == Stage::shortcut;
  });
  EXPECT_EQ(shortcut, 50);
  EXPECT_EQ(n_short, 0);
  chain.solve(q_bound, u, f);  // the last answer was a shortcut: give the active set its guess
  const long n_active = count_during([&] {
    for (int k = 0; k < 50; ++k) active += chain.solve(q_bound, u, f).stage == Stage::active_set;
  });
  EXPECT_EQ(active, 50);
  EXPECT_EQ(n_active, 0);
}

// Hard rows only (the recorded closed loops' class): shortcut, one-row and many-row active-set
// answers, untimed (the default) and as the service runs the chain (timed, with a budget).
TEST(QpAllocations, HardRowSolvesDoNotAllocateTimedOrNot) {
  const int nu = 2, M = 10;
  const MoveProblemDims dims{nu, M, 0, 0};
  std::mt19937 rng(11u);
  const Eigen::MatrixXd P = qp_test::random_spd(rng, nu * M);
  MoveLimits l = MoveLimits::unbounded(dims);
  l.du_min.setConstant(-0.2);
  l.du_max.setConstant(0.2);
  l.u_min.setConstant(-0.5);
  l.u_max.setConstant(0.5);
  const Eigen::VectorXd u = Eigen::VectorXd::Zero(nu);
  const Eigen::VectorXd q_free = -P * Eigen::VectorXd::Constant(nu * M, 0.01);
  Eigen::VectorXd x_one = Eigen::VectorXd::Zero(nu * M);
  x_one[0] = 0.5;  // one rate row binds
  const Eigen::VectorXd q_one = -P * x_one;
  const Eigen::VectorXd q_many = -P * Eigen::VectorXd::Constant(nu * M, 0.3);  // rates and |u|
  for (const bool timed : {false, true}) {
    SCOPED_TRACE(timed ? "timed, with a budget" : "untimed");
    armpc::qp::MoveSolverOptions o;
    o.measure_time = timed;
    o.time_budget_ns = timed ? 500000000 : 0;
    MoveSolverChain chain;
    ASSERT_EQ(chain.setup(dims, l, o), MoveSolverError::none);
    ASSERT_EQ(chain.update_hessian(P), MoveSolverError::none);
    for (int k = 0; k < 3; ++k)
      for (const Eigen::VectorXd* q : {&q_free, &q_one, &q_many}) chain.solve(*q, u);
    int shortcut = 0, active = 0;
    const long n = count_during([&] {
      for (int k = 0; k < 20; ++k) {
        shortcut += chain.solve(q_free, u).stage == Stage::shortcut;
        active += chain.solve(q_one, u).stage == Stage::active_set;
        active += chain.solve(q_many, u).stage == Stage::active_set;
      }
    });
    EXPECT_EQ(shortcut, 20);
    EXPECT_EQ(active, 40);
    EXPECT_EQ(n, 0);
  }
}

}  // namespace
