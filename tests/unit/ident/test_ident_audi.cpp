// AUDI order selection (thesis chapter 3): losses of every residual order from one factorization.
#include <gtest/gtest.h>

#include <cstdio>

#include "core/ident/audi.hpp"
#include "core/ident/least_squares.hpp"
#include "unit/ident/ident_test_support.hpp"

using namespace armpc;
using namespace armpc::ident;
using namespace ident_test;

namespace {
void print_table(const char* title, const AudiResult& r) {
  std::printf("[ AUDI %s ] samples %ld, suggested order %d\n", title, static_cast<long>(r.samples), r.suggested_order);
  std::printf("   order  params        SSE      loss J/N        FPE          AIC  full-rank\n");
  for (const auto& row : r.losses)
    std::printf("   %5d  %6d  %10.4e  %10.4e  %10.4e  %11.2f  %s\n", row.order, row.parameters, row.sse.sum(), row.loss,
                row.fpe, row.aic, row.full_rank ? "yes" : "no");
}
}  // namespace

TEST(IdentAudi, Example31KneeAtOrderTwoAndTable32Parameters) {
  // (3.12): G(z) = (z + 0.5) / (z^2 - 1.5 z + 0.7) = (z^-1 + 0.5 z^-2) / (1 - 1.5 z^-1 + 0.7 z^-2),
  // in the AUDI model (3.1) with white equation noise. The thesis gives neither the noise level
  // nor the record length; here: PRBS +-1 input, e ~ N(0, 0.1^2), N = 2000, seeds fixed.
  const Eigen::Index N = 2000;
  const Matrix u = prbs(1, N, 71);
  const Matrix e = white_noise(1, N, 72, 0.1);
  Matrix y = Matrix::Zero(1, N);
  for (Eigen::Index k = 0; k < N; ++k) {
    double v = e(0, k);
    if (k >= 1) v += 1.5 * y(0, k - 1) + u(0, k - 1);
    if (k >= 2) v += -0.7 * y(0, k - 2) + 0.5 * u(0, k - 2);
    y(0, k) = v;
  }
  AudiOptions o;
  o.mu = 1;  // mu = 1: the ARX case of the AUDI-ARMarkov arrangement (3.14)
  o.max_order = 4;
  const AudiResult r = audi_order_selection(y, u, o);
  print_table("(3.12), mu = 1, n_max = 4", r);
  ASSERT_EQ(r.losses.size(), 5u);
  const double j1 = r.losses[1].loss, j2 = r.losses[2].loss, j3 = r.losses[3].loss, j4 = r.losses[4].loss;
  EXPECT_GT(j1 / j2, 5.0);          // the knee: order 2 removes almost all of the order-1 loss
  EXPECT_LT((j2 - j4) / j2, 0.01);  // and higher orders add almost nothing
  EXPECT_GE(j2, j3);
  EXPECT_GE(j3, j4);
  EXPECT_NEAR(j2, 0.01, 0.0015);  // the noise variance
  EXPECT_EQ(r.suggested_order, 2);
  const ArmarkovModel m2 = r.model(2);
  std::printf("[ AUDI (3.12) ] order-2 parameters: b2 %.4f a2 %.4f b1 %.4f a1 %.4f (Table 3.2: 0.5 0.7 1.0 -1.5)\n",
              m2.input_blocks[1](0, 0), m2.ar_blocks[1](0, 0), m2.input_blocks[0](0, 0), m2.ar_blocks[0](0, 0));
  EXPECT_NEAR(m2.ar_blocks[0](0, 0), -1.5, 0.01);
  EXPECT_NEAR(m2.ar_blocks[1](0, 0), 0.7, 0.01);
  EXPECT_NEAR(m2.input_blocks[0](0, 0), 1.0, 0.01);
  EXPECT_NEAR(m2.input_blocks[1](0, 0), 0.5, 0.01);
  // Every order from the one factor equals a separate LS over the same samples.
  for (int order = 1; order <= 4; ++order) {
    LeastSquaresOptions lo;
    lo.regressor.mu = 1;
    lo.regressor.n = order;
    const Eigen::Index skip = r.first_sample - r.layout(order).first_sample();
    const LeastSquaresResult ls = estimate_armarkov(y.rightCols(N - skip), u.rightCols(N - skip), lo);
    ASSERT_EQ(ls.samples, r.samples);
    EXPECT_LE((ls.weights - r.weights(order)).cwiseAbs().maxCoeff(), 1e-10) << "order " << order;
    EXPECT_NEAR(ls.sse(0), r.losses[static_cast<std::size_t>(order)].sse(0), 1e-9 * ls.sse(0)) << "order " << order;
  }
}

TEST(IdentAudi, Example32ArmarkovResidualOrderWithTenMarkovParameters) {
  // (3.23) = (2.38) with mu = 10 and n_max = 4 (3.5). Small white output noise (not given in
  // the thesis: 1e-3 here). The thesis: "order 2 or 3 could be used"; the true order is 3.
  const TransferMatrix tm{1, 1, {thesis_plant_2_38()}};
  const Eigen::Index N = 2000;
  const Matrix u = prbs(1, N, 81);
  const Matrix y = simulate(tm, u) + white_noise(1, N, 82, 1e-3);
  AudiOptions o;
  o.mu = 10;
  o.max_order = 4;
  const AudiResult r = audi_order_selection(y, u, o);
  print_table("(3.23), mu = 10, n_max = 4", r);
  for (int m = 1; m <= 4; ++m) EXPECT_LE(r.losses[m].loss, r.losses[m - 1].loss * (1.0 + 1e-12));
  EXPECT_GE(r.suggested_order, 2);
  EXPECT_LE(r.suggested_order, 3);
  const auto h = thesis_plant_2_38().impulse_response(10);
  const ArmarkovModel m = r.model(r.suggested_order);
  for (int k = 0; k < 10; ++k) EXPECT_NEAR(m.markov_blocks[k](0, 0), h[k], 1e-3) << "h_" << k;
}

TEST(IdentAudi, MimoLossesMatchSeparateFits) {
  const TransferMatrix tm = full_rank_2x2();
  const Eigen::Index N = 1000;
  const Matrix u = prbs(2, N, 91);
  const Matrix y = simulate(tm, u) + white_noise(2, N, 92, 0.01);
  AudiOptions o;
  o.mu = 3;
  o.max_order = 3;
  const AudiResult r = audi_order_selection(y, u, o);
  print_table("2x2, mu = 3, n_max = 3", r);
  EXPECT_EQ(r.suggested_order, 2);
  for (int order = 0; order <= 3; ++order) {
    LeastSquaresOptions lo;
    lo.regressor.mu = 3;
    lo.regressor.n = order;
    if (order == 0) {
      // n = 0, mu = 3: H_1, H_2 only.
    }
    const Eigen::Index skip = r.first_sample - r.layout(order).first_sample();
    const LeastSquaresResult ls = estimate_armarkov(y.rightCols(N - skip), u.rightCols(N - skip), lo);
    EXPECT_LE((ls.weights - r.weights(order)).cwiseAbs().maxCoeff(), 1e-9) << "order " << order;
    EXPECT_LE((ls.sse - r.losses[static_cast<std::size_t>(order)].sse).cwiseAbs().maxCoeff(), 1e-9 * ls.sse.sum());
  }
}

TEST(IdentAudi, RejectsBadOptionsAndTooFewSamples) {
  const Matrix u = prbs(1, 30, 1);
  const Matrix y = u;
  AudiOptions o;
  o.max_order = 0;
  EXPECT_THROW((void)audi_order_selection(y, u, o), DesignError);
  o.max_order = 4;
  o.mu = 10;
  try {
    (void)audi_order_selection(y, u, o);
    FAIL();
  } catch (const DesignError& e) {
    EXPECT_NE(std::string(e.what()).find("too few samples"), std::string::npos) << e.what();
  }
}
