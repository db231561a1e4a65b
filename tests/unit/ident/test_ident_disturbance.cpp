// The C polynomial by the iterated prediction-error steps of 7.2.
#include <gtest/gtest.h>

#include <cstdio>

#include "core/ident/disturbance.hpp"
#include "unit/ident/ident_test_support.hpp"

using namespace armpc;
using namespace armpc::ident;
using namespace ident_test;

namespace {
// y(k) = 1.5 y(k-1) - 0.7 y(k-2) + u(k-1) + 0.5 u(k-2) + x(k), x = C / D e   ((3.12) with noise)
Matrix simulate_armax(const Matrix& u, const Vector& x) {
  Matrix y = Matrix::Zero(1, u.cols());
  for (Eigen::Index k = 0; k < u.cols(); ++k) {
    double v = x(k);
    if (k >= 1) v += 1.5 * y(0, k - 1) + u(0, k - 1);
    if (k >= 2) v += -0.7 * y(0, k - 2) + 0.5 * u(0, k - 2);
    y(0, k) = v;
  }
  return y;
}
double max_plant_error(const ArmarkovModel& m) {
  return std::max({std::abs(m.ar_blocks[0](0, 0) + 1.5), std::abs(m.ar_blocks[1](0, 0) - 0.7),
                   std::abs(m.input_blocks[0](0, 0) - 1.0), std::abs(m.input_blocks[1](0, 0) - 0.5)});
}
}  // namespace

TEST(IdentDisturbance, MovingAverageOfAKnownSequence) {
  const Vector e = white_noise(1, 20000, 151, 1.0).row(0).transpose();
  const Vector w = filter({1.0, -0.5, 0.3}, {1.0}, e);
  const Polynomial c = estimate_moving_average(w, 2);
  EXPECT_NEAR(c[1], -0.5, 0.03);
  EXPECT_NEAR(c[2], 0.3, 0.03);
  // Non-minimum-phase roots are reflected: 1 + 2 z^-1 -> 1 + 0.5 z^-1 (same spectrum shape).
  const Polynomial r = minimum_phase({1.0, 2.0});
  EXPECT_NEAR(r[1], 0.5, 1e-12);
}

TEST(IdentDisturbance, ArmaxNoiseCIsFoundAndRemovesTheLsBias) {
  // C = 1 + 0.7 z^-1 (stationary, D = 1). White-noise LS of the ARX structure is biased; the
  // prediction-error steps of 7.2 recover C and the plant.
  const Eigen::Index N = 5000;
  const Matrix u = prbs(1, N, 161);
  const Vector x = filter({1.0, 0.7}, {1.0}, white_noise(1, N, 162, 0.3).row(0).transpose());
  const Matrix y = simulate_armax(u, x);
  DisturbanceModelOptions o;
  o.least_squares.regressor.mu = 1;
  o.least_squares.regressor.n = 2;
  o.c_order = 1;
  const DisturbanceModelResult r = estimate_disturbance_model(y, u, o);
  LeastSquaresOptions white = o.least_squares;
  const LeastSquaresResult ls = estimate_armarkov(y, u, white);
  std::printf(
      "[ C (7.2) ] C = 1 + %.4f z^-1 (true 0.7) after %d iterations (converged %d); max plant error %.4f vs "
      "white-noise LS %.4f;"
      " innovation variance %.4f (true 0.09)\n",
      r.c_polynomials[0][1], r.iterations, r.converged ? 1 : 0, max_plant_error(r.model), max_plant_error(ls.model),
      r.innovation_variance(0));
  EXPECT_NEAR(r.c_polynomials[0][1], 0.7, 0.05);
  EXPECT_TRUE(r.converged);
  EXPECT_LT(max_plant_error(r.model), 0.03);
  EXPECT_LT(max_plant_error(r.model), 0.5 * max_plant_error(ls.model));
  EXPECT_NEAR(r.innovation_variance(0), 0.09, 0.01);
  ASSERT_GE(r.loss_history.size(), 2u);
  EXPECT_LT(r.loss_history.back(), r.loss_history.front());
}

TEST(IdentDisturbance, TypeIWithObserverPolynomial) {
  // x = C / Delta e with C = 1 - 0.6 z^-1, identified in the differenced form.
  const Eigen::Index N = 5000;
  const Matrix u = prbs(1, N, 171);
  const Vector x = filter({1.0, -0.6}, {1.0, -1.0}, white_noise(1, N, 172, 0.05).row(0).transpose());
  const Matrix y = simulate_armax(u, x);
  DisturbanceModelOptions o;
  o.least_squares.regressor.mu = 1;
  o.least_squares.regressor.n = 2;
  o.least_squares.regressor.type_I = true;
  o.c_order = 1;
  const DisturbanceModelResult r = estimate_disturbance_model(y, u, o);
  std::printf("[ C (7.2), type-I ] C = 1 + %.4f z^-1 (true -0.6), plant error %.4f, %d iterations\n",
              r.c_polynomials[0][1], max_plant_error(r.model), r.iterations);
  EXPECT_NEAR(r.c_polynomials[0][1], -0.6, 0.05);
  EXPECT_LT(max_plant_error(r.model), 0.02);
}

TEST(IdentDisturbance, OptionsValidate) {
  DisturbanceModelOptions o;
  o.least_squares.regressor.n = 1;
  o.c_order = 0;
  EXPECT_TRUE(o.validate().has_value());
  o.c_order = 2;
  o.long_ar_order = 1;
  EXPECT_TRUE(o.validate().has_value());
  o.long_ar_order = 0;
  EXPECT_FALSE(o.validate().has_value());
}
