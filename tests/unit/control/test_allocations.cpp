// Setup allocates, the per-interval step does not: count heap allocations during steps.
#include <gtest/gtest.h>

#include "core/control/horizon_extension.hpp"
#include "core/control/loop_controller.hpp"
#include "core/control/state_space.hpp"
#include "support/allocation_counter.hpp"
#include "support/plant_fixtures.hpp"

using namespace armpc;

TEST(Allocations, LoopStepAllocatesNothing) {
  if (!test::counts_malloc()) GTEST_SKIP() << "AddressSanitizer owns malloc: Eigen's allocations cannot be counted";
  {  // the counter must see an Eigen allocation, or zero below proves nothing
    test::CountAllocations probe;
    Vector v = Vector::Zero(64);
    EXPECT_GT(probe.count(), 0) << v.sum();
  }
  const TransferMatrix p2 = armpc::test::wood_berry();
  const ArmarkovModel model = armarkov_from_transfer_matrix(p2, 26, minimum_residual_order(p2));
  ControllerTuning a, b, c;
  a.prediction_horizon = b.prediction_horizon = c.prediction_horizon = 30;
  a.control_horizon = 5;
  b.control_horizon = 2;
  c.control_horizon = 1;
  a.move_weight = b.move_weight = c.move_weight = Vector::Constant(2, 1.0);
  b.steady_state_weight = 1.0;
  c.observer_polynomial = {{1.0, -0.8}, {1.0, -0.5}};
  c.disturbance_horizon = 5;
  c.beyond_disturbance_horizon = DisturbanceBeyondHorizon::fade;
  LoopController loop(LoopDesign{model, {a, b, c}, {}, {}});
  // The same plant with a measured disturbance (a third column of the transfer matrix, split off
  // as the feed-forward's blocks), soft output limits, input limits and a setpoint preview.
  TransferMatrix p3{2, 3, {}};
  p3.channels = {p2.channel(0, 0), p2.channel(0, 1), c2d_zero_order_hold({3.8}, {14.9, 1.0}, 1.0, 2),
                 p2.channel(1, 0), p2.channel(1, 1), c2d_zero_order_hold({4.9}, {13.2, 1.0}, 1.0, 1)};
  LoopDesign featured_design{
      split_measured_disturbances(armarkov_from_transfer_matrix(p3, 26, minimum_residual_order(p3)), 2),
      {a, b},
      {},
      {}};
  featured_design.limits = {Vector::Constant(2, -0.2),
                            Vector::Constant(2, 0.2),
                            Vector::Constant(2, -1.0),
                            Vector::Constant(2, 1.0),
                            {},
                            {}};  // no soft rows in the input limits
  featured_design.output_limits = OutputLimits::none(2);
  featured_design.output_limits.y_max.setConstant(50.0);  // loose: the soft rows are in the problem, inactive
  featured_design.output_limits.y_min.setConstant(-50.0);
  featured_design.reference_preview = true;
  LoopController featured(featured_design);
  ASSERT_EQ(featured.nd(), 1);
  ASSERT_GT(featured.soft_rows(0), 0);
  Vector preview = Vector::Zero(featured.reference_steps() * 2), d = Vector::Zero(1), u_f = Vector::Zero(2);
  for (Eigen::Index t = 0; t < featured.reference_steps(); ++t) preview.segment(2 * t, 2) << (t > 5 ? 1.0 : 0.5), -0.5;
  const ControllerDesign base(model, b);
  HorizonExtension ext(base, model, 3);
  const DualModelStateSpace ss = dual_model_state_space(model);
  const ControllerDesign sd(model, a);
  StateSpaceController sc(sd, ss, deadbeat_observer_gain(model, ss));
  Vector y(2), u = Vector::Zero(2), r(2), e = Vector::Ones(60), du_b(base.moves_size()), du_x(10);
  r << 1.0, -0.5;
  y << 0.1, 0.2;
  loop.step(y, u, r, 0.3, 0.1);  // warm-up
  featured.step(y, u_f, d, preview, 0.3);
  test::CountAllocations all;
  long in_loop = 0, in_featured = 0, in_design = 0, in_extension = 0, in_state_space = 0;
  for (int k = 0; k < 200; ++k) {
    y(0) = 0.01 * k;
    long mark = test::g_allocations.load();
    const LoopMove& mv = loop.step(y, u, r, 0.3, 0.1);
    in_loop += test::g_allocations.load() - mark;
    u = mv.u;
    d(0) = k >= 50 ? 1.0 : 0.0;  // a measured step
    mark = test::g_allocations.load();
    const LoopMove& mf = featured.step(y, u_f, d, preview, 0.3);
    in_featured += test::g_allocations.load() - mark;
    u_f = mf.u;
    mark = test::g_allocations.load();
    base.unconstrained_moves(e, y, du_b);
    in_design += test::g_allocations.load() - mark;
    mark = test::g_allocations.load();
    ext.extend(du_b, e, du_x);
    in_extension += test::g_allocations.load() - mark;
    mark = test::g_allocations.load();
    sc.step(y, r);
    in_state_space += test::g_allocations.load() - mark;
  }
  EXPECT_EQ(in_loop, 0) << "LoopController::step";
  EXPECT_EQ(in_featured, 0) << "LoopController::step with output limits, a measured disturbance and a preview";
  EXPECT_EQ(in_design, 0) << "ControllerDesign::unconstrained_moves";
  EXPECT_EQ(in_extension, 0) << "HorizonExtension::extend";
  EXPECT_EQ(in_state_space, 0) << "StateSpaceController::step";
  EXPECT_EQ(all.count(), 0);
}
