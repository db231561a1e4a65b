// Test signals: the PRBS is a maximal-length sequence (period 2^m - 1, one more 1 than 0s, a
// two-valued autocorrelation N and -1), held for the switching time; steps move one input at
// a time.
#include <gtest/gtest.h>

#include "core/ident/excitation.hpp"

using namespace armpc;
using namespace armpc::ident;

TEST(IdentExcitation, MaximalLengthSequencesHaveTheirPeriodBalanceAndAutocorrelation) {
  for (int m = 3; m <= 14; ++m) {
    const std::vector<int> s = maximal_length_sequence(m, 0x5a5a5u);
    const long n = (1L << m) - 1;
    ASSERT_EQ(static_cast<long>(s.size()), n);
    long ones = 0;
    for (int b : s) ones += b;
    EXPECT_EQ(ones, 1L << (m - 1)) << "degree " << m;
    // +-1 levels: autocorrelation N at shift 0, -1 at every other shift: the sequence is
    // maximal only if no shift repeats it.
    for (long shift = 1; shift < std::min<long>(n, 200); ++shift) {
      long r = 0;
      for (long k = 0; k < n; ++k)
        r += (2 * s[static_cast<std::size_t>(k)] - 1) * (2 * s[static_cast<std::size_t>((k + shift) % n)] - 1);
      ASSERT_EQ(r, -1) << "degree " << m << ", shift " << shift;
    }
  }
}

TEST(IdentExcitation, PrbsHoldsEachBitForTheSwitchingTime) {
  ExcitationOptions o;
  o.inputs = 2;
  o.samples = 600;
  o.switching_samples = 3;
  o.amplitude = Vector::Constant(2, 0.5);
  o.offset = (Vector(2) << 2.0, -1.0).finished();
  const Matrix u = excitation_signal(o);
  ASSERT_EQ(u.rows(), 2);
  ASSERT_EQ(u.cols(), 600);
  for (int j = 0; j < 2; ++j)
    for (Eigen::Index k = 0; k < u.cols(); ++k) {
      EXPECT_NEAR(std::abs(u(j, k) - o.offset(j)), 0.5, 1e-15);
      if (k % 3) {
        EXPECT_EQ(u(j, k), u(j, k - 1)) << "switched inside a bit at k = " << k;
      }
    }
  // The two inputs nearly uncorrelated (shifted copies of one m-sequence), each nearly zero-mean.
  const Vector mean = u.rowwise().mean();
  const Matrix dev = u.colwise() - mean;
  const double corr = dev.row(0).dot(dev.row(1)) / (dev.row(0).norm() * dev.row(1).norm());
  EXPECT_LT(std::abs(corr), 0.1);
  EXPECT_LT(std::abs(mean(0) - 2.0), 0.05);
}

TEST(IdentExcitation, StepsMoveOneInputAtATime) {
  ExcitationOptions o;
  o.shape = ExcitationShape::steps;
  o.inputs = 2;
  o.samples = 80;
  o.switching_samples = 5;
  const Matrix u = excitation_signal(o);
  for (Eigen::Index k = 0; k < u.cols(); ++k) {
    EXPECT_FALSE(u(0, k) != 0.0 && u(1, k) != 0.0) << "both inputs moved at k = " << k;
    const long slot = k / 5, phase = slot % 4;
    const int active = static_cast<int>((slot / 4) % 2);
    EXPECT_EQ(u(active, k), phase == 0 ? 1.0 : phase == 1 ? -1.0 : 0.0) << "k = " << k;
  }
}

TEST(IdentExcitation, BadOptionsAreRefused) {
  ExcitationOptions o;
  o.switching_samples = 0;
  EXPECT_TRUE(o.validate());
  o.switching_samples = 1;
  o.amplitude = Vector::Constant(2, 1.0);
  EXPECT_TRUE(o.validate());
  o.amplitude = Vector::Constant(1, -1.0);
  EXPECT_TRUE(o.validate());
  EXPECT_THROW(excitation_signal(o), DesignError);
}
