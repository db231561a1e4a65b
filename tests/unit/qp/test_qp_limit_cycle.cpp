// The 4x4 limit cycle: a 4x4 plant with a different time constant on every channel, under
// rate limits, rides its rate limits bang-bang (the move's sign flips interval after
// interval, the unconstrained optimum far from the move). This test pins the cause:
//  - not the move problem: every interval is answered by the dual active-set stage with its
//    KKT certificate (the chain's answer is the optimum of the problem it is given);
//  - not the predictor: without noise its free response equals the plant's own future with
//    the input held to 1e-9;
//  - the model's noise gain: the exact form of this plant (row-wise common denominator a of
//    four distinct slow poles, 1/a with a DC gain in the thousands) weighs the measured
//    outputs mu samples back by the tail of 1/a's impulse response (alpha_j in the hundreds
//    at mu 20); in the predictor of (7.10) those terms take the measured outputs directly, so
//    a unit of measurement noise moves the free response by about 740 units (mu 20, C = 1;
//    8400 at mu 1 with C = 1, where the recursion through A does it). The free response is
//    then off by hundreds of noise widths and the moves chase it on their rate limits. At
//    mu >= N2 an observer polynomial cannot help (those terms bypass 1/C: 396 with C = a_i);
//    at mu 1 the observer C = A (chapter 7: an output-additive disturbance) makes the gain
//    exactly 1 and the same loop is calm. A configuration choice, not a defect of the code: bench_qp's
//    4x4 sequence now uses mu 1, C = A and keeps the cycling loop as "4x4 M10 cycle".
#include "core/control/controller.hpp"
#include "core/control/loop_controller.hpp"
#include "core/control/predictor.hpp"
#include "core/model/transfer_function.hpp"
#include "core/sim/plant.hpp"
#include "support/plant_fixtures.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

namespace {

using namespace armpc;

using armpc::test::plant_4x4;

// The loop's controller; with c_equals_a the observer polynomial C = A, row by row.
ControllerTuning tuning_4x4(const ArmarkovModel& model, bool c_equals_a) {
  ControllerTuning t;
  t.id = "4x4";
  t.prediction_horizon = 20;
  t.control_horizon = 10;
  t.move_weight = Vector::Constant(4, 0.5);
  if (c_equals_a)
    for (int i = 0; i < 4; ++i) {
      Polynomial c{1.0};
      for (const Matrix& A : model.ar_blocks) c.push_back(A(i, i));  // row-wise: A_j diagonal
      t.observer_polynomial.push_back(c);
    }
  return t;
}

struct LoopFigures {
  double free_response_error = 0.0;  // max |y(k+i|k) - plant's y(k+i) with u held|
  int sign_flips = 0;                // a move on its rate limit with the opposite sign of the last
  int certified = 0;                 // intervals answered by an optimiser with a certificate
  int intervals = 0;
};

// Closed loop of 400 samples, setpoint changes every 80; noise_variance 0 = noise free.
LoopFigures run_loop(int mu, bool c_equals_a, double noise_variance) {
  const TransferMatrix tm = plant_4x4();
  const ArmarkovModel model = armarkov_from_transfer_matrix(tm, mu, minimum_residual_order(tm));
  const ControllerTuning t = tuning_4x4(model, c_equals_a);
  LoopDesign ld;
  ld.model = model;
  ld.controllers = {t};
  ld.limits = {Vector::Constant(4, -0.1),
               Vector::Constant(4, 0.1),
               Vector::Constant(4, -0.5),
               Vector::Constant(4, 0.5),
               {},
               {}};  // no soft rows
  LoopController loop(ld);
  LoopHistory hist(model, 0);
  FreeResponsePredictor pred(model, t);
  std::vector<sim::NoiseSpec> noise;
  if (noise_variance > 0.0)
    for (int i = 0; i < 4; ++i) noise.push_back({i, noise_variance, {1.0}, {1.0, -0.8}});
  sim::TransferFunctionPlant plant(tm, {}, noise, 7);
  plant.reset(Vector::Zero(4));
  const Vector y0 = plant.measure();
  loop.reset(y0, Vector::Zero(4));
  hist.reset(y0, Vector::Zero(4));
  pred.reset(hist);
  Vector f = Vector::Zero(80), ss = Vector::Zero(4), last = Vector::Zero(4), r = Vector::Zero(4);
  const double steps[4][5] = {{0.3, -0.2, 0.1, 0.25, -0.1},
                              {-0.1, 0.2, 0.3, -0.2, 0.1},
                              {0.2, 0.1, -0.3, 0.0, 0.2},
                              {0.0, -0.25, 0.2, 0.1, -0.2}};
  LoopFigures out;
  for (int k = 0; k < 400; ++k) {
    if (k % 80 == 10)
      for (int i = 0; i < 4; ++i) r[i] = steps[i][(k / 80) % 5];
    const Vector y = plant.measure();
    const Vector up = plant.applied_input();
    hist.push(y, up);
    pred.update(hist);
    pred.predict(hist, f, ss);
    // The plant's own future with the input held (the same noise realisation: a copy).
    sim::TransferFunctionPlant ahead = plant;
    ahead.apply(up);
    for (int i = 0; i < 20; ++i) {
      const Vector yi = ahead.measure();
      out.free_response_error = std::max(out.free_response_error, (yi - f.segment(4 * i, 4)).lpNorm<Eigen::Infinity>());
      ahead.apply(up);
    }
    const LoopMove& mv = loop.step(y, up, r, 0.0);
    const ControllerSolveReport& rep = mv.reports[0];
    out.certified += rep.status == qp::SolveStatus::solved &&
                     (rep.stage == qp::Stage::shortcut || rep.stage == qp::Stage::active_set);
    for (int i = 0; i < 4; ++i) out.sign_flips += std::abs(std::abs(mv.du[i]) - 0.1) < 1e-9 && mv.du[i] * last[i] < 0.0;
    last = mv.du;
    ++out.intervals;
    plant.apply(mv.u);
  }
  return out;
}

// Noise gain of the free response: the standard deviation of f(k+i|k) per unit of white
// measurement noise on every output (inputs zero), worst over outputs and horizon. The
// predictor is linear, so it is the root sum of squares of its impulse response to one unit
// of noise on one output at one sample, summed over the outputs and the samples after it.
double free_response_noise_gain(const ArmarkovModel& model, const ControllerTuning& t) {
  const int ny = model.ny(), n2 = t.prediction_horizon;
  LoopHistory hist(model, 0);
  FreeResponsePredictor pred(model, t);
  Vector f = Vector::Zero(n2 * ny), ss = Vector::Zero(ny), sum_sq = Vector::Zero(n2 * ny);
  for (int o = 0; o < ny; ++o) {
    hist.reset(Vector::Zero(ny), Vector::Zero(model.nu()));
    pred.reset(hist);
    for (int k = 0; k < 3000; ++k) {  // long enough for the filter 1/C to die out
      const Vector y = k == 0 ? Vector(Vector::Unit(ny, o)) : Vector(Vector::Zero(ny));
      hist.push(y, Vector::Zero(model.nu()));
      pred.update(hist);
      pred.predict(hist, f, ss);
      sum_sq += f.cwiseAbs2();
    }
  }
  return std::sqrt(sum_sq.maxCoeff());
}

// The same gain in closed form for mu >= N2 and C = 1, from (7.10): every predicted output
// is f_i(k+h) = -sum_j a_j y_i(k + h - lag_j) + x_i(k), x_i(k) = y_i(k) + sum_j a_j y_i(k - lag_j)
// (inputs zero; A_j diagonal in the exact row-wise form), so its noise gain is the norm of
// those coefficients on the lags.
double noise_gain_closed_form(const ArmarkovModel& model, int n2) {
  double worst = 0.0;
  for (int i = 0; i < model.ny(); ++i)
    for (int h = 1; h <= n2; ++h) {
      std::vector<double> coef(static_cast<std::size_t>(model.memory() + 1), 0.0);
      coef[0] += 1.0;
      for (int j = 1; j <= model.n(); ++j) {
        const double a = model.ar_blocks[static_cast<std::size_t>(j - 1)](i, i);
        coef[static_cast<std::size_t>(model.output_lag(j))] += a;
        coef[static_cast<std::size_t>(model.output_lag(j) - h)] -= a;
      }
      double ss = 0.0;
      for (double c : coef) ss += c * c;
      worst = std::max(worst, std::sqrt(ss));
    }
  return worst;
}

// The cause itself, without a closed loop: the exact ARMarkov form of this plant weighs the
// measured outputs mu samples back by the tail of 1/a's impulse response (a the row's
// fourth-order common denominator, DC gain 1/prod(1 - p) in the thousands), so a unit of
// measurement noise moves the free response by hundreds of units. An observer polynomial
// cannot help at mu >= N2 (those terms bypass 1/C); at mu 1 the observer C = A removes them.
TEST(QpLimitCycle, ExactFormAmplifiesMeasurementNoiseInTheFreeResponse) {
  const TransferMatrix tm = plant_4x4();
  const int n = minimum_residual_order(tm);
  const ArmarkovModel m20 = armarkov_from_transfer_matrix(tm, 20, n);
  const ArmarkovModel m1 = armarkov_from_transfer_matrix(tm, 1, n);
  const double g20 = free_response_noise_gain(m20, tuning_4x4(m20, false));
  const double g20_closed = noise_gain_closed_form(m20, 20);
  ControllerTuning t20_observer = tuning_4x4(m20, false);  // C = a_i, the row's common denominator
  for (int i = 0; i < 4; ++i) t20_observer.observer_polynomial.push_back(common_denominator_row(tm, i).denominator);
  const double g20_observer = free_response_noise_gain(m20, t20_observer);
  const double g1 = free_response_noise_gain(m1, tuning_4x4(m1, false));
  const double g1_observer = free_response_noise_gain(m1, tuning_4x4(m1, true));
  std::printf(
      "[ qp ] 4x4 free-response noise gain: mu 20, C = 1: %.4g (closed form %.4g); mu 20, C = a_i: "
      "%.4g; mu 1, C = 1: %.4g; mu 1, C = A: %.4g\n",
      g20, g20_closed, g20_observer, g1, g1_observer);
  EXPECT_NEAR(g20, g20_closed, 1e-9 * g20_closed);
  EXPECT_GT(g20, 100.0);
  EXPECT_GT(g20_observer, 100.0);  // the measured outputs mu back bypass 1/C
  EXPECT_GT(g1, 100.0);
  // With C = A at mu 1 the predictor is the independent model plus the current offset
  // y(k) - y_m(k): a unit of noise moves the free response by exactly one unit.
  EXPECT_NEAR(g1_observer, 1.0, 1e-9);
}

TEST(QpLimitCycle, FourByFourCycleComesFromTheDisturbanceModelNotTheSolverOrPredictor) {
  const double variance = 1e-4;  // noise std about 0.017 after the 1/(1 - 0.8 z^-1) filter
  const LoopFigures clean = run_loop(20, false, 0.0);
  const LoopFigures noisy = run_loop(20, false, variance);
  const LoopFigures arx = run_loop(1, false, variance);
  const LoopFigures observer = run_loop(1, true, variance);
  std::printf(
      "[ qp ] 4x4, 400 samples: free-response error / rate-limit sign flips: noise free mu 20 "
      "%.2e / %d; noisy mu 20, C = 1: %.3g / %d; noisy mu 1, C = 1: %.3g / %d; noisy mu 1, "
      "C = A: %.3g / %d\n",
      clean.free_response_error, clean.sign_flips, noisy.free_response_error, noisy.sign_flips, arx.free_response_error,
      arx.sign_flips, observer.free_response_error, observer.sign_flips);
  // The solver answers every interval exactly, cycle or not.
  for (const LoopFigures* l : {&clean, &noisy, &arx, &observer}) EXPECT_EQ(l->certified, l->intervals);
  // The predictor is exact on the noise-free loop, which does not cycle.
  EXPECT_LT(clean.free_response_error, 1e-9);
  EXPECT_LT(clean.sign_flips, 20);
  // With noise and C = 1 the free response is off by far more than the noise and the moves
  // flip on their rate limits most intervals; with C = A both go away.
  EXPECT_GT(noisy.free_response_error, 100.0 * std::sqrt(variance));
  EXPECT_GT(arx.free_response_error, 100.0 * std::sqrt(variance));
  EXPECT_GT(noisy.sign_flips, 400);
  EXPECT_GT(arx.sign_flips, 400);
  EXPECT_LT(observer.free_response_error, arx.free_response_error / 100.0);
  EXPECT_LT(observer.sign_flips, arx.sign_flips / 20);
}

}  // namespace
