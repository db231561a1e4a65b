// Topic<Wire>, Reader<Wire> and Writer<Wire> over the generated C types (idl/armpc.idl).
// Most code wants the C++ structs instead: see sample_endpoints.hpp.
#pragma once

#include <dds/dds.h>

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <memory>
#include <new>
#include <string>
#include <utility>
#include <vector>

#include "dds/entity.hpp"
#include "dds/error.hpp"
#include "dds/qos.hpp"
#include "dds/topic_traits.hpp"

namespace armpc::dds {

template <class Wire>
class Topic : public Entity {
 public:
  explicit Topic(const Participant& participant, const char* name = TopicTraits<Wire>::name)
      : Entity(check(dds_create_topic(participant.handle(), TopicTraits<Wire>::descriptor(), name, nullptr, nullptr),
                     "dds_create_topic")) {}

  // A content filter of this topic entity: readers created on it afterwards get only the
  // samples for which accept(sample, arg) is true. It runs on Cyclone's receive threads.
  using Filter = bool (*)(const void* sample, void* arg);
  void set_filter(Filter accept, void* arg) {
    check(dds_set_topic_filter_and_arg(handle_, accept, arg), "dds_set_topic_filter_and_arg");
  }
  // The filter of a client that serves one loop: readers created afterwards get only the
  // samples whose loop_id is `loop_id`. The string is read on Cyclone's receive threads, so it
  // must outlive the readers (and not change while they exist).
  void set_loop_filter(const std::string& loop_id) { set_filter(&same_loop, const_cast<std::string*>(&loop_id)); }
  // A filter that sees only the sample's info, chiefly its instance handle: Cyclone does not
  // deserialize the sample to run it (a sample filter costs a deserialization per reader).
  using InfoFilter = bool (*)(const dds_sample_info_t* info, void* arg);
  void set_info_filter(InfoFilter accept, void* arg) {
    dds_topic_filter f{};
    f.mode = DDS_TOPIC_FILTER_SAMPLEINFO_ARG;
    f.f.sampleinfo_arg = accept;
    f.arg = arg;
    check(dds_set_topic_filter_extended(handle_, &f), "dds_set_topic_filter_extended");
  }

 private:
  static bool same_loop(const void* sample, void* arg) {
    const auto& wire_id = static_cast<const Wire*>(sample)->loop_id;  // char[bound + 1]
    return std::strncmp(wire_id, static_cast<const std::string*>(arg)->c_str(), sizeof wire_id) == 0;
  }
};

// Default number of samples one take() moves out of the reader cache.
inline constexpr std::size_t default_take_batch = 16;

// A data reader that takes into samples it allocated once. Cyclone deserializes into them
// and reuses their sequence buffers when they are large enough, so after the first few
// samples a take does not touch the heap. The samples and infos are valid until the next
// take().
template <class Wire>
class Reader : public Entity {
 public:
  Reader(const Participant& participant, const Topic<Wire>& topic, const Qos& qos,
         std::size_t batch = default_take_batch)
      : Entity(check(dds_create_reader(participant.handle(), topic.handle(), qos.get(), nullptr), "dds_create_reader")),
        samples_(batch == 0 ? 1 : batch),
        pointers_(samples_.size()),
        infos_(samples_.size()) {
    for (std::size_t i = 0; i < samples_.size(); ++i) {
      pointers_[i] = &samples_[i];
    }
  }

  Reader(Reader&& other) noexcept = default;
  Reader& operator=(Reader&& other) noexcept {
    if (this != &other) {
      release_samples();
      Entity::operator=(std::move(other));
      samples_ = std::move(other.samples_);
      pointers_ = std::move(other.pointers_);
      infos_ = std::move(other.infos_);
    }
    return *this;
  }
  ~Reader() {
    // The reader goes first so Cyclone cannot be writing into the samples being freed.
    reset();
    release_samples();
  }

  // Takes up to batch() samples of any state (data, dispose and no-writers notifications:
  // check info(i).valid_data) and returns how many.
  std::size_t take() { return take_mask(DDS_ANY_STATE); }
  // Takes only samples in the given sample/view/instance states (DDS_NOT_READ_SAMPLE_STATE...).
  std::size_t take_mask(std::uint32_t mask) {
    const dds_return_t n = check(dds_take_mask(handle_, pointers_.data(), infos_.data(), pointers_.size(),
                                               static_cast<std::uint32_t>(pointers_.size()), mask),
                                 "dds_take_mask");
    return static_cast<std::size_t>(n);
  }
  // Reads (leaves in the cache) instead of taking.
  std::size_t read() {
    const dds_return_t n = check(dds_read(handle_, pointers_.data(), infos_.data(), pointers_.size(),
                                          static_cast<std::uint32_t>(pointers_.size())),
                                 "dds_read");
    return static_cast<std::size_t>(n);
  }

  // The handle of the key's instance in this domain's instance table, 0 when there is none.
  dds_instance_handle_t lookup_instance(const Wire& key) const { return dds_lookup_instance(handle_, &key); }

  const Wire& sample(std::size_t i) const noexcept { return samples_[i]; }
  const dds_sample_info_t& info(std::size_t i) const noexcept { return infos_[i]; }
  std::size_t batch() const noexcept { return samples_.size(); }

  // For transient-local topics: blocks until the historical samples have arrived.
  // Returns false on timeout.
  bool wait_for_historical_data(std::chrono::nanoseconds timeout) {
    const dds_return_t rc = dds_reader_wait_for_historical_data(handle_, static_cast<dds_duration_t>(timeout.count()));
    if (rc == DDS_RETCODE_TIMEOUT) {
      return false;
    }
    check(rc, "dds_reader_wait_for_historical_data");
    return true;
  }

  // on_missed(reader, status, arg) on Cyclone's thread, once per instance whose deadline passed
  // without a sample; clear_listener() before `arg` goes (Cyclone waits for a running callback).
  using DeadlineMissed = void (*)(dds_entity_t, dds_requested_deadline_missed_status_t, void*);
  void on_deadline_missed(DeadlineMissed on_missed, void* arg) {
    std::unique_ptr<dds_listener_t, void (*)(dds_listener_t*)> l(dds_create_listener(arg), &dds_delete_listener);
    if (!l) throw std::bad_alloc();
    dds_lset_requested_deadline_missed(l.get(), on_missed);
    check(dds_set_listener(handle_, l.get()), "dds_set_listener");
  }
  void clear_listener() noexcept { dds_set_listener(handle_, nullptr); }

  dds_subscription_matched_status_t subscription_matched() const {
    dds_subscription_matched_status_t s{};
    check(dds_get_subscription_matched_status(handle_, &s), "dds_get_subscription_matched_status");
    return s;
  }
  dds_liveliness_changed_status_t liveliness_changed() const {
    dds_liveliness_changed_status_t s{};
    check(dds_get_liveliness_changed_status(handle_, &s), "dds_get_liveliness_changed_status");
    return s;
  }
  dds_requested_deadline_missed_status_t deadline_missed() const {
    dds_requested_deadline_missed_status_t s{};
    check(dds_get_requested_deadline_missed_status(handle_, &s), "dds_get_requested_deadline_missed_status");
    return s;
  }
  dds_sample_lost_status_t sample_lost() const {
    dds_sample_lost_status_t s{};
    check(dds_get_sample_lost_status(handle_, &s), "dds_get_sample_lost_status");
    return s;
  }
  dds_sample_rejected_status_t sample_rejected() const {
    dds_sample_rejected_status_t s{};
    check(dds_get_sample_rejected_status(handle_, &s), "dds_get_sample_rejected_status");
    return s;
  }
  dds_requested_incompatible_qos_status_t incompatible_qos() const {
    dds_requested_incompatible_qos_status_t s{};
    check(dds_get_requested_incompatible_qos_status(handle_, &s), "dds_get_requested_incompatible_qos_status");
    return s;
  }

 private:
  void release_samples() noexcept {
    for (Wire& s : samples_) {
      dds_sample_free(&s, TopicTraits<Wire>::descriptor(), DDS_FREE_CONTENTS);
    }
    samples_.clear();
  }

  std::vector<Wire> samples_;
  std::vector<void*> pointers_;
  std::vector<dds_sample_info_t> infos_;
};

template <class Wire>
class Writer : public Entity {
 public:
  Writer(const Participant& participant, const Topic<Wire>& topic, const Qos& qos)
      : Entity(
            check(dds_create_writer(participant.handle(), topic.handle(), qos.get(), nullptr), "dds_create_writer")) {}

  void write(const Wire& sample) { check(dds_write(handle_, &sample), "dds_write"); }
  // With an explicit DDS source timestamp (ns on the DDS clock).
  void write(const Wire& sample, std::int64_t source_timestamp_ns) {
    check(dds_write_ts(handle_, &sample, static_cast<dds_time_t>(source_timestamp_ns)), "dds_write_ts");
  }
  // Only the key fields of the sample matter for these three. register_instance makes the
  // instance's bookkeeping (key hash, instance maps) at setup, not at its first write: a writer
  // of thousands of instances would otherwise pay it all in its first interval.
  dds_instance_handle_t register_instance(const Wire& key) {
    dds_instance_handle_t ih = 0;
    check(dds_register_instance(handle_, &ih, &key), "dds_register_instance");
    return ih;
  }
  void dispose(const Wire& key) { check(dds_dispose(handle_, &key), "dds_dispose"); }
  void unregister(const Wire& key) { check(dds_unregister_instance(handle_, &key), "dds_unregister_instance"); }

  // Sends what this writer has queued while writes are batched (batch_writes); a no-op when
  // nothing is queued. Without batching every write is sent at once and this does nothing.
  void flush() noexcept { dds_write_flush(handle_); }

  // For MANUAL_BY_TOPIC liveliness (status_qos): proves this writer alive without writing.
  void assert_liveliness() { check(dds_assert_liveliness(handle_), "dds_assert_liveliness"); }

  // Waits until at least `count` readers match. Returns false on timeout. Used at start-up
  // and in tests; a running loop does not need it.
  bool wait_for_readers(std::uint32_t count, std::chrono::nanoseconds timeout) {
    const std::int64_t deadline = now_ns() + static_cast<std::int64_t>(timeout.count());
    while (publication_matched().current_count < count) {
      if (now_ns() >= deadline) {
        return false;
      }
      dds_sleepfor(DDS_MSECS(5));
    }
    return true;
  }

  dds_publication_matched_status_t publication_matched() const {
    dds_publication_matched_status_t s{};
    check(dds_get_publication_matched_status(handle_, &s), "dds_get_publication_matched_status");
    return s;
  }
  dds_liveliness_lost_status_t liveliness_lost() const {
    dds_liveliness_lost_status_t s{};
    check(dds_get_liveliness_lost_status(handle_, &s), "dds_get_liveliness_lost_status");
    return s;
  }
  dds_offered_deadline_missed_status_t deadline_missed() const {
    dds_offered_deadline_missed_status_t s{};
    check(dds_get_offered_deadline_missed_status(handle_, &s), "dds_get_offered_deadline_missed_status");
    return s;
  }
  dds_offered_incompatible_qos_status_t incompatible_qos() const {
    dds_offered_incompatible_qos_status_t s{};
    check(dds_get_offered_incompatible_qos_status(handle_, &s), "dds_get_offered_incompatible_qos_status");
    return s;
  }
};

// Waits until `reader` matches at least `count` writers. Returns false on timeout.
template <class Wire>
bool wait_for_writers(const Reader<Wire>& reader, std::uint32_t count, std::chrono::nanoseconds timeout) {
  const std::int64_t deadline = now_ns() + static_cast<std::int64_t>(timeout.count());
  while (reader.subscription_matched().current_count < count) {
    if (now_ns() >= deadline) {
      return false;
    }
    dds_sleepfor(DDS_MSECS(5));
  }
  return true;
}

}  // namespace armpc::dds
