// Response metrics on hand-made traces whose answers are worked out in the comments.
#include <gtest/gtest.h>

#include "core/analysis/response_metrics.hpp"

using namespace armpc;
using namespace armpc::analysis;

namespace {
Matrix row(std::initializer_list<double> v) {
  Matrix m(1, static_cast<Eigen::Index>(v.size()));
  Eigen::Index j = 0;
  for (double x : v) m(0, j++) = x;
  return m;
}
}  // namespace

TEST(ResponseMetrics, UpwardStep) {
  //            k = 0  1  2     3    4    5    6     7     8     9    10
  const Matrix r = row({0, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1});
  const Matrix y = row({0, 0, 0.05, 0.2, 0.5, 0.8, 0.95, 1.05, 1.01, 1.0, 1.0});
  const auto m = setpoint_step_metrics(r, y);
  ASSERT_EQ(m.size(), 1u);
  EXPECT_EQ(m[0].step.k, 1);
  EXPECT_EQ(m[0].end, 11);
  // 10 %: between k = 2 (0.05) and 3 (0.2): 2 + 0.05/0.15; 90 %: 5 + 0.1/0.15.
  ASSERT_TRUE(m[0].rise_time);
  EXPECT_NEAR(*m[0].rise_time, (5.0 + 0.1 / 0.15) - (2.0 + 0.05 / 0.15), 1e-12);
  // Last sample outside |y - 1| <= 0.02 is k = 7 (1.05): settled 8 - 1 = 7 samples after the step.
  ASSERT_TRUE(m[0].settling_time);
  EXPECT_EQ(*m[0].settling_time, 7);
  EXPECT_NEAR(m[0].overshoot_percent, 5.0, 1e-9);
}

TEST(ResponseMetrics, DownwardStepIsMeasuredFromTheOldSetpoint) {
  // r 1 -> 0.5 at k = 1; y falls 1, 1, 0.9, 0.6, 0.5, 0.48, 0.5: progress 0, 0, 0.2, 0.8, 1, 1.04, 1.
  const Matrix r = row({1, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5});
  const Matrix y = row({1, 1, 0.9, 0.6, 0.5, 0.48, 0.5});
  const auto m = step_metrics(y, {0, 1, 1.0, 0.5}, 7);
  // 10 %: between k = 1 (0) and 2 (0.2): 1.5; 90 %: between 3 (0.8) and 4 (1): 3.5.
  ASSERT_TRUE(m.rise_time);
  EXPECT_NEAR(*m.rise_time, 2.0, 1e-12);
  // Band is 2 % of 0.5 = 0.01: k = 5 (0.48) is outside, so settled at 6 - 1 = 5.
  EXPECT_EQ(m.settling_time, 5);
  EXPECT_NEAR(m.overshoot_percent, 4.0, 1e-9);
  (void)r;
}

TEST(ResponseMetrics, UnsettledAndUnreachedAreEmpty) {
  const Matrix y = row({0, 0, 0.3, 0.6, 0.85, 0.88});
  const auto m = step_metrics(y, {0, 1, 0.0, 1.0}, 6);
  EXPECT_FALSE(m.rise_time);      // 90 % never reached
  EXPECT_FALSE(m.settling_time);  // still outside the band at the last sample
  EXPECT_EQ(m.overshoot_percent, 0.0);
}

TEST(ResponseMetrics, WindowsEndAtTheNextEvent) {
  // Two outputs; y1 steps at k = 1, y2 at k = 4; a boundary (disturbance) at k = 6.
  Matrix r(2, 8), y(2, 8);
  r << 0, 1, 1, 1, 1, 1, 1, 1,  //
      0, 0, 0, 0, 2, 2, 2, 2;
  y << 0, 0, 1, 1, 1, 1, 3, 3,  //
      0, 0, 0, 0, 0, 2, 2, 2;
  const auto m = setpoint_step_metrics(r, y, {6});
  ASSERT_EQ(m.size(), 2u);
  EXPECT_EQ(m[0].step.output, 0);
  EXPECT_EQ(m[0].end, 4);                  // ends at y2's step
  EXPECT_EQ(m[0].overshoot_percent, 0.0);  // y1 = 3 at k = 6 is outside its window
  EXPECT_EQ(m[0].settling_time, 1);
  EXPECT_EQ(m[1].step.output, 1);
  EXPECT_EQ(m[1].step.from, 0.0);
  EXPECT_EQ(m[1].step.to, 2.0);
  EXPECT_EQ(m[1].end, 6);  // ends at the boundary
  EXPECT_EQ(m[1].settling_time, 1);
}

TEST(ResponseMetrics, StepAtTheFirstSampleNeedsTheValueBefore) {
  const Matrix r = row({1, 1, 1});
  EXPECT_TRUE(setpoint_steps(r).empty());
  const Vector before = Vector::Zero(1);
  const auto s = setpoint_steps(r, &before);
  ASSERT_EQ(s.size(), 1u);
  EXPECT_EQ(s[0].k, 0);
  EXPECT_EQ(s[0].from, 0.0);
}

TEST(ResponseMetrics, VarianceAndCost) {
  Matrix u(2, 4);
  u << 1, 2, 3, 4,  //
      5, 5, 5, 5;
  const Vector v = row_variance(u);
  EXPECT_DOUBLE_EQ(v(0), 1.25);  // mean 2.5: (2.25 + 0.25 + 0.25 + 2.25) / 4
  EXPECT_DOUBLE_EQ(v(1), 0.0);
  // (6.35) over i = 1, 2 with y_sp(i) = r(i-1): errors r(0) - y(1) = 1 - 1, r(1) - y(2) = 2 - 3
  // -> 1; u(1)'u(1) + u(2)'u(2) = 4 + 9 = 13; lambda = 0.5 -> 1 + 6.5. The same-sample sum:
  // errors 1 - 0, 2 - 1, 2 - 3 -> 3; u'u = 1 + 4 + 9 = 14 -> 3 + 7.
  const Matrix r = row({1, 2, 2}), y = row({0, 1, 3}), uu = row({1, 2, 3});
  EXPECT_DOUBLE_EQ(performance_cost(r, y, uu, 0.0), 1.0);
  EXPECT_DOUBLE_EQ(performance_cost(r, y, uu, 0.5), 7.5);
  EXPECT_DOUBLE_EQ(same_sample_cost(r, y, uu, 0.0), 3.0);
  EXPECT_DOUBLE_EQ(same_sample_cost(r, y, uu, 0.5), 10.0);
  EXPECT_THROW(performance_cost(r, row({1, 2}), uu, 0.0), DesignError);
  EXPECT_THROW(same_sample_cost(r, row({1, 2}), uu, 0.0), DesignError);
  // A unit step arriving at rest at sample 2, answered perfectly one sample later: the thesis
  // count is 0, the same-sample sum 1 (the arrival sample, which no controller can react to).
  const Matrix step_r = row({0, 0, 1, 1}), step_y = row({0, 0, 0, 1}), zero_u = row({0, 0, 0, 0});
  EXPECT_DOUBLE_EQ(performance_cost(step_r, step_y, zero_u, 1.0), 0.0);
  EXPECT_DOUBLE_EQ(same_sample_cost(step_r, step_y, zero_u, 1.0), 1.0);
}
