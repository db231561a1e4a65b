// RAII ownership of Cyclone DDS entities: participant, conditions, waitset.
//
// Every wrapper owns one dds_entity_t and deletes it when destroyed. Cyclone deletes an
// entity's children with it (a participant takes its topics, readers and writers along),
// so declare the participant first and its children after it: they are then destroyed
// first, and a child outliving its parent only makes its own dds_delete a no-op.
#pragma once

#include <dds/dds.h>

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "dds/error.hpp"

namespace armpc::dds {

// Every communication status bit (Cyclone 0.10 has no named constant for it).
inline constexpr std::uint32_t all_statuses = (2u << DDS_STATUS_ID_MAX) - 1u;

// The DDS clock (ns since the Unix epoch), the same clock Cyclone stamps samples with.
inline std::int64_t now_ns() noexcept { return dds_time(); }

class Entity {
 public:
  Entity() noexcept = default;
  // Takes ownership of a handle that must already be valid (checked by the caller).
  explicit Entity(dds_entity_t handle) noexcept : handle_(handle) {}
  Entity(const Entity&) = delete;
  Entity& operator=(const Entity&) = delete;
  Entity(Entity&& other) noexcept;
  Entity& operator=(Entity&& other) noexcept;
  ~Entity();

  dds_entity_t handle() const noexcept { return handle_; }
  explicit operator bool() const noexcept { return handle_ > 0; }

  // Deletes the entity now (and its children). Safe to call twice.
  void reset() noexcept;

  // The entity's GUID (a reader's or writer's identity on the wire).
  dds_guid_t guid() const;

  // Which status changes trigger this entity's status condition in a waitset
  // (e.g. DDS_LIVELINESS_CHANGED_STATUS | DDS_REQUESTED_DEADLINE_MISSED_STATUS).
  void set_status_mask(std::uint32_t mask);
  // The pending status changes, cleared by reading them (dds_take_status).
  std::uint32_t take_status_changes(std::uint32_t mask = all_statuses);

 protected:
  dds_entity_t handle_ = 0;
};

class Participant : public Entity {
 public:
  // DDS_DOMAIN_DEFAULT takes the domain id from the configuration in CYCLONEDDS_URI; with
  // deploy/cyclonedds/loopback.xml that is ARMPC_DDS_DOMAIN (default 0). An explicit id gets
  // the same settings (the config applies to "any" domain).
  explicit Participant(dds_domainid_t domain = DDS_DOMAIN_DEFAULT);

  dds_domainid_t domain_id() const;
};

// A condition the application triggers itself, e.g. to wake a waitset for shutdown.
class GuardCondition : public Entity {
 public:
  explicit GuardCondition(const Participant& owner);
  void set(bool triggered);
  bool triggered() const;
  // Returns whether it was triggered and clears it.
  bool take();
};

// Triggers while the reader holds samples in the given states; taking them clears it.
class ReadCondition : public Entity {
 public:
  explicit ReadCondition(const Entity& reader, std::uint32_t mask = DDS_ANY_STATE);
};

class WaitSet : public Entity {
 public:
  // The tokens of the conditions that triggered in the last wait.
  struct Triggered {
    const dds_attach_t* first;
    std::size_t count;
    const dds_attach_t* begin() const noexcept { return first; }
    const dds_attach_t* end() const noexcept { return first + count; }
    std::size_t size() const noexcept { return count; }
    bool empty() const noexcept { return count == 0; }
  };

  explicit WaitSet(const Participant& owner);

  // Attaches a read condition, a guard condition, or a reader or writer (its status
  // condition: see Entity::set_status_mask). token comes back from wait() when it triggers.
  void attach(const Entity& condition, dds_attach_t token);
  void detach(const Entity& condition);

  // Blocks until a condition triggers or the timeout passes (empty result). No allocation:
  // the result storage grows in attach(), not here.
  Triggered wait(std::chrono::nanoseconds timeout);
  // Same with an absolute deadline on the DDS clock (now_ns()).
  Triggered wait_until(std::int64_t deadline_ns);

 private:
  std::vector<dds_attach_t> triggered_;
};

// What discovery shows of a remote writer a local reader matched (its GUID and USER_DATA text),
// or nothing while discovery has not shown it.
struct MatchedWriter {
  dds_guid_t guid{};
  std::string user_data;
};
std::optional<MatchedWriter> matched_writer(dds_entity_t reader, dds_instance_handle_t writer);

// Write batching, process-wide (Cyclone 0.10 has no per-writer switch): with it, every writer of
// every domain of this process, existing or created later, queues its samples until the
// writer's flush() (or until a datagram is full) instead of sending each write in its own
// datagram. For a process whose every writer is flushed after each burst of writes
// (armpc-service's workers: once per wake-up; the load driver: once per send slot).
void batch_writes(bool enable);

// A GUID as 32 lower-case hex digits (logs, Status.refused_writer, USER_DATA).
std::string guid_hex(const dds_guid_t& guid);
// GUID of a local entity.
std::string guid_hex_of(dds_entity_t entity);
// Whether a local writer (its matched subscriptions) or reader (its matched publications) is
// matched with the remote endpoint of that GUID.
bool matched_with(dds_entity_t endpoint, bool is_writer, const std::string& remote_guid_hex);
// The instance handles of the remote endpoints a writer (its readers) or a reader (its writers)
// has matched now; empty on an error.
std::vector<dds_instance_handle_t> matched_endpoints(dds_entity_t endpoint, bool is_writer);
// An armpc-service worker names the endpoints serving its loops in its Status writer's USER_DATA
// ("armpc-endpoints=GUID GUID..": its Measurement reader, then its Move writers). Whether the
// local `measurement_writer` is matched with that reader and `move_reader` with those writers,
// for the Status writer `status_writer` that `status_reader` matched: only then does a loop's
// seq 1 reach the worker hosting it and its Move come back. False while discovery has not shown
// the Status writer; true for a writer that names no endpoints.
bool service_endpoints_matched(dds_entity_t status_reader, dds_instance_handle_t status_writer,
                               dds_entity_t measurement_writer, dds_entity_t move_reader);

}  // namespace armpc::dds
