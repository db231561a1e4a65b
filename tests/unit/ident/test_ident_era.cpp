// ERA realization (9.2) with order selection by the singular-value share eta (9.10).
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>

#include "core/ident/era.hpp"
#include "core/ident/least_squares.hpp"
#include "unit/ident/ident_test_support.hpp"

using namespace armpc;
using namespace armpc::ident;
using namespace ident_test;

namespace {
// A known third-order SISO system (A, B, C, D = 0) with poles 0.9, 0.6 +- 0.3j.
void third_order(Matrix& A, Matrix& B, Matrix& C) {
  A.resize(3, 3);
  A << 0.9, 0.0, 0.0, 0.0, 0.6, 0.3, 0.0, -0.3, 0.6;
  B.resize(3, 1);
  B << 1.0, 0.5, -0.4;
  C.resize(1, 3);
  C << 0.3, 0.8, 0.5;
}
std::vector<Matrix> markov_of(const Matrix& A, const Matrix& B, const Matrix& C, const Matrix& D, int length) {
  std::vector<Matrix> h{D};
  Matrix apb = B;
  for (int k = 1; k < length; ++k) {
    h.push_back(C * apb);
    apb = A * apb;
  }
  return h;
}
std::vector<double> sorted_abs_eigs(const Matrix& A) {
  std::vector<double> v;
  const Eigen::VectorXcd ev = A.eigenvalues();
  for (Eigen::Index i = 0; i < ev.size(); ++i) v.push_back(std::abs(ev(i)));
  std::sort(v.begin(), v.end());
  return v;
}
}  // namespace

TEST(IdentEra, RecoversOrderAndMarkovParametersOfAThirdOrderSystem) {
  Matrix A, B, C;
  third_order(A, B, C);
  const Matrix D = Matrix::Zero(1, 1);
  const auto h = markov_of(A, B, C, D, 20);
  EraOptions o;
  o.singular_value_share = 0.999999;
  const StateSpaceRealization r = era_realization(h, o);
  std::printf("[ ERA ] Hankel %dx%d blocks, singular values:", r.block_rows, r.block_cols);
  for (Eigen::Index i = 0; i < std::min<Eigen::Index>(6, r.singular_values.size()); ++i)
    std::printf(" %.3e", r.singular_values(i));
  std::printf(" ...; order %d, share %.8f\n", r.order, r.share);
  EXPECT_EQ(r.order, 3);
  const auto hr = r.markov_blocks(40);
  const auto ht = markov_of(A, B, C, D, 40);
  for (int k = 0; k < 40; ++k) EXPECT_NEAR(hr[k](0, 0), ht[k](0, 0), 1e-10) << "h_" << k;
  const auto e1 = sorted_abs_eigs(r.A), e2 = sorted_abs_eigs(A);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(e1[i], e2[i], 1e-10);
  // The thesis minimum: 2n + 1 blocks with r = s = n - 1.
  EraOptions tight;
  tight.block_rows = 3;
  tight.block_cols = 3;
  const StateSpaceRealization rt = era_realization(markov_of(A, B, C, D, 7), tight);
  EXPECT_EQ(rt.order, 3);
  EXPECT_NEAR(rt.markov_blocks(12)[11](0, 0), ht[11](0, 0), 1e-10);
}

TEST(IdentEra, ShareSelectsTheSmallestSufficientOrder) {
  Matrix A, B, C;
  third_order(A, B, C);
  const auto h = markov_of(A, B, C, Matrix::Zero(1, 1), 20);
  const StateSpaceRealization full = era_realization(h, {});
  const Vector& s = full.singular_values;
  const double total = s.sum();
  // eta just above the share of the first singular value alone -> order 2; at it -> order 1.
  EraOptions o;
  o.singular_value_share = s(0) / total;
  EXPECT_EQ(era_realization(h, o).order, 1);
  o.singular_value_share = s(0) / total + 1e-6;
  EXPECT_EQ(era_realization(h, o).order, 2);
  o.order = 2;
  EXPECT_EQ(era_realization(h, o).order, 2);
  o.order = 7;  // above the numerical rank 3
  EXPECT_THROW((void)era_realization(h, o), DesignError);
}

TEST(IdentEra, MimoRealizationFromIdentifiedMarkovBlocks) {
  // A 2x2 plant with McMillan degree 4; Markov blocks from noise-free ARMarkov LS (mu = 12).
  const TransferMatrix tm = full_rank_2x2();
  const Matrix u = prbs(2, 1000, 141);
  const Matrix y = simulate(tm, u);
  LeastSquaresOptions lo;
  lo.regressor.mu = 12;
  lo.regressor.n = 2;
  const LeastSquaresResult ls = estimate_armarkov(y, u, lo);
  EraOptions o;
  o.singular_value_share = 1.0 - 1e-9;
  const StateSpaceRealization r = era_realization(ls.model.markov_blocks, o);
  EXPECT_EQ(r.order, 4);
  const auto ht = impulse_response(tm, 30);
  const auto hr = r.markov_blocks(30);
  for (int k = 0; k < 30; ++k) EXPECT_LE((hr[k] - ht[k]).cwiseAbs().maxCoeff(), 1e-7) << "h_" << k;
}

TEST(IdentEra, RejectsBadInput) {
  EXPECT_THROW((void)era_realization({}, {}), DesignError);
  EXPECT_THROW((void)era_realization({Matrix::Zero(1, 1), Matrix::Ones(1, 1)}, {}), DesignError);
  std::vector<Matrix> zeros(10, Matrix::Zero(1, 1));
  EXPECT_THROW((void)era_realization(zeros, {}), DesignError);
  std::vector<Matrix> bad(10, Matrix::Ones(1, 1));
  bad[3](0, 0) = std::nan("");
  EXPECT_THROW((void)era_realization(bad, {}), DesignError);
  EraOptions o;
  o.singular_value_share = 0.0;
  EXPECT_TRUE(o.validate().has_value());
}
