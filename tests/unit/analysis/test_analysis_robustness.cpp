// Closed-loop matrix, rho_rb (10.41) and the structured bounds (10.45-10.52, Table 10.2).
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <random>

#include "unit/analysis/analysis_test_support.hpp"

using namespace armpc;
using namespace armpc::analysis;
using namespace armpc::analysis::testing;

namespace {
constexpr double kPi = 3.14159265358979323846;

// The thesis loop with the plant perturbed to (A_p + dA, B_p + dB): the closed loop built from
// scratch by closed_loop_matrix (same controller, same observer).
Matrix perturbed_loop(const LoopMatrices& l, const Matrix& da, const Matrix& db) {
  Realization p = l.plant;
  p.a += da;
  p.b += db;
  return closed_loop_matrix(p, l.ss, l.k_obs, l.k_first);
}

Matrix random_matrix(Eigen::Index r, Eigen::Index c, std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Matrix m(r, c);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = n(rng);
  return m;
}
double two_norm(const Matrix& m) { return Eigen::JacobiSVD<Matrix>(m).singularValues()(0); }
}  // namespace

TEST(Robustness, RhoRbEqualsTheClosedFormOnANormalMatrix) {
  // A_cl = diag(0.5, -0.8) (+) 0.9 R(theta): normal, eigenvalues 0.5, -0.8, 0.9 e^{+-j theta}, so
  // sigma_min(A - e^{jw} I) = min_i |lambda_i - e^{jw}| and its minimum over the unit circle is
  // min_i (1 - |lambda_i|) = 0.1, at w = theta (theta deliberately off the frequency grid).
  const double theta = 1.2345, r = 0.9;
  Matrix a = Matrix::Zero(4, 4);
  a(0, 0) = 0.5;
  a(1, 1) = -0.8;
  a.block(2, 2, 2, 2) << r * std::cos(theta), -r * std::sin(theta), r * std::sin(theta), r * std::cos(theta);
  const RobustnessBound b = robustness_bound(a);
  EXPECT_NEAR(b.rho, 0.1, 1e-9);
  EXPECT_NEAR(b.frequency, theta, 1e-4);
  for (double w : {0.0, 0.3, 2.0, kPi}) {
    const std::complex<double> z = std::polar(1.0, w);
    const double expected = std::min({std::abs(0.5 - z), std::abs(-0.8 - z), std::abs(std::polar(r, theta) - z),
                                      std::abs(std::polar(r, -theta) - z)});
    EXPECT_NEAR(unstructured_margin_at(a, w), expected, 1e-12) << "w = " << w;
  }
  // Real diagonal: min_i (1 - |lambda_i|), at w = 0 for the positive one, w = pi for the negative.
  Matrix d = Matrix::Zero(3, 3);
  d.diagonal() << 0.3, 0.7, -0.4;
  const RobustnessBound bd = robustness_bound(d);
  EXPECT_NEAR(bd.rho, 0.3, 1e-12);
  EXPECT_NEAR(bd.frequency, 0.0, 1e-9);
  d(1, 1) = 0.2;
  d(2, 2) = -0.75;
  const RobustnessBound bn = robustness_bound(d);
  EXPECT_NEAR(bn.rho, 0.25, 1e-12);
  EXPECT_NEAR(bn.frequency, kPi, 1e-9);
}

TEST(Robustness, ClosedLoopEigenvaluesAreSortedAndMatchEigen) {
  const LoopMatrices l = thesis_loop(thesis_tuning(1));
  const auto ev = closed_loop_eigenvalues(l.a_cl);
  ASSERT_EQ(static_cast<Eigen::Index>(ev.size()), l.a_cl.rows());
  for (std::size_t i = 1; i < ev.size(); ++i) EXPECT_GE(std::abs(ev[i - 1]), std::abs(ev[i]) - 1e-15);
  const Eigen::ComplexEigenSolver<Eigen::MatrixXcd> ces(l.a_cl.cast<std::complex<double>>());
  EXPECT_NEAR(std::abs(ev.front()), ces.eigenvalues().cwiseAbs().maxCoeff(), 1e-10);
  EXPECT_LT(std::abs(ev.front()), 1.0);
  // The thesis example (8.78): 3 plant states + 13 trajectory points + u(k-1).
  EXPECT_EQ(l.a_cl.rows(), 3 + 13 + 1);
}

TEST(Robustness, MismatchStructuresReproduceThePerturbedClosedLoopExactly) {
  // dA_cl = Left Delta Right (10.45-10.47 in these coordinates) against the closed loop rebuilt
  // with the perturbed plant.
  const LoopMatrices l = thesis_loop(thesis_tuning(2, 0.5, 0.1));
  std::mt19937 rng(7);
  const Eigen::Index np = l.plant.a.rows(), n = l.a_cl.rows();
  const Matrix da = 1e-2 * random_matrix(np, np, rng), db = 1e-2 * random_matrix(np, 1, rng);
  const Matrix zero_a = Matrix::Zero(np, np), zero_b = Matrix::Zero(np, 1);
  // slow dynamics (dPhi): E dA E'
  MismatchStructure s = mismatch_structure(l, Mismatch::slow_dynamics);
  EXPECT_LT((perturbed_loop(l, da, zero_b) - l.a_cl - s.left * da * s.right).cwiseAbs().maxCoeff(), 1e-14);
  // fast dynamics (dtheta): E dB L_u
  s = mismatch_structure(l, Mismatch::fast_dynamics);
  EXPECT_LT((perturbed_loop(l, zero_a, db) - l.a_cl - s.left * db * s.right).cwiseAbs().maxCoeff(), 1e-14);
  // gain: B_p (1 + dk): dk E B_p L_u
  const double dk = 0.07;
  s = mismatch_structure(l, Mismatch::gain);
  EXPECT_LT((perturbed_loop(l, zero_a, dk * l.plant.b) - l.a_cl - dk * s.left * s.right).cwiseAbs().maxCoeff(), 1e-14);
  // general: only the plant's rows change, dA_cl = E (E' dA_cl)
  s = mismatch_structure(l, Mismatch::general);
  const Matrix dacl = perturbed_loop(l, da, db) - l.a_cl;
  EXPECT_LT((dacl - s.left * (s.left.transpose() * dacl) * s.right).cwiseAbs().maxCoeff(), 1e-14);
  EXPECT_GT(dacl.topRows(np).cwiseAbs().maxCoeff(), 1e-3);
  EXPECT_EQ(dacl.bottomRows(n - np).cwiseAbs().maxCoeff(), 0.0);
}

TEST(Robustness, StructuredBoundsAreSufficientAndLessConservative) {
  const LoopMatrices l = thesis_loop(thesis_tuning(1));
  const Eigen::Index np = l.plant.a.rows();
  const double rho_rb = robustness_bound(l, Mismatch::unstructured).rho;
  const double rho_general = robustness_bound(l, Mismatch::general).rho;
  const double rho_slow = robustness_bound(l, Mismatch::slow_dynamics).rho;
  const double rho_gain = robustness_bound(l, Mismatch::gain).rho;
  ASSERT_GT(rho_rb, 0.0);
  // E has orthonormal columns: ||M E|| <= ||M||, and E' M E is a compression of M E.
  EXPECT_GE(rho_general, rho_rb * (1 - 1e-9));
  EXPECT_GE(rho_slow, rho_general * (1 - 1e-9));
  // Small gain theorem (10.35-10.40): any dA with ||dA||_2 < rho_slow keeps the loop stable.
  std::mt19937 rng(11);
  for (int trial = 0; trial < 20; ++trial) {
    Matrix da = random_matrix(np, np, rng);
    da *= 0.99 * rho_slow / two_norm(da);
    EXPECT_LT(spectral_radius(perturbed_loop(l, da, Matrix::Zero(np, 1))), 1.0) << "trial " << trial;
  }
  // Gain mismatch: stable for |dk| < rho_gain; the true gain margin is at least as large.
  for (double dk : {-0.99 * rho_gain, 0.99 * rho_gain})
    EXPECT_LT(spectral_radius(perturbed_loop(l, Matrix::Zero(np, np), dk * l.plant.b)), 1.0) << "dk = " << dk;
  double dk_unstable = 0.0;
  for (double dk = 0.0; dk < 20.0; dk += 1e-3)
    if (spectral_radius(perturbed_loop(l, Matrix::Zero(np, np), dk * l.plant.b)) >= 1.0) {
      dk_unstable = dk;
      break;
    }
  ASSERT_GT(dk_unstable, 0.0);
  EXPECT_LE(rho_gain, dk_unstable);
}

TEST(Robustness, ThesisTrendsRhoRbRisesWithGammaInfAndFallsWithM) {
  // Thesis example (8.78), mu = 10, n = 3, N2 = 10, lambda = 0. The rho_rb of chapters 10.6 and 11
  // (Figure 10.11, Table 11.1, Figure 11.6) is the bound (10.52) with k_c moved out: here the
  // `general` structure. It rises with gamma_inf over [0, 1] (the detuning of 11.6, strongest at
  // small gamma_inf) and falls with M (Figure 10.13a).
  for (int m : {1, 2}) {
    std::vector<double> by_gamma;
    for (double gamma : {0.0, 0.2, 0.5, 1.0})
      by_gamma.push_back(robustness_bound(thesis_loop(thesis_tuning(m, gamma)), Mismatch::general).rho);
    for (std::size_t i = 1; i < by_gamma.size(); ++i)
      EXPECT_GT(by_gamma[i], by_gamma[i - 1]) << "M " << m << " gamma step " << i;
    // The detuning is strongest in the low range of gamma_inf (11.6).
    EXPECT_GT(by_gamma[1] - by_gamma[0], by_gamma[3] - by_gamma[2]) << "M " << m;
  }
  // Both the unstructured (10.41) and the structured (10.52) bound fall with M.
  for (Mismatch kind : {Mismatch::unstructured, Mismatch::general}) {
    std::vector<double> by_m;
    for (int m : {1, 2, 3, 4}) by_m.push_back(robustness_bound(thesis_loop(thesis_tuning(m)), kind).rho);
    for (std::size_t i = 1; i < by_m.size(); ++i) EXPECT_LT(by_m[i], by_m[i - 1]) << to_string(kind) << " M step " << i;
  }
}

// --- the thesis' coordinates (10.43) ------------------------------------------------------------

TEST(ThesisCoordinates, ClosedLoopMatrixPropagatesTheModelStateAndTheObserverError) {
  // Built a second way, from the definitions: the model's state space (8.30) as the process,
  // X(k+1) = Phi X(k) + theta du(k), y = H X, closed by the stepping StateSpaceController (observer
  // 8.39, control 8.43) from a random state and a wrong estimate; s(k) = [X(k); X(k) - X*(k)] must
  // follow s(k+1) = A_cl s(k) (10.43) with r = 0.
  for (double gamma_inf : {0.0, 0.5}) {
    const ArmarkovModel model = thesis_model();
    const ControllerDesign design(model, thesis_tuning(1, gamma_inf, 0.0, 5));
    const LoopMatrices l = thesis_loop(thesis_tuning(1, gamma_inf, 0.0, 5));
    ASSERT_EQ(l.a_cl_thesis.rows(), 2 * l.ss.phi.rows());
    StateSpaceController c(design, l.ss, l.k_obs);
    c.reset(Vector::Constant(1, 0.3));
    std::mt19937 rng(5);
    Vector x = random_matrix(l.ss.phi.rows(), 1, rng);
    const Eigen::Index n = x.size();
    Vector s_prev;
    for (int k = 0; k < 8; ++k) {
      const Vector du = c.step(l.ss.h * x, Vector::Zero(1));
      Vector s(2 * n);
      s << x, x - c.estimate();
      if (k > 0) {
        EXPECT_LT((s - l.a_cl_thesis * s_prev).norm(), 1e-10 * std::max(1.0, s_prev.norm())) << "k = " << k;
      }
      s_prev = s;
      x = l.ss.phi * x + l.ss.theta * du;
    }
    // The deadbeat observer's error block is nilpotent: ((I - K H) Phi)^(mu + n) = 0.
    Matrix p = Matrix::Identity(n, n);
    for (int i = 0; i < l.ss.blocks; ++i) p = l.a_cl_thesis.bottomRightCorner(n, n) * p;
    EXPECT_LT(p.cwiseAbs().maxCoeff(), 1e-8);
  }
}

TEST(ThesisCoordinates, RhoRbIsTheMinimumOfADenseEigenvalueSweep) {
  // rho_rb (10.41) on A_cl (10.43) against sigma_min computed another way: the square root of the
  // smallest eigenvalue of (A - e^{jw} I)^H (A - e^{jw} I) on 20001 frequencies.
  for (double gamma_inf : {0.0, 1.0}) {
    const LoopMatrices l = thesis_loop(thesis_tuning(1, gamma_inf, 0.0, 5));
    const RobustnessBound b = robustness_bound(l.a_cl_thesis);
    double dense = INFINITY;
    for (int i = 0; i <= 20000; ++i) {
      const double w = kPi * i / 20000.0;
      Eigen::MatrixXcd m = l.a_cl_thesis.cast<std::complex<double>>();
      m.diagonal().array() -= std::polar(1.0, w);
      const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXcd> es(m.adjoint() * m, Eigen::EigenvaluesOnly);
      dense = std::min(dense, std::sqrt(std::max(0.0, es.eigenvalues()(0))));
    }
    EXPECT_LE(b.rho, dense * (1.0 + 1e-9) + 1e-12) << "gamma_inf " << gamma_inf;
    EXPECT_NEAR(b.rho, dense, 1e-4 * dense) << "gamma_inf " << gamma_inf;
  }
}
