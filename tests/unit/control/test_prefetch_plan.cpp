// The look-ahead's cache hints (core/prefetch.hpp): a plan holds one entry per cache line of the
// blocks it is given, never more than its capacity, and a loop's plan reaches its solver chains.
// Hints never change a result: a loop stepped with its plan issued before every step moves
// exactly as one stepped without.
#include <gtest/gtest.h>

#include <random>
#include <set>

#include "core/control/loop_controller.hpp"
#include "core/model/transfer_function.hpp"
#include "core/prefetch.hpp"
#include "support/plant_fixtures.hpp"
#include "support/tunings.hpp"

using namespace armpc;

namespace {

ArmarkovModel wood_berry(int mu) {
  const TransferMatrix p = armpc::test::wood_berry();
  return armarkov_from_transfer_matrix(p, mu, minimum_residual_order(p));
}

std::vector<ControllerTuning> two_tunings() {
  return {armpc::test::controller_tuning("a", 30, 5, 2, 1.0), armpc::test::controller_tuning("b", 20, 2, 2, 1.0)};
}

MoveLimits binding_limits() {
  MoveLimits limits;
  limits.du_min = Vector::Constant(2, -0.1);
  limits.du_max = Vector::Constant(2, 0.1);
  limits.u_min = Vector::Constant(2, -0.6);
  limits.u_max = Vector::Constant(2, 0.6);
  return limits;
}

bool inside(const void* line, const void* block, std::size_t bytes) {
  const auto* l = static_cast<const char*>(line);
  const auto* b = static_cast<const char*>(block);
  return l >= b && l < b + bytes;
}

}  // namespace

TEST(PrefetchPlan, OneEntryPerCacheLineUpToItsCapacity) {
  alignas(64) static char block[64 * 200];
  PrefetchPlan plan;
  plan.add(block, 200);  // 200 bytes: four lines
  ASSERT_EQ(plan.count, 4u);
  for (std::uint32_t i = 0; i < plan.count; ++i) EXPECT_EQ(plan.lines[i], block + 64 * i);
  plan.add(block, sizeof block, 2 * cache_line);  // capped by max_bytes
  EXPECT_EQ(plan.count, 6u);
  plan.add_data(Vector());  // an empty vector has no storage
  EXPECT_EQ(plan.count, 6u);
  plan.add(block, sizeof block, sizeof block);  // more lines than the plan holds: the rest left out
  EXPECT_EQ(plan.count, PrefetchPlan::capacity);
  plan.issue();
  plan.issue_self();
  plan.clear();
  EXPECT_EQ(plan.count, 0u);
}

TEST(PrefetchPlan, ALoopsPlanReachesItsChainsAndChangesNoMove) {
  const ArmarkovModel model = wood_berry(26);
  LoopController hinted(LoopDesign{model, two_tunings(), binding_limits(), {}});
  LoopController plain(LoopDesign{model, two_tunings(), binding_limits(), {}});
  const LoopController unconstrained(LoopDesign{model, two_tunings(), {}, {}});
  PrefetchPlan with_chains, without;
  hinted.plan_prefetch(with_chains);
  unconstrained.plan_prefetch(without);
  EXPECT_GT(with_chains.count, without.count) << "the chains' blocks are in the plan";
  EXPECT_LE(with_chains.count, PrefetchPlan::capacity);
  EXPECT_TRUE(inside(with_chains.lines[0], &hinted, sizeof hinted)) << "the controller's own lines first";
  const std::set<const void*> distinct(with_chains.lines.begin(), with_chains.lines.begin() + with_chains.count);
  EXPECT_EQ(distinct.size(), with_chains.count) << "no line twice";
  EXPECT_EQ(distinct.count(nullptr), 0u);

  std::mt19937 rng(4);
  std::normal_distribution<double> nd(0.0, 1.0);
  Vector y = Vector::Zero(2), u = Vector::Zero(2), r(2);
  r << 2.0, -1.0;  // beyond what the input limits reach: the chains solve with active rows
  hinted.reset(y, u);
  plain.reset(y, u);
  for (int k = 0; k < 100; ++k) {
    y = 0.95 * y + 0.1 * Vector::NullaryExpr(2, [&] { return nd(rng); });
    with_chains.issue();
    const Vector a = hinted.step(y, u, r, 0.5, 0.2).u;
    const Vector b = plain.step(y, u, r, 0.5, 0.2).u;
    ASSERT_EQ(a, b) << "interval " << k;
    u = b;
  }
}
