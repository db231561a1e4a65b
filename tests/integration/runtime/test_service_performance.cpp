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
#include "wire_peer.hpp"

using namespace armpc;
using armpc::testing::ChildProcess;
using armpc::testing::eventually;
using armpc::testing::TempDir;

TEST(ServicePerformance, TheAssessmentOnTheWireIsTheWindowsAndTheMonitorShowsIt) {
  TempDir dir("svc-perf");
  const std::string text = armpc::testing::siso_loops_yaml("assessed", "    performance: {window: 800, every: 200}\n");
  ChildProcess service({ARMPC_SERVICE_EXE, "--config", dir.write("loops.yaml", text), "--status-period-ms", "200"},
                       dir.file("service.log"));
  armpc::testing::WirePeer peer;
  const dds::Topic<armpc_Performance> performance_topic(peer.participant);
  dds::Qos deep = dds::performance_qos();
  dds_qset_history(deep.get(), DDS_HISTORY_KEEP_LAST, 16);
  dds::SampleReader<PerformanceSample> performances(peer.participant, performance_topic, deep);
  ASSERT_TRUE(peer.matched([&] { return performances.reader().subscription_matched().current_count >= 1; }))
      << service.log();

  sim::TransferFunctionPlant plant({1, 1, {c2d_zero_order_hold({1.0}, {15.0, 23.0, 9.0, 1.0}, 1.0)}});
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
    for (int i = 0; i < 800; ++i) var_e += (e(i) - mean_e) * (e(i) - mean_e) / 800, var_du += (dw(i) - mean_du) * (dw(i) - mean_du) / 800;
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
  }

  ChildProcess monitor({ARMPC_MONITOR_EXE, "watch", "--duration", "2"}, dir.file("monitor.log"));
  EXPECT_EQ(monitor.wait(std::chrono::seconds(30)), 0) << monitor.log();
  EXPECT_NE(monitor.log().find("performance (last 800 intervals, to seq " + std::to_string(got.back().k) + "): harris"),
            std::string::npos)
      << monitor.log();
  EXPECT_EQ(service.stop(), 0) << service.log();
}
