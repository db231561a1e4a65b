#include "dds/status.hpp"

#include <memory>
#include <new>

#include "dds/error.hpp"

namespace armpc::dds {

namespace {

StatusCounter* self(void* arg) { return static_cast<StatusCounter*>(arg); }

// Raises a cumulative total; a callback and the initial query may race, and the larger
// total is the newer one.
void raise_to(std::atomic<std::uint64_t>& total, std::uint64_t value) {
  std::uint64_t seen = total.load(std::memory_order_relaxed);
  while (seen < value && !total.compare_exchange_weak(seen, value, std::memory_order_relaxed)) {}
}

// Stores a current count unless a callback has already stored a fresher one.
void seed(std::atomic<std::int32_t>& current, std::int32_t value, const std::atomic<bool>& updated) {
  if (!updated.load(std::memory_order_relaxed)) {
    current.store(value, std::memory_order_relaxed);
  }
}

struct ListenerDeleter {
  void operator()(dds_listener_t* l) const noexcept { dds_delete_listener(l); }
};

}  // namespace

StatusCounter::StatusCounter(const Entity& reader_or_writer) : entity_(reader_or_writer.handle()) {
  std::unique_ptr<dds_listener_t, ListenerDeleter> listener(dds_create_listener(this));
  if (!listener) {
    throw std::bad_alloc();
  }
  // Only the statuses counted here: data-available stays with read conditions and the
  // application, and unset callbacks keep inheriting from the parent entities.
  dds_lset_requested_deadline_missed(listener.get(), &StatusCounter::on_requested_deadline_missed);
  dds_lset_offered_deadline_missed(listener.get(), &StatusCounter::on_offered_deadline_missed);
  dds_lset_liveliness_changed(listener.get(), &StatusCounter::on_liveliness_changed);
  dds_lset_liveliness_lost(listener.get(), &StatusCounter::on_liveliness_lost);
  dds_lset_sample_lost(listener.get(), &StatusCounter::on_sample_lost);
  dds_lset_sample_rejected(listener.get(), &StatusCounter::on_sample_rejected);
  dds_lset_subscription_matched(listener.get(), &StatusCounter::on_subscription_matched);
  dds_lset_publication_matched(listener.get(), &StatusCounter::on_publication_matched);
  dds_lset_requested_incompatible_qos(listener.get(), &StatusCounter::on_requested_incompatible_qos);
  dds_lset_offered_incompatible_qos(listener.get(), &StatusCounter::on_offered_incompatible_qos);
  // Cyclone copies the listener, so ours can go when this returns.
  check(dds_set_listener(entity_, listener.get()), "dds_set_listener");
  seed_from_current_status();
}

// Events that happened before the listener was installed (a reader matching writers that
// already exist does so inside dds_create_reader) reach no callback, so the counts start
// from Cyclone's current statuses. Queries for the other kind of entity fail and are skipped.
void StatusCounter::seed_from_current_status() noexcept {
  dds_requested_deadline_missed_status_t rdm{};
  if (dds_get_requested_deadline_missed_status(entity_, &rdm) == DDS_RETCODE_OK) {
    raise_to(deadline_missed_, rdm.total_count);
  }
  dds_offered_deadline_missed_status_t odm{};
  if (dds_get_offered_deadline_missed_status(entity_, &odm) == DDS_RETCODE_OK) {
    raise_to(deadline_missed_, odm.total_count);
  }
  dds_liveliness_changed_status_t lc{};
  if (dds_get_liveliness_changed_status(entity_, &lc) == DDS_RETCODE_OK) {
    seed(alive_writers_, static_cast<std::int32_t>(lc.alive_count), liveliness_updated_);
    seed(not_alive_writers_, static_cast<std::int32_t>(lc.not_alive_count), liveliness_updated_);
  }
  dds_liveliness_lost_status_t ll{};
  if (dds_get_liveliness_lost_status(entity_, &ll) == DDS_RETCODE_OK) {
    raise_to(liveliness_lost_, ll.total_count);
  }
  dds_sample_lost_status_t sl{};
  if (dds_get_sample_lost_status(entity_, &sl) == DDS_RETCODE_OK) {
    raise_to(sample_lost_, sl.total_count);
  }
  dds_sample_rejected_status_t sr{};
  if (dds_get_sample_rejected_status(entity_, &sr) == DDS_RETCODE_OK) {
    raise_to(sample_rejected_, sr.total_count);
  }
  dds_subscription_matched_status_t sm{};
  if (dds_get_subscription_matched_status(entity_, &sm) == DDS_RETCODE_OK) {
    seed(matched_writers_, static_cast<std::int32_t>(sm.current_count), matched_updated_);
  }
  dds_publication_matched_status_t pm{};
  if (dds_get_publication_matched_status(entity_, &pm) == DDS_RETCODE_OK) {
    seed(matched_readers_, static_cast<std::int32_t>(pm.current_count), matched_updated_);
  }
  dds_requested_incompatible_qos_status_t riq{};
  if (dds_get_requested_incompatible_qos_status(entity_, &riq) == DDS_RETCODE_OK && riq.total_count > 0) {
    raise_to(incompatible_qos_, riq.total_count);
    last_incompatible_policy_.store(riq.last_policy_id, std::memory_order_relaxed);
  }
  dds_offered_incompatible_qos_status_t oiq{};
  if (dds_get_offered_incompatible_qos_status(entity_, &oiq) == DDS_RETCODE_OK && oiq.total_count > 0) {
    raise_to(incompatible_qos_, oiq.total_count);
    last_incompatible_policy_.store(oiq.last_policy_id, std::memory_order_relaxed);
  }
}

StatusCounter::~StatusCounter() {
  // Fails harmlessly when the entity is already gone (then no callback can run either).
  (void)dds_set_listener(entity_, nullptr);
}

StatusCounts StatusCounter::counts() const noexcept {
  StatusCounts c;
  c.deadline_missed = deadline_missed_.load(std::memory_order_relaxed);
  c.liveliness_changes = liveliness_changes_.load(std::memory_order_relaxed);
  c.alive_writers = alive_writers_.load(std::memory_order_relaxed);
  c.not_alive_writers = not_alive_writers_.load(std::memory_order_relaxed);
  c.sample_lost = sample_lost_.load(std::memory_order_relaxed);
  c.sample_rejected = sample_rejected_.load(std::memory_order_relaxed);
  c.matched_writers = matched_writers_.load(std::memory_order_relaxed);
  c.liveliness_lost = liveliness_lost_.load(std::memory_order_relaxed);
  c.matched_readers = matched_readers_.load(std::memory_order_relaxed);
  c.incompatible_qos = incompatible_qos_.load(std::memory_order_relaxed);
  c.last_incompatible_policy = last_incompatible_policy_.load(std::memory_order_relaxed);
  return c;
}

// The callbacks keep Cyclone's cumulative totals rather than adding up changes, so the
// counts agree with dds_get_*_status whatever happened before the listener was installed.
void StatusCounter::on_requested_deadline_missed(dds_entity_t, const dds_requested_deadline_missed_status_t s,
                                                 void* arg) {
  raise_to(self(arg)->deadline_missed_, s.total_count);
}

void StatusCounter::on_offered_deadline_missed(dds_entity_t, const dds_offered_deadline_missed_status_t s, void* arg) {
  raise_to(self(arg)->deadline_missed_, s.total_count);
}

void StatusCounter::on_liveliness_changed(dds_entity_t, const dds_liveliness_changed_status_t s, void* arg) {
  StatusCounter* c = self(arg);
  c->liveliness_updated_.store(true, std::memory_order_relaxed);
  c->alive_writers_.store(static_cast<std::int32_t>(s.alive_count), std::memory_order_relaxed);
  c->not_alive_writers_.store(static_cast<std::int32_t>(s.not_alive_count), std::memory_order_relaxed);
  c->liveliness_changes_.fetch_add(1, std::memory_order_relaxed);
}

void StatusCounter::on_liveliness_lost(dds_entity_t, const dds_liveliness_lost_status_t s, void* arg) {
  raise_to(self(arg)->liveliness_lost_, s.total_count);
}

void StatusCounter::on_sample_lost(dds_entity_t, const dds_sample_lost_status_t s, void* arg) {
  raise_to(self(arg)->sample_lost_, s.total_count);
}

void StatusCounter::on_sample_rejected(dds_entity_t, const dds_sample_rejected_status_t s, void* arg) {
  raise_to(self(arg)->sample_rejected_, s.total_count);
}

void StatusCounter::on_subscription_matched(dds_entity_t, const dds_subscription_matched_status_t s, void* arg) {
  self(arg)->matched_updated_.store(true, std::memory_order_relaxed);
  self(arg)->matched_writers_.store(static_cast<std::int32_t>(s.current_count), std::memory_order_relaxed);
}

void StatusCounter::on_publication_matched(dds_entity_t, const dds_publication_matched_status_t s, void* arg) {
  self(arg)->matched_updated_.store(true, std::memory_order_relaxed);
  self(arg)->matched_readers_.store(static_cast<std::int32_t>(s.current_count), std::memory_order_relaxed);
}

void StatusCounter::on_requested_incompatible_qos(dds_entity_t, const dds_requested_incompatible_qos_status_t s,
                                                  void* arg) {
  raise_to(self(arg)->incompatible_qos_, s.total_count);
  self(arg)->last_incompatible_policy_.store(s.last_policy_id, std::memory_order_relaxed);
}

void StatusCounter::on_offered_incompatible_qos(dds_entity_t, const dds_offered_incompatible_qos_status_t s,
                                                void* arg) {
  raise_to(self(arg)->incompatible_qos_, s.total_count);
  self(arg)->last_incompatible_policy_.store(s.last_policy_id, std::memory_order_relaxed);
}

std::string describe_status_mask(std::uint32_t mask) {
  struct Bit {
    std::uint32_t bit;
    const char* name;
  };
  static constexpr Bit bits[] = {
      {DDS_INCONSISTENT_TOPIC_STATUS, "inconsistent-topic"},
      {DDS_OFFERED_DEADLINE_MISSED_STATUS, "offered-deadline-missed"},
      {DDS_REQUESTED_DEADLINE_MISSED_STATUS, "requested-deadline-missed"},
      {DDS_OFFERED_INCOMPATIBLE_QOS_STATUS, "offered-incompatible-qos"},
      {DDS_REQUESTED_INCOMPATIBLE_QOS_STATUS, "requested-incompatible-qos"},
      {DDS_SAMPLE_LOST_STATUS, "sample-lost"},
      {DDS_SAMPLE_REJECTED_STATUS, "sample-rejected"},
      {DDS_DATA_ON_READERS_STATUS, "data-on-readers"},
      {DDS_DATA_AVAILABLE_STATUS, "data-available"},
      {DDS_LIVELINESS_LOST_STATUS, "liveliness-lost"},
      {DDS_LIVELINESS_CHANGED_STATUS, "liveliness-changed"},
      {DDS_PUBLICATION_MATCHED_STATUS, "publication-matched"},
      {DDS_SUBSCRIPTION_MATCHED_STATUS, "subscription-matched"},
  };
  std::string out;
  for (const Bit& b : bits) {
    if ((mask & b.bit) != 0) {
      if (!out.empty()) {
        out += ' ';
      }
      out += b.name;
    }
  }
  return out;
}

}  // namespace armpc::dds
