// Publish/subscribe of every armpc topic between two participants, keyed instances,
// transient-local history for late joiners, lifespan, and the waitset loop.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include "dds/instance_routes.hpp"
#include "dds/sample_endpoints.hpp"
#include "dds/qos.hpp"
#include "dds_test_support.hpp"

namespace {

using namespace std::chrono_literals;
using namespace armpc;
using namespace armpc::dds;
using namespace armpc::dds::testing;

constexpr auto sampling_interval = 200ms;

// Two participants, as a plant and the service would have. In one process Cyclone
// delivers between them locally; test_two_process covers the loopback network path.
struct TwoParticipants : ::testing::Test {
  Participant plant_side;
  Participant service_side;
  Topics plant_topics{plant_side};
  Topics service_topics{service_side};
};

// Takes samples until `want` have arrived or the bound passes.
template <class Sample>
std::vector<Sample> take_until(SampleReader<Sample>& reader, std::size_t want,
                               std::chrono::milliseconds bound = 10000ms) {
  std::vector<Sample> got;
  eventually(
      [&] {
        reader.take_each([&](const Sample& s, const dds_sample_info_t&) { got.push_back(s); });
        return got.size() >= want;
      },
      bound);
  return got;
}

TEST_F(TwoParticipants, MeasurementArrivesIntactIncludingALargeOne) {
  SampleWriter<MeasurementSample> writer(plant_side, plant_topics.measurement, measurement_qos(sampling_interval));
  SampleReader<MeasurementSample> reader(service_side, service_topics.measurement, measurement_qos(sampling_interval));
  ASSERT_TRUE(writer.writer().wait_for_readers(1, 10s));

  MeasurementSample m;
  m.loop_id = unique_loop_id("measurement");
  m.seq = 1;
  m.source_stamp_ns = now_ns();
  m.y = {1.0, 2.0};
  m.u_applied = {0.5, -0.5};
  m.quality = Quality::good;
  writer.write(m);
  // Far beyond one UDP datagram: Cyclone fragments it.
  MeasurementSample big = m;
  big.seq = 2;
  big.y.assign(20000, 3.25);
  big.measured_disturbance.assign(5000, -1.0);
  writer.write(big);

  const auto got = take_until(reader, 2);
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(got[0].loop_id, m.loop_id);
  EXPECT_EQ(got[0].seq, 1u);
  EXPECT_EQ(got[0].y, m.y);
  EXPECT_EQ(got[0].u_applied, m.u_applied);
  EXPECT_TRUE(got[0].measured_disturbance.empty());
  EXPECT_EQ(got[1].seq, 2u);
  EXPECT_EQ(got[1].y, big.y);
  EXPECT_EQ(got[1].measured_disturbance, big.measured_disturbance);
}

TEST_F(TwoParticipants, SetpointMoveTuningAndStatusArrive) {
  const std::string loop = unique_loop_id("all");

  SampleWriter<SetpointSample> setpoints(plant_side, plant_topics.setpoint, setpoint_qos());
  SampleReader<SetpointSample> setpoint_reader(service_side, service_topics.setpoint, setpoint_qos());
  SampleWriter<MoveSample> moves(service_side, service_topics.move, move_qos(sampling_interval));
  SampleReader<MoveSample> move_reader(plant_side, plant_topics.move, move_qos(sampling_interval));
  SampleWriter<TuningSample> tunings(plant_side, plant_topics.tuning, tuning_qos());
  SampleReader<TuningSample> tuning_reader(service_side, service_topics.tuning, tuning_qos());
  SampleWriter<StatusSample> statuses(service_side, service_topics.status, status_qos(5s));
  SampleReader<StatusSample> status_reader(plant_side, plant_topics.status, status_qos(5s));
  ASSERT_TRUE(setpoints.writer().wait_for_readers(1, 10s));
  ASSERT_TRUE(moves.writer().wait_for_readers(1, 10s));
  ASSERT_TRUE(tunings.writer().wait_for_readers(1, 10s));
  ASSERT_TRUE(statuses.writer().wait_for_readers(1, 10s));

  SetpointSample sp;
  sp.loop_id = loop;
  sp.seq = 4;
  sp.r = {0.5, 1.5};
  sp.r_trajectory = {0.1, 0.2, 0.3, 0.4};
  sp.trajectory_steps = 2;
  setpoints.write(sp);

  MoveSample mv;
  mv.loop_id = loop;
  mv.seq = 8;
  mv.du = {0.01, -0.02};
  mv.u = {1.01, 0.98};
  mv.alpha = 0.5;
  mv.controllers = {{0, SolverPath::shortcut, SolverStatus::solved, 0, 100},
                    {1, SolverPath::active_set, SolverStatus::solved, 2, 900}};
  mv.state = LoopState::running;
  moves.write(mv);

  TuningSample tu;
  tu.loop_id = loop;
  tu.seq = 2;
  tu.requester = "test";
  tu.alpha = 0.75;
  tunings.write(tu);

  StatusSample st;
  st.loop_id = loop;
  st.seq = 1;
  st.heartbeat = 10;
  st.state = LoopState::running;
  st.counters.accepted = 8;
  st.last_error = "none so far";
  st.certificate.certified = true;
  st.certificate_level = CertificateLevel::frozen;
  st.certificate_rho = 0.9608;
  statuses.write(st);

  const auto sps = take_until(setpoint_reader, 1);
  ASSERT_EQ(sps.size(), 1u);
  EXPECT_EQ(sps[0].r, sp.r);
  EXPECT_EQ(sps[0].r_trajectory, sp.r_trajectory);
  EXPECT_EQ(sps[0].trajectory_steps, 2u);

  const auto mvs = take_until(move_reader, 1);
  ASSERT_EQ(mvs.size(), 1u);
  EXPECT_EQ(mvs[0].seq, 8u);
  EXPECT_EQ(mvs[0].du, mv.du);
  EXPECT_EQ(mvs[0].u, mv.u);
  ASSERT_EQ(mvs[0].controllers.size(), 2u);
  EXPECT_EQ(mvs[0].controllers[1].path, SolverPath::active_set);
  EXPECT_EQ(mvs[0].state, LoopState::running);

  const auto tus = take_until(tuning_reader, 1);
  ASSERT_EQ(tus.size(), 1u);
  EXPECT_EQ(tus[0].alpha, 0.75);
  EXPECT_EQ(tus[0].requester, "test");

  const auto sts = take_until(status_reader, 1);
  ASSERT_EQ(sts.size(), 1u);
  EXPECT_EQ(sts[0].heartbeat, 10u);
  EXPECT_EQ(sts[0].counters.accepted, 8u);
  EXPECT_EQ(sts[0].last_error, "none so far");
  EXPECT_TRUE(sts[0].certificate.certified);
  EXPECT_EQ(sts[0].certificate_level, CertificateLevel::frozen);
  EXPECT_EQ(sts[0].certificate_rho, 0.9608);
}

TEST_F(TwoParticipants, LateJoinerGetsTheLastTuningOfEveryLoop) {
  const std::string loop_a = unique_loop_id("late-a");
  const std::string loop_b = unique_loop_id("late-b");
  SampleWriter<TuningSample> tunings(plant_side, plant_topics.tuning, tuning_qos());
  TuningSample t;
  t.requester = "supervisor";
  for (int i = 1; i <= 3; ++i) {
    t.loop_id = loop_a;
    t.seq = static_cast<std::uint64_t>(i);
    t.alpha = 0.1 * i;
    tunings.write(t);
  }
  t.loop_id = loop_b;
  t.seq = 1;
  t.alpha = 0.9;
  tunings.write(t);

  // The service starts after the supervisor has spoken.
  Participant late;
  Topics late_topics(late);
  SampleReader<TuningSample> reader(late, late_topics.tuning, tuning_qos());
  ASSERT_TRUE(wait_for_writers(reader.reader(), 1, 10s));
  ASSERT_TRUE(reader.reader().wait_for_historical_data(10s));

  std::map<std::string, TuningSample> last;
  eventually([&] {
    reader.take_each([&](const TuningSample& s, const dds_sample_info_t&) { last[s.loop_id] = s; });
    return last.size() == 2;
  });
  ASSERT_EQ(last.size(), 2u);
  EXPECT_EQ(last[loop_a].seq, 3u);  // keep-last 1: only the latest order survives
  EXPECT_DOUBLE_EQ(last[loop_a].alpha, 0.3);
  EXPECT_EQ(last[loop_b].seq, 1u);
  EXPECT_DOUBLE_EQ(last[loop_b].alpha, 0.9);
}

TEST_F(TwoParticipants, KeyedInstancesStayApart) {
  const std::string loop_a = unique_loop_id("key-a");
  const std::string loop_b = unique_loop_id("key-b");
  SampleWriter<MeasurementSample> writer(plant_side, plant_topics.measurement, measurement_qos(sampling_interval));
  SampleReader<MeasurementSample> reader(service_side, service_topics.measurement, measurement_qos(sampling_interval));
  ASSERT_TRUE(writer.writer().wait_for_readers(1, 10s));

  // More samples per loop than the keep-last depth: each loop keeps its own newest ones,
  // a busy loop never pushes another loop's samples out.
  const int per_loop = measurement_history_depth + 3;
  MeasurementSample m;
  m.y = {0.0};
  m.u_applied = {0.0};
  for (int i = 1; i <= per_loop; ++i) {
    for (const std::string* loop : {&loop_a, &loop_b}) {
      m.loop_id = *loop;
      m.seq = static_cast<std::uint64_t>(i);
      m.y[0] = loop == &loop_a ? i : -i;
      writer.write(m);
    }
  }

  // Wait until the newest of both loops are in the cache, then look at everything.
  std::map<std::string, std::vector<std::uint64_t>> seqs;
  std::map<std::string, dds_instance_handle_t> instance;
  eventually([&] {
    reader.take_each([&](const MeasurementSample& s, const dds_sample_info_t& info) {
      seqs[s.loop_id].push_back(s.seq);
      instance[s.loop_id] = info.instance_handle;
      EXPECT_EQ(s.y[0], s.loop_id == loop_a ? static_cast<double>(s.seq) : -static_cast<double>(s.seq));
    });
    return seqs[loop_a].size() > 0 && seqs[loop_a].back() == static_cast<std::uint64_t>(per_loop) &&
           seqs[loop_b].size() > 0 && seqs[loop_b].back() == static_cast<std::uint64_t>(per_loop);
  });
  ASSERT_EQ(seqs.size(), 2u);
  EXPECT_NE(instance[loop_a], instance[loop_b]);
  for (const std::string* loop : {&loop_a, &loop_b}) {
    const auto& s = seqs[*loop];
    ASSERT_FALSE(s.empty());
    EXPECT_EQ(s.back(), static_cast<std::uint64_t>(per_loop));
    for (std::size_t i = 1; i < s.size(); ++i) {
      EXPECT_LT(s[i - 1], s[i]) << "samples of one loop arrive in order";
    }
  }
}

// A plant's Measurement writer and a service's reader of it (the look-ahead and routing tests).
struct MeasurementLink {
  explicit MeasurementLink(TwoParticipants& t)
      : writer(t.plant_side, t.plant_topics.measurement, measurement_qos(sampling_interval)),
        reader(t.service_side, t.service_topics.measurement, measurement_qos(sampling_interval)) {}
  bool matched() { return writer.writer().wait_for_readers(1, 10s); }
  SampleWriter<MeasurementSample> writer;
  SampleReader<MeasurementSample> reader;
};

// A SISO loop's seq 1 (its loop_id still to be set).
MeasurementSample siso_measurement() {
  MeasurementSample m;
  m.y = {0.0};
  m.u_applied = {0.0};
  m.seq = 1;
  return m;
}

// The service's look-ahead: before each sample of a take is handed on, the samples one and two
// places further in the same take are shown (distance 1 and 2), so the worker can fetch their
// loops' data into the cache; the last two of a take have fewer ahead of them.
TEST_F(TwoParticipants, TakeEachShowsTheNextTwoSamplesOfTheTakeAheadOfEach) {
  MeasurementLink link(*this);
  ASSERT_TRUE(link.matched());
  auto& [writer, reader] = link;
  MeasurementSample m = siso_measurement();
  const int n = 6;
  for (int i = 0; i < n; ++i) {
    m.loop_id = unique_loop_id(("ahead-" + std::to_string(i)).c_str());
    writer.write(m);
  }
  eventually([&] { return reader.reader().read() == n; });  // all in the cache: one take gets them
  std::vector<std::string> events, taken;
  const TakeCount c = reader.take_each(
      [&](const MeasurementSample& s, const dds_sample_info_t&) {
        taken.push_back(s.loop_id);
        events.push_back("take " + s.loop_id);
      },
      [&](const armpc_Measurement& next, int distance) {
        events.push_back("ahead " + std::to_string(distance) + " " + next.loop_id);
      });
  ASSERT_EQ(c.samples, static_cast<std::size_t>(n));
  std::vector<std::string> expected;
  for (int i = 0; i < n; ++i) {
    if (i + 2 < n) expected.push_back("ahead 2 " + taken[i + 2]);
    if (i + 1 < n) expected.push_back("ahead 1 " + taken[i + 1]);
    expected.push_back("take " + taken[i]);
  }
  EXPECT_EQ(events, expected);
}

// The routes register each loop's key on a private writer and map its instance handle to a
// worker: a reader of another participant sees every loop's samples under exactly those handles,
// and a loop that was not registered is not mistaken for one that was.
TEST_F(TwoParticipants, InstanceRoutesKnowTheHandleEveryReaderSees) {
  std::vector<std::string> ids;
  std::vector<std::size_t> owner;
  for (std::size_t i = 0; i < 40; ++i) {
    ids.push_back(unique_loop_id(("route-" + std::to_string(i)).c_str()));
    owner.push_back(i % 3);
  }
  const InstanceRoutes<MeasurementSample> routes(service_side, ids, owner);
  ASSERT_TRUE(routes.verified());
  MeasurementLink link(*this);
  ASSERT_TRUE(link.matched());
  auto& [writer, reader] = link;
  MeasurementSample m = siso_measurement();
  std::string stranger = unique_loop_id("route-stranger");
  for (std::string* id : {&ids[0], &ids[1], &ids[2], &ids[39], &stranger}) {
    m.loop_id = *id;
    writer.write(m);
  }
  std::map<std::string, dds_instance_handle_t> seen;
  eventually([&] {
    reader.take_each(
        [&](const MeasurementSample& s, const dds_sample_info_t& info) { seen[s.loop_id] = info.instance_handle; });
    return seen.size() == 5;
  });
  ASSERT_EQ(seen.size(), 5u);
  for (std::size_t i : {0u, 1u, 2u, 39u}) EXPECT_EQ(routes.owner_of(seen[ids[i]], 99), owner[i]) << ids[i];
  EXPECT_EQ(routes.owner_of(seen[stranger], 99), 99u);
  EXPECT_EQ(routes.owner_of(0, 99), 99u);
}

// A client serving one loop (armpc-plant) filters its topics by loop id: its readers get only
// that loop's samples, not another loop's nor one whose id merely starts with it. An unfiltered
// reader of the same writer gets them all, so the samples were on the wire.
TEST_F(TwoParticipants, ALoopFilterPassesOnlyThatLoopsSamples) {
  const std::string loop = unique_loop_id("filtered");
  Participant client_side;
  Topic<armpc_Measurement> filtered_topic(client_side);
  filtered_topic.set_loop_filter(loop);
  SampleReader<MeasurementSample> filtered(client_side, filtered_topic, measurement_qos(sampling_interval));
  SampleReader<MeasurementSample> unfiltered(service_side, service_topics.measurement,
                                             measurement_qos(sampling_interval));
  SampleWriter<MeasurementSample> writer(plant_side, plant_topics.measurement, measurement_qos(sampling_interval));
  ASSERT_TRUE(writer.writer().wait_for_readers(2, 10s));

  MeasurementSample m;
  m.y = {0.0};
  m.u_applied = {0.0};
  const std::vector<std::pair<std::string, std::uint64_t>> sent{
      {loop, 1}, {loop + "x", 1}, {unique_loop_id("other"), 1}, {loop, 2}};
  for (const auto& [id, seq] : sent) {
    m.loop_id = id;
    m.seq = seq;
    writer.write(m);
  }
  const auto all = take_until(unfiltered, sent.size());
  ASSERT_EQ(all.size(), sent.size());
  // The writer's samples arrive in order: once the loop's seq 2 is in, nothing else is coming.
  const auto got = take_until(filtered, 2);
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(got[0].loop_id, loop);
  EXPECT_EQ(got[0].seq, 1u);
  EXPECT_EQ(got[1].loop_id, loop);
  EXPECT_EQ(got[1].seq, 2u);
  EXPECT_EQ(filtered.reader().take(), 0u);
}

TEST_F(TwoParticipants, MoveOlderThanItsLifespanIsNeverDelivered) {
  const auto lifespan = 100ms;
  SampleWriter<MoveSample> writer(service_side, service_topics.move, move_qos(lifespan));
  SampleReader<MoveSample> reader(plant_side, plant_topics.move, move_qos(lifespan));
  ASSERT_TRUE(writer.writer().wait_for_readers(1, 10s));

  MoveSample mv;
  mv.loop_id = unique_loop_id("lifespan");
  mv.seq = 1;
  mv.du = {0.0};
  mv.u = {0.0};
  writer.write(mv);
  // First see it arrive (read leaves it in the cache), so the wait below starts from a
  // sample that certainly is there.
  ASSERT_TRUE(eventually([&] { return reader.reader().read() == 1; }));
  // Expiry is a lower bound: on a loaded machine it can only happen later, so wait for it.
  EXPECT_TRUE(eventually([&] { return reader.reader().read() == 0; }, 10000ms))
      << "a move outlived its lifespan in the reader cache";
}

// A handover (runtime/standby.hpp rule 4): two services answer seq 1, the late copy reaches the
// plant after the answer to seq 2. Taken together, the plant's reader must still hold seq 2.
TEST_F(TwoParticipants, ALateSecondAnswerDoesNotHideTheNextAnswerFromThePlant) {
  Participant other_service;
  Topics other_topics{other_service};
  SampleWriter<MoveSample> first(service_side, service_topics.move, move_qos(sampling_interval * 10));
  SampleWriter<MoveSample> second(other_service, other_topics.move, move_qos(sampling_interval * 10));
  SampleReader<MoveSample> plant(plant_side, plant_topics.move, move_reader_qos(sampling_interval * 10));
  ASSERT_TRUE(first.writer().wait_for_readers(1, 10s));
  ASSERT_TRUE(second.writer().wait_for_readers(1, 10s));

  MoveSample mv;
  mv.loop_id = unique_loop_id("handover");
  mv.du = {0.0};
  mv.u = {0.0};
  mv.seq = 2;
  first.write(mv);  // the answer to seq 2 ...
  ASSERT_TRUE(eventually([&] { return plant.reader().read() == 1; }));
  mv.seq = 1;
  second.write(mv);  // ... and then the other service's late answer to seq 1
  ASSERT_TRUE(eventually([&] { return plant.reader().read() == 2; }))
      << "the late answer replaced the next one in the plant's cache";
  std::vector<std::uint64_t> seqs;
  plant.take_each([&](const MoveSample& s, const dds_sample_info_t&) { seqs.push_back(s.seq); });
  EXPECT_EQ(seqs, (std::vector<std::uint64_t>{2, 1}));
}

TEST_F(TwoParticipants, WaitSetLoopWakesForDataAndForTheStopGuard) {
  SampleWriter<MeasurementSample> writer(plant_side, plant_topics.measurement, measurement_qos(sampling_interval));
  SampleReader<MeasurementSample> reader(service_side, service_topics.measurement, measurement_qos(sampling_interval));
  ReadCondition has_data(reader.reader());
  GuardCondition stop(service_side);
  WaitSet waitset(service_side);
  constexpr dds_attach_t data_token = 1;
  constexpr dds_attach_t stop_token = 2;
  waitset.attach(has_data, data_token);
  waitset.attach(stop, stop_token);
  ASSERT_TRUE(writer.writer().wait_for_readers(1, 10s));

  const int count = 20;
  std::atomic<int> received{0};
  std::atomic<bool> stopped{false};
  std::thread loop([&] {
    while (true) {
      bool stop_seen = false;
      for (dds_attach_t token : waitset.wait(5s)) {
        if (token == stop_token) {
          stop_seen = true;
        }
      }
      reader.take_each([&](const MeasurementSample&, const dds_sample_info_t&) { ++received; });
      if (stop_seen && stop.take()) {
        stopped = true;
        return;
      }
    }
  });

  MeasurementSample m;
  m.loop_id = unique_loop_id("waitset");
  m.y = {1.0};
  m.u_applied = {1.0};
  for (int i = 1; i <= count; ++i) {
    m.seq = static_cast<std::uint64_t>(i);
    writer.write(m);
    // Paced so the keep-last depth never drops one: this test is about waking up.
    ASSERT_TRUE(eventually([&] { return received.load() == i; }));
  }
  stop.set(true);
  loop.join();
  EXPECT_TRUE(stopped.load());
  EXPECT_EQ(received.load(), count);
}

TEST_F(TwoParticipants, TakingReusesThePreallocatedSampleBuffers) {
  SampleWriter<MeasurementSample> writer(plant_side, plant_topics.measurement, measurement_qos(sampling_interval));
  // Batch of one, so every take lands in the same preallocated sample.
  Reader<armpc_Measurement> reader(service_side, service_topics.measurement, measurement_qos(sampling_interval), 1);
  ASSERT_TRUE(writer.writer().wait_for_readers(1, 10s));

  MeasurementSample m;
  m.loop_id = unique_loop_id("reuse");
  m.y = {1.0, 2.0};
  m.u_applied = {3.0, 4.0};
  const double* y_storage = nullptr;
  for (std::uint64_t seq = 1; seq <= 5; ++seq) {
    m.seq = seq;
    m.y[0] = static_cast<double>(seq);
    writer.write(m);
    ASSERT_TRUE(eventually([&] { return reader.take() == 1; }));
    const armpc_Measurement& got = reader.sample(0);
    ASSERT_EQ(got.seq, seq);
    ASSERT_EQ(got.y._length, 2u);
    EXPECT_EQ(got.y._buffer[0], static_cast<double>(seq));
    if (y_storage == nullptr) {
      y_storage = got.y._buffer;
    }
    // Cyclone deserializes into the buffer it allocated for the first sample.
    EXPECT_EQ(got.y._buffer, y_storage) << "take reallocated a sequence of unchanged length";
  }
}

TEST(Participant, DomainComesFromTheConfiguration) {
  // ctest sets ARMPC_DDS_DOMAIN for this executable; loopback.xml turns it into the
  // default domain.
  const char* env = std::getenv("ARMPC_DDS_DOMAIN");
  ASSERT_NE(env, nullptr) << "run through ctest, which sets CYCLONEDDS_URI and ARMPC_DDS_DOMAIN";
  Participant p;
  EXPECT_EQ(p.domain_id(), static_cast<dds_domainid_t>(std::stoul(env)));
  // An explicit id is honoured too (and gets the same loopback settings).
  Participant other(static_cast<dds_domainid_t>(std::stoul(env) + 150));
  EXPECT_EQ(other.domain_id(), static_cast<dds_domainid_t>(std::stoul(env) + 150));
}

TEST(Errors, NameTheFailedCall) {
  try {
    Participant p(static_cast<dds_domainid_t>(1000000));  // above Cyclone's domain id range
    FAIL() << "an impossible domain id was accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.call(), "dds_create_participant");
    EXPECT_LT(e.code(), 0);
    EXPECT_NE(std::string(e.what()).find("dds_create_participant: "), std::string::npos);
  }
}

}  // namespace
