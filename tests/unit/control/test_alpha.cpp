// Alpha blending (11.1, 11.3), the Lemma 11.1 certificate, and the tuning surface (11.8).
#include <gtest/gtest.h>

#include "core/control/certificate.hpp"
#include "core/control/loop_controller.hpp"
#include "support/plant_fixtures.hpp"
#include "support/tunings.hpp"

using namespace armpc;

namespace {
using armpc::test::thesis_plant;
ControllerTuning tuning(const char* id, int m, double gamma, double lambda) {
  ControllerTuning t = armpc::test::controller_tuning(id, 10, m, 1, lambda);
  t.steady_state_weight = gamma;
  return t;
}
}  // namespace

TEST(Alpha, BlendedMoveAndGainAreExactlyTheConvexCombination) {
  const ArmarkovModel model = armarkov_from_transfer_matrix(thesis_plant(), 10, 3);
  const auto c0 = tuning("conservative", 1, 1.0, 0.5), c1 = tuning("aggressive", 2, 0.0, 0.0);
  LoopController blend(LoopDesign{model, {c0, c1}, {}, {}});
  LoopController only0(LoopDesign{model, {c0}, {}, {}}), only1(LoopDesign{model, {c1}, {}, {}});
  Vector y = Vector::Zero(1), u = Vector::Zero(1);
  const Vector r = Vector::Constant(1, 1.0);
  for (int k = 0; k < 20; ++k) {
    const double alpha = 0.05 * k;
    y(0) = 0.1 * k;
    const double d0 = only0.step(y, u, r, 0.0).du(0), d1 = only1.step(y, u, r, 0.0).du(0);
    const double db = blend.step(y, u, r, alpha).du(0);
    EXPECT_NEAR(db, (1.0 - alpha) * d0 + alpha * d1, 1e-12);
  }
  // Gains: K_a = K_0 + a (K_1 - K_0) (11.3), via the state feedback of each design.
  const DualModelStateSpace ss = dual_model_state_space(model);
  const ControllerDesign d0(model, c0), d1(model, c1);
  const Matrix k0 = state_feedback(d0, ss).k_state.topRows(1), k1 = state_feedback(d1, ss).k_state.topRows(1);
  const Realization p = minimal_realization(model);
  const Matrix kobs = deadbeat_observer_gain(model, ss);
  const Matrix a0 = closed_loop_matrix(p, ss, kobs, k0), a1 = closed_loop_matrix(p, ss, kobs, k1);
  for (double a : {0.0, 0.3, 0.7, 1.0}) {
    const Matrix ka = k0 + a * (k1 - k0);
    const Matrix acl = closed_loop_matrix(p, ss, kobs, ka);
    EXPECT_LT((acl - ((1 - a) * a0 + a * a1)).cwiseAbs().maxCoeff(), 1e-12);  // affine in alpha
  }
}

TEST(Alpha, CertificateMatchesHandComputedNormsOnSmallCase) {
  // Two 2x2 closed-loop matrices with norms computed by hand:
  // A0 = [[0.5, 0.2], [0.1, 0.3]]: 1-norm max(0.6, 0.5) = 0.6, inf-norm max(0.7, 0.4) = 0.7.
  // A1 = [[0.2, -0.6], [0.0, 0.4]]: 1-norm max(0.2, 1.0) = 1.0, inf-norm max(0.8, 0.4) = 0.8.
  Matrix a0(2, 2), a1(2, 2);
  a0 << 0.5, 0.2, 0.1, 0.3;
  a1 << 0.2, -0.6, 0.0, 0.4;
  const AlphaCertificate c = certify_alpha_pair(a0, a1, 21);
  EXPECT_DOUBLE_EQ(c.norms0.one, 0.6);
  EXPECT_DOUBLE_EQ(c.norms0.inf, 0.7);
  EXPECT_DOUBLE_EQ(c.norms1.one, 1.0);
  EXPECT_DOUBLE_EQ(c.norms1.inf, 0.8);
  // 2-norm of A1: sqrt of the largest eigenvalue of A1'A1 = [[0.04, -0.12], [-0.12, 0.52]].
  const double t = 0.56, det = 0.04 * 0.52 - 0.12 * 0.12;
  EXPECT_NEAR(c.norms1.two, std::sqrt(t / 2 + std::sqrt(t * t / 4 - det)), 1e-12);
  EXPECT_TRUE(c.certified_plain);
  EXPECT_EQ(c.plain_norm, "2");  // 1-norm fails on A1 (= 1), 2-norm is the first below 1 for both
  // Spectral radii on the grid equal directly computed eigenvalues of the blend.
  for (std::size_t i = 0; i < c.alpha_grid.size(); ++i) {
    const double a = c.alpha_grid[i];
    const Matrix m = (1 - a) * a0 + a * a1;
    const double tr = m.trace(), dt = m.determinant(), disc = tr * tr / 4 - dt;
    const double rho =
        disc >= 0 ? std::max(std::abs(tr / 2 + std::sqrt(disc)), std::abs(tr / 2 - std::sqrt(disc))) : std::sqrt(dt);
    EXPECT_NEAR(c.radius_grid[i], rho, 1e-12);
  }
  // A pair whose plain norms all exceed 1 though both are stable: the weighted norm decides.
  Matrix b0(2, 2), b1(2, 2);
  b0 << 0.5, 4.0, 0.0, 0.5;
  b1 << 0.4, 3.0, 0.0, 0.6;
  const AlphaCertificate w = certify_alpha_pair(b0, b1, 11);
  EXPECT_FALSE(w.certified_plain);
  EXPECT_TRUE(w.certified_weighted);
  EXPECT_LT(w.weighted_norm0, 1.0);
  EXPECT_LT(w.weighted_norm1, 1.0);
}

TEST(Alpha, ThesisPairIsStableOverTheGridAndTheMinimalRealizationHasThePlantOrder) {
  const ArmarkovModel model = armarkov_from_transfer_matrix(thesis_plant(), 10, 3);
  const Realization p = minimal_realization(model);
  EXPECT_EQ(p.a.rows(), 3);  // the third-order plant: mu - 1 cancelling poles removed
  const ControllerDesign d0(model, tuning("M1", 1, 0.0, 0.0)), d1(model, tuning("M2", 2, 0.0, 0.0));
  const AlphaCertificate c = certify_alpha_pair(model, d0, d1);
  for (double r : c.radius_grid) EXPECT_LT(r, 1.0);
  EXPECT_LT(c.radius0, 1.0);
  EXPECT_LT(c.radius1, 1.0);
}

TEST(Alpha, ThreeControllerSurfaceBlendsTowardTheFailSafe) {
  const ArmarkovModel model = armarkov_from_transfer_matrix(thesis_plant(), 10, 3);
  const auto c1 = tuning("C1", 1, 0.0, 0.0), c3 = tuning("C3", 2, 0.0, 0.0), c2 = tuning("C2-failsafe", 1, 1.0, 1.0);
  LoopController surface(LoopDesign{model, {c1, c3, c2}, {}, {}});
  LoopController a(LoopDesign{model, {c1}, {}, {}}), b(LoopDesign{model, {c3}, {}, {}}),
      f(LoopDesign{model, {c2}, {}, {}});
  const Vector y = Vector::Constant(1, 0.2), u = Vector::Zero(1), r = Vector::Constant(1, 1.0);
  const double alpha1 = 0.5, w = 0.25;
  const double expect = (1 - w) * ((1 - alpha1) * a.step(y, u, r, 0).du(0) + alpha1 * b.step(y, u, r, 0).du(0)) +
                        w * f.step(y, u, r, 0).du(0);
  EXPECT_NEAR(surface.step(y, u, r, alpha1, w).du(0), expect, 1e-12);
}

TEST(Tuning, ValidateNamesTheFieldAndRejectsAnUnstableObserverPolynomial) {
  ControllerTuning t;
  t.id = "c";
  EXPECT_FALSE(t.validate(1, 1));
  t.control_horizon = 11;
  ASSERT_TRUE(t.validate(1, 1));
  EXPECT_NE(t.validate(1, 1)->find("control_horizon"), std::string::npos);
  t.control_horizon = 1;
  t.observer_polynomial = {{1.0, -0.8}};
  EXPECT_FALSE(t.validate(1, 1));
  t.observer_polynomial = {{1.0, -1.2}};  // root at z = 1.2
  ASSERT_TRUE(t.validate(1, 1));
  EXPECT_NE(t.validate(1, 1)->find("unit circle"), std::string::npos);
  t.observer_polynomial = {{1.0, -0.8}};
  t.move_weight = Vector::Constant(2, 1.0);
  ASSERT_TRUE(t.validate(1, 1));
  EXPECT_NE(t.validate(1, 1)->find("move_weight"), std::string::npos);
}
