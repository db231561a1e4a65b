// Counting DDS status events with a listener, so a loop thread can check what happened
// (deadlines missed, writers lost, samples lost) with a few atomic loads and no locks.
#pragma once

#include <dds/dds.h>

#include <atomic>
#include <cstdint>
#include <string>

#include "dds/entity.hpp"

namespace armpc::dds {

// A snapshot of the counts. Totals are cumulative since the listener was installed;
// current values mirror Cyclone's current_count fields.
struct StatusCounts {
  // readers
  std::uint64_t deadline_missed = 0;     // requested deadline missed (reader) or offered (writer)
  std::uint64_t liveliness_changes = 0;  // liveliness-changed callbacks (reader)
  std::int32_t alive_writers = 0;        // writers currently alive for this reader
  std::int32_t not_alive_writers = 0;    // writers currently known but not alive
  std::uint64_t sample_lost = 0;
  std::uint64_t sample_rejected = 0;
  std::int32_t matched_writers = 0;  // subscription matched, current
  // writers
  std::uint64_t liveliness_lost = 0;
  std::int32_t matched_readers = 0;  // publication matched, current
  // either
  std::uint64_t incompatible_qos = 0;
  std::uint32_t last_incompatible_policy = 0;  // DDS_*_QOS_POLICY_ID of the last mismatch
};

// Installs a listener on one reader or writer that counts every status event on it.
// Callbacks run on Cyclone's threads; counts() may be called from any thread.
// Status events a listener handles are consumed by it: do not also wait for the same
// statuses on this entity's status condition. Reading them with Reader::deadline_missed()
// and friends still works (the totals stay right).
// Not movable: the listener holds this object's address.
class StatusCounter {
 public:
  explicit StatusCounter(const Entity& reader_or_writer);
  StatusCounter(const StatusCounter&) = delete;
  StatusCounter& operator=(const StatusCounter&) = delete;
  // Removes the listener; Cyclone waits for callbacks in progress to finish first.
  ~StatusCounter();

  StatusCounts counts() const noexcept;

 private:
  void seed_from_current_status() noexcept;

  static void on_requested_deadline_missed(dds_entity_t, const dds_requested_deadline_missed_status_t, void*);
  static void on_offered_deadline_missed(dds_entity_t, const dds_offered_deadline_missed_status_t, void*);
  static void on_liveliness_changed(dds_entity_t, const dds_liveliness_changed_status_t, void*);
  static void on_liveliness_lost(dds_entity_t, const dds_liveliness_lost_status_t, void*);
  static void on_sample_lost(dds_entity_t, const dds_sample_lost_status_t, void*);
  static void on_sample_rejected(dds_entity_t, const dds_sample_rejected_status_t, void*);
  static void on_subscription_matched(dds_entity_t, const dds_subscription_matched_status_t, void*);
  static void on_publication_matched(dds_entity_t, const dds_publication_matched_status_t, void*);
  static void on_requested_incompatible_qos(dds_entity_t, const dds_requested_incompatible_qos_status_t, void*);
  static void on_offered_incompatible_qos(dds_entity_t, const dds_offered_incompatible_qos_status_t, void*);

  dds_entity_t entity_;
  std::atomic<std::uint64_t> deadline_missed_{0};
  std::atomic<std::uint64_t> liveliness_changes_{0};
  std::atomic<std::int32_t> alive_writers_{0};
  std::atomic<std::int32_t> not_alive_writers_{0};
  std::atomic<std::uint64_t> sample_lost_{0};
  std::atomic<std::uint64_t> sample_rejected_{0};
  std::atomic<std::int32_t> matched_writers_{0};
  std::atomic<std::uint64_t> liveliness_lost_{0};
  std::atomic<std::int32_t> matched_readers_{0};
  std::atomic<std::uint64_t> incompatible_qos_{0};
  std::atomic<std::uint32_t> last_incompatible_policy_{0};
  std::atomic<bool> liveliness_updated_{false};
  std::atomic<bool> matched_updated_{false};
};

// Names of the status bits set in a DDS status mask, e.g. "liveliness-changed deadline-missed".
std::string describe_status_mask(std::uint32_t mask);

}  // namespace armpc::dds
