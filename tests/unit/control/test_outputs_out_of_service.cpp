// Outputs out of service (without_outputs, LoopController::continue_from) against computations
// written here: the move of a design with output 2 out of service is the least-squares move of
// the problem with output 2's rows deleted from G, Q and the steady-state row (normal equations
// over the plant's own simulated step responses and DC gains), and switching designs between two
// intervals continues the same history as a design that ran from the start.
#include <gtest/gtest.h>

#include "core/control/loop_controller.hpp"
#include "core/sim/plant.hpp"
#include "support/plant_fixtures.hpp"
#include "support/tunings.hpp"

using namespace armpc;

namespace {

using armpc::test::wood_berry;

// G (N2 ny x M nu) from the plant's simulated unit step responses, one input at a time.
Matrix dynamic_matrix_from_plant(const TransferMatrix& tm, int n2, int m) {
  const int ny = tm.ny, nu = tm.nu;
  std::vector<Matrix> s(static_cast<std::size_t>(n2) + 1, Matrix::Zero(ny, nu));
  for (int j = 0; j < nu; ++j) {
    sim::TransferFunctionPlant p(tm);
    p.reset(Vector::Zero(nu));
    p.measure();
    const Vector step = Vector::Unit(nu, j);
    p.apply(step);
    for (int t = 1; t <= n2; ++t) {
      s[static_cast<std::size_t>(t)].col(j) = p.measure();
      p.apply(step);
    }
  }
  Matrix g = Matrix::Zero(n2 * ny, m * nu);
  for (int t = 1; t <= n2; ++t)
    for (int k = 0; k < m && k < t; ++k) g.block((t - 1) * ny, k * nu, ny, nu) = s[static_cast<std::size_t>(t - k)];
  return g;
}

ControllerTuning tuning(int n2, int m, double lambda, double gamma_inf) {
  ControllerTuning t = armpc::test::controller_tuning("c", n2, m, 2, lambda);
  t.output_weight = (Vector(2) << 1.0, 2.0).finished();
  t.steady_state_weight = gamma_inf;
  return t;
}

LoopDesign design(double gamma_inf, bool rate_limited) {
  const TransferMatrix p = wood_berry();
  LoopDesign d{armarkov_from_transfer_matrix(p, 26, minimum_residual_order(p)),
               {tuning(20, 3, 0.5, gamma_inf)},
               MoveLimits::unlimited(2),
               {}};
  if (rate_limited) {
    d.limits.du_min.setConstant(-0.02);
    d.limits.du_max.setConstant(0.02);
  }
  return d;
}

}  // namespace

// From a steady operating point (y0, u0) the free response is y0 held (C = 1) and the predicted
// steady state is y0: the move minimises q1 |r1 - y0_1 - G_1 dU|^2 + lambda |dU|^2 +
// gamma |r1 - y0_1 - S_inf,1 du(k)|^2 with output 2's rows gone. The full design's move differs.
TEST(OutputsOutOfService, ReducedMoveIsTheDirectSolveWithTheRowsDeleted) {
  const int n2 = 20, m = 3, ny = 2;
  const double lambda = 0.5, gamma = 0.7, q1 = 1.0;
  LoopController full(design(gamma, false)), reduced(without_outputs(design(gamma, false), 0b10));
  const Vector y0 = (Vector(2) << 0.4, -0.3).finished(), u0 = (Vector(2) << 0.1, 0.05).finished();
  const Vector r = (Vector(2) << 1.0, 0.6).finished();
  full.reset(y0, u0);
  reduced.reset(y0, u0);
  const Vector du_full = full.step(y0, u0, r, 0.0).controller_moves[0];
  const Vector du_reduced = reduced.step(y0, u0, r, 0.0).controller_moves[0];

  const Matrix g = dynamic_matrix_from_plant(wood_berry(), n2, m);
  Matrix g1(n2, m * 2);  // output 1's rows of G only
  for (int t = 0; t < n2; ++t) g1.row(t) = g.row(t * ny);
  Matrix x1 = Matrix::Zero(1, m * 2);  // the steady-state row of output 1: [12.8, -18.9, 0, ..]
  x1(0, 0) = 12.8;
  x1(0, 1) = -18.9;
  const Matrix h = q1 * g1.transpose() * g1 + lambda * Matrix::Identity(m * 2, m * 2) + gamma * x1.transpose() * x1;
  const double e1 = r(0) - y0(0);
  const Vector expected = h.ldlt().solve(q1 * g1.transpose() * Vector::Constant(n2, e1) + gamma * x1.transpose() * e1);
  EXPECT_LT((du_reduced - expected).cwiseAbs().maxCoeff(), 1e-7 * expected.cwiseAbs().maxCoeff())
      << du_reduced.transpose() << "\nvs\n"
      << expected.transpose();
  EXPECT_GT((du_full - du_reduced).cwiseAbs().maxCoeff(), 1e-3)
      << "output 2's error must have weighed in the full design";
}

// Rate limited (a move problem per interval): the reduced design switched in between two
// intervals by continue_from gives, from then on, the moves of the reduced design that ran on the
// same measurements from the start (the state is the measured history, not the moves).
TEST(OutputsOutOfService, SwitchingDesignsContinuesTheSameHistory) {
  LoopController full(design(0.0, true)), switched(without_outputs(design(0.0, true), 0b10)),
      from_start(without_outputs(design(0.0, true), 0b10));
  sim::TransferFunctionPlant plant(wood_berry());
  plant.reset(Vector::Zero(2));
  const Vector r = (Vector(2) << 1.0, -0.5).finished();
  const int switch_at = 25;
  double worst = 0.0, moved = 0.0;
  for (int k = 0; k < 60; ++k) {
    const Vector y = plant.measure(), u_prev = plant.applied_input();
    const LoopMove& reference = from_start.step(y, u_prev, r, 0.0);
    const Vector du_reference = reference.du;
    Vector du;
    if (k < switch_at) {
      du = full.step(y, u_prev, r, 0.0).du;
    } else {
      if (k == switch_at) {
        ASSERT_TRUE(switched.continue_from(full));
      }
      du = switched.step(y, u_prev, r, 0.0).du;
      worst = std::max(worst, (du - du_reference).cwiseAbs().maxCoeff());
      moved = std::max(moved, du.cwiseAbs().maxCoeff());
    }
    EXPECT_LE(du.cwiseAbs().maxCoeff(), 0.02 + 1e-12) << "k " << k;
    plant.apply(u_prev + du);
  }
  EXPECT_LT(worst, 1e-8);
  EXPECT_GT(moved, 1e-3);
  // A design of another model has another state: refused, nothing changed.
  LoopDesign other = design(0.0, true);
  other.model = armarkov_from_transfer_matrix(wood_berry(), 20, minimum_residual_order(wood_berry()));
  LoopController different(other);
  EXPECT_FALSE(different.continue_from(full));
}

// Every output out of service leaves no objective: the tuning says so.
TEST(OutputsOutOfService, EveryOutputOutIsRefused) {
  EXPECT_THROW(LoopController(without_outputs(design(0.0, false), 0b11)), DesignError);
  ControllerTuning t = tuning(20, 3, 0.5, 0.0);
  t.outputs_out_of_service = 0b100;
  ASSERT_TRUE(t.validate(2, 2));
  EXPECT_NE(t.validate(2, 2)->find("beyond ny"), std::string::npos) << *t.validate(2, 2);
}
