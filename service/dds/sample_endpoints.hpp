// Readers and writers of the C++ samples of wire/messages.hpp, and the five armpc topics.
//
// Typical loop thread:
//
//   armpc::dds::Participant participant;                       // domain from CYCLONEDDS_URI
//   armpc::dds::Topics topics(participant);
//   armpc::dds::SampleReader<armpc::MeasurementSample> measurements(
//       participant, topics.measurement, armpc::dds::measurement_qos(ts));
//   armpc::dds::SampleWriter<armpc::MoveSample> moves(participant, topics.move, armpc::dds::move_qos(ts));
//   armpc::dds::ReadCondition has_data(measurements.reader());
//   armpc::dds::GuardCondition stop(participant);
//   armpc::dds::WaitSet waitset(participant);
//   waitset.attach(has_data, 1);
//   waitset.attach(stop, 0);
//   while (!stop.triggered()) {
//     waitset.wait(std::chrono::milliseconds(100));
//     measurements.take_each([&](const armpc::MeasurementSample& m, const dds_sample_info_t&) {
//       ... validate, step, moves.write(move) ...
//     });
//   }
#pragma once

#include <dds/dds.h>

#include <cstddef>
#include <utility>

#include "dds/convert.hpp"
#include "dds/endpoints.hpp"

namespace armpc::dds {

// The five topics of idl/armpc.idl for one participant.
struct Topics {
  explicit Topics(const Participant& participant)
      : measurement(participant), setpoint(participant), move(participant), tuning(participant), status(participant) {}

  Topic<armpc_Measurement> measurement;
  Topic<armpc_Setpoint> setpoint;
  Topic<armpc_Move> move;
  Topic<armpc_Tuning> tuning;
  Topic<armpc_Status> status;
};

// What one take_each() found.
struct TakeCount {
  std::size_t samples = 0;        // valid samples handed to the callback
  std::size_t notifications = 0;  // instance state changes without data (disposed, no writers)
};

template <class Sample>
class SampleWriter {
 public:
  using Wire = WireType<Sample>;

  SampleWriter(const Participant& participant, const Topic<Wire>& topic, const Qos& qos)
      : writer_(participant, topic, qos) {}

  // Serializes straight from the sample's own storage (WireView); throws ConversionError
  // when the sample does not fit the wire type and Error when the write fails.
  void write(const Sample& sample) { writer_.write(view_.borrow(sample)); }
  void register_instance(const Sample& key) { writer_.register_instance(view_.borrow(key)); }
  void dispose(const Sample& key) { writer_.dispose(view_.borrow(key)); }
  void unregister(const Sample& key) { writer_.unregister(view_.borrow(key)); }
  void flush() noexcept { writer_.flush(); }

  Writer<Wire>& writer() noexcept { return writer_; }
  const Writer<Wire>& writer() const noexcept { return writer_; }

 private:
  Writer<Wire> writer_;
  WireView<Sample> view_;
};

template <class Sample>
class SampleReader {
 public:
  using Wire = WireType<Sample>;

  SampleReader(const Participant& participant, const Topic<Wire>& topic, const Qos& qos,
               std::size_t batch = default_take_batch)
      : reader_(participant, topic, qos, batch) {}

  // Takes everything available and calls on_sample(const Sample&, const dds_sample_info_t&)
  // for each valid sample, in order. The Sample reference is to one object reused for every
  // sample (its vectors keep their capacity), so copy what must outlive the call.
  template <class OnSample>
  TakeCount take_each(OnSample&& on_sample) {
    return take_each(std::forward<OnSample>(on_sample), [](const Wire&, int) {});
  }
  // The same, with a look-ahead: before each sample is handed on, ahead(sample, distance) is
  // called on the taken samples one and two places further (as the wire has them), to fetch
  // into the cache what they will need.
  template <class OnSample, class Ahead>
  TakeCount take_each(OnSample&& on_sample, Ahead&& ahead) {
    TakeCount count;
    for (;;) {
      const std::size_t n = reader_.take();
      for (std::size_t i = 0; i < n; ++i) {
        if (i + 2 < n) ahead(reader_.sample(i + 2), 2);
        if (i + 1 < n) ahead(reader_.sample(i + 1), 1);
        const dds_sample_info_t& info = reader_.info(i);
        if (!info.valid_data) {
          ++count.notifications;
          continue;
        }
        from_wire(reader_.sample(i), scratch_);
        ++count.samples;
        on_sample(static_cast<const Sample&>(scratch_), info);
      }
      // A short batch means the cache is empty; a full one may have left samples behind.
      if (n < reader_.batch()) {
        return count;
      }
    }
  }

  Reader<Wire>& reader() noexcept { return reader_; }
  const Reader<Wire>& reader() const noexcept { return reader_; }

 private:
  Reader<Wire> reader_;
  Sample scratch_;
};

}  // namespace armpc::dds
