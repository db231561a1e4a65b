// The 4x4 limit cycle: a 4x4 plant with a different time constant on every channel, under
// rate limits, rides its rate limits bang-bang (the move's sign flips interval after
// interval, the unconstrained optimum far from the move). This test pins the cause:
//  - not the move problem: every interval is answered by the dual active-set stage with its
//    KKT certificate (the chain's answer is the optimum of the problem it is given);
//  - not the predictor: without noise its free response equals the plant's own future with
//    the input held to 1e-9;
//  - the model's disturbance structure: with C = 1 the disturbance enters the model's
//    equation (v = e / Delta, 6.3), so the predictions pass the measurement noise through
//    1/A, A the row-wise common denominator of four distinct slow poles (and, for mu > 1,
//    the ARMarkov form's extra residual roots, |z| up to about 114 at mu = 20): the free
//    response is off by orders of magnitude more than the noise and the moves chase it. With
//    the observer polynomial C = A (chapter 7: an output-additive disturbance) the same loop
//    is calm. A configuration choice, not a defect of the code.
#include "core/control/controller.hpp"
#include "core/control/loop_controller.hpp"
#include "core/control/predictor.hpp"
#include "core/model/transfer_function.hpp"
#include "core/sim/plant.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

namespace {

using namespace armpc;

TransferMatrix plant_4x4() {
  TransferMatrix p{4, 4, {}};
  const double gain[4][4] = {{1.0, 0.4, -0.3, 0.2}, {0.3, 1.2, 0.25, -0.2},
                             {-0.2, 0.3, 0.9, 0.35}, {0.25, -0.15, 0.3, 1.1}};
  const double tau[4][4] = {{5.0, 8.0, 12.0, 6.5}, {9.0, 4.0, 7.0, 11.0},
                            {10.0, 6.0, 3.5, 8.5}, {7.5, 13.0, 5.5, 4.5}};
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j)
      p.channels.push_back(c2d_zero_order_hold({gain[i][j]}, {tau[i][j], 1.0}, 1.0, 1 + (i + j) % 3));
  return p;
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
  LoopDesign ld;
  ld.model = model;
  ld.controllers = {t};
  ld.limits = {Vector::Constant(4, -0.1), Vector::Constant(4, 0.1), Vector::Constant(4, -0.5),
               Vector::Constant(4, 0.5)};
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
  const double steps[4][5] = {{0.3, -0.2, 0.1, 0.25, -0.1}, {-0.1, 0.2, 0.3, -0.2, 0.1},
                              {0.2, 0.1, -0.3, 0.0, 0.2}, {0.0, -0.25, 0.2, 0.1, -0.2}};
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
    for (int i = 0; i < 4; ++i)
      out.sign_flips += std::abs(std::abs(mv.du[i]) - 0.1) < 1e-9 && mv.du[i] * last[i] < 0.0;
    last = mv.du;
    ++out.intervals;
    plant.apply(mv.u);
  }
  return out;
}

TEST(QpLimitCycle, FourByFourCycleComesFromTheDisturbanceModelNotTheSolverOrPredictor) {
  const double variance = 1e-4;  // noise std about 0.017 after the 1/(1 - 0.8 z^-1) filter
  const LoopFigures clean = run_loop(20, false, 0.0);
  const LoopFigures noisy = run_loop(20, false, variance);
  const LoopFigures arx = run_loop(1, false, variance);
  const LoopFigures observer = run_loop(1, true, variance);
  std::printf("[ qp ] 4x4, 400 samples: free-response error / rate-limit sign flips: noise free mu 20 "
              "%.2e / %d; noisy mu 20, C = 1: %.3g / %d; noisy mu 1, C = 1: %.3g / %d; noisy mu 1, "
              "C = A: %.3g / %d\n",
              clean.free_response_error, clean.sign_flips, noisy.free_response_error, noisy.sign_flips,
              arx.free_response_error, arx.sign_flips, observer.free_response_error, observer.sign_flips);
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
