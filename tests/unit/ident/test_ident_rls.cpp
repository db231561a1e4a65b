// Recursive ARMarkov LS (2.36): equals the batch estimate with forgetting 1, tracks with
// forgetting < 1, and update() performs no heap allocation (counted by a replaced operator new).
#include <gtest/gtest.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <new>

#include "core/ident/least_squares.hpp"
#include "core/ident/recursive_least_squares.hpp"
#include "support/allocation_counter.hpp"
#include "unit/ident/ident_test_support.hpp"

// Counting: tests/support/allocation_counter.hpp (malloc and operator new; operator new only
// under ASan).
using armpc::test::g_allocations;
using armpc::test::g_counting;

using namespace armpc;
using namespace armpc::ident;
using namespace ident_test;

namespace {
struct Record {
  Matrix y, u;
};
Record thesis_2x2_record(Eigen::Index n, unsigned seed) {
  const TransferMatrix tm = thesis_plant_2_40();
  Record r;
  r.u = prbs(2, n, seed);
  r.y = simulate(tm, r.u) + white_noise(2, n, seed + 1, 0.01);
  return r;
}
LeastSquaresOptions options(int mu, int n) {
  LeastSquaresOptions o;
  o.regressor.mu = mu;
  o.regressor.n = n;
  return o;
}
}  // namespace

TEST(IdentRls, ForgettingOneFromBatchStartEqualsBatch) {
  const Record rec = thesis_2x2_record(1500, 101);
  const LeastSquaresOptions o = options(4, 2);
  const Eigen::Index t0 = 200;
  const LeastSquaresResult start = estimate_armarkov(rec.y.leftCols(t0), rec.u.leftCols(t0), o);
  RecursiveLeastSquares rls = RecursiveLeastSquares::from_batch(start);
  const Regression all = build_regression(rec.y, rec.u, o.regressor);
  for (Eigen::Index row = t0 - all.first_sample; row < all.regressors.rows(); ++row)
    ASSERT_TRUE(rls.update(all.targets.row(row).transpose(), all.regressors.row(row).transpose()));
  const LeastSquaresResult batch = estimate_armarkov(rec.y, rec.u, o);
  const double diff = (rls.weights() - batch.weights).cwiseAbs().maxCoeff();
  const double pdiff = (rls.covariance() - batch.information_inverse).cwiseAbs().maxCoeff() /
                       batch.information_inverse.cwiseAbs().maxCoeff();
  std::printf(
      "[ RLS ] from batch on %ld samples, %ld updates: max |W_rls - W_batch| = %.2e, rel |P - (Phi'Phi)^-1| = %.2e\n",
      static_cast<long>(t0), rls.updates(), diff, pdiff);
  EXPECT_LT(diff, 1e-6);
  EXPECT_LT(pdiff, 1e-6);
}

TEST(IdentRls, LargeInitialCovarianceConvergesToBatch) {
  const Record rec = thesis_2x2_record(2000, 111);
  const LeastSquaresOptions o = options(3, 2);
  const Regression all = build_regression(rec.y, rec.u, o.regressor);
  const int p = static_cast<int>(all.regressors.cols());
  RecursiveLeastSquares rls(p, 2);
  rls.initialize(Matrix::Identity(p, p) * 1e8, Matrix::Zero(2, p));
  for (Eigen::Index row = 0; row < all.regressors.rows(); ++row)
    ASSERT_TRUE(rls.update(all.targets.row(row).transpose(), all.regressors.row(row).transpose()));
  const LeastSquaresResult batch = estimate_armarkov(rec.y, rec.u, o);
  const double diff = (rls.weights() - batch.weights).cwiseAbs().maxCoeff();
  std::printf("[ RLS ] P0 = 1e8 I, W0 = 0: max |W_rls - W_batch| = %.2e\n", diff);
  EXPECT_LT(diff, 1e-6);
}

TEST(IdentRls, ForgettingFactorTracksAGainChange) {
  // FIR-like plant whose gain doubles halfway; lambda = 0.98 follows, lambda = 1 averages.
  const Eigen::Index N = 2000;
  const Matrix u = prbs(1, N, 121);
  Matrix y(1, N);
  for (Eigen::Index k = 0; k < N; ++k) {
    const double g = k < N / 2 ? 1.0 : 2.0;
    y(0, k) = (k >= 1 ? 0.5 * g * u(0, k - 1) : 0.0) + (k >= 2 ? 0.25 * g * u(0, k - 2) : 0.0);
  }
  LeastSquaresOptions o = options(3, 0);
  const Regression all = build_regression(y + white_noise(1, N, 122, 0.01), u, o.regressor);
  RecursiveLeastSquaresOptions forget;
  forget.forgetting_factor = 0.98;
  RecursiveLeastSquares tracking(2, 1, forget), averaging(2, 1);
  for (Eigen::Index row = 0; row < all.regressors.rows(); ++row) {
    tracking.update(all.targets.row(row).transpose(), all.regressors.row(row).transpose());
    averaging.update(all.targets.row(row).transpose(), all.regressors.row(row).transpose());
  }
  EXPECT_NEAR(tracking.weights()(0, 0), 1.0, 0.02);  // h_1 = 0.5 * 2
  EXPECT_NEAR(tracking.weights()(0, 1), 0.5, 0.02);  // h_2 = 0.25 * 2
  EXPECT_NEAR(averaging.weights()(0, 0), 0.75, 0.03);
}

TEST(IdentRls, UpdateDoesNotAllocate) {
  const Record rec = thesis_2x2_record(600, 131);
  const LeastSquaresOptions o = options(5, 3);
  const Regression all = build_regression(rec.y, rec.u, o.regressor);
  const LeastSquaresResult start = estimate_armarkov(rec.y.leftCols(200), rec.u.leftCols(200), o);
  RecursiveLeastSquaresOptions ro;
  ro.forgetting_factor = 0.995;
  RecursiveLeastSquares rls = RecursiveLeastSquares::from_batch(start, ro);
  // Pre-extracted vectors (the caller's workspace), so only update() runs inside the window.
  std::vector<Vector> ys, phis;
  for (Eigen::Index row = 200 - all.first_sample; row < all.regressors.rows(); ++row) {
    ys.emplace_back(all.targets.row(row).transpose());
    phis.emplace_back(all.regressors.row(row).transpose());
  }
  // And the allocation-free regressor construction from the data.
  Vector phi(all.regressors.cols());
  g_allocations = 0;
  g_counting = true;
  bool ok = true;
  for (std::size_t i = 0; i < ys.size(); ++i) ok = rls.update(ys[i], phis[i]) && ok;
  for (Eigen::Index k = all.first_sample; k < rec.y.cols(); ++k) fill_regressor(rec.y, rec.u, k, all.layout, phi);
  g_counting = false;
  EXPECT_TRUE(ok);
  EXPECT_EQ(g_allocations.load(), 0) << "heap allocations during " << ys.size() << " updates";
  std::printf("[ RLS ] %zu updates (p = %ld, ny = 2): %ld heap allocations\n", ys.size(),
              static_cast<long>(all.regressors.cols()), g_allocations.load());
  // The counter works: the setup path allocates (Eigen storage is counted through malloc
  // outside sanitizer builds; operator new always).
  g_allocations = 0;
  g_counting = true;
  {
    std::vector<double> v(100);
    RecursiveLeastSquares other(10, 2);
    (void)v;
  }
  g_counting = false;
  EXPECT_GE(g_allocations.load(), armpc::test::counts_malloc() ? 2 : 1);
}

TEST(IdentRls, RejectsBadInputWithoutChangingTheEstimate) {
  RecursiveLeastSquares rls(3, 1);
  Vector y(1), phi(3);
  y << 1.0;
  phi << 1.0, std::nan(""), 0.0;
  const Matrix before = rls.weights();
  EXPECT_FALSE(rls.update(y, phi));
  EXPECT_EQ(rls.weights(), before);
  Vector wrong(2);
  EXPECT_FALSE(rls.update(y, wrong));
  EXPECT_THROW(rls.initialize(-Matrix::Identity(3, 3), Matrix::Zero(1, 3)), DesignError);
  RecursiveLeastSquaresOptions bad;
  bad.forgetting_factor = 1.5;
  EXPECT_TRUE(bad.validate().has_value());
  EXPECT_THROW(RecursiveLeastSquares(3, 1, bad), DesignError);
}
