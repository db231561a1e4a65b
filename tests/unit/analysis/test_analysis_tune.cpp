// Alpha sweep (11.1, 11.3; Figures 11.5, 11.6) and the automatic tuning search (NLopt).
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>

#include "core/analysis/loop_analysis.hpp"
#include "core/analysis/parameter_search.hpp"
#include "unit/analysis/analysis_test_support.hpp"

using namespace armpc;
using namespace armpc::analysis;
using namespace armpc::analysis::testing;

namespace {
sim::ClosedLoopScenario thesis_alpha_scenario() {
  sim::ClosedLoopScenario s;
  s.plant = thesis_plant();
  s.loop.model = thesis_model();
  s.loop.controllers = {thesis_tuning(1), thesis_tuning(2)};
  s.loop.limits = MoveLimits::unlimited(1);
  s.samples = 120;
  s.setpoint.points = {{10, Vector::Constant(1, 1.0)}};
  return s;
}
}  // namespace

TEST(AlphaSweep, SpectralRadiiMatchEigenvaluesComputedDirectly) {
  const sim::ClosedLoopScenario s = thesis_alpha_scenario();
  AlphaSweepOptions o;
  o.points = 6;
  o.simulate = false;
  const auto sweep = alpha_sweep(s, o);
  ASSERT_EQ(sweep.size(), 6u);
  // Directly: the blended gain K_a = (1 - a) K_0 + a K_1 (11.3) in a closed loop assembled here,
  // its eigenvalues by the complex Schur form; and the certificate's own grid.
  const ArmarkovModel model = thesis_model();
  const DualModelStateSpace ss = dual_model_state_space(model);
  const Matrix kobs = deadbeat_observer_gain(model, ss);
  const ControllerDesign d0(model, s.loop.controllers[0]), d1(model, s.loop.controllers[1]);
  const Matrix k0 = state_feedback(d0, ss).k_state.topRows(1), k1 = state_feedback(d1, ss).k_state.topRows(1);
  const Realization p = minimal_realization(model);
  const AlphaCertificate cert = certify_alpha_pair(model, d0, d1, 6);
  for (std::size_t i = 0; i < sweep.size(); ++i) {
    const double a = sweep[i].alpha;
    EXPECT_NEAR(a, 0.2 * double(i), 1e-15);
    const Matrix acl = closed_loop_matrix(p, ss, kobs, (1 - a) * k0 + a * k1);
    const Eigen::ComplexEigenSolver<Eigen::MatrixXcd> ces(acl.cast<std::complex<double>>());
    EXPECT_NEAR(sweep[i].spectral_radius, ces.eigenvalues().cwiseAbs().maxCoeff(), 1e-9) << "alpha " << a;
    EXPECT_NEAR(sweep[i].spectral_radius, cert.radius_grid[i], 1e-9) << "alpha " << a;
    ASSERT_TRUE(sweep[i].variances.has_value());
  }
  // M = 1 -> M = 2: robustness falls and the control becomes more active (Figures 11.5, 11.6).
  EXPECT_LT(sweep.back().rho_rb.rho, sweep.front().rho_rb.rho);
  EXPECT_GT(sweep.back().variances->sum_du(), sweep.front().variances->sum_du());
}

TEST(AlphaSweep, SimulatedCostEqualsASeparateRunAtThatAlpha) {
  const sim::ClosedLoopScenario s = thesis_alpha_scenario();
  AlphaSweepOptions o;
  o.points = 3;
  const auto sweep = alpha_sweep(s, o);
  sim::ClosedLoopScenario half = s;
  half.alpha.points = {{0, 0.5}};
  const sim::ClosedLoopTrace tr = sim::run_closed_loop(half);
  double j = 0.0;
  for (long k = 1; k < s.samples; ++k) j += std::pow(tr.r(0, k - 1) - tr.y(0, k), 2);  // (6.35), y_sp(k) = r(k-1)
  ASSERT_TRUE(sweep[1].simulated.has_value());
  EXPECT_NEAR(sweep[1].simulated->cost_j, j, 1e-9 * j);
  ASSERT_TRUE(sweep[1].simulated->settling_time.has_value());
  // The faster controller (M = 2) settles no later than M = 1.
  EXPECT_LE(*sweep[2].simulated->settling_time, *sweep[0].simulated->settling_time);
}

TEST(Tune, FindsTheMinimumOfAQuadratic) {
  int calls = 0;
  ScalarSearchOptions o;
  o.lower = 0.0;
  o.upper = 1.0;
  const auto r = search_scalar(
      [](double x) {
        return SearchEvaluation{(x - 0.3183) * (x - 0.3183) + 2.0, -1.0};
      },
      o, [&](int n, double, const SearchEvaluation&) { calls = n; });
  EXPECT_NEAR(r.x, 0.3183, 1e-4);
  EXPECT_NEAR(r.best.objective, 2.0, 1e-8);
  EXPECT_TRUE(r.feasible);
  EXPECT_EQ(r.algorithm, SearchAlgorithm::bobyqa);
  EXPECT_EQ(calls, r.evaluations);
  EXPECT_GT(r.evaluations, o.grid_points);
}

TEST(Tune, FindsTheConstrainedOptimumOnTheConstraintBoundary) {
  // minimise J(x) = (x - 2)^2 on [0, 1] (decreasing) subject to g(x) = x^2 - 0.49 <= 0: x* = 0.7.
  ScalarSearchOptions o;
  o.constrained = true;
  const auto r = search_scalar([](double x) { return SearchEvaluation{(x - 2) * (x - 2), x * x - 0.49}; }, o);
  EXPECT_EQ(r.algorithm, SearchAlgorithm::cobyla);
  EXPECT_TRUE(r.feasible);
  EXPECT_NEAR(r.x, 0.7, 1e-4);
}

TEST(Tune, AlphaForATargetInputVarianceOfTheThesisLoop) {
  // Constructed problem with a known answer: the alpha whose var(du) (Lyapunov, 10.5) equals the
  // value at alpha = 0.37 of the M = 1 / M = 2 thesis pair.
  const sim::ClosedLoopScenario s = thesis_alpha_scenario();
  const auto loops = controller_loops(s);
  const NoiseModel noise{1.0, 0.1};
  auto var_du = [&](double a) { return closed_loop_variances(blended_loop(loops[0], loops[1], a), noise).sum_du(); };
  const double target = var_du(0.37);
  ScalarSearchOptions o;
  const auto r = search_scalar(
      [&](double a) {
        return SearchEvaluation{std::pow(std::log(var_du(a) / target), 2), -1.0};
      },
      o);
  EXPECT_NEAR(r.x, 0.37, 1e-3);
}
