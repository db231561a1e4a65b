// The plant's fault injector without a network: options validation, reproducibility by seed,
// and the rates and shapes it was asked for.
#include <gtest/gtest.h>

#include <limits>
#include <map>
#include <vector>

#include "fault_injector.hpp"

using armpc::plant::Fault;
using armpc::plant::FaultInjector;
using armpc::plant::FaultOptions;

namespace {

std::vector<Fault> run(const FaultOptions& o, long n) {
  FaultInjector inj(o, n);
  std::vector<Fault> out;
  for (long k = 0; k < n; ++k) out.push_back(inj.next(k).kind);
  return out;
}

long count(const std::vector<Fault>& v, Fault f) {
  long c = 0;
  for (Fault x : v) c += x == f;
  return c;
}

}  // namespace

TEST(FaultInjector, DefaultsInjectNothingAndValidate) {
  FaultOptions o;
  EXPECT_FALSE(o.validate());
  EXPECT_FALSE(o.any());
  for (Fault f : run(o, 1000)) EXPECT_EQ(f, Fault::none);
}

TEST(FaultInjector, ValidateNamesTheBadOption) {
  FaultOptions o;
  o.drop = 1.5;
  ASSERT_TRUE(o.validate());
  EXPECT_NE(o.validate()->find("drop"), std::string::npos);
  o = FaultOptions{};
  o.burst_length = 0.5;
  EXPECT_NE(o.validate().value_or("").find("burst_length"), std::string::npos);
  o = FaultOptions{};
  o.freeze_samples = 3;
  EXPECT_NE(o.validate().value_or("").find("freeze_at"), std::string::npos);
  o = FaultOptions{};
  o.delay = -1.0;
  EXPECT_NE(o.validate().value_or("").find("delay"), std::string::npos);
  o = FaultOptions{};
  o.nan = -0.1;
  EXPECT_THROW(FaultInjector(o, 10), std::invalid_argument);
}

TEST(FaultInjector, SameSeedSameFaultsOtherSeedOthers) {
  FaultOptions o;
  o.seed = 42;
  o.drop = 0.1;
  o.duplicate = 0.1;
  o.reorder = 0.1;
  o.nan = 0.05;
  o.stale = 0.05;
  const auto a = run(o, 2000), b = run(o, 2000);
  EXPECT_EQ(a, b);
  o.seed = 43;
  EXPECT_NE(run(o, 2000), a);
}

TEST(FaultInjector, RatesMatchTheOptions) {
  FaultOptions o;
  o.seed = 5;
  o.drop = 0.1;
  const auto v = run(o, 20000);
  EXPECT_NEAR(static_cast<double>(count(v, Fault::drop)) / 20000.0, 0.1, 0.01);
  o = FaultOptions{};
  o.seed = 6;
  o.stale = 0.2;
  EXPECT_NEAR(static_cast<double>(count(run(o, 20000), Fault::stale)) / 20000.0, 0.2, 0.015);
}

// A spike is drawn from a stream of its own: turning it on takes samples only from the faults
// after it in the order (here stale), never moves those before it (drop, nan), and comes at its
// rate. Its value must be finite.
TEST(FaultInjector, SpikesHaveTheirOwnStreamAndRate) {
  FaultOptions o;
  o.seed = 9;
  o.drop = 0.1;
  o.nan = 0.1;
  o.stale = 0.1;
  const auto without = run(o, 20000);
  o.spike = 0.2;
  const auto with = run(o, 20000);
  long spikes = 0, from_stale = 0;
  for (std::size_t k = 0; k < with.size(); ++k) {
    if (without[k] == Fault::drop || without[k] == Fault::nan) {
      EXPECT_EQ(with[k], without[k]) << "k = " << k;
    }
    if (with[k] != Fault::spike) continue;
    ++spikes;
    EXPECT_TRUE(without[k] == Fault::none || without[k] == Fault::stale) << "k = " << k;
    from_stale += without[k] == Fault::stale;
  }
  EXPECT_GT(from_stale, 0);
  // Samples the earlier faults leave: 0.9 * 0.9 of them.
  EXPECT_NEAR(static_cast<double>(spikes) / 20000.0, 0.2 * 0.81, 0.015);
  o.spike_value = std::numeric_limits<double>::infinity();
  EXPECT_NE(o.validate().value_or("").find("spike_value"), std::string::npos);
}

TEST(FaultInjector, BurstsCoverTheFractionWithTheMeanLength) {
  FaultOptions o;
  o.seed = 9;
  o.burst_loss = 0.5;
  o.burst_length = 8.0;
  const long n = 50000;
  const auto v = run(o, n);
  const long lost = count(v, Fault::burst);
  EXPECT_NEAR(static_cast<double>(lost) / static_cast<double>(n), 0.5, 0.05);
  long bursts = 0;
  for (long k = 0; k < n; ++k)
    bursts += v[static_cast<std::size_t>(k)] == Fault::burst &&
              (k == 0 || v[static_cast<std::size_t>(k - 1)] != Fault::burst);
  EXPECT_NEAR(static_cast<double>(lost) / static_cast<double>(bursts), 8.0, 1.0);
}

TEST(FaultInjector, WarmUpFreezeAndTheSampleAfterAReorderAreIntact) {
  FaultOptions o;
  o.seed = 3;
  o.start = 50;
  o.reorder = 0.5;
  o.freeze_at = 100;
  o.freeze_samples = 10;
  const auto v = run(o, 300);
  for (long k = 0; k < 50; ++k) EXPECT_EQ(v[static_cast<std::size_t>(k)], Fault::none);
  for (long k = 100; k < 110; ++k) EXPECT_EQ(v[static_cast<std::size_t>(k)], Fault::freeze);
  EXPECT_NE(v[99], Fault::reorder) << "no sample is held back into a freeze";
  EXPECT_NE(v[299], Fault::reorder) << "nor at the end of the run";
  for (std::size_t k = 0; k + 1 < v.size(); ++k)
    if (v[k] == Fault::reorder) {
      EXPECT_EQ(v[k + 1], Fault::none) << "k = " << k;
    }
  EXPECT_GT(count(v, Fault::reorder), 30);
}

TEST(FaultInjector, DelaysLieInTheirRange) {
  FaultOptions o;
  o.seed = 4;
  o.delay = 0.2;
  o.delay_jitter = 0.3;
  o.delay_probability = 0.5;
  FaultInjector inj(o, 5000);
  long delayed = 0;
  for (long k = 0; k < 5000; ++k) {
    const auto f = inj.next(k);
    if (f.kind != Fault::delay) continue;
    ++delayed;
    EXPECT_GE(f.delay_s, 0.2);
    EXPECT_LE(f.delay_s, 0.5);
  }
  EXPECT_NEAR(static_cast<double>(delayed) / 5000.0, 0.5, 0.03);
}
