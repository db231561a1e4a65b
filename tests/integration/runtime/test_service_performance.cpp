// The live performance assessment of armpc-service over loopback DDS: the thesis plant under
// a random-walk disturbance and measurement noise, driven lock-step by this test, with
// performance.window 800. The Performance sample the service publishes equals what this test
// computes from the same 800 intervals it saw on the wire: var(y - r) and var(du) by the
// textbook formula, the minimum-variance index of y - r, the distance of the measured point to
// the design's LQG curve; and armpc-monitor shows it.
#include <gtest/gtest.h>

#include <random>

#include "config/config_node.hpp"
#include "config/loop_config.hpp"
#include "core/analysis/design_benchmark.hpp"
#include "core/analysis/minimum_variance.hpp"
#include "core/model/transfer_function.hpp"
#include "core/sim/plant.hpp"
#include "runtime/performance_monitor.hpp"
#include "wire_peer.hpp"
#include "../../support/plant_fixtures.hpp"

using namespace armpc;
using namespace armpc::testing;

TEST(ServicePerformance, TheAssessmentOnTheWireIsTheWindowsAndTheMonitorShowsIt) {
  TempDir dir("svc-perf");
  const std::string text = armpc::testing::siso_loops_yaml("assessed", "    performance: {window: 800, every: 200}\n");
  ChildProcess service = start_service(dir, text);
  WirePeer peer;
  const dds::Topic<armpc_Performance> performance_topic(peer.participant);
  dds::Qos deep = dds::performance_qos();
  dds_qset_history(deep.get(), DDS_HISTORY_KEEP_LAST, 16);
  dds::SampleReader<PerformanceSample> performances(peer.participant, performance_topic, deep);
  ASSERT_TRUE(peer.matched([&] { return performances.reader().subscription_matched().current_count >= 1; }))
      << service.log();

  sim::TransferFunctionPlant plant(armpc::test::thesis_plant());
  plant.reset(Vector::Zero(1));
  std::mt19937_64 rng(2024);
  std::normal_distribution<double> w(0.0, 0.1), v(0.0, 0.05);
  double d = 0.0, u = 0.0;
  std::vector<double> error, du;  // y - r (r = 0) and du of every answered interval
  std::vector<PerformanceSample> got;
  for (std::uint64_t seq = 1; seq <= 1000; ++seq) {
    d += w(rng);
    const double y = plant.measure()(0) + d + v(rng);
    const auto answer = peer.step("assessed", seq, y, u);
    ASSERT_TRUE(answer) << "seq " << seq << "\n" << service.log();
    error.push_back(y);
    du.push_back(answer->du[0]);
    u = answer->u[0];
    plant.apply(Vector::Constant(1, u));
    performances.take_each([&](const PerformanceSample& p, const dds_sample_info_t&) { got.push_back(p); });
  }
  eventually([&] {
    performances.take_each([&](const PerformanceSample& p, const dds_sample_info_t&) { got.push_back(p); });
    return got.size() >= 2;
  });
  // Full window at seq 800, then every 200: seq 800 and 1000 (the tick may run after a later sample).
  ASSERT_GE(got.size(), 1u) << service.log();
  const config::LoopConfig config =
      config::parse_loops(config::ConfigNode::load_string(text, "loops.yaml")["loops"]).at(0);
  const analysis::DesignBenchmark design =
      analysis::design_benchmark(config.design.model, config.design.controllers, {}, {1e-5, 1e3, 17});
  for (const PerformanceSample& p : got) {
    ASSERT_EQ(p.window, 800u);
    ASSERT_GE(p.k, 800u);
    ASSERT_EQ(p.harris_index.size(), 1u);
    // The window the service assessed: the 800 intervals up to seq k.
    const Eigen::Map<const Vector> e_all(error.data(), static_cast<Eigen::Index>(error.size()));
    const Eigen::Map<const Vector> du_all(du.data(), static_cast<Eigen::Index>(du.size()));
    const Vector e = e_all.segment(static_cast<Eigen::Index>(p.k) - 800, 800);
    const Vector dw = du_all.segment(static_cast<Eigen::Index>(p.k) - 800, 800);
    double mean_e = 0, mean_du = 0, var_e = 0, var_du = 0;
    for (int i = 0; i < 800; ++i) mean_e += e(i) / 800, mean_du += dw(i) / 800;
    for (int i = 0; i < 800; ++i)
      var_e += (e(i) - mean_e) * (e(i) - mean_e) / 800, var_du += (dw(i) - mean_du) * (dw(i) - mean_du) / 800;
    EXPECT_NEAR(p.var_y, var_e, 1e-9 * var_e) << "seq " << p.k;
    EXPECT_NEAR(p.var_du, var_du, 1e-9 * var_du) << "seq " << p.k;
    const int delay = analysis::output_delays(config.design.model.markov_blocks).at(0);
    const auto mv = analysis::minimum_variance_index(e, delay);
    EXPECT_NEAR(p.harris_index[0], mv.index, 1e-9) << "seq " << p.k;
    EXPECT_NEAR(p.harris_half_width[0], mv.half_width, 1e-9);
    EXPECT_GT(p.harris_index[0], 0.0);
    EXPECT_LT(p.harris_index[0], 1.0 + p.harris_half_width[0]);
    EXPECT_NEAR(p.lqg_log_distance, analysis::distance_to_curve(design.curve, var_du, var_e).log_distance, 1e-6);
    EXPECT_TRUE(p.predicted) << "alpha 0: controller 0 alone, a stable loop";
    EXPECT_NEAR(p.predicted_var_y, design.controllers[0].variances->sum_y(), 1e-9 * p.predicted_var_y);
    EXPECT_FALSE(p.harris_multivariable) << "one output: the per-output index is the loop's";
  }

  ChildProcess monitor({ARMPC_MONITOR_EXE, "watch", "--duration", "2"}, dir.file("monitor.log"));
  EXPECT_EQ(monitor.wait(std::chrono::seconds(30)), 0) << monitor.log();
  EXPECT_NE(monitor.log().find("performance (last 800 intervals, to seq " + std::to_string(got.back().k) + "): harris"),
            std::string::npos)
      << monitor.log();
  EXPECT_EQ(service.stop(), 0) << service.log();
}

// A loop of two coupled outputs: the service's assessment carries the multivariable index of
// the window's error (Huang and Shah, through the model's unitary interactor), equal to the
// index computed here from the same window; no DDS (PerformanceMonitor alone).
TEST(ServicePerformance, ATwoOutputLoopCarriesTheMultivariableIndexOfItsWindow) {
  const std::string text = R"(loops:
  - loop_id: coupled
    sample_time: 1.0
    model:
      transfer_function:
        - - {num_s: [1.0], den_s: [4.0, 1]}
          - {num_s: [0.5], den_s: [6.0, 1], delay: 1}
        - - {num_s: [0.3], den_s: [5.0, 1], delay: 1}
          - {num_s: [1.0], den_s: [3.0, 1]}
      mu: 8
      n: auto
    controllers:
      - {id: c, prediction_horizon: 10, control_horizon: 2, move_weight: [1.0, 1.0]}
    timeouts: {max_sample_age: 30.0, hold_after_missing: 30}
    certification: {require: false}
    performance: {window: 1600, every: 1600}
)";
  const config::LoopConfig config =
      config::parse_loops(config::ConfigNode::load_string(text, "loops.yaml")["loops"]).at(0);
  runtime::PerformanceMonitor monitor(config);
  // A coupled vector AR(1) error and white moves, as routine data would give.
  std::mt19937_64 rng(7);
  std::normal_distribution<double> a(0.0, 1.0);
  Matrix error(2, 1600);
  Vector e = Vector::Zero(2);
  MeasurementSample m;
  m.loop_id = "coupled";
  m.y.assign(2, 0.0);
  MoveSample move;
  move.du.assign(2, 0.0);
  move.controllers.resize(1);
  const Vector r = Vector::Zero(2);
  for (int k = 0; k < 1600; ++k) {
    const Vector next(Vector{{0.7 * e(0) + 0.2 * e(1) + a(rng), -0.1 * e(0) + 0.5 * e(1) + a(rng)}});
    e = next;
    error.col(k) = e;
    m.y = {e(0), e(1)};
    move.seq = static_cast<std::uint64_t>(k + 1);
    move.du = {0.1 * a(rng), 0.1 * a(rng)};
    monitor.record(m, move, r);
  }
  ASSERT_TRUE(monitor.due());
  const PerformanceSample& p = monitor.assess(1);
  ASSERT_TRUE(p.harris_multivariable);
  const auto direct = analysis::multivariable_minimum_variance_index(
      error, analysis::unitary_interactor(config.design.model.markov_blocks),
      config.performance.assessment.minimum_variance);
  EXPECT_NEAR(p.harris_multivariable_index, direct.index, 1e-12);
  EXPECT_GT(p.harris_multivariable_index, 0.0);
  EXPECT_LT(p.harris_multivariable_index, 1.0);
  ASSERT_EQ(p.harris_index.size(), 2u);

  // Half that window: per-output indices only (the vector AR model needs ny x 800 samples).
  config::LoopConfig shorter = config;
  shorter.performance.window = 800;
  shorter.performance.every = 800;
  runtime::PerformanceMonitor half(shorter);
  for (int k = 0; k < 800; ++k) {
    m.y = {error(0, k), error(1, k)};
    move.seq = static_cast<std::uint64_t>(k + 1);
    half.record(m, move, r);
  }
  ASSERT_TRUE(half.due());
  const PerformanceSample& q = half.assess(2);
  EXPECT_FALSE(q.harris_multivariable);
  EXPECT_EQ(q.harris_index.size(), 2u);
}
