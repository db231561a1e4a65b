// The minimum-variance (Harris) index against closed loops whose minimum variance is known in
// closed form: the plant y(k) = a y(k-1) + b u(k-d) + e(k) with d = 2 under its own
// minimum-variance law (the output becomes e(k) + a e(k-1), variance (1 + a^2) sigma^2: index
// 1) and under a detuned law (the index against the ratio (1 + a^2) sigma^2 / var(y) measured
// on a long simulation of the same loop). Fixed seeds.
#include <gtest/gtest.h>

#include <random>

#include "core/analysis/minimum_variance.hpp"

using namespace armpc;
using analysis::minimum_variance_index;

namespace {

constexpr double a = 0.8, b = 0.5, sigma = 1.0;

// The d = 2 loop under u(k) = -g (a^2 y(k) + a b u(k-1)) / b; g = 1 is minimum variance:
// y(k+2) = a^2 y(k) + a b u(k-1) + b u(k) + e(k+2) + a e(k+1).
Vector closed_loop_output(double g, Eigen::Index n, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, sigma);
  Vector y(n);
  double y1 = 0.0, u1 = 0.0, u2 = 0.0;  // y(k-1), u(k-1), u(k-2)
  const Eigen::Index burn_in = 500;
  for (Eigen::Index k = -burn_in; k < n; ++k) {
    const double yk = a * y1 + b * u2 + noise(rng);
    const double uk = -g * (a * a * yk + a * b * u1) / b;
    if (k >= 0) y(k) = yk;
    y1 = yk;
    u2 = u1;
    u1 = uk;
  }
  return y;
}

double variance(const Vector& v) { return (v.array() - v.mean()).square().sum() / static_cast<double>(v.size()); }

}  // namespace

TEST(MinimumVarianceIndex, OneWithinItsBoundUnderTheMinimumVarianceLaw) {
  const Vector y = closed_loop_output(1.0, 4000, 11);
  const auto r = minimum_variance_index(y, 2);
  EXPECT_GT(r.half_width, 0.0);
  EXPECT_LT(r.half_width, 0.1) << "4000 samples should pin the index to a few per cent";
  EXPECT_NEAR(r.index, 1.0, r.half_width) << "mv variance " << r.mv_variance << ", variance " << r.variance;
  // The benchmark variance itself is the closed form (1 + a^2) sigma^2 (within sampling error).
  EXPECT_NEAR(r.mv_variance, (1.0 + a * a) * sigma * sigma, 0.1);
}

TEST(MinimumVarianceIndex, DetunedLoopMatchesTheRatioOfALongSimulation) {
  for (const double g : {0.6, 0.3}) {
    const double long_ratio = (1.0 + a * a) * sigma * sigma / variance(closed_loop_output(g, 2'000'000, 99));
    ASSERT_LT(long_ratio, 0.97) << "g " << g << " must be visibly detuned";
    const auto r = minimum_variance_index(closed_loop_output(g, 4000, 7), 2);
    EXPECT_NEAR(r.index, long_ratio, r.half_width) << "g " << g;
    EXPECT_LT(r.index + r.half_width, 1.0) << "g " << g << ": the index tells the detuned loop from an MV one";
  }
}

TEST(MinimumVarianceIndex, DelayOneOfWhiteNoiseIsOneAndTheSeriesIsChecked) {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> noise(0.0, 2.0);
  Vector e(3000);
  for (auto& v : e) v = 3.0 + noise(rng);  // the mean is removed
  const auto r = minimum_variance_index(e, 1);
  EXPECT_NEAR(r.index, 1.0, r.half_width);
  EXPECT_NEAR(r.variance, 4.0, 0.3);
  EXPECT_THROW(minimum_variance_index(e.head(100), 1), DesignError) << "too short for 8 batches of AR(10)";
  EXPECT_THROW(minimum_variance_index(e, 0), DesignError);
  EXPECT_THROW(minimum_variance_index(Vector::Constant(3000, 1.0), 1), DesignError);
  Vector bad = e;
  bad(17) = std::nan("");
  EXPECT_THROW(minimum_variance_index(bad, 1), DesignError);
}

TEST(MinimumVarianceIndex, OutputDelaysFromTheMarkovBlocks) {
  // 2 outputs x 1 input: output 0 responds through H_1, output 1 first through H_3.
  std::vector<Matrix> h(5, Matrix::Zero(2, 1));
  h[1](0, 0) = 0.4;
  h[3](1, 0) = -0.2;
  h[4](0, 0) = 0.1;
  EXPECT_EQ(analysis::output_delays(h), (std::vector<int>{1, 3}));
  h[0](0, 0) = 1.0;  // direct feedthrough still leaves one sample for feedback
  EXPECT_EQ(analysis::output_delays(h), (std::vector<int>{1, 3}));
}
