// The LQG benchmark (10.5): Riccati solutions, the MPC -> LQG limit, exact variances against a
// long simulation of the real (input-output) controller, and the trade-off curve.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/analysis/lqg_benchmark.hpp"
#include "core/analysis/loop_analysis.hpp"
#include "core/control/loop_controller.hpp"
#include "support/sanitizer.hpp"
#include "unit/analysis/analysis_test_support.hpp"

using namespace armpc;
using namespace armpc::analysis;
using namespace armpc::analysis::testing;

namespace {
// Residuals written out here, independently of the library's own residual functions.
double control_residual(const Matrix& phi, const Matrix& theta, const Matrix& q, const Matrix& r, const Matrix& p) {
  const Matrix s = theta.transpose() * p * theta + r;
  const Matrix k = s.inverse() * theta.transpose() * p * phi;
  // P = Phi' P Phi - Phi' P theta K + Q  (K = S^-1 theta' P Phi)
  return (phi.transpose() * p * phi - phi.transpose() * p * theta * k + q - p).cwiseAbs().maxCoeff();
}
double filter_residual(const Matrix& a, const Matrix& c, const Matrix& q, const Matrix& r, const Matrix& p) {
  const Matrix s = c * p * c.transpose() + r;
  return (a * p * a.transpose() - a * p * c.transpose() * s.inverse() * c * p * a.transpose() + q - p)
      .cwiseAbs()
      .maxCoeff();
}
}  // namespace

TEST(Lqg, RiccatiSolutionsSatisfyTheirEquations) {
  const Realization model = minimal_realization(thesis_model());
  const NoiseModel noise{1.0, 0.1};
  for (double lambda : {1e-3, 0.1, 1.0, 100.0}) {
    const LqgDesign d = lqg_design(model, Vector::Ones(1), lambda, noise);
    ASSERT_TRUE(d.control.converged && d.filter.converged) << "lambda " << lambda;
    const Matrix qx = d.model.h.transpose() * d.model.h;
    const Matrix r = lambda * Matrix::Identity(1, 1);
    EXPECT_LE(control_residual(d.model.phi, d.model.theta, qx, r, d.control.p), 1e-9) << "lambda " << lambda;
    EXPECT_LE(d.control_residual, 1e-9);
    Matrix g = Matrix::Zero(d.model.phi.rows(), 1);
    g(g.rows() - 1, 0) = 1.0;
    EXPECT_LE(filter_residual(d.model.phi, d.model.h, g * g.transpose(), 0.1 * Matrix::Identity(1, 1), d.filter.p),
              1e-9);
    // Both loops stable: the LQ regulator and the estimator error dynamics (I - K_f H) Phi.
    EXPECT_LT(spectral_radius(d.model.phi - d.model.theta * d.k_control), 1.0);
    const Matrix eye = Matrix::Identity(d.model.phi.rows(), d.model.phi.rows());
    EXPECT_LT(spectral_radius((eye - d.k_filter * d.model.h) * d.model.phi), 1.0);
  }
}

TEST(Lqg, MpcGainApproachesTheLqgGainAsTheHorizonsGrow) {
  // Matching weights: Q = 1, Lambda = R = lambda, gamma_inf = 0, M = N2 -> infinity. The MPC law
  // du = -K_mpc X* in the incremental coordinates xi: X* = O xi with O = [H; H Phi; ...].
  const ArmarkovModel model = thesis_model();
  const Realization real = minimal_realization(model);
  for (double lambda : {0.1, 1.0}) {
    const LqgDesign lqg = lqg_design(real, Vector::Ones(1), lambda, NoiseModel{});
    const DualModelStateSpace ss = dual_model_state_space(model);
    Matrix o(ss.blocks, lqg.model.phi.cols());
    Matrix p = Matrix::Identity(o.cols(), o.cols());
    for (int i = 0; i < ss.blocks; ++i, p = lqg.model.phi * p) o.row(i) = lqg.model.h * p;
    std::vector<double> error;
    for (int n : {5, 10, 20, 40, 80}) {
      const ControllerDesign d(model, thesis_tuning(n, 0.0, lambda, n));
      const Matrix k_mpc = state_feedback(d, ss).k_state.topRows(1) * o;
      error.push_back((k_mpc - lqg.k_control).norm() / lqg.k_control.norm());
    }
    for (std::size_t i = 1; i < error.size(); ++i)
      EXPECT_LT(error[i], error[i - 1]) << "lambda " << lambda << " step " << i;
    EXPECT_LT(error.back(), 1e-6) << "lambda " << lambda;
    EXPECT_GT(error.front(), 1e-3) << "lambda " << lambda;  // short horizons really differ
  }
}

TEST(Lqg, LyapunovVariancesMatchALongSimulationOfTheLoopController) {
  // The real input-output controller (LoopController) against the plant's realization, with a
  // random-walk output disturbance and white measurement noise.
  const ArmarkovModel model = thesis_model();
  const Realization plant = minimal_realization(model);
  const ControllerTuning t = thesis_tuning(2, 0.5, 0.1);
  const NoiseModel noise{1.0, 0.1};
  const LoopVariances exact = closed_loop_variances(loop_matrices(plant, model, ControllerDesign(model, t)), noise);

  LoopController loop(LoopDesign{model, {t}, {}, {}});
  loop.reset(Vector::Zero(1), Vector::Zero(1));
  std::mt19937_64 rng(2024);
  std::normal_distribution<double> w(0.0, std::sqrt(noise.disturbance_variance)),
      v(0.0, std::sqrt(noise.measurement_variance));
  Vector x = Vector::Zero(plant.a.rows()), u = Vector::Zero(1), y(1);
  const Vector r = Vector::Zero(1);
  double d = 0.0, sy = 0, syy = 0, sdu = 0, sdudu = 0;
  // 400k samples: the estimates are then within ~1 % of the exact variances; 4 % is the bound.
  // Sanitized: 50k samples and a bound widened by sqrt(8) (the standard error grows so).
  const long burn = 2000, n = armpc::test::kSanitized ? 50000 : 400000;
  const double tolerance = armpc::test::kSanitized ? 0.12 : 0.04;
  for (long k = 0; k < burn + n; ++k) {
    const double y_true = (plant.c * x)(0) + d;
    y(0) = y_true + v(rng);
    const LoopMove& mv = loop.step(y, u, r, 0.0);
    u = mv.u;
    x = plant.a * x + plant.b * u;
    d += w(rng);
    if (k >= burn) {
      sy += y_true;
      syy += y_true * y_true;
      sdu += mv.du(0);
      sdudu += mv.du(0) * mv.du(0);
    }
  }
  const double var_y = syy / n - (sy / n) * (sy / n), var_du = sdudu / n - (sdu / n) * (sdu / n);
  EXPECT_NEAR(var_y / exact.var_y(0), 1.0, tolerance) << "simulated " << var_y << " exact " << exact.var_y(0);
  EXPECT_NEAR(var_du / exact.var_du(0), 1.0, tolerance) << "simulated " << var_du << " exact " << exact.var_du(0);
}

TEST(Lqg, TradeoffCurveIsMonotoneAndBoundsEveryMpcPoint) {
  const ArmarkovModel model = thesis_model();
  const Realization plant = minimal_realization(model);
  const NoiseModel noise{1.0, 0.1};
  const LqgCurve curve = lqg_tradeoff_curve(plant, plant, Vector::Ones(1), noise, {1e-3, 1e3, 13});
  ASSERT_EQ(curve.points.size(), 13u);
  for (std::size_t i = 1; i < curve.points.size(); ++i) {
    EXPECT_LT(curve.points[i].var_du, curve.points[i - 1].var_du);
    EXPECT_GT(curve.points[i].var_y, curve.points[i - 1].var_y);
  }
  // LQG minimises var y + lambda var du over every linear controller with the same information:
  // no MPC does better at any lambda of the curve.
  for (const auto& t : {thesis_tuning(1), thesis_tuning(2), thesis_tuning(2, 1.0), thesis_tuning(3, 0.0, 1.0)}) {
    const LoopVariances v = closed_loop_variances(loop_matrices(plant, model, ControllerDesign(model, t)), noise);
    for (const auto& p : curve.points)
      EXPECT_GE(v.sum_y() + p.weight * v.sum_du(), (p.var_y + p.weight * p.var_du) * (1 - 1e-9))
          << t.id << " lambda " << p.weight;
    const CurveDistance dist = distance_to_curve(curve, v.sum_du(), v.sum_y());
    EXPECT_GT(dist.log_distance, 0.0);
    if (std::isfinite(dist.variance_ratio)) {
      EXPECT_GE(dist.variance_ratio, 1.0 - 1e-9);
    }
  }
  // A point of the curve is at distance 0 with ratio 1.
  const auto& mid = curve.points[6];
  const CurveDistance on = distance_to_curve(curve, mid.var_du, mid.var_y);
  EXPECT_NEAR(on.log_distance, 0.0, 1e-12);
  EXPECT_NEAR(on.variance_ratio, 1.0, 1e-12);
}
