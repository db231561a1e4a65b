// The Trend topic of armpc-service over loopback DDS: a loop with trend.decimation 2 publishes
// the first answered interval and every second one after it, each carrying exactly the r, y,
// u, du, alpha, solver paths and state of that interval's Measurement and Move; a loop with
// decimation 0 publishes none; the writer offers best-effort, keep-last 1 (as discovery
// reports it), so no reader can make a write wait.
#include <gtest/gtest.h>

#include <map>

#include "wire_peer.hpp"

using namespace armpc;
using namespace armpc::testing;

TEST(ServiceTrend, DecimatedTrendEqualsTheMovesAndTheWriterNeverWaits) {
  TempDir dir("svc-trend");
  const std::string loops =
      armpc::testing::siso_loops_yaml("trended", "    trend: {decimation: 2}\n    setpoint: 0.5\n") +
      armpc::testing::siso_loops_yaml("quiet", "    trend: {decimation: 0}\n").substr(std::string("loops:\n").size());
  ChildProcess service = start_service(dir, loops);
  WirePeer peer;
  // Deeper than the writer's keep-last 1 so that this test sees every sample that arrives.
  dds::Qos deep = dds::trend_qos();
  dds_qset_history(deep.get(), DDS_HISTORY_KEEP_LAST, 64);
  const dds::Topic<armpc_Trend> trend_topic(peer.participant);
  dds::SampleReader<TrendSample> trends(peer.participant, trend_topic, deep);
  ASSERT_TRUE(peer.matched([&] { return trends.reader().subscription_matched().current_count >= 1; })) << service.log();

  // The Trend writer's QoS as discovery reports it.
  dds_instance_handle_t writers[4];
  const dds_return_t n = dds_get_matched_publications(trends.reader().handle(), writers, 4);
  ASSERT_EQ(n, 1);
  dds_builtintopic_endpoint_t* info = dds_get_matched_publication_data(trends.reader().handle(), writers[0]);
  ASSERT_NE(info, nullptr);
  dds_reliability_kind_t reliability{};
  dds_duration_t blocking = 0;
  dds_history_kind_t history{};
  int32_t depth = 0;
  ASSERT_TRUE(dds_qget_reliability(info->qos, &reliability, &blocking));
  ASSERT_TRUE(dds_qget_history(info->qos, &history, &depth));
  EXPECT_EQ(reliability, DDS_RELIABILITY_BEST_EFFORT);
  EXPECT_EQ(history, DDS_HISTORY_KEEP_LAST);
  EXPECT_EQ(depth, 1);
  dds_builtintopic_free_endpoint(info);

  // Lock-step: 12 intervals of each loop; the plant input follows the moves.
  std::map<std::string, std::map<std::uint64_t, MoveSample>> answered;
  std::map<std::string, std::map<std::uint64_t, TrendSample>> trended;
  std::map<std::string, double> u{{"trended", 0.0}, {"quiet", 0.0}};
  for (std::uint64_t seq = 1; seq <= 12; ++seq) {
    for (const std::string loop : {"trended", "quiet"}) {
      const auto answer = peer.step(loop, seq, 0.1 * static_cast<double>(seq), u[loop]);
      ASSERT_TRUE(answer) << loop << " seq " << seq << "\n" << service.log();
      answered[loop][seq] = *answer;
      u[loop] = answer->u[0];
    }
  }
  // Best-effort over loopback: allow a lost sample, but not a pattern of them.
  eventually(
      [&] {
        trends.take_each([&](const TrendSample& t, const dds_sample_info_t&) { trended[t.loop_id][t.k] = t; });
        return trended["trended"].size() >= 6;
      },
      std::chrono::milliseconds(3000));
  EXPECT_TRUE(trended["quiet"].empty()) << "decimation 0 publishes no Trend";
  EXPECT_GE(trended["trended"].size(), 5u);
  for (const auto& [k, t] : trended["trended"]) {
    EXPECT_EQ(k % 2, 1u) << "the first answered interval (seq 1), then every second one";
    EXPECT_EQ(t.seq, (k + 1) / 2) << "Trend seq counts its own samples";
    const MoveSample& m = answered["trended"].at(k);
    ASSERT_EQ(t.y.size(), 1u);
    ASSERT_EQ(t.u.size(), 1u);
    EXPECT_EQ(t.y[0], 0.1 * static_cast<double>(k));
    EXPECT_EQ(t.r, std::vector<double>{0.5});
    EXPECT_EQ(t.u, m.u);
    EXPECT_EQ(t.du, m.du);
    EXPECT_EQ(t.alpha, m.alpha);
    EXPECT_EQ(t.state, m.state);
    ASSERT_EQ(t.controllers.size(), m.controllers.size());
    for (std::size_t i = 0; i < m.controllers.size(); ++i) EXPECT_EQ(t.controllers[i].path, m.controllers[i].path);
    EXPECT_EQ(t.source_stamp_ns, m.source_stamp_ns);
  }
  EXPECT_EQ(service.stop(), 0) << service.log();
}
