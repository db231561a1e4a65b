// ARMarkov model: conversion from transfer functions, impulse/step responses, steady-state gain.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/model/armarkov_model.hpp"
#include "core/model/transfer_function.hpp"

using namespace armpc;

namespace {
// The thesis plant (8.78), 1/((s+1)(3s+1)(5s+1)) sampled with Ts = 1, as printed.
DiscreteTransferFunction thesis_plant_printed() {
  return {{0.0, 0.0077, 0.0212, 0.0036}, {1.0, -1.9031, 1.1514, -0.2158}, 0};
}
TransferMatrix siso(const DiscreteTransferFunction& g) { return {1, 1, {g}}; }
// Largest root magnitude of the SISO ARMarkov denominator 1 + sum A_j z^-(mu+j-1), by companion matrix.
double largest_denominator_root(const ArmarkovModel& m) {
  const int d = m.memory();
  if (d == 0) return 0.0;
  Matrix c = Matrix::Zero(d, d);
  for (int j = 1; j <= m.n(); ++j) c(0, m.output_lag(j) - 1) = -m.ar_blocks[j - 1](0, 0);
  for (int i = 1; i < d; ++i) c(i, i - 1) = 1.0;
  return c.eigenvalues().cwiseAbs().maxCoeff();
}
}  // namespace

TEST(TransferFunction, ZeroOrderHoldReproducesThesisPlant) {
  // (s+1)(3s+1)(5s+1) = 15 s^3 + 23 s^2 + 9 s + 1
  const auto g = c2d_zero_order_hold({1.0}, {15.0, 23.0, 9.0, 1.0}, 1.0);
  const auto ref = thesis_plant_printed();
  ASSERT_EQ(g.denominator.size(), 4u);
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_NEAR(g.denominator[i], ref.denominator[i], 5e-5) << "a_" << i;
    EXPECT_NEAR(g.numerator[i], ref.numerator[i], 5e-5) << "b_" << i;
  }
  EXPECT_NEAR(g.numerator[0], 0.0, 1e-14);  // sampled with its hold: no feedthrough
  // Steady-state gain of the continuous plant is 1.
  double sb = 0, sa = 0;
  for (double v : g.numerator) sb += v;
  for (double v : g.denominator) sa += v;
  EXPECT_NEAR(sb / sa, 1.0, 1e-10);
}

TEST(TransferFunction, ArmarkovConversionIsExactSiso) {
  const auto tm = siso(thesis_plant_printed());
  for (int mu : {1, 2, 5, 10, 26}) {
    const ArmarkovModel m = armarkov_from_transfer_matrix(tm, mu, 3);
    ASSERT_FALSE(m.validate()) << *m.validate();
    // The exact ARMarkov denominator has mu - 1 extra roots that cancel against numerator
    // zeros; for middle mu some lie outside the unit circle (|z| = 1.9 for mu = 2, 1.12 for
    // mu = 10), so rounding grows like |z|^k along a free run. Exact up to that growth.
    const double rho = std::max(1.0, largest_denominator_root(m));
    const auto h_model = impulse_response(m, 60);
    const auto h_tf = impulse_response(tm, 60);
    for (int k = 0; k < 60; ++k)
      EXPECT_NEAR(h_model[k](0, 0), h_tf[k](0, 0), 1e-13 * std::pow(rho, k) + 1e-13) << "mu " << mu << " k " << k;
    // The Markov blocks are the first mu impulse-response coefficients.
    for (int k = 0; k < mu; ++k) EXPECT_NEAR(m.markov_blocks[k](0, 0), h_tf[k](0, 0), 1e-14);
  }
}

TEST(TransferFunction, ConversionRejectsTooSmallResidualOrder) {
  const auto tm = siso(thesis_plant_printed());
  EXPECT_EQ(minimum_residual_order(tm), 3);
  try {
    (void)armarkov_from_transfer_matrix(tm, 10, 2);
    FAIL() << "expected DesignError";
  } catch (const DesignError& e) {
    EXPECT_NE(std::string(e.what()).find("n >= 3"), std::string::npos) << e.what();
  }
}

TEST(TransferFunction, MimoWithDelaysIsExact) {
  // A 2x2 plant with different denominators per row and input delays.
  TransferMatrix tm{2, 2, {}};
  tm.channels = {{{0.0, 0.3}, {1.0, -0.7}, 1},
                 {{0.0, 0.1, 0.05}, {1.0, -1.2, 0.4}, 2},
                 {{0.0, -0.2}, {1.0, -0.5}, 0},
                 {{0.0, 0.4}, {1.0, -0.5}, 3}};
  const int nmin = minimum_residual_order(tm);
  const ArmarkovModel m = armarkov_from_transfer_matrix(tm, 6, nmin);
  const auto a = impulse_response(m, 40), b = impulse_response(tm, 40);
  for (int k = 0; k < 40; ++k) EXPECT_LT((a[k] - b[k]).cwiseAbs().maxCoeff(), 1e-12) << "k " << k;
  // Shared denominators in row 2 are not multiplied twice: order 1 + ... stays small.
  EXPECT_EQ(common_denominator_row(tm, 1).denominator.size(), 2u);
  // A larger n pads with zeros and stays exact.
  const ArmarkovModel m2 = armarkov_from_transfer_matrix(tm, 6, nmin + 2);
  const auto c = impulse_response(m2, 40);
  for (int k = 0; k < 40; ++k) EXPECT_LT((c[k] - b[k]).cwiseAbs().maxCoeff(), 1e-10);
}

TEST(ArmarkovModel, SteadyStateGainTwoWaysAgreeAndEqualTransferFunctionAtOne) {
  // (8.61) equals G(1) (8.62), on the thesis plant and on random stable MIMO models.
  const auto tm = siso(thesis_plant_printed());
  const ArmarkovModel m = armarkov_from_transfer_matrix(tm, 10, 3);
  const double g1 = (0.0077 + 0.0212 + 0.0036) / (1.0 - 1.9031 + 1.1514 - 0.2158);
  EXPECT_NEAR(steady_state_gain(m)(0, 0), g1, 1e-10);
  EXPECT_NEAR(steady_state_gain_state_space(m)(0, 0), g1, 1e-10);
  // And the step response converges to it (mu = 26: every root of the ARMarkov denominator is
  // inside the unit circle, so a long free run is numerically safe).
  const ArmarkovModel m26 = armarkov_from_transfer_matrix(tm, 26, 3);
  EXPECT_NEAR(step_response(m26, 400).back()(0, 0), g1, 1e-8);

  std::mt19937 rng(7);
  std::normal_distribution<double> nd(0.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    ArmarkovModel r;
    const int ny = 1 + trial % 3, nu = 1 + (trial / 3) % 3, mu = 1 + trial % 5, n = trial % 4;
    for (int j = 0; j < mu; ++j)
      r.markov_blocks.push_back(j == 0 ? Matrix::Zero(ny, nu)
                                       : Matrix(Matrix::NullaryExpr(ny, nu, [&] { return nd(rng); })));
    for (int j = 0; j < n; ++j) {
      r.ar_blocks.push_back(Matrix::NullaryExpr(ny, ny, [&] { return 0.15 * nd(rng); }));
      r.input_blocks.push_back(Matrix::NullaryExpr(ny, nu, [&] { return nd(rng); }));
    }
    EXPECT_LT((steady_state_gain(r) - steady_state_gain_state_space(r)).cwiseAbs().maxCoeff(), 1e-9) << trial;
  }
}

TEST(ArmarkovModel, SingularSteadyStateIsDetectedRelativeToTheArCoefficients) {
  // y(k) = p y(k-1) + 0.5 u(k-1) (mu = 1, n = 1, A_1 = -p): A(1) = 1 - p, conditioning
  // (1 - p) / (1 + p), gain 0.5 / (1 - p).
  auto first_order = [](double p) {
    ArmarkovModel m;
    m.markov_blocks = {Matrix::Zero(1, 1)};
    m.ar_blocks = {Matrix::Constant(1, 1, -p)};
    m.input_blocks = {Matrix::Constant(1, 1, 0.5)};
    return m;
  };
  for (double p : {0.9, 0.999, 0.999999}) {
    const ArmarkovModel m = first_order(p);
    EXPECT_NEAR(steady_state_conditioning(m), (1.0 - p) / (1.0 + p), 1e-12) << p;
    EXPECT_FALSE(has_singular_steady_state(m)) << p;
    EXPECT_NEAR(steady_state_gain(m)(0, 0), 0.5 / (1.0 - p), 1e-6 * 0.5 / (1.0 - p)) << p;
  }
  // An integrator, exactly and after round-off (1 - (1 - 1e-13)): a 1 x 1 FullPivLU would call
  // both invertible and return 0.5 / 1e-13.
  for (double p : {1.0, 1.0 - 1e-13}) {
    const ArmarkovModel m = first_order(p);
    EXPECT_TRUE(has_singular_steady_state(m)) << p;
    EXPECT_THROW(steady_state_gain(m), DesignError) << p;
    EXPECT_THROW(steady_state_gain_state_space(m), DesignError) << p;
  }
  // 2 x 2 with one integrating output: A(1) = diag(1 - 1, 1 - 0.5) is singular as a whole.
  ArmarkovModel mimo;
  mimo.markov_blocks = {Matrix::Zero(2, 2)};
  mimo.ar_blocks = {Matrix(Eigen::DiagonalMatrix<double, 2>(-1.0, -0.5))};
  mimo.input_blocks = {Matrix::Identity(2, 2)};
  EXPECT_TRUE(has_singular_steady_state(mimo));
  EXPECT_THROW(steady_state_gain(mimo), DesignError);
}

TEST(ArmarkovModel, ValidateNamesTheBadBlock) {
  ArmarkovModel m;
  EXPECT_TRUE(m.validate().has_value());
  m.markov_blocks = {Matrix::Zero(2, 1), Matrix::Ones(2, 1)};
  m.ar_blocks = {Matrix::Zero(2, 2)};
  m.input_blocks = {Matrix::Zero(1, 1)};
  ASSERT_TRUE(m.validate().has_value());
  EXPECT_NE(m.validate()->find("B_1"), std::string::npos) << *m.validate();
  m.input_blocks = {Matrix::Zero(2, 1)};
  EXPECT_FALSE(m.validate().has_value());
  m.markov_blocks[1](1, 0) = std::nan("");
  ASSERT_TRUE(m.validate().has_value());
  EXPECT_NE(m.validate()->find("H_1"), std::string::npos);
}
