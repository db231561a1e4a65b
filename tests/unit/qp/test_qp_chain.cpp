// Every stage of the move-problem chain against an exhaustive active-set enumeration
// (tests/unit/qp/qp_reference.hpp) on 500 random feasible problems, and the shortcut /
// active-set stages declining wrong guesses.
#include "core/qp/move_solver_chain.hpp"
#include "core/qp/qp_backends.hpp"
#include "support/random_qp.hpp"
#include "support/sanitizer.hpp"
#include "unit/qp/chain_test_support.hpp"
#include "unit/qp/qp_reference.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <random>
#include <thread>
#include <vector>

namespace {

using namespace armpc::qp;
using qp_test::kInf;
using qp_test::only;
using qp_test::to_limits;

using RandomProblem = armpc::test::RandomHardQp;

// Up to 6 variables (the enumeration is exhaustive); a quarter with an optimum so small that no
// limit binds; about one limit in seven open.
RandomProblem make_problem(std::mt19937& rng) {
  std::uniform_int_distribution<int> nu_d(1, 3);
  const int nu = nu_d(rng);
  std::uniform_int_distribution<int> M_d(1, std::min(8, 6 / nu));
  const int M = M_d(rng);
  armpc::test::RandomHardQpShape shape;
  shape.small_optimum_share = 0.25;
  shape.small_scale = 0.05;
  shape.optimum_scale = 1.2;
  shape.rate_unbounded_share = 0.15;
  shape.rate_base = 0.3;
  shape.rate_span = 1.2;
  shape.box_unbounded_share = 0.15;
  shape.box_base = 0.2;
  shape.box_span = 2.8;
  return armpc::test::random_hard_qp(rng, nu, M, shape);
}

// only() with every stage timed (MoveSolverOptions::measure_time): the test prints stage times.
MoveSolverOptions timed_only(std::uint32_t stages) {
  MoveSolverOptions o = only(stages);
  o.measure_time = true;
  return o;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

TEST(QpChain, EveryStageMatchesExhaustiveEnumerationOn500RandomProblems) {
  std::mt19937 rng(20240611u);
  int constrained = 0, unconstrained = 0, active_from_empty = 0;
  std::vector<double> t_short, t_active, t_ipopt, t_nlopt;
  long max_active = 0;
  // Sanitized builds run the first 100 problems (same seed): the memory checks need no more.
  const int trials = armpc::test::kSanitized ? 100 : 500;
  for (int trial = 0; trial < trials; ++trial) {
    SCOPED_TRACE("trial " + std::to_string(trial));
    const RandomProblem p = make_problem(rng);
    const int n = p.nu * p.M;
    const qp_test::DenseProblem dense = qp_test::hard_problem(p.P, p.q, p.lim, p.u_prev, p.nu, p.M);
    const qp_test::Reference ref = qp_test::Enumerator(dense).solve();
    ASSERT_TRUE(ref.found) << "the reference found no KKT point";
    ASSERT_TRUE(qp_test::within_limits(ref.x, p.u_prev, p.lim, p.nu, 1e-9));
    const bool binding = !ref.rows.empty();
    (binding ? constrained : unconstrained)++;
    max_active = std::max<long>(max_active, static_cast<long>(ref.rows.size()));

    MoveSolverChain chain;
    ASSERT_EQ(chain.setup(MoveProblemDims{p.nu, p.M, 0, 0}, to_limits(p.lim)), MoveSolverError::none);
    ASSERT_EQ(chain.update_hessian(p.P), MoveSolverError::none);

    // Default chain, empty guess.
    {
      const MoveSolution& s = chain.solve(p.q, p.u_prev);
      ASSERT_EQ(s.status, SolveStatus::solved) << to_string(s.stage);
      EXPECT_LT((s.dU - ref.x).lpNorm<Eigen::Infinity>(), 1e-8) << to_string(s.stage);
      EXPECT_LT(s.report(s.stage).kkt_residual, 1e-9);
      if (s.stage == Stage::active_set) ++active_from_empty;
    }
    // Shortcut alone: accepted exactly when no constraint binds at the optimum.
    {
      ASSERT_EQ(chain.update_options(timed_only(stage_bit(Stage::shortcut))), MoveSolverError::none);
      const MoveSolution& s = chain.solve(p.q, p.u_prev);
      const bool took = s.stage == Stage::shortcut;
      if (!binding) {
        EXPECT_TRUE(took);
      } else {
        // A binding row may still be exactly weakly active (multiplier 0); then the
        // unconstrained optimum is feasible. Otherwise the shortcut must decline.
        const Eigen::VectorXd x_unc = p.P.llt().solve(-p.q);
        if (!qp_test::within_limits(x_unc, p.u_prev, p.lim, p.nu, 1e-9)) {
          EXPECT_FALSE(took);
          EXPECT_EQ(s.report(Stage::shortcut).status, SolveStatus::declined);
          EXPECT_EQ(s.status, SolveStatus::fallback);
        }
      }
      if (took) {
        EXPECT_LT((s.dU - ref.x).lpNorm<Eigen::Infinity>(), 1e-8);
        EXPECT_LT(s.report(Stage::shortcut).kkt_residual, 1e-9);
        t_short.push_back(static_cast<double>(s.report(Stage::shortcut).time_ns));
      }
    }
    // Active set alone, seeded with the reference's active set: certified in one KKT solve.
    {
      MoveSolverOptions o = timed_only(stage_bit(Stage::active_set));
      o.active_set_max_iterations = 1;
      ASSERT_EQ(chain.update_options(o), MoveSolverError::none);
      ActiveSet g = chain.make_active_set();
      for (std::size_t t = 0; t < ref.rows.size(); ++t) g.side[ref.rows[t]] = ref.sides[t];
      ASSERT_EQ(chain.seed_active_set(g), MoveSolverError::none);
      const MoveSolution& s = chain.solve(p.q, p.u_prev);
      ASSERT_EQ(s.stage, Stage::active_set);
      EXPECT_EQ(s.status, SolveStatus::solved);
      EXPECT_EQ(s.report(Stage::active_set).iterations, 1);
      EXPECT_LT((s.dU - ref.x).lpNorm<Eigen::Infinity>(), 1e-8);
      EXPECT_LT(s.report(Stage::active_set).kkt_residual, 1e-9);
      t_active.push_back(static_cast<double>(s.report(Stage::active_set).time_ns));
    }
    // Ipopt alone, then NLopt alone (each after its polish).
    for (const auto& [stage, times] :
         {std::pair<Stage, std::vector<double>*>{Stage::ipopt, &t_ipopt}, {Stage::nlopt, &t_nlopt}}) {
      ASSERT_EQ(chain.update_options(timed_only(stage_bit(stage))), MoveSolverError::none);
      chain.reset_active_set();
      const MoveSolution& s = chain.solve(p.q, p.u_prev);
      ASSERT_EQ(s.stage, stage) << to_string(s.report(stage).status);
      EXPECT_EQ(s.status, SolveStatus::solved);
      EXPECT_LT((s.dU - ref.x).lpNorm<Eigen::Infinity>(), 1e-8);
      EXPECT_LT(s.report(stage).kkt_residual, 1e-9);
      times->push_back(static_cast<double>(s.report(stage).time_ns));
    }
    (void)n;
  }
  // The sample must exercise both regimes, or the test proves little.
  EXPECT_GE(constrained, trials * 2 / 5);
  EXPECT_GE(unconstrained, trials / 10);
  std::printf(
      "[ qp ] problems: %d constrained, %d unconstrained, max active %ld; "
      "active set from empty answered %d\n",
      constrained, unconstrained, max_active, active_from_empty);
  std::printf(
      "[ qp ] median stage time (ns, n<=6, unoptimised by warm state): shortcut %.0f, "
      "active_set %.0f, ipopt %.0f, nlopt %.0f\n",
      median(t_short), median(t_active), median(t_ipopt), median(t_nlopt));
}

// nu = 1, M = 2, P = I, q = (-5, 0): unconstrained (5, 0); with du_max = 1 the optimum is
// (1, 0) with the rate row of block 0 active (multiplier 4 > 0).
struct TinyProblem {
  MoveSolverChain chain;
  Eigen::VectorXd q = Eigen::Vector2d(-5.0, 0.0);
  Eigen::VectorXd u_prev = Eigen::VectorXd::Zero(1);
  TinyProblem(const MoveSolverOptions& o) {
    MoveLimits l = MoveLimits::unbounded(MoveProblemDims{1, 2, 0, 0});
    l.du_min[0] = -1.0;
    l.du_max[0] = 1.0;
    EXPECT_EQ(chain.setup(MoveProblemDims{1, 2, 0, 0}, l, o), MoveSolverError::none);
    EXPECT_EQ(chain.update_hessian(Eigen::Matrix2d::Identity()), MoveSolverError::none);
  }
};

TEST(QpChain, ConsecutiveWarmSolvesOfOneChainMatchEnumeration) {
  // One chain for a whole receding-horizon walk, as a controller uses it: each solve starts
  // from the last one's working set shifted, and its factor (and, up to 10 variables, the
  // inverse of its triangle) is reused for the rows the two sets share in order, cut where
  // they differ and extended from there. A full, random P couples every row with every other,
  // so a stale column anywhere shows as a wrong answer. Every interval against the exhaustive
  // enumeration.
  std::mt19937 rng(4242u);
  std::normal_distribution<double> N(0.0, 1.0);
  int warm_first_try = 0, with_changes = 0, intervals = 0;
  // Sanitized builds walk 15 intervals per shape (the memory checks need no more).
  const int steps = armpc::test::kSanitized ? 15 : 40;
  for (const auto& [nu, M] : {std::pair<int, int>{1, 5}, {2, 2}, {1, 4}}) {
    SCOPED_TRACE("nu " + std::to_string(nu) + ", M " + std::to_string(M));
    const int n = nu * M;
    const Eigen::MatrixXd P = armpc::test::random_spd(rng, n);
    qp_test::Limits lim;
    lim.du_min = Eigen::VectorXd::Constant(nu, -0.3);
    lim.du_max = Eigen::VectorXd::Constant(nu, 0.3);
    lim.u_min = Eigen::VectorXd::Constant(nu, -0.8);
    lim.u_max = Eigen::VectorXd::Constant(nu, 0.8);
    MoveSolverChain chain;
    ASSERT_EQ(chain.setup(MoveProblemDims{nu, M, 0, 0}, to_limits(lim)), MoveSolverError::none);
    ASSERT_EQ(chain.update_hessian(P), MoveSolverError::none);
    Eigen::VectorXd u_prev = Eigen::VectorXd::Zero(nu);
    Eigen::VectorXd target = Eigen::VectorXd::Zero(n);
    // A receding horizon: interval k wants the plan plan[k..k+M-1] (piecewise constant over 12
    // intervals, often beyond the limits), so the optimal set moves one block per interval
    // with stretches where it repeats and changes between them.
    std::vector<double> plan(static_cast<std::size_t>((steps + M) * nu));
    for (std::size_t t = 0; t < plan.size(); t += 12 * nu) {
      Eigen::VectorXd level(nu);
      for (int i = 0; i < nu; ++i) level[i] = 0.8 * N(rng);
      for (std::size_t j = t; j < std::min(plan.size(), t + 12 * nu); ++j) plan[j] = level[static_cast<int>(j % nu)];
    }
    for (int k = 0; k < steps; ++k) {
      SCOPED_TRACE("interval " + std::to_string(k));
      for (int t = 0; t < n; ++t) target[t] = plan[static_cast<std::size_t>(k * nu + t)];
      const Eigen::VectorXd q = -P * target;
      const qp_test::Reference ref = qp_test::Enumerator(qp_test::hard_problem(P, q, lim, u_prev, nu, M)).solve();
      ASSERT_TRUE(ref.found);
      const MoveSolution& s = chain.solve(q, u_prev);
      ASSERT_EQ(s.status, SolveStatus::solved) << to_string(s.stage);
      // Answered by the exact stages: a dual stage that declined on a stale factor would be
      // rescued by Ipopt and hide here.
      EXPECT_TRUE(s.stage == Stage::shortcut || s.stage == Stage::active_set) << to_string(s.stage);
      EXPECT_LT((s.dU - ref.x).lpNorm<Eigen::Infinity>(), 1e-9) << to_string(s.stage);
      EXPECT_LT(s.report(s.stage).kkt_residual, 1e-9);
      ++intervals;
      if (s.stage == Stage::active_set) {
        if (s.report(Stage::active_set).iterations == 1) ++warm_first_try;
        else ++with_changes;
      }
      u_prev += s.dU.head(nu);
    }
  }
  // Both kinds ran: guesses certified as they were (the whole factor reused) and guesses
  // that added or dropped rows (a cut factor, extended and updated). With a full P the
  // optimal set rarely just shifts, so the first kind is the rare one.
  // The counts are the full walk's (40 intervals a shape); a sanitized build's 15 a shape ran
  // into none of the rare kind, and its check is the answers themselves.
  if (!armpc::test::kSanitized) {
    EXPECT_GE(warm_first_try, 4);
  }
  EXPECT_GE(with_changes, intervals / 2);
  std::printf("[ qp ] warm walk: %d intervals, %d certified on the shifted guess, %d with changes\n", intervals,
              warm_first_try, with_changes);
}

TEST(QpChain, ShortcutDeclinesInfeasibleUnconstrainedOptimum) {
  TinyProblem t(only(stage_bit(Stage::shortcut)));
  const MoveSolution& s = t.chain.solve(t.q, t.u_prev);
  EXPECT_TRUE(s.report(Stage::shortcut).ran);
  EXPECT_FALSE(s.report(Stage::shortcut).accepted);
  EXPECT_EQ(s.report(Stage::shortcut).status, SolveStatus::declined);
  EXPECT_EQ(s.stage, Stage::clip);
  EXPECT_EQ(s.status, SolveStatus::fallback);
  // The clip of (5, 0) to |du| <= 1 is (1, 0), here also the optimum.
  EXPECT_DOUBLE_EQ(s.dU[0], 1.0);
  EXPECT_DOUBLE_EQ(s.dU[1], 0.0);
}

// measure_time off (the default): no time is reported, with or without a time budget (the
// budget reads the clock for itself); on: the solve and every stage that ran are timed.
TEST(QpChain, TimesAreReportedOnlyWhenMeasured) {
  for (const std::int64_t budget : {std::int64_t{0}, std::int64_t{1000000000}}) {
    MoveSolverOptions o;
    o.time_budget_ns = budget;
    TinyProblem untimed(o);
    const MoveSolution& s = untimed.chain.solve(untimed.q, untimed.u_prev);
    EXPECT_EQ(s.stage, Stage::active_set);
    EXPECT_EQ(s.time_ns, 0);
    for (const auto& r : s.stages) EXPECT_EQ(r.time_ns, 0);
    o.measure_time = true;
    TinyProblem timed(o);
    const MoveSolution& st = timed.chain.solve(timed.q, timed.u_prev);
    EXPECT_EQ(st.stage, Stage::active_set);
    EXPECT_GT(st.time_ns, 0);
    EXPECT_GT(st.report(Stage::shortcut).time_ns, 0);
    EXPECT_GT(st.report(Stage::active_set).time_ns, 0);
    EXPECT_LE(st.report(Stage::shortcut).time_ns + st.report(Stage::active_set).time_ns, st.time_ns);
  }
}

TEST(QpChain, ActiveSetDeclinesWrongGuesses) {
  MoveSolverOptions o = only(stage_bit(Stage::active_set));
  o.active_set_max_iterations = 1;  // certify the guess only
  TinyProblem t(o);
  // Wrong: rate row of block 1 at its upper bound -> du(1) = 1, multiplier -1 (wrong sign).
  ActiveSet g = t.chain.make_active_set();
  g.side[g.rate(0, 0)] = armpc::qp::kAtUpper;
  g.side[g.rate(1, 0)] = armpc::qp::kAtUpper;
  ASSERT_EQ(t.chain.seed_active_set(g), MoveSolverError::none);
  const MoveSolution& s1 = t.chain.solve(t.q, t.u_prev);
  EXPECT_EQ(s1.report(Stage::active_set).status, SolveStatus::declined);
  EXPECT_EQ(s1.stage, Stage::clip);
  // Wrong: empty guess -> (5, 0) violates du_max.
  t.chain.reset_active_set();
  ActiveSet empty = t.chain.make_active_set();
  ASSERT_EQ(t.chain.seed_active_set(empty), MoveSolverError::none);
  const MoveSolution& s2 = t.chain.solve(t.q, t.u_prev);
  EXPECT_EQ(s2.report(Stage::active_set).status, SolveStatus::declined);
  // Wrong side: rate row of block 0 at its LOWER bound -> du(0) = -1, multiplier 6 wrong sign.
  ActiveSet lower = t.chain.make_active_set();
  lower.side[lower.rate(0, 0)] = armpc::qp::kAtLower;
  ASSERT_EQ(t.chain.seed_active_set(lower), MoveSolverError::none);
  const MoveSolution& s3 = t.chain.solve(t.q, t.u_prev);
  EXPECT_EQ(s3.report(Stage::active_set).status, SolveStatus::declined);
  // Right guess: accepted, exact.
  ActiveSet right = t.chain.make_active_set();
  right.side[right.rate(0, 0)] = armpc::qp::kAtUpper;
  ASSERT_EQ(t.chain.seed_active_set(right), MoveSolverError::none);
  const MoveSolution& s4 = t.chain.solve(t.q, t.u_prev);
  ASSERT_EQ(s4.stage, Stage::active_set);
  EXPECT_NEAR(s4.dU[0], 1.0, 1e-14);
  EXPECT_NEAR(s4.dU[1], 0.0, 1e-14);
  // With a few iterations the wrong guess is repaired (drop the wrong-sign row).
  MoveSolverOptions o8 = o;
  o8.active_set_max_iterations = 4;
  ASSERT_EQ(t.chain.update_options(o8), MoveSolverError::none);
  ASSERT_EQ(t.chain.seed_active_set(g), MoveSolverError::none);
  const MoveSolution& s5 = t.chain.solve(t.q, t.u_prev);
  ASSERT_EQ(s5.stage, Stage::active_set);
  EXPECT_EQ(s5.report(Stage::active_set).iterations, 2);
  EXPECT_NEAR(s5.dU[0], 1.0, 1e-14);
  EXPECT_NEAR(s5.dU[1], 0.0, 1e-14);
}

TEST(QpChain, ShiftedActiveSetAnswersAClosedLoopSequence) {
  // A receding-horizon sequence whose optimal plan moves one block per interval: P diagonal,
  // rate limits only, so the optimum is the unconstrained target clipped entry by entry and
  // its active set at interval k+1 is the one of interval k shifted by one block. After the
  // first interval the shifted guess must be certified in one KKT solve.
  const int nu = 2, M = 4, steps = 30;
  std::mt19937 rng(7u);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  Eigen::VectorXd pdiag(nu * M);
  for (int t = 0; t < nu * M; ++t) pdiag[t] = 0.5 + U(rng);
  const Eigen::MatrixXd P = pdiag.asDiagonal();
  std::vector<double> target((steps + M + 1) * nu);
  for (double& v : target) v = (U(rng) < 0.5 ? -1.0 : 1.0) * (U(rng) < 0.5 ? 0.1 : 0.6);
  MoveLimits l = MoveLimits::unbounded(MoveProblemDims{nu, M, 0, 0});
  l.du_min.setConstant(-0.3);
  l.du_max.setConstant(0.3);
  MoveSolverChain chain;
  ASSERT_EQ(chain.setup(MoveProblemDims{nu, M, 0, 0}, l), MoveSolverError::none);
  ASSERT_EQ(chain.update_hessian(P), MoveSolverError::none);
  const Eigen::VectorXd u = Eigen::VectorXd::Zero(nu);
  // The last block is new every interval and the shifted guess gives it the previous last
  // block's rows: each of its rows that binds now and not then costs one more KKT solve (an
  // add), one that bound then and not now one (a drop), a change of side two.
  auto side_of = [](double wanted) { return wanted > 0.3 ? 1 : (wanted < -0.3 ? -1 : 0); };
  int constrained = 0, first_try = 0;
  for (int k = 0; k < steps; ++k) {
    SCOPED_TRACE("interval " + std::to_string(k));
    Eigen::VectorXd x_star(nu * M), expect(nu * M);
    for (int t = 0; t < nu * M; ++t) {
      x_star[t] = target[k * nu + t];
      expect[t] = std::min(0.3, std::max(-0.3, x_star[t]));
    }
    const MoveSolution& s = chain.solve(-P * x_star, u);
    ASSERT_EQ(s.status, SolveStatus::solved);
    EXPECT_LT((s.dU - expect).lpNorm<Eigen::Infinity>(), 1e-12);
    if (k == 0 || s.stage == Stage::shortcut) continue;
    ++constrained;
    int changes = 0;
    for (int i = 0; i < nu; ++i) {
      const int before = side_of(target[(k - 1) * nu + (M - 1) * nu + i]);
      const int now = side_of(x_star[(M - 1) * nu + i]);
      if (before != now) changes += (before != 0 && now != 0) ? 2 : 1;
    }
    ASSERT_EQ(s.stage, Stage::active_set);
    EXPECT_EQ(s.report(Stage::active_set).iterations, 1 + changes);
    first_try += changes == 0 ? 1 : 0;
  }
  EXPECT_GE(constrained, steps / 2);
  EXPECT_GE(first_try, 3) << "some intervals must be certified by the shifted guess alone";
}

TEST(QpChain, OptionsAndLimitsValidationSayWhatIsWrong) {
  MoveSolverOptions o;
  EXPECT_EQ(o.validate(), "");
  o.feasibility_tolerance = -1.0;
  EXPECT_NE(o.validate().find("feasibility_tolerance"), std::string::npos);
  o = MoveSolverOptions{};
  o.force_fail = stage_bit(Stage::clip);
  EXPECT_NE(o.validate().find("clip"), std::string::npos);
  const MoveProblemDims d{2, 3, 0, 0};
  EXPECT_EQ(d.validate(), "");
  EXPECT_NE((MoveProblemDims{0, 3, 0, 0}.validate().find("nu")), std::string::npos);
  MoveLimits l = MoveLimits::unbounded(d);
  EXPECT_EQ(l.validate(d), "");
  l.du_min[1] = 0.5;
  EXPECT_NE(l.validate(d).find("du_min[1]"), std::string::npos);
  MoveSolverChain chain;
  EXPECT_EQ(chain.setup(d, l), MoveSolverError::invalid_limits);
  EXPECT_EQ(chain.update_hessian(Eigen::MatrixXd::Identity(6, 6)), MoveSolverError::not_set_up);
  for (int s = 0; s < armpc::qp::kStageCount; ++s) EXPECT_STRNE(to_string(static_cast<Stage>(s)), "unknown_stage");
  for (int s = 0; s <= static_cast<int>(SolveStatus::not_run); ++s)
    EXPECT_STRNE(to_string(static_cast<SolveStatus>(s)), "unknown_status");
  for (int e = 0; e <= static_cast<int>(MoveSolverError::nlopt_setup_failed); ++e)
    EXPECT_STRNE(to_string(static_cast<MoveSolverError>(e)), "unknown error");
}

TEST(QpChain, HessianMustBePositiveDefinite) {
  MoveSolverChain chain;
  const MoveProblemDims d{1, 2, 0, 0};
  ASSERT_EQ(chain.setup(d, MoveLimits::unbounded(d)), MoveSolverError::none);
  Eigen::Matrix2d P;
  P << 1.0, 2.0, 2.0, 1.0;  // eigenvalues 3 and -1
  EXPECT_EQ(chain.update_hessian(P), MoveSolverError::not_positive_definite);
  EXPECT_FALSE(chain.has_hessian());
  EXPECT_EQ(chain.update_hessian(Eigen::Matrix3d::Identity()), MoveSolverError::size_mismatch);
}

// Ipopt's applications are made at a chain's first Ipopt solve, on the solving thread's option
// registry (Ipopt's reference counts are not atomic). Chains set up on this thread and solved by
// Ipopt alone on two threads at once answer what one thread answers (the sanitized build checks
// the memory too), and solving again (Ipopt's re-optimization) changes nothing.
TEST(QpChain, IpoptChainsSolvedOnTwoThreadsAtOnceAnswerAsOnOne) {
  std::mt19937 rng(20261225u);
  const int per_thread = armpc::test::kSanitized ? 8 : 24;
  std::vector<RandomProblem> problems;
  for (int i = 0; i < 2 * per_thread; ++i) problems.push_back(make_problem(rng));
  auto set_up = [&](std::vector<MoveSolverChain>& chains) {
    chains.clear();
    for (const RandomProblem& p : problems) {
      chains.emplace_back();
      ASSERT_EQ(chains.back().setup(MoveProblemDims{p.nu, p.M, 0, 0}, to_limits(p.lim),
                                    only(stage_bit(Stage::ipopt) | stage_bit(Stage::clip))),
                MoveSolverError::none);
      ASSERT_EQ(chains.back().update_hessian(p.P), MoveSolverError::none);
    }
  };
  auto solve_range = [&](std::vector<MoveSolverChain>& chains, int from, int to, std::vector<Eigen::VectorXd>& out) {
    for (int round = 0; round < 3; ++round)
      for (int i = from; i < to; ++i) {
        const RandomProblem& p = problems[static_cast<std::size_t>(i)];
        const MoveSolution& s = chains[static_cast<std::size_t>(i)].solve(p.q, p.u_prev);
        if (round == 2) out[static_cast<std::size_t>(i)] = s.stage == Stage::ipopt ? s.dU : Eigen::VectorXd();
      }
  };
  const std::size_t n = problems.size();
  std::vector<MoveSolverChain> chains;
  set_up(chains);
  std::vector<Eigen::VectorXd> one(n), two(n);
  solve_range(chains, 0, static_cast<int>(n), one);
  set_up(chains);
  std::thread a([&] { solve_range(chains, 0, per_thread, two); });
  std::thread b([&] { solve_range(chains, per_thread, static_cast<int>(n), two); });
  a.join();
  b.join();
  int by_ipopt = 0;
  for (std::size_t i = 0; i < n; ++i) {
    ASSERT_EQ(one[i].size(), two[i].size()) << "problem " << i;
    if (one[i].size() == 0) continue;
    ++by_ipopt;
    EXPECT_LT((one[i] - two[i]).lpNorm<Eigen::Infinity>(), 1e-12) << "problem " << i;
  }
  EXPECT_GE(by_ipopt, static_cast<int>(n) - 2);  // Ipopt answers (nearly) every one
}

// Setup still checks Ipopt's options although the application comes at the first solve: one
// Ipopt refuses (a negative MUMPS memory share) fails setup and update_options.
TEST(QpChain, IpoptOptionsAreCheckedAtSetup) {
  const detail::IpoptSpeedSettings kept = detail::ipopt_speed_settings();
  detail::IpoptSpeedSettings bad = kept;
  bad.mumps_mem_percent = -5;
  const MoveProblemDims d{1, 2, 0, 0};
  MoveSolverChain chain;
  detail::set_ipopt_speed_settings(bad);
  const MoveSolverError refused = chain.setup(d, MoveLimits::unbounded(d));
  detail::set_ipopt_speed_settings(kept);
  EXPECT_EQ(refused, MoveSolverError::ipopt_setup_failed);
  ASSERT_EQ(chain.setup(d, MoveLimits::unbounded(d)), MoveSolverError::none);
  detail::set_ipopt_speed_settings(bad);
  const MoveSolverError refused_later = chain.update_options(MoveSolverOptions{});
  detail::set_ipopt_speed_settings(kept);
  EXPECT_EQ(refused_later, MoveSolverError::ipopt_setup_failed);
}

}  // namespace
