// The unitary interactor and the multivariable minimum-variance index (Huang and Shah 1999)
// against independent computations written here:
//   - the textbook plant whose interactor is known in closed form, D(q) = [[c q, s q],
//     [s q^2, -c q^2]] with c = 1/sqrt(1.09), s = 0.3/sqrt(1.09) (up to a constant orthogonal
//     factor on the left, so the comparison is of the products D_i' D_j), and the interactor's
//     defining properties (all-pass, a full-rank leading matrix of D T);
//   - a decoupled plant with per-output delays: the interactor is diag(q^d1, q^d2), and the
//     multivariable minimum variance of independent outputs is the sum of the single-output
//     ones (minimum_variance_index);
//   - a loop at minimum variance (its error made from the textbook interactor's invariant terms:
//     index 1) and a detuned one (a known MA(3): the index in closed form from the textbook D).
// Fixed seeds.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include <Eigen/Eigenvalues>

#include "core/analysis/minimum_variance.hpp"

using namespace armpc;
using analysis::multivariable_minimum_variance_index;
using analysis::unitary_interactor;
using analysis::UnitaryInteractor;

namespace {

// T(q^-1) = [[q^-1/(1-0.4q^-1), 4q^-2/(1-0.1q^-1)], [0.3q^-1/(1-0.1q^-1), q^-2/(1-0.8q^-1)]].
std::vector<Matrix> textbook_blocks(int count) {
  std::vector<Matrix> h;
  for (int j = 0; j < count; ++j) {
    Matrix m = Matrix::Zero(2, 2);
    if (j >= 1) m(0, 0) = std::pow(0.4, j - 1);
    if (j >= 2) m(0, 1) = 4.0 * std::pow(0.1, j - 2);
    if (j >= 1) m(1, 0) = 0.3 * std::pow(0.1, j - 1);
    if (j >= 2) m(1, 1) = std::pow(0.8, j - 2);
    h.push_back(m);
  }
  return h;
}

// sum_i D_i' D_{i+s}: I for s = 0, zero otherwise, for an all-pass D.
Matrix gram(const UnitaryInteractor& d, int shift) {
  const auto& c = d.coefficients;
  Matrix g = Matrix::Zero(c.front().cols(), c.front().cols());
  for (std::size_t i = 0; i + static_cast<std::size_t>(shift) < c.size(); ++i)
    g += c[i].transpose() * c[i + static_cast<std::size_t>(shift)];
  return g;
}

// The textbook interactor in closed form: D_1 = [[c, s], [0, 0]], D_2 = [[0, 0], [s, -c]].
std::vector<Matrix> textbook_interactor() {
  const double c = 1.0 / std::sqrt(1.09), s = 0.3 / std::sqrt(1.09);
  std::vector<Matrix> d(3, Matrix::Zero(2, 2));
  d[1].row(0) << c, s;
  d[2].row(1) << s, -c;
  return d;
}

// The first `order` terms of q^-order D(q) G(q^-1): F_j = sum_i D_i G_{j-order+i}.
std::vector<Matrix> invariant_terms(const std::vector<Matrix>& d, const std::vector<Matrix>& g) {
  const int order = static_cast<int>(d.size()) - 1;
  std::vector<Matrix> f;
  for (int j = 0; j < order; ++j) {
    Matrix t = Matrix::Zero(2, 2);
    for (int i = 0; i <= order; ++i) {
      const int m = j - order + i;
      if (m >= 0 && m < static_cast<int>(g.size()))
        t += d[static_cast<std::size_t>(i)] * g[static_cast<std::size_t>(m)];
    }
    f.push_back(t);
  }
  return f;
}

// e(k) = sum_m P_m a(k - m).
Matrix moving_average(const std::vector<Matrix>& p, const Matrix& a) {
  const Eigen::Index lag = static_cast<Eigen::Index>(p.size()) - 1, n = a.cols() - lag;
  Matrix e = Matrix::Zero(a.rows(), n);
  for (std::size_t m = 0; m < p.size(); ++m) e += p[m] * a.middleCols(lag - static_cast<Eigen::Index>(m), n);
  return e;
}

std::vector<Matrix> detuned_loop() {
  std::vector<Matrix> g(4, Matrix::Identity(2, 2));  // G(q^-1) = sum_i G_i q^-i, G_0 = I
  g[1] << 0.5, 0.2, -0.1, 0.4;
  g[2] << 0.2, 0.0, 0.1, -0.2;
  g[3] << -0.1, 0.1, 0.05, 0.1;
  return g;
}

Matrix white(Eigen::Index n, const Matrix& chol, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  Matrix w(chol.rows(), n);
  for (Eigen::Index k = 0; k < n; ++k)
    for (Eigen::Index i = 0; i < w.rows(); ++i) w(i, k) = g(rng);
  return chol * w;
}

}  // namespace

TEST(UnitaryInteractor, TheTextbookPlantsInteractorInClosedForm) {
  const UnitaryInteractor d = unitary_interactor(textbook_blocks(12));
  ASSERT_EQ(d.order(), 2);
  const double c = 1.0 / std::sqrt(1.09), s = 0.3 / std::sqrt(1.09);
  std::vector<Matrix> expected(3, Matrix::Zero(2, 2));
  expected[1].row(0) << c, s;
  expected[2].row(1) << s, -c;
  for (int i = 0; i <= 2; ++i)
    for (int j = 0; j <= 2; ++j) {
      const Matrix got =
          d.coefficients[static_cast<std::size_t>(i)].transpose() * d.coefficients[static_cast<std::size_t>(j)];
      const Matrix want = expected[static_cast<std::size_t>(i)].transpose() * expected[static_cast<std::size_t>(j)];
      EXPECT_LT((got - want).norm(), 1e-12) << "D_" << i << "' D_" << j;
    }
  EXPECT_LT((gram(d, 0) - Matrix::Identity(2, 2)).norm(), 1e-12);
  EXPECT_LT(gram(d, 1).norm(), 1e-12);
  EXPECT_LT(gram(d, 2).norm(), 1e-12);
  // K = lim D(q) T(q) = D_1 H_1 + D_2 H_2, full rank; its determinant up to the sign of Omega.
  const auto h = textbook_blocks(3);
  const Matrix k = d.coefficients[1] * h[1] + d.coefficients[2] * h[2];
  EXPECT_LT((k - d.leading).norm(), 1e-12);
  const double det_expected = (c * 1.0 + s * 0.3) * (s * 4.0 - c * 1.0);  // rows [c s] H_1 and [s -c] H_2
  EXPECT_NEAR(std::abs(d.leading.determinant()), std::abs(det_expected), 1e-12);
}

TEST(UnitaryInteractor, ADecoupledPlantsInteractorIsItsDelaysAndAgreesWithTheSingleOutputIndex) {
  // y1 = q^-1 / (1 - 0.5 q^-1) u1, y2 = q^-3 u2.
  std::vector<Matrix> h;
  for (int j = 0; j < 8; ++j) {
    Matrix m = Matrix::Zero(2, 2);
    if (j >= 1) m(0, 0) = std::pow(0.5, j - 1);
    if (j == 3) m(1, 1) = 1.0;
    h.push_back(m);
  }
  const UnitaryInteractor d = unitary_interactor(h);
  ASSERT_EQ(d.order(), 3);
  Matrix diag1 = Matrix::Zero(2, 2), diag3 = Matrix::Zero(2, 2);
  diag1(0, 0) = 1.0;
  diag3(1, 1) = 1.0;
  EXPECT_LT((d.coefficients[1].transpose() * d.coefficients[1] - diag1).norm(), 1e-12);
  EXPECT_LT((d.coefficients[3].transpose() * d.coefficients[3] - diag3).norm(), 1e-12);
  EXPECT_LT(d.coefficients[0].norm() + d.coefficients[2].norm(), 1e-12);
  // Independent outputs, each an AR(1): the multivariable minimum variance is the sum.
  const Eigen::Index n = 20000;
  Matrix e = white(n, Matrix::Identity(2, 2), 11);
  for (Eigen::Index k = 1; k < n; ++k) {
    e(0, k) += 0.7 * e(0, k - 1);
    e(1, k) += -0.5 * e(1, k - 1);
  }
  const auto mimo = multivariable_minimum_variance_index(e, d);
  const auto y1 = analysis::minimum_variance_index(e.row(0).transpose(), 1);
  const auto y2 = analysis::minimum_variance_index(e.row(1).transpose(), 3);
  EXPECT_NEAR(mimo.mv_variance, y1.mv_variance + y2.mv_variance, 0.02 * (y1.mv_variance + y2.mv_variance));
  EXPECT_NEAR(mimo.variance, y1.variance + y2.variance, 1e-9 * mimo.variance);
  EXPECT_NEAR(mimo.index, (y1.mv_variance + y2.mv_variance) / (y1.variance + y2.variance), 0.02);
}

TEST(MultivariableMinimumVariance, ALoopAtMinimumVarianceHasIndexOne) {
  // Under minimum-variance control q^-d D(q) e has only its d invariant terms F: the error is
  // e = q^d D'(q^-1) F(q^-1) a, causal with leading term I (checked here).
  const std::vector<Matrix> d = textbook_interactor();
  const std::vector<Matrix> f = invariant_terms(d, detuned_loop());
  std::vector<Matrix> p(3, Matrix::Zero(2, 2));  // power of q^-1: m = i + j - 2
  for (int i = 0; i <= 2; ++i)
    for (int j = 0; j < 2; ++j) {
      const Matrix term = d[static_cast<std::size_t>(i)].transpose() * f[static_cast<std::size_t>(j)];
      if (i + j - 2 < 0) {
        EXPECT_LT(term.norm(), 1e-12) << "a non-causal term";
      } else {
        p[static_cast<std::size_t>(i + j - 2)] += term;
      }
    }
  ASSERT_LT((p[0] - Matrix::Identity(2, 2)).norm(), 1e-12);
  Matrix chol(2, 2);
  chol << 1.0, 0.0, 0.6, 0.8;  // correlated innovations
  const Matrix e = moving_average(p, white(30000, chol, 5));
  const auto r = multivariable_minimum_variance_index(e, unitary_interactor(textbook_blocks(12)));
  EXPECT_NEAR(r.index, 1.0, 0.03);
}

TEST(MultivariableMinimumVariance, ADetunedLoopsIndexIsTheClosedFormRatio) {
  const std::vector<Matrix> g = detuned_loop();
  Matrix chol(2, 2);
  chol << 1.0, 0.0, -0.3, 0.9;
  const Matrix sigma = chol * chol.transpose();
  // a are the error's innovations only when G is invertible: the block companion matrix of
  // G(q^-1) has its eigenvalues inside the unit circle.
  Matrix companion = Matrix::Zero(6, 6);
  for (int i = 0; i < 3; ++i) companion.block(0, 2 * i, 2, 2) = -g[static_cast<std::size_t>(i + 1)];
  companion.bottomLeftCorner(4, 4) = Matrix::Identity(4, 4);
  ASSERT_LT(companion.eigenvalues().cwiseAbs().maxCoeff(), 0.9);
  const Matrix e = moving_average(g, white(40003, chol, 9));
  double mv = 0.0, total = 0.0;
  for (const auto& f : invariant_terms(textbook_interactor(), g)) mv += (f * sigma * f.transpose()).trace();
  for (const auto& m : g) total += (m * sigma * m.transpose()).trace();
  analysis::MinimumVarianceOptions o;
  o.ar_order = 20;  // an AR fit of an MA(3) needs more lags than the default
  const auto r = multivariable_minimum_variance_index(e, unitary_interactor(textbook_blocks(12)), o);
  EXPECT_NEAR(r.index, mv / total, 0.03) << "closed form " << mv / total;
  EXPECT_NEAR(r.variance, total, 0.05 * total);
  // The per-output delays (1 and 2) would credit output 1 with one invariant term only.
  EXPECT_LT(mv / total, 1.0);
}

TEST(MultivariableMinimumVariance, BadInputIsRefusedWithTheReason) {
  std::vector<Matrix> rank_deficient(6, Matrix::Zero(2, 2));
  for (auto& m : rank_deficient) m.row(0) << 1.0, 1.0;  // output 2 never reached
  EXPECT_THROW(unitary_interactor(rank_deficient), DesignError);
  const UnitaryInteractor d = unitary_interactor(textbook_blocks(12));
  EXPECT_THROW(multivariable_minimum_variance_index(Matrix::Ones(2, 5000), d), DesignError) << "constant";
  EXPECT_THROW(multivariable_minimum_variance_index(Matrix::Random(2, 50), d), DesignError) << "too short";
  EXPECT_THROW(multivariable_minimum_variance_index(Matrix::Random(3, 5000), d), DesignError)
      << "3 outputs, 2x2 interactor";
}
