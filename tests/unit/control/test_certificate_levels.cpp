// Certificate levels of a blended loop: the common quadratic Lyapunov function by SDP
// (switching), the exact frozen-alpha segment test (frozen), and the slowly-varying rate bound.
// Every claim is checked here independently of the code that produced it: eigenvalues of the
// returned P and of rho^2 P - A_i' P A_i, closed-form crossing alphas, dense eigenvalue sweeps,
// and a time-varying simulation at the rate limit.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <random>

#include "core/control/certificate.hpp"
#include "core/control/loop_controller.hpp"
#include "support/plant_fixtures.hpp"

using namespace armpc;

namespace {

double radius(const Matrix& a) {
  const Eigen::ComplexEigenSolver<Eigen::MatrixXcd> es(a.cast<std::complex<double>>());
  return es.eigenvalues().cwiseAbs().maxCoeff();
}
double min_eigenvalue(const Matrix& s) { return Eigen::SelfAdjointEigenSolver<Matrix>(s).eigenvalues()(0); }

// The Lyapunov inequalities on P, computed here: P > 0 and rho^2 P - A' P A > 0 for each A.
void expect_common_lyapunov(const std::vector<Matrix>& vertices, const Matrix& p, double rho) {
  ASSERT_GT(p.rows(), 0);
  EXPECT_EQ((p - p.transpose()).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_GT(min_eigenvalue(p), 0.0);
  const Eigen::LLT<Matrix> llt(p);
  ASSERT_EQ(llt.info(), Eigen::Success);
  for (const Matrix& a : vertices) {
    const Matrix apa = a.transpose() * p * a;
    EXPECT_GT(min_eigenvalue(rho * rho * p - 0.5 * (apa + apa.transpose())), 0.0);
    // The same as an induced norm: ||L' A L^-T||_2 < rho with P = L L'.
    const Matrix l = llt.matrixL();
    const Matrix m = l.transpose() * a * l.transpose().inverse();
    EXPECT_LT(Eigen::JacobiSVD<Matrix>(m).singularValues()(0), rho);
  }
}

Matrix rotation(double theta) {
  Matrix r(2, 2);
  r << std::cos(theta), -std::sin(theta), std::sin(theta), std::cos(theta);
  return r;
}

Matrix random_matrix(std::mt19937& rng, int n) {
  std::normal_distribution<double> g(0.0, 1.0);
  Matrix a(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) a(i, j) = g(rng);
  return a;
}

// Two stable matrices whose blend is unstable: A(alpha) = [[0.5, 3 (1 - alpha)], [3 alpha, 0.5]]
// has eigenvalues 0.5 +- 3 sqrt(alpha (1 - alpha)), so +1 at alpha = (1 - sqrt(8/9)) / 2.
void unstable_blend_pair(Matrix& a0, Matrix& a1) {
  a0.resize(2, 2);
  a1.resize(2, 2);
  a0 << 0.5, 3.0, 0.0, 0.5;
  a1 << 0.5, 0.0, 3.0, 0.5;
}

// Every constant blend stable, alternate switching unstable: [[0.5, c], [0, 0.5]] and
// [[0.5, 0], [-c, 0.5]] with c = 1.6 have |lambda(alpha)|^2 = 0.25 + c^2 alpha (1 - alpha) <= 0.89,
// while A0 A1 has trace 0.5 - c^2 = -2.06 and det 0.0625 (spectral radius 2.03): no common P.
void frozen_only_pair(Matrix& a0, Matrix& a1) {
  a0.resize(2, 2);
  a1.resize(2, 2);
  a0 << 0.5, 1.6, 0.0, 0.5;
  a1 << 0.5, 0.0, -1.6, 0.5;
}

}  // namespace

TEST(CommonLyapunov, FindsAndVerifiesAKnownCommonQuadraticLyapunovFunction) {
  // A_i = T^-1 (0.8 U_i) T with U_i orthogonal: P = T'T makes both contractions by exactly 0.8,
  // and the SDP may only do better (down to the spectral radius 0.8: rho in [0.8, 0.8 + tol]).
  std::mt19937 rng(11);
  const int n = 6;
  const Matrix t = random_matrix(rng, n) + 3.0 * Matrix::Identity(n, n);
  std::vector<Matrix> vertices;
  for (int i = 0; i < 3; ++i) {
    const Matrix u = Eigen::HouseholderQR<Matrix>(random_matrix(rng, n)).householderQ();
    vertices.push_back(t.inverse() * (0.8 * u) * t);
  }
  const CommonLyapunovResult r = common_quadratic_lyapunov(vertices);
  ASSERT_TRUE(r.found);
  EXPECT_GE(r.rho, 0.8 - 1e-9);
  EXPECT_LE(r.rho, 0.8 + 2e-3);
  expect_common_lyapunov(vertices, r.p, r.rho);
}

TEST(CommonLyapunov, RefusesAPairWhoseBlendIsUnstable) {
  Matrix a0, a1;
  unstable_blend_pair(a0, a1);
  ASSERT_LT(radius(a0), 1.0);
  ASSERT_LT(radius(a1), 1.0);
  ASSERT_GT(radius(0.5 * (a0 + a1)), 1.0);  // no common P can exist
  const CommonLyapunovResult r = common_quadratic_lyapunov({a0, a1});
  EXPECT_FALSE(r.found);
  const BlendStability b = certify_blend({a0, a1});
  EXPECT_EQ(b.level, CertificateLevel::none);
  EXPECT_NE(b.detail.find("unstable from alpha"), std::string::npos) << b.detail;
}

TEST(CommonLyapunov, VerificationRejectsAWrongP) {
  Matrix a0, a1;
  frozen_only_pair(a0, a1);
  CommonLyapunovResult into;
  // P = I: A0' A0 - rho^2 I is indefinite for every rho < ||A0||_2 = 1.74.
  EXPECT_FALSE(verify_common_lyapunov({a0, a1}, Matrix::Identity(2, 2), 0.99, into));
  EXPECT_TRUE(verify_common_lyapunov({a0, a1}, Matrix::Identity(2, 2), 1.8, into));
  Matrix indefinite = Matrix::Identity(2, 2);
  indefinite(1, 1) = -1.0;
  EXPECT_FALSE(verify_common_lyapunov({a0}, indefinite, 1.8, into));
}

TEST(SegmentTest, FindsTheEigenvalueOneCrossingInClosedForm) {
  Matrix a0, a1;
  unstable_blend_pair(a0, a1);
  const SegmentStability s = frozen_segment_test(a0, a1);
  EXPECT_FALSE(s.stable);
  EXPECT_NEAR(s.unstable_from, (1.0 - std::sqrt(8.0 / 9.0)) / 2.0, 1e-9);
  // -1 is reached at alpha(1 - alpha) = 1/4, i.e. alpha = 1/2; and +1 again on the way back.
  ASSERT_EQ(s.crossings.size(), 3u);
  EXPECT_NEAR(s.crossings[1], 0.5, 1e-9);
  EXPECT_NEAR(s.crossings[2], (1.0 + std::sqrt(8.0 / 9.0)) / 2.0, 1e-9);
}

TEST(SegmentTest, FindsAComplexPairCrossingWithAFullRankChange) {
  // (0.5 + alpha) R(theta) beside a fixed stable block, in random coordinates: |lambda| = 1 at
  // alpha = 1/2 exactly, a complex pair (the bialternate, quadratic route).
  std::mt19937 rng(5);
  const int n = 5;
  Matrix b0 = Matrix::Zero(n, n), b1 = Matrix::Zero(n, n);
  b0.topLeftCorner(2, 2) = 0.5 * rotation(0.7);
  b1.topLeftCorner(2, 2) = 1.5 * rotation(0.7);
  Matrix fixed(3, 3);
  fixed << 0.3, 0.2, 0.0, -0.1, 0.4, 0.1, 0.0, 0.2, -0.5;
  b0.bottomRightCorner(3, 3) = fixed;
  b1.bottomRightCorner(3, 3) = fixed;
  const Matrix t = random_matrix(rng, n) + 2.0 * Matrix::Identity(n, n), ti = t.inverse();
  const SegmentStability s = frozen_segment_test(ti * b0 * t, ti * b1 * t);
  EXPECT_FALSE(s.stable);
  EXPECT_NEAR(s.unstable_from, 0.5, 1e-9);
}

TEST(SegmentTest, FindsAComplexPairCrossingWithARankOneChange) {
  // Companion matrices of z^2 - 0.6 z + (0.5 + alpha): the change is one row (one input, as in a
  // SISO loop), the roots are complex with |z|^2 = 0.5 + alpha: on the circle at alpha = 1/2.
  Matrix a0(2, 2), a1(2, 2);
  a0 << 0.6, -0.5, 1.0, 0.0;
  a1 << 0.6, -1.5, 1.0, 0.0;
  const SegmentStability s = frozen_segment_test(a0, a1);
  EXPECT_FALSE(s.stable);
  EXPECT_NEAR(s.unstable_from, 0.5, 1e-9);
}

TEST(SegmentTest, AgreesWithADenseEigenvalueSweepOnRandomStablePairs) {
  std::mt19937 rng(2026);
  int stable = 0, unstable = 0;
  const int sweep = 4001;
  for (int trial = 0; trial < 40; ++trial) {
    const int n = 3 + trial % 5;
    // Non-normal vertices (random eigenvectors), so that many blends leave the unit disc.
    auto vertex = [&] {
      const Matrix v = random_matrix(rng, n);
      const Matrix a = v * random_matrix(rng, n) * v.inverse();
      return Matrix(a * (0.95 / radius(a)));
    };
    const Matrix a0 = vertex(), a1 = vertex();
    const SegmentStability s = frozen_segment_test(a0, a1);
    // The first sweep point at or beyond the circle.
    double first = INFINITY;
    for (int i = 0; i < sweep && !std::isfinite(first); ++i) {
      const double alpha = double(i) / (sweep - 1);
      if (radius(a0 + alpha * (a1 - a0)) >= 1.0) first = alpha;
    }
    if (s.stable) {
      ++stable;
      EXPECT_FALSE(std::isfinite(first)) << "trial " << trial << ": the sweep is unstable at alpha " << first;
    } else {
      ++unstable;
      ASSERT_TRUE(std::isfinite(first)) << "trial " << trial << ": unstable from " << s.unstable_from;
      EXPECT_LE(s.unstable_from, first + 1e-12) << "trial " << trial;
      EXPECT_GT(s.unstable_from, first - 1.0 / (sweep - 1)) << "trial " << trial;
      EXPECT_NEAR(radius(a0 + s.unstable_from * (a1 - a0)), 1.0, 1e-8) << "trial " << trial;
    }
  }
  // Both outcomes occur, so both branches were compared.
  EXPECT_GT(stable, 3);
  EXPECT_GT(unstable, 3);
}

TEST(SegmentTest, BialternateProductHasTheEigenvalueProducts) {
  std::mt19937 rng(3);
  const Matrix a = random_matrix(rng, 4);
  const Eigen::VectorXcd l = a.eigenvalues();
  const Eigen::VectorXcd p = bialternate_product(a, a).eigenvalues();
  ASSERT_EQ(p.size(), 6);
  for (int i = 0; i < 4; ++i)
    for (int j = i + 1; j < 4; ++j) {
      const std::complex<double> prod = l(i) * l(j);
      EXPECT_LT((p.array() - prod).abs().minCoeff(), 1e-10) << i << "," << j;
    }
}

TEST(CertificateLevels, FrozenOnlyPairGetsARateLimitThatKeepsTheLoopStable) {
  Matrix a0, a1;
  frozen_only_pair(a0, a1);
  ASSERT_GT(radius(a0 * a1), 1.0);  // alternate switching diverges: no common P
  const BlendStability b = certify_blend({a0, a1});
  ASSERT_EQ(b.level, CertificateLevel::frozen) << b.method << " " << b.detail;
  EXPECT_NEAR(b.rho, std::sqrt(0.89), 1e-3);  // the sweep's largest frozen radius (alpha = 1/2)
  ASSERT_GT(b.alpha_rate_limit, 0.0);
  ASSERT_LT(b.alpha_rate_limit, 1.0);
  // Drive alpha back and forth between 0 and 1 at the rate limit, from many initial states:
  // the state decays (the bound's promise), while switching every sample diverges.
  const double delta = b.alpha_rate_limit;
  std::mt19937 rng(8);
  for (int trial = 0; trial < 5; ++trial) {
    Vector x = random_matrix(rng, 2).col(0), xs = x;
    double alpha = 0.0, dir = 1.0;
    const long steps = std::max(2000L, static_cast<long>(6.0 / delta));
    for (long k = 0; k < steps; ++k) {
      x = (a0 + alpha * (a1 - a0)) * x;
      if (k < 200) xs = (k % 2 ? a1 : a0) * xs;
      alpha += dir * delta;
      if (alpha >= 1.0 || alpha <= 0.0) {
        alpha = std::clamp(alpha, 0.0, 1.0);
        dir = -dir;
      }
    }
    EXPECT_LT(x.norm(), 1e-6);
    EXPECT_GT(xs.norm(), 1e6);
  }
}

TEST(CertificateLevels, TriangleOfThreeClosedLoops) {
  // Three contractions in one rotated norm: switching. Replacing one vertex by a matrix that is
  // stable alone but whose edge blends are not: none, naming the edge.
  const Matrix a0 = 0.6 * rotation(0.3), a1 = 0.5 * rotation(-1.0), a2 = 0.7 * rotation(2.0);
  const BlendStability good = certify_blend({a0, a1, a2});
  EXPECT_EQ(good.level, CertificateLevel::switching) << good.detail;
  EXPECT_LE(good.rho, 0.7 + 2e-3);
  expect_common_lyapunov({a0, a1, a2}, good.lyapunov.p, good.lyapunov.rho);
  Matrix b0, b1;
  unstable_blend_pair(b0, b1);
  const BlendStability bad = certify_blend({b0, b1, 0.5 * Matrix::Identity(2, 2)});
  EXPECT_EQ(bad.level, CertificateLevel::none);
  EXPECT_NE(bad.detail.find("edge (0,1)"), std::string::npos) << bad.detail;
  // Frozen-only pair plus its own centroid: edges exact, interior on the grid.
  Matrix f0, f1;
  frozen_only_pair(f0, f1);
  const BlendStability frozen = certify_blend({f0, f1, 0.5 * (f0 + f1)});
  EXPECT_EQ(frozen.level, CertificateLevel::frozen) << frozen.detail;
  EXPECT_NE(frozen.method.find("barycentric grid"), std::string::npos);
}

TEST(CertificateLevels, ThesisAlphaPairHasACommonLyapunovFunction) {
  // Example 11.1: plant (8.78), mu 10, n 3, N2 10, lambda 0, M = 1 vs M = 2 (thesis-alpha.yaml).
  const TransferMatrix plant = armpc::test::thesis_plant();
  const ArmarkovModel model = armarkov_from_transfer_matrix(plant, 10, 3);
  ControllerTuning t0, t1;
  t0.prediction_horizon = t1.prediction_horizon = 10;
  t0.control_horizon = 1;
  t1.control_horizon = 2;
  const ControllerDesign d0(model, t0), d1(model, t1);
  const Matrix a0 = design_closed_loop(model, d0), a1 = design_closed_loop(model, d1);
  const AlphaCertificate c = certify_alpha_pair(a0, a1);
  ASSERT_EQ(c.stability.level, CertificateLevel::switching) << c.stability.detail;
  // Lemma 11.1's plain and Lyapunov-weighted norms do not certify this pair; the SDP does.
  EXPECT_FALSE(c.certified_plain);
  EXPECT_FALSE(c.certified_weighted);
  EXPECT_LT(c.stability.rho, 1.0);
  EXPECT_GE(c.stability.rho, std::max(radius(a0), radius(a1)));
  expect_common_lyapunov({a0, a1}, c.stability.lyapunov.p, c.stability.rho);
  EXPECT_TRUE(c.segment.stable);  // switching implies frozen
}

namespace {

// A random stable non-normal n x n matrix (spectral radius `r`) and a change of rank `rank`.
Matrix random_stable(std::mt19937& rng, int n, double r) {
  const Matrix v = random_matrix(rng, n);
  const Matrix a = v * random_matrix(rng, n) * v.inverse();
  return a * (r / radius(a));
}

// The Wood-Berry column (Ts = 1 min), mu 26, n auto: the shipped 2x2 loops' model.
ArmarkovModel wood_berry_model() {
  const TransferMatrix p = armpc::test::wood_berry();
  return armarkov_from_transfer_matrix(p, 26, minimum_residual_order(p));
}

Matrix wood_berry_closed_loop(const ArmarkovModel& model, double move_weight) {
  ControllerTuning t;
  t.prediction_horizon = 30;
  t.control_horizon = 5;
  t.move_weight = Vector::Constant(2, move_weight);
  return design_closed_loop(model, ControllerDesign(model, t));
}

// min_i | |lambda_i(a)| - 1 |.
double distance_from_circle(const Matrix& a) {
  const Eigen::ComplexEigenSolver<Eigen::MatrixXcd> es(a.cast<std::complex<double>>());
  return (es.eigenvalues().cwiseAbs().array() - 1.0).abs().minCoeff();
}

// The first alpha of a dense sweep with spectral radius >= 1 (infinity if none).
double first_unstable_on_sweep(const Matrix& a0, const Matrix& a1, int points) {
  for (int i = 0; i < points; ++i) {
    const double alpha = double(i) / (points - 1);
    if (radius(a0 + alpha * (a1 - a0)) >= 1.0) return alpha;
  }
  return INFINITY;
}

}  // namespace

TEST(SegmentTest, LowRankPencilAgreesWithASweepAndTheBialternatePencilOnRandomLowRankChanges) {
  // A1 = A0 + G E with G, E of rank 1 or 2, as two controllers of a loop with one or two inputs:
  // the low-rank pencil's verdict and first crossing agree with a dense sweep, and it finds every
  // crossing the bialternate pencil finds.
  std::mt19937 rng(77);
  int stable = 0, unstable = 0, compared = 0;
  for (int trial = 0; trial < 24; ++trial) {
    const int n = 6 + trial % 9, r = 1 + trial % 2;
    const Matrix a0 = random_stable(rng, n, 0.9);
    const Matrix d = random_matrix(rng, n).leftCols(r) * random_matrix(rng, n).topRows(r);
    // Half the trials: the largest change 2^-k d that leaves A1 stable (the blends mostly stay
    // stable); the other half: a change 2^k d that makes A1 unstable (a crossing inside).
    double scale = 1.0;
    if (trial % 4 < 2)
      while (!(radius(a0 + scale * d) < 0.98)) scale *= 0.5;
    else
      while (radius(a0 + scale * d) < 1.05) scale *= 2.0;
    const Matrix a1 = a0 + scale * d;
    const SegmentStability lr = frozen_segment_test(a0, a1, SegmentMethod::low_rank);
    EXPECT_EQ(lr.method, SegmentMethod::low_rank);
    EXPECT_EQ(lr.change_rank, r) << "trial " << trial;
    // Every crossing found has an eigenvalue on the circle (not necessarily the largest one).
    for (double x : lr.crossings) EXPECT_LT(distance_from_circle(a0 + x * (a1 - a0)), 1e-8) << "trial " << trial;
    try {
      // The bialternate pencil's crossings are among them (its large QZ can also lose one).
      const SegmentStability bi = frozen_segment_test(a0, a1, SegmentMethod::bialternate);
      EXPECT_EQ(bi.method, SegmentMethod::bialternate);
      for (double x : bi.crossings) {
        double nearest = INFINITY;
        for (double y : lr.crossings) nearest = std::min(nearest, std::abs(x - y));
        EXPECT_LT(nearest, 1e-9) << "trial " << trial << ": bialternate crossing " << x;
      }
      ++compared;
    } catch (const DesignError& e) {
      // Its QZ can fail to converge on these sizes; the sweep below still checks.
      std::printf("trial %d (n %d): bialternate not compared: %s\n", trial, n, e.what());
    }
    const double first = first_unstable_on_sweep(a0, a1, 2001);
    if (lr.stable) {
      ++stable;
      EXPECT_FALSE(std::isfinite(first)) << "trial " << trial;
    } else {
      ++unstable;
      ASSERT_TRUE(std::isfinite(first)) << "trial " << trial;
      EXPECT_LE(lr.unstable_from, first + 1e-12);
      EXPECT_GT(lr.unstable_from, first - 1.0 / 2000);
      EXPECT_NEAR(radius(a0 + lr.unstable_from * (a1 - a0)), 1.0, 1e-8);
    }
  }
  EXPECT_GT(stable, 2);
  EXPECT_GT(unstable, 2);
  EXPECT_GE(compared, 16);
}

TEST(SegmentTest, LowRankPencilFindsARankTwoComplexPairCrossingInClosedForm) {
  // Two companion blocks z^2 - 0.6 z + (0.5 + alpha) and z^2 + 0.4 z + (0.7 + alpha), coupled by
  // a fixed upper block, in random coordinates: complex pairs on the circle at alpha = 0.3 and 0.5.
  std::mt19937 rng(19);
  const int n = 10;
  Matrix b0 = Matrix::Zero(n, n), b1;
  b0.block(0, 0, 2, 2) << 0.6, -0.5, 1.0, 0.0;
  b0.block(2, 2, 2, 2) << -0.4, -0.7, 1.0, 0.0;
  b0.block(4, 4, 6, 6) = random_stable(rng, 6, 0.5);
  b0.block(0, 4, 4, 6) = 0.3 * random_matrix(rng, 6).topRows(4);
  b1 = b0;
  b1(0, 1) -= 1.0;
  b1(2, 3) -= 1.0;
  const Matrix t = random_matrix(rng, n) + 3.0 * Matrix::Identity(n, n), ti = t.inverse();
  const SegmentStability s = frozen_segment_test(ti * b0 * t, ti * b1 * t);
  EXPECT_EQ(s.method, SegmentMethod::low_rank);
  EXPECT_EQ(s.change_rank, 2);
  EXPECT_FALSE(s.stable);
  EXPECT_NEAR(s.unstable_from, 0.3, 1e-9);
  ASSERT_EQ(s.crossings.size(), 2u);
  EXPECT_NEAR(s.crossings[1], 0.5, 1e-9);
}

TEST(SegmentTest, WoodBerryPairIsFrozenStableAndItsExtrapolationCrossesWhereTheSweepDoes) {
  // The shipped 2x2 pair (move_weight 10 vs 1): 86 states, most moved by the blend, a change of
  // rank 2 (two inputs): only the low-rank pencil is small enough.
  const ArmarkovModel model = wood_berry_model();
  const Matrix a0 = wood_berry_closed_loop(model, 10.0), a1 = wood_berry_closed_loop(model, 1.0);
  const SegmentStability s = frozen_segment_test(a0, a1);
  EXPECT_EQ(s.method, SegmentMethod::low_rank);
  EXPECT_EQ(s.change_rank, 2);
  EXPECT_GT(s.varying_states, 32);
  EXPECT_TRUE(s.stable);
  EXPECT_FALSE(std::isfinite(first_unstable_on_sweep(a0, a1, 401)));
  // Far beyond alpha = 1 (move weight towards 0 and past it) the loop goes unstable: the segment
  // A0 -> A0 + c (A1 - A0) must cross exactly where its eigenvalues reach the circle.
  double c = 2.0;
  while (c < 1e4 && radius(a0 + c * (a1 - a0)) < 1.0) c *= 2.0;
  ASSERT_LT(c, 1e4) << "no unstable extrapolation found";
  const Matrix far = a0 + c * (a1 - a0);
  const SegmentStability x = frozen_segment_test(a0, far);
  ASSERT_FALSE(x.stable);
  EXPECT_NEAR(radius(a0 + x.unstable_from * (far - a0)), 1.0, 1e-8);
  const double first = first_unstable_on_sweep(a0, far, 801);
  EXPECT_LE(x.unstable_from, first + 1e-12);
  EXPECT_GT(x.unstable_from, first - 1.0 / 800);
}
