// A state-space model as a transfer matrix (so an ERA realization runs as a plant and converts
// to ARMarkov form): checked against the realization's own Markov blocks, the 2x2 closed form
// of det(I - A z^-1), and companion-matrix roots against known roots.
#include <gtest/gtest.h>

#include <random>

#include "core/model/realization.hpp"
#include "core/model/transfer_function.hpp"

using namespace armpc;

namespace {
Realization random_realization(int order, int ny, int nu, unsigned seed) {
  std::mt19937 gen(seed);
  std::uniform_real_distribution<double> d(-1.0, 1.0);
  Realization r;
  r.a = Matrix::NullaryExpr(order, order, [&] { return d(gen); });
  r.a *= 0.9 / r.a.eigenvalues().cwiseAbs().maxCoeff();  // stable, spectral radius 0.9
  r.b = Matrix::NullaryExpr(order, nu, [&] { return d(gen); });
  r.c = Matrix::NullaryExpr(ny, order, [&] { return d(gen); });
  r.d = Matrix::Zero(ny, nu);
  return r;
}
}  // namespace

TEST(Realization, CharacteristicPolynomialOfATwoByTwoIsTraceAndDeterminant) {
  Matrix a(2, 2);
  a << 0.5, 0.3, -0.4, 0.7;
  const Polynomial p = characteristic_polynomial(a);
  ASSERT_EQ(p.size(), 3u);
  EXPECT_DOUBLE_EQ(p[0], 1.0);
  EXPECT_NEAR(p[1], -(0.5 + 0.7), 1e-14);
  EXPECT_NEAR(p[2], 0.5 * 0.7 + 0.3 * 0.4, 1e-14);
}

TEST(Realization, LargestRootModulusOfKnownRoots) {
  // (1 - 0.5 z^-1)(1 + 0.8 z^-1) = 1 + 0.3 z^-1 - 0.4 z^-2: roots 0.5 and -0.8.
  EXPECT_NEAR(largest_root_modulus({1.0, 0.3, -0.4}), 0.8, 1e-12);
  // 1 + 1.21 z^-2: roots +-1.1 i.
  EXPECT_NEAR(largest_root_modulus({1.0, 0.0, 1.21}), 1.1, 1e-12);
  EXPECT_EQ(largest_root_modulus({1.0}), 0.0);
}

// The transfer matrix's impulse response (its own recursion over the common denominator) is
// the realization's C A^(k-1) B far beyond the n + 1 terms used to build it.
TEST(Realization, TransferMatrixHasTheRealizationsMarkovBlocks) {
  for (const auto& [order, ny, nu] :
       {std::tuple{1, 1, 1}, std::tuple{5, 1, 1}, std::tuple{7, 2, 2}, std::tuple{4, 3, 2}}) {
    const Realization r = random_realization(order, ny, nu, 11u + static_cast<unsigned>(order));
    const TransferMatrix tm = transfer_matrix(r);
    ASSERT_FALSE(tm.validate()) << *tm.validate();
    EXPECT_EQ(minimum_residual_order(tm), order);
    const auto h_tm = impulse_response(tm, 60);
    const auto h_r = markov_blocks(r, 60);
    for (int k = 0; k < 60; ++k)
      EXPECT_LT((h_tm[static_cast<std::size_t>(k)] - h_r[static_cast<std::size_t>(k)]).cwiseAbs().maxCoeff(), 1e-10)
          << "order " << order << ", h_" << k;
    // And its exact ARMarkov form (2.11-2.18) as well.
    const ArmarkovModel m = armarkov_from_transfer_matrix(tm, 6, order);
    const auto h_m = impulse_response(m, 40);
    for (int k = 0; k < 40; ++k)
      EXPECT_LT((h_m[static_cast<std::size_t>(k)] - h_r[static_cast<std::size_t>(k)]).cwiseAbs().maxCoeff(), 1e-9)
          << "ARMarkov form, order " << order << ", h_" << k;
  }
}
