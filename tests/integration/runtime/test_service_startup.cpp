// Start-up of many loops: certificates computed once per distinct design (CertificateCache,
// checked against the computation without a cache), the registry built in parallel, and a
// service whose every loop answers its first sample (seq 1) once the plant side has waited for
// the endpoints the service names (dds::service_endpoints_matched).
#include <gtest/gtest.h>

#include <map>
#include <set>

#include "config/config_node.hpp"
#include "config/loop_config.hpp"
#include "dds/qos.hpp"
#include "dds/sample_endpoints.hpp"
#include "runtime/certificate_cache.hpp"
#include "runtime/registry.hpp"
#include "runtime_test_support.hpp"
#include "wire_peer.hpp"

using namespace armpc;
using namespace armpc::testing;

namespace {

// Four designs: the thesis plant (8.78) with the conservative controller's move weight varied.
constexpr std::array<double, 4> move_weights{1.0, 0.5, 2.0, 0.25};

std::string loop_id(int i) {
  char b[16];
  std::snprintf(b, sizeof b, "m%03d", i);
  return b;
}

std::string loops_yaml(int loops) {
  std::string t = "loops:\n";
  for (int i = 0; i < loops; ++i)
    t += "  - loop_id: " + loop_id(i) + "\n    sample_time: 1.0\n" + armpc::testing::siso_model_yaml +
         "    controllers:\n"
         "      - {id: conservative, prediction_horizon: 10, control_horizon: 1, move_weight: [" +
         std::to_string(move_weights[static_cast<std::size_t>(i) % move_weights.size()]) +
         "]}\n"
         "      - {id: aggressive, prediction_horizon: 10, control_horizon: 2, move_weight: [0.05]}\n"
         "    timeouts: {max_sample_age: 30.0, hold_after_missing: 30}\n"
         "    certification: {require: false}\n";
  return t;
}

std::vector<config::LoopConfig> parse(int loops) {
  return config::parse_loops(config::ConfigNode::load_string(loops_yaml(loops), "loops.yaml")["loops"]);
}

// Every field of two loops' certificates equal (the cached one is the same computation).
void expect_same_certificates(const runtime::LoopRuntime& a, const runtime::LoopRuntime& b) {
  ASSERT_EQ(a.certificates().size(), b.certificates().size());
  for (std::size_t i = 0; i < a.certificates().size(); ++i) {
    const runtime::PairCertificate& x = a.certificates()[i];
    const runtime::PairCertificate& y = b.certificates()[i];
    EXPECT_EQ(x.low, y.low);
    EXPECT_EQ(x.high, y.high);
    EXPECT_EQ(x.error, y.error);
    EXPECT_EQ(x.level(), y.level());
    EXPECT_EQ(x.stability.method, y.stability.method);
    EXPECT_EQ(x.stability.rho, y.stability.rho);
    EXPECT_EQ(x.stability.alpha_rate_limit, y.stability.alpha_rate_limit);
    EXPECT_EQ(x.certificate.norm_2, y.certificate.norm_2);
    EXPECT_EQ(x.certificate.max_spectral_radius, y.certificate.max_spectral_radius);
    EXPECT_EQ(x.certificate.alpha_at_max_spectral_radius, y.certificate.alpha_at_max_spectral_radius);
  }
}

// Seq 1 of every loop m000.., one after the other (y 0, u 0).
template <class Writer>
void write_first_samples(Writer& measurements, int loops) {
  MeasurementSample m;
  m.seq = 1;
  m.y = {0.0};
  m.u_applied = {0.0};
  for (int i = 0; i < loops; ++i) {
    m.loop_id = loop_id(i);
    m.source_stamp_ns = dds::now_ns();
    measurements.write(m);
  }
}

}  // namespace

TEST(CertificateCache, EqualDesignsShareOneComputationEqualToTheDirectOne) {
  const auto configs = parse(5);  // designs 0 1 2 3 0
  runtime::CertificateCache cache;
  const runtime::LoopRuntime first(configs[0], &cache);
  const runtime::LoopRuntime again(configs[4], &cache);
  EXPECT_EQ(cache.computed(), 1u);
  EXPECT_EQ(cache.reused(), 1u);
  const runtime::LoopRuntime direct(configs[0]);  // no cache: certify_alpha_pair itself
  expect_same_certificates(first, direct);
  expect_same_certificates(again, direct);

  const runtime::LoopRuntime other(configs[1], &cache);  // another move weight: its own entry
  EXPECT_EQ(cache.computed(), 2u);
  EXPECT_EQ(cache.reused(), 1u);
  expect_same_certificates(other, runtime::LoopRuntime(configs[1]));
  ASSERT_FALSE(first.certificates().empty());
  EXPECT_NE(other.certificates()[0].certificate.norm_2, first.certificates()[0].certificate.norm_2);
}

TEST(CertificateCache, CertificateOptionsArePartOfTheKey) {
  auto configs = parse(1);
  config::LoopConfig finer = configs[0];
  finer.certification.options.sweep_points = 51;
  runtime::CertificateCache cache;
  const runtime::LoopRuntime a(configs[0], &cache);
  const runtime::LoopRuntime b(finer, &cache);
  EXPECT_EQ(cache.computed(), 2u);
  EXPECT_EQ(cache.reused(), 0u);
}

TEST(LoopRegistry, ParallelBuildCertifiesEachDistinctDesignOnce) {
  const auto configs = parse(40);
  const runtime::LoopRegistry registry(configs, 4);
  ASSERT_EQ(registry.size(), 40u);
  EXPECT_EQ(registry.certificates_computed(), move_weights.size());
  EXPECT_EQ(registry.certificates_reused(), 40u - move_weights.size());
  for (std::size_t i = 0; i < configs.size(); ++i) {
    SCOPED_TRACE(configs[i].loop_id);
    EXPECT_EQ(registry.at(i).loop_id(), configs[i].loop_id);  // configuration order kept
    expect_same_certificates(registry.at(i), runtime::LoopRuntime(configs[i % move_weights.size()]));
  }
}

// 200 loops on 4 workers: the plant side waits until it is matched with every worker's
// Measurement reader and Move writers, then publishes seq 1 of every loop at once; every loop
// answers it (none is lost to a worker that was not matched yet).
TEST(ServiceStartup, EveryLoopAnswersItsFirstSample) {
  constexpr int loops = 200;
  TempDir dir("startup");
  ChildProcess service({ARMPC_SERVICE_EXE, "--config", dir.write("loops.yaml", loops_yaml(loops)), "--workers", "4"},
                       dir.file("service.log"));
  WirePeer plant(dds::move_reader_qos(std::chrono::seconds(10)));
  auto& measurements = plant.measurements;
  auto& moves = plant.moves;
  dds::SampleReader<StatusSample> statuses(plant.participant, plant.topics.status,
                                           dds::status_qos(std::chrono::seconds(3)));
  std::set<std::string> up;
  std::set<dds_instance_handle_t> workers;
  ASSERT_TRUE(eventually(
      [&] {
        statuses.take_each([&](const StatusSample& s, const dds_sample_info_t& info) {
          up.insert(s.loop_id);
          workers.insert(info.publication_handle);
        });
        if (up.size() < static_cast<std::size_t>(loops)) return false;
        for (dds_instance_handle_t w : workers)
          if (!dds::service_endpoints_matched(statuses.reader().handle(), w, measurements.writer().handle(),
                                              moves.reader().handle()))
            return false;
        return true;
      },
      std::chrono::seconds(60)))
      << up.size() << " loops up, " << workers.size() << " workers\n"
      << service.log();
  EXPECT_EQ(workers.size(), 4u);  // one Status writer per worker

  write_first_samples(measurements, loops);
  std::map<std::string, std::uint64_t> answered;
  eventually(
      [&] {
        moves.take_each([&](const MoveSample& mv, const dds_sample_info_t&) { answered.emplace(mv.loop_id, mv.seq); });
        return answered.size() >= static_cast<std::size_t>(loops);
      },
      std::chrono::seconds(20));
  EXPECT_EQ(answered.size(), static_cast<std::size_t>(loops)) << service.log();
  for (const auto& [id, seq] : answered) EXPECT_EQ(seq, 1u) << id;
  // Four designs: four certificate computations, the other loops reuse one.
  EXPECT_NE(service.log().find("200 loop(s) designed in"), std::string::npos) << service.log();
  EXPECT_NE(service.log().find("4 distinct certificate computation(s), 196 loop(s) reused one"), std::string::npos);
}

// A worker whose loops all start in one wake-up publishes their waiting -> running Status after
// the wake-up's Moves, at most 256 a wake-up: with 600 loops on one worker the rest follow at
// the next wake-ups, and every loop's Status says running (none is lost to the cap). The
// heartbeat is ten minutes, so only the published changes can say it.
TEST(ServiceStartup, EveryLoopsRunningStatusFollowsItsFirstAnswer) {
  constexpr int loops = 600;
  TempDir dir("startup-status");
  ChildProcess service({ARMPC_SERVICE_EXE, "--config", dir.write("loops.yaml", loops_yaml(loops)), "--workers", "1",
                        "--status-period-ms", "600000", "--liveliness-lease-ms", "1200000"},
                       dir.file("service.log"));
  WirePeer plant(dds::move_reader_qos(std::chrono::seconds(10)));
  // The reader's lease at least the writer's (liveliness is requested vs offered).
  dds::SampleReader<StatusSample> statuses(plant.participant, plant.topics.status,
                                           dds::status_qos(std::chrono::seconds(1300)));
  std::map<std::string, LoopState> state;
  const auto take_statuses = [&] {
    statuses.take_each([&](const StatusSample& s, const dds_sample_info_t&) { state[s.loop_id] = s.state; });
  };
  ASSERT_TRUE(eventually(
      [&] {
        take_statuses();
        return state.size() >= static_cast<std::size_t>(loops) &&
               plant.measurements.writer().publication_matched().current_count > 0 &&
               plant.moves.reader().subscription_matched().current_count > 0;
      },
      std::chrono::seconds(60)))
      << state.size() << " loops up\n"
      << service.log();
  for (const auto& [id, s] : state) ASSERT_EQ(s, LoopState::waiting) << id;

  write_first_samples(plant.measurements, loops);
  std::set<std::string> answered;
  const bool all = eventually(
      [&] {
        plant.moves.take_each([&](const MoveSample& mv, const dds_sample_info_t&) { answered.insert(mv.loop_id); });
        take_statuses();
        return answered.size() >= static_cast<std::size_t>(loops) &&
               std::all_of(state.begin(), state.end(), [](const auto& e) { return e.second == LoopState::running; });
      },
      std::chrono::seconds(20));
  const auto running =
      std::count_if(state.begin(), state.end(), [](const auto& e) { return e.second == LoopState::running; });
  EXPECT_TRUE(all) << answered.size() << " of " << loops << " answered, " << running << " running\n" << service.log();
}
