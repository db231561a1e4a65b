// Batch ARMarkov least squares (2.28, 2.32), the type-I form (6.4), statistics (4.27-4.44) and
// bad-data errors. Data come from transfer functions (ident_test_support.hpp), fixed seeds.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <map>

#include "core/ident/least_squares.hpp"
#include "core/model/transfer_function.hpp"
#include "support/error_message.hpp"
#include "unit/ident/ident_test_support.hpp"

using namespace armpc;
using namespace armpc::ident;
using namespace ident_test;

namespace {
LeastSquaresOptions ls_options(int mu, int n, bool type_I = false) {
  LeastSquaresOptions o;
  o.regressor.mu = mu;
  o.regressor.n = n;
  o.regressor.type_I = type_I;
  return o;
}

void expect_models_near(const ArmarkovModel& a, const ArmarkovModel& b, double tol, const std::string& what) {
  ASSERT_EQ(a.mu(), b.mu());
  ASSERT_EQ(a.n(), b.n());
  for (int j = 0; j < a.mu(); ++j)
    EXPECT_LE((a.markov_blocks[j] - b.markov_blocks[j]).cwiseAbs().maxCoeff(), tol) << what << " H_" << j;
  for (int j = 0; j < a.n(); ++j) {
    EXPECT_LE((a.ar_blocks[j] - b.ar_blocks[j]).cwiseAbs().maxCoeff(), tol) << what << " A_" << j + 1;
    EXPECT_LE((a.input_blocks[j] - b.input_blocks[j]).cwiseAbs().maxCoeff(), tol) << what << " B_" << j + 1;
  }
}

std::string error_of(const std::function<void()>& f) {
  return armpc::test::message_of<DesignError>(f, "(no DesignError)");
}
// The least-squares estimate at each mu of `mus` (residual order n) from `samples` of the
// noise-free response of `tm` to a PRBS (`seed`): the exact ARMarkov model to 1e-8. The
// estimates, by mu, for the caller's further checks.
std::map<int, LeastSquaresResult> expect_exact_recovery(const TransferMatrix& tm, int n, std::initializer_list<int> mus,
                                                        Eigen::Index samples, unsigned seed, const std::string& what) {
  const Matrix u = prbs(tm.nu, samples, seed);
  const Matrix y = simulate(tm, u);
  std::map<int, LeastSquaresResult> estimates;
  for (int mu : mus) {
    const ArmarkovModel exact = armarkov_from_transfer_matrix(tm, mu, n);
    const LeastSquaresResult r = estimate_armarkov(y, u, ls_options(mu, n));
    expect_models_near(r.model, exact, 1e-8, what + "mu " + std::to_string(mu));
    estimates.emplace(mu, r);
  }
  return estimates;
}
}  // namespace

TEST(IdentLeastSquares, NoiseFreeSisoRecoversExactArmarkovParameters) {
  const TransferMatrix tm{1, 1, {thesis_plant_2_38()}};
  for (const auto& [mu, r] : expect_exact_recovery(tm, 3, {1, 3, 10}, 600, 11, "")) {
    EXPECT_LT(r.loss, 1e-20);
    EXPECT_EQ(r.parameters, 3 + (mu + 3 - 1));
  }
}

TEST(IdentLeastSquares, NoiseFree2x2RecoversExactArmarkovBlocks) {
  const TransferMatrix tm = full_rank_2x2();
  ASSERT_EQ(minimum_residual_order(tm), 2);
  expect_exact_recovery(tm, 2, {1, 3, 6}, 800, 12, "2x2 ");
}

TEST(IdentLeastSquares, FeedthroughIsEstimatedWhenAsked) {
  // G = (0.3 + 0.5 z^-1) / (1 - 0.6 z^-1): H_0 = 0.3.
  const TransferMatrix tm{1, 1, {{{0.3, 0.5}, {1.0, -0.6}, 0}}};
  const Matrix u = prbs(1, 300, 13);
  const Matrix y = simulate(tm, u);
  LeastSquaresOptions o = ls_options(4, 1);
  o.regressor.include_feedthrough = true;
  const LeastSquaresResult r = estimate_armarkov(y, u, o);
  expect_models_near(r.model, armarkov_from_transfer_matrix(tm, 4, 1), 1e-9, "feedthrough");
  EXPECT_NEAR(r.model.markov_blocks[0](0, 0), 0.3, 1e-10);
  // Forced to zero (default), the misfit shows in the loss.
  const LeastSquaresResult forced = estimate_armarkov(y, u, ls_options(4, 1));
  EXPECT_EQ(forced.model.markov_blocks[0](0, 0), 0.0);
  EXPECT_GT(forced.loss, 1e-3);
}

TEST(IdentLeastSquares, ColoredNoiseArmarkovMarkovParametersBeatArxLongDivision) {
  // Example 2.1: plant (2.38), colored noise (2.39) H = 1 / (1 - 0.95 z^-1). The first mu
  // Markov parameters from ARMarkov LS (mu = 10, n = 3) against those of an ARX fit of the same
  // order (mu = 1, n = 3) obtained by long division of B/A.
  const auto g = thesis_plant_2_38();
  const TransferMatrix tm{1, 1, {g}};
  const int mu = 10, n = 3, runs = 20;
  const Eigen::Index N = 1500;
  const std::vector<double> h_true = g.impulse_response(mu);
  double err_armarkov = 0.0, err_arx = 0.0;
  int armarkov_wins = 0;
  for (int run = 0; run < runs; ++run) {
    const Matrix u = prbs(1, N, 1000 + run);
    const Vector v = filter({1.0}, {1.0, -0.95}, white_noise(1, N, 2000 + run, 0.02).row(0).transpose());
    const Matrix y = simulate(tm, u) + v.transpose();
    const LeastSquaresResult arm = estimate_armarkov(y, u, ls_options(mu, n));
    const LeastSquaresResult arx = estimate_armarkov(y, u, ls_options(1, n));
    // ARX impulse response by long division: B(z^-1) / A(z^-1) with B = [0, B_1..B_n], A = [1, A_1..A_n].
    Polynomial num{0.0}, den{1.0};
    for (int j = 0; j < n; ++j) {
      num.push_back(arx.model.input_blocks[j](0, 0));
      den.push_back(arx.model.ar_blocks[j](0, 0));
    }
    const Polynomial h_arx = poly_series(num, den, mu);
    double e1 = 0.0, e2 = 0.0;
    for (int k = 0; k < mu; ++k) {
      e1 += std::abs(arm.model.markov_blocks[k](0, 0) - h_true[k]);
      e2 += std::abs(h_arx[k] - h_true[k]);
    }
    e1 /= mu;
    e2 /= mu;
    err_armarkov += e1 / runs;
    err_arx += e2 / runs;
    if (e1 < e2) ++armarkov_wins;
  }
  std::printf(
      "[ colored noise, %d runs, N = %ld ] mean |h_j - h_j,true| over j = 0..%d: ARMarkov(mu=%d,n=%d) %.3e,"
      " ARX(n=%d, long division) %.3e; ARMarkov better in %d of %d runs\n",
      runs, static_cast<long>(N), mu - 1, mu, n, err_armarkov, n, err_arx, armarkov_wins, runs);
  EXPECT_LT(err_armarkov, err_arx);
}

TEST(IdentLeastSquares, Thesis2x2PlantFirstTwoMarkovBlocksAtHighSnr) {
  // Example 2.2: (2.40) with the disturbance (2.41), small noise. Table 2.1 "g0, g1" are the
  // first two nonzero blocks h_1, h_2 (every channel has at least one sample of delay).
  const TransferMatrix tm = thesis_plant_2_40();
  const Eigen::Index N = 4000;
  const Matrix u = prbs(2, N, 21);
  Matrix y = simulate(tm, u);
  const Matrix e = white_noise(2, N, 22, 1e-3);
  y.row(0) += filter({1.0}, {1.0, -0.95}, e.row(0).transpose()).transpose();
  y.row(1) += filter({1.0}, {1.0, -0.99}, e.row(1).transpose()).transpose();
  const LeastSquaresResult r = estimate_armarkov(y, u, ls_options(5, 3));
  const auto h = impulse_response(tm, 3);
  Matrix g0(2, 2), g1(2, 2);
  g0 << 0.1091, 0.0406, 0.0406, 0.0;  // Table 2.1, "Actual"
  g1 << 0.1883, 0.0151, 0.0426, 0.0077;
  EXPECT_LE((h[1] - g0).cwiseAbs().maxCoeff(), 1e-4);
  // Table 2.1 prints g1(2,1) = 0.0426, but (2.40) as printed gives -0.0299 + 0.7849 * 0.0406 =
  // 0.0020; the other three entries agree. The test uses (2.40).
  EXPECT_NEAR(h[2](1, 0), 0.0020, 1e-4);
  g1(1, 0) = h[2](1, 0);
  EXPECT_LE((h[2] - g1).cwiseAbs().maxCoeff(), 1e-4);
  std::printf("[ 2x2 (2.40) ] h_1 estimated [%.4f %.4f; %.4f %.4f] (true [%.4f %.4f; %.4f %.4f])\n",
              r.model.markov_blocks[1](0, 0), r.model.markov_blocks[1](0, 1), r.model.markov_blocks[1](1, 0),
              r.model.markov_blocks[1](1, 1), h[1](0, 0), h[1](0, 1), h[1](1, 0), h[1](1, 1));
  std::printf("[ 2x2 (2.40) ] h_2 estimated [%.4f %.4f; %.4f %.4f] (true [%.4f %.4f; %.4f %.4f])\n",
              r.model.markov_blocks[2](0, 0), r.model.markov_blocks[2](0, 1), r.model.markov_blocks[2](1, 0),
              r.model.markov_blocks[2](1, 1), h[2](0, 0), h[2](0, 1), h[2](1, 0), h[2](1, 1));
  EXPECT_LE((r.model.markov_blocks[1] - h[1]).cwiseAbs().maxCoeff(), 2e-3);
  EXPECT_LE((r.model.markov_blocks[2] - h[2]).cwiseAbs().maxCoeff(), 2e-3);
  // And the true blocks lie inside the 95 % bounds (4.44) up to a few standard errors.
  for (int j = 1; j <= 2; ++j)
    EXPECT_LE(((r.model.markov_blocks[j] - h[j]).cwiseAbs().array() / r.markov_standard_errors[j].array()).maxCoeff(),
              5.0);
}

TEST(IdentLeastSquares, StandardErrorsMatchMonteCarloSpreadAndIndependentFormula) {
  // FIR plant with white output noise: the LS model (mu = 5, n = 0) is exact, so (4.27)-(4.30)
  // hold exactly: se(h_j) = sigma sqrt([(Phi'Phi)^-1]_jj).
  const TransferMatrix tm{1, 1, {{{0.0, 0.5, 0.3, -0.2, 0.1}, {1.0}, 0}}};
  const int runs = 400;
  const Eigen::Index N = 200;
  const double sigma = 0.1;
  const Matrix u = prbs(1, N, 31);  // fixed input: the covariance is conditional on it
  const Matrix y0 = simulate(tm, u);
  LeastSquaresOptions o = ls_options(5, 0);
  std::vector<double> h1;
  double se_mean = 0.0;
  int covered = 0;
  for (int run = 0; run < runs; ++run) {
    const Matrix y = y0 + white_noise(1, N, 5000 + run, sigma);
    const LeastSquaresResult r = estimate_armarkov(y, u, o);
    h1.push_back(r.model.markov_blocks[1](0, 0));
    se_mean += r.markov_standard_errors[1](0, 0) / runs;
    if (r.markov_lower[1](0, 0) <= 0.5 && 0.5 <= r.markov_upper[1](0, 0)) ++covered;
    if (run == 0) {
      // Independent check of (4.27) and (4.30) with the explicit normal equations.
      const Regression reg = build_regression(y, u, o.regressor);
      const Matrix info = reg.regressors.transpose() * reg.regressors;
      const Matrix c = info.inverse();
      const Vector theta = c * reg.regressors.transpose() * reg.targets;
      const Vector res = reg.targets - reg.regressors * theta;
      const double lambda2 = res.squaredNorm() / static_cast<double>(reg.regressors.rows() - reg.regressors.cols());
      EXPECT_NEAR(r.residual_covariance(0, 0), lambda2, 1e-12);
      EXPECT_LE((r.information_inverse - c).cwiseAbs().maxCoeff(), 1e-12);
      EXPECT_LE((r.parameter_covariance(0) - lambda2 * c).cwiseAbs().maxCoeff(), 1e-14);
      EXPECT_NEAR(r.standard_errors(0, 0), std::sqrt(lambda2 * c(0, 0)), 1e-12);
      // t_{0.025, N - p} for N - p = 191 is 1.9725 (tables).
      EXPECT_NEAR(r.t_quantile, 1.9725, 1e-3);
    }
  }
  double mean = 0.0, var = 0.0;
  for (double v : h1) mean += v / runs;
  for (double v : h1) var += (v - mean) * (v - mean) / (runs - 1);
  std::printf("[ covariance ] Monte-Carlo sd(h_1) %.4e, mean predicted se %.4e, 95%% coverage %d/%d\n", std::sqrt(var),
              se_mean, covered, runs);
  EXPECT_NEAR(std::sqrt(var) / se_mean, 1.0, 0.12);
  EXPECT_NEAR(static_cast<double>(covered) / runs, 0.95, 0.035);
}

TEST(IdentLeastSquares, StudentTQuantilesMatchTables) {
  EXPECT_NEAR(student_t_quantile(0.975, 1), 12.7062, 1e-3);
  EXPECT_NEAR(student_t_quantile(0.975, 10), 2.2281, 1e-4);
  EXPECT_NEAR(student_t_quantile(0.95, 30), 1.6973, 1e-4);
  EXPECT_NEAR(student_t_quantile(0.975, 1e6), 1.95996, 1e-4);
  EXPECT_NEAR(student_t_quantile(0.025, 10), -2.2281, 1e-4);
}

TEST(IdentLeastSquares, TypeIFormHandlesRandomWalkAndDrift) {
  // The type-I disturbance of (6.3), x = e / Delta (random steps every sample: a random walk),
  // plus a slow drift, on a fast plant G = 0.5 z^-1 / (1 - 0.5 z^-1). With the DMC-like model
  // (mu = 15, n = 0) the absolute form (2.19) has the whole walk as its residual; the
  // differenced form (6.4) has the white e.
  const DiscreteTransferFunction g{{0.0, 0.5}, {1.0, -0.5}, 0};
  const TransferMatrix tm{1, 1, {g}};
  const Eigen::Index N = 1500;
  const int mu = 15;
  const std::vector<double> h = g.impulse_response(mu);
  double e_diff = 0.0, e_abs = 0.0;
  const int runs = 10;
  for (int run = 0; run < runs; ++run) {
    const Matrix u = prbs(1, N, 41 + run);
    Matrix y = simulate(tm, u);
    const Vector walk = filter({1.0}, {1.0, -1.0}, white_noise(1, N, 142 + run, 1e-2).row(0).transpose());
    for (Eigen::Index k = 0; k < N; ++k) y(0, k) += walk(k) + 1e-3 * static_cast<double>(k);
    const LeastSquaresResult diff = estimate_armarkov(y, u, ls_options(mu, 0, true));
    const LeastSquaresResult abs = estimate_armarkov(y, u, ls_options(mu, 0, false));
    double d = 0.0, a = 0.0;
    for (int k = 0; k < mu; ++k) {
      d = std::max(d, std::abs(diff.model.markov_blocks[k](0, 0) - h[k]));
      a = std::max(a, std::abs(abs.model.markov_blocks[k](0, 0) - h[k]));
    }
    e_diff += d / runs;
    e_abs += a / runs;
    if (run == 0) {
      EXPECT_TRUE(diff.layout.type_I);
      EXPECT_EQ(diff.first_sample, abs.first_sample + 1);
      // The differenced residual is the white e (variance 1e-4, plus the drift's constant 1e-3).
      EXPECT_NEAR(diff.residual_covariance(0, 0), 1e-4, 2e-5);
    }
  }
  std::printf(
      "[ type-I ] mean over %d runs of max |h_j error|, mu = %d, n = 0: differenced (6.4) %.2e, absolute (2.19) %.2e\n",
      runs, mu, e_diff, e_abs);
  EXPECT_LT(e_diff, 5e-3);
  EXPECT_LT(4.0 * e_diff, e_abs);
}

TEST(IdentLeastSquares, BadDataErrorsNameSignalAndSample) {
  const TransferMatrix tm = full_rank_2x2();
  const Matrix u = prbs(2, 300, 51);
  const Matrix y = simulate(tm, u);
  const LeastSquaresOptions o = ls_options(3, 2);
  Matrix u_nan = u;
  u_nan(1, 17) = std::nan("");
  std::string msg = error_of([&] { (void)estimate_armarkov(y, u_nan, o); });
  EXPECT_NE(msg.find("input u2"), std::string::npos) << msg;
  EXPECT_NE(msg.find("sample 17"), std::string::npos) << msg;
  EXPECT_NE(msg.find("NaN"), std::string::npos) << msg;
  Matrix y_inf = y;
  y_inf(0, 250) = -std::numeric_limits<double>::infinity();
  msg = error_of([&] { (void)estimate_armarkov(y_inf, u, o); });
  EXPECT_NE(msg.find("output y1"), std::string::npos) << msg;
  EXPECT_NE(msg.find("sample 250"), std::string::npos) << msg;
  EXPECT_NE(msg.find("-Inf"), std::string::npos) << msg;
  msg = error_of([&] { (void)estimate_armarkov(y.leftCols(299), u, o); });
  EXPECT_NE(msg.find("299 samples but inputs have 300"), std::string::npos) << msg;
  msg = error_of([&] { (void)estimate_armarkov(y.leftCols(15), u.leftCols(15), o); });
  EXPECT_NE(msg.find("too few samples"), std::string::npos) << msg;
  EXPECT_NE(msg.find("N >= "), std::string::npos) << msg;
  LeastSquaresOptions bad = o;
  bad.regressor.mu = 0;
  msg = error_of([&] { (void)estimate_armarkov(y, u, bad); });
  EXPECT_NE(msg.find("mu must be >= 1"), std::string::npos) << msg;
}

TEST(IdentLeastSquares, RankDeficiencyIsDiagnosed) {
  const TransferMatrix tm = full_rank_2x2();
  Matrix u = prbs(2, 400, 61);
  // Input u2 held constant: not exciting.
  Matrix u_const = u;
  u_const.row(1).setConstant(0.5);
  Matrix y = simulate(tm, u_const) + white_noise(2, 400, 62, 0.01);
  std::string msg = error_of([&] { (void)estimate_armarkov(y, u_const, ls_options(3, 2)); });
  EXPECT_NE(msg.find("input u2 is not exciting"), std::string::npos) << msg;
  // Input u1 identically zero.
  Matrix u_zero = u;
  u_zero.row(0).setZero();
  y = simulate(tm, u_zero) + white_noise(2, 400, 63, 0.01);
  msg = error_of([&] { (void)estimate_armarkov(y, u_zero, ls_options(3, 2)); });
  EXPECT_NE(msg.find("input u1 is not exciting"), std::string::npos) << msg;
  // Noise-free data with a residual order above the plant's: rank and size.
  const TransferMatrix siso{1, 1, {thesis_plant_2_38()}};
  const Matrix u1 = prbs(1, 400, 64);
  const Matrix y1 = simulate(siso, u1);
  msg = error_of([&] { (void)estimate_armarkov(y1, u1, ls_options(4, 5)); });
  EXPECT_NE(msg.find("regressor rank"), std::string::npos) << msg;
  EXPECT_NE(msg.find("parameters"), std::string::npos) << msg;
  std::printf("[ rank ] %s\n", msg.c_str());
}
