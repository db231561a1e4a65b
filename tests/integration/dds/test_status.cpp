// DDS statuses armpc relies on: deadline missed (a plant skipping intervals), liveliness
// lost (a service that stops heartbeating), matching and incompatible QoS, seen both by
// polling and through the listener-based StatusCounter and a waitset.
//
// Timing tests follow Cyclone's own deadline and liveliness tests: an attempt that can fail
// from scheduler jitter is retried with a doubled time base, never made to pass by
// sleeping longer.
#include <gtest/gtest.h>

#include <chrono>
#include <string>
#include <thread>

#include "dds/qos.hpp"
#include "dds/sample_endpoints.hpp"
#include "dds/status.hpp"
#include "dds_test_support.hpp"

namespace {

using namespace std::chrono_literals;
using namespace armpc;
using namespace armpc::dds;
using namespace armpc::dds::testing;

struct Statuses : ::testing::Test {
  Participant plant_side;
  Participant service_side;
  Topics plant_topics{plant_side};
  Topics service_topics{service_side};
};

MeasurementSample measurement(const std::string& loop, std::uint64_t seq) {
  MeasurementSample m;
  m.loop_id = loop;
  m.seq = seq;
  m.source_stamp_ns = now_ns();
  m.y = {1.0, 2.0};
  m.u_applied = {0.0, 0.0};
  return m;
}

TEST_F(Statuses, DeadlineMissedOnlyWhenThePlantStopsPublishing) {
  const bool ok = with_growing_time_base(50ms, [&](std::chrono::milliseconds ts) {
    // Fresh endpoints per attempt: deadline counts are cumulative.
    SampleWriter<MeasurementSample> writer(plant_side, plant_topics.measurement, measurement_qos(ts));
    SampleReader<MeasurementSample> reader(service_side, service_topics.measurement, measurement_qos(ts));
    StatusCounter counter(reader.reader());
    if (!writer.writer().wait_for_readers(1, 10s)) {
      return false;
    }
    const std::string loop = unique_loop_id("deadline");
    // Publishing every Ts against a 2 Ts deadline: no miss, unless the machine stalls.
    for (std::uint64_t seq = 1; seq <= 10; ++seq) {
      writer.write(measurement(loop, seq));
      std::this_thread::sleep_for(ts);
      reader.take_each([](const MeasurementSample&, const dds_sample_info_t&) {});
    }
    if (reader.reader().deadline_missed().total_count != 0) {
      return false;  // jitter: try again with a longer interval
    }
    // The plant goes quiet: the deadline is missed for its instance, seen by both sides.
    const bool missed = eventually([&] { return reader.reader().deadline_missed().total_count >= 1; }, 10 * ts + 5s);
    EXPECT_TRUE(missed);
    EXPECT_TRUE(eventually([&] { return writer.writer().deadline_missed().total_count >= 1; }, 10 * ts + 5s));
    EXPECT_TRUE(eventually([&] { return counter.counts().deadline_missed >= 1; }, 10 * ts + 5s));
    return missed;
  });
  EXPECT_TRUE(ok) << "deadline misses while publishing every Ts, even at 8x the interval";
}

TEST_F(Statuses, DeadlineMissedWakesAWaitSetThroughTheReaderStatusCondition) {
  const auto ts = 50ms;
  SampleWriter<MeasurementSample> writer(plant_side, plant_topics.measurement, measurement_qos(ts));
  SampleReader<MeasurementSample> reader(service_side, service_topics.measurement, measurement_qos(ts));
  reader.reader().set_status_mask(DDS_REQUESTED_DEADLINE_MISSED_STATUS);
  WaitSet waitset(service_side);
  waitset.attach(reader.reader(), 7);
  ASSERT_TRUE(writer.writer().wait_for_readers(1, 10s));
  writer.write(measurement(unique_loop_id("deadline-ws"), 1));

  bool woke = false;
  const std::int64_t give_up = now_ns() + DDS_SECS(10);
  while (!woke && now_ns() < give_up) {
    for (dds_attach_t token : waitset.wait(1s)) {
      woke = woke || token == 7;
    }
  }
  ASSERT_TRUE(woke);
  const std::uint32_t changes = reader.reader().take_status_changes(DDS_REQUESTED_DEADLINE_MISSED_STATUS);
  EXPECT_NE(changes & DDS_REQUESTED_DEADLINE_MISSED_STATUS, 0u) << describe_status_mask(changes);
  const auto status = reader.reader().deadline_missed();
  EXPECT_GE(status.total_count, 1u);
  EXPECT_NE(status.last_instance_handle, 0u) << "the status names the loop instance that went quiet";
}

TEST_F(Statuses, LivelinessLostWhenTheServiceStopsAssertingAndRegainedWhenItWrites) {
  const bool ok = with_growing_time_base(200ms, [&](std::chrono::milliseconds lease) {
    SampleWriter<StatusSample> writer(service_side, service_topics.status, status_qos(lease));
    SampleReader<StatusSample> reader(plant_side, plant_topics.status, status_qos(lease));
    StatusCounter reader_counter(reader.reader());
    StatusCounter writer_counter(writer.writer());
    if (!writer.writer().wait_for_readers(1, 10s)) {
      return false;
    }
    StatusSample st;
    st.loop_id = unique_loop_id("liveliness");
    st.seq = 1;
    writer.write(st);
    if (!eventually([&] { return reader.reader().liveliness_changed().alive_count == 1; }, 10s)) {
      return false;
    }
    // Asserting at a quarter of the lease keeps it alive unless the machine stalls.
    for (int i = 0; i < 12; ++i) {
      std::this_thread::sleep_for(lease / 4);
      writer.writer().assert_liveliness();
    }
    if (writer.writer().liveliness_lost().total_count != 0) {
      return false;  // jitter: try again with a longer lease
    }
    // The heartbeat stops: the writer loses liveliness and the reader sees it go.
    const bool lost = eventually([&] { return writer.writer().liveliness_lost().total_count >= 1; }, 10 * lease + 5s);
    EXPECT_TRUE(lost);
    EXPECT_TRUE(eventually(
        [&] {
          const auto s = reader.reader().liveliness_changed();
          return s.alive_count == 0 && s.not_alive_count == 1;
        },
        10 * lease + 5s));
    EXPECT_TRUE(eventually([&] { return writer_counter.counts().liveliness_lost >= 1; }, 5s));
    EXPECT_TRUE(eventually([&] { return reader_counter.counts().not_alive_writers == 1; }, 5s));
    // Writing again brings it back.
    st.seq = 2;
    writer.write(st);
    EXPECT_TRUE(eventually([&] { return reader.reader().liveliness_changed().alive_count == 1; }, 10s));
    EXPECT_TRUE(eventually([&] { return reader_counter.counts().alive_writers == 1; }, 5s));
    return lost;
  });
  EXPECT_TRUE(ok) << "liveliness lost although asserted at a quarter of the lease, even at 8x the lease";
}

TEST_F(Statuses, MatchingIsCountedAndIncompatibleQosIsNamed) {
  // A writer offering volatile data cannot serve a reader that wants transient-local.
  Qos volatile_qos = tuning_qos();  // the reader's QoS but for its durability
  dds_qset_durability(volatile_qos.get(), DDS_DURABILITY_VOLATILE);
  SampleWriter<TuningSample> volatile_writer(plant_side, plant_topics.tuning, volatile_qos);
  StatusCounter writer_counter(volatile_writer.writer());
  SampleReader<TuningSample> reader(service_side, service_topics.tuning, tuning_qos());
  StatusCounter reader_counter(reader.reader());
  EXPECT_TRUE(eventually([&] { return reader_counter.counts().incompatible_qos >= 1; }));
  EXPECT_EQ(reader_counter.counts().last_incompatible_policy, static_cast<std::uint32_t>(DDS_DURABILITY_QOS_POLICY_ID));
  EXPECT_TRUE(eventually([&] { return writer_counter.counts().incompatible_qos >= 1; }));
  EXPECT_EQ(reader.reader().subscription_matched().current_count, 0u);

  SampleWriter<TuningSample> good_writer(plant_side, plant_topics.tuning, tuning_qos());
  StatusCounter good_counter(good_writer.writer());
  EXPECT_TRUE(eventually([&] { return good_counter.counts().matched_readers == 1; }));
  EXPECT_TRUE(eventually([&] { return reader_counter.counts().matched_writers == 1; }));
  EXPECT_EQ(reader.reader().incompatible_qos().last_policy_id,
            static_cast<std::uint32_t>(DDS_DURABILITY_QOS_POLICY_ID));
}

TEST(StatusMask, NamesEveryBit) {
  EXPECT_EQ(describe_status_mask(DDS_LIVELINESS_CHANGED_STATUS | DDS_REQUESTED_DEADLINE_MISSED_STATUS),
            "requested-deadline-missed liveliness-changed");
  EXPECT_EQ(describe_status_mask(0), "");
}

}  // namespace
