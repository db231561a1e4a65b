#include "dds/entity.hpp"

#include "dds/qos.hpp"

#include <cstring>
#include <optional>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

namespace armpc::dds {

Entity::Entity(Entity&& other) noexcept : handle_(std::exchange(other.handle_, 0)) {}

Entity& Entity::operator=(Entity&& other) noexcept {
  if (this != &other) {
    reset();
    handle_ = std::exchange(other.handle_, 0);
  }
  return *this;
}

Entity::~Entity() { reset(); }

void Entity::reset() noexcept {
  if (handle_ > 0) {
    // The parent may have deleted this entity already; that return code is expected and
    // there is nothing else a destructor could do about a failure.
    (void)dds_delete(handle_);
    handle_ = 0;
  }
}

void Entity::set_status_mask(std::uint32_t mask) { check(dds_set_status_mask(handle_, mask), "dds_set_status_mask"); }

std::uint32_t Entity::take_status_changes(std::uint32_t mask) {
  std::uint32_t status = 0;
  check(dds_take_status(handle_, &status, mask), "dds_take_status");
  return status;
}

Participant::Participant(dds_domainid_t domain)
    : Entity(check(dds_create_participant(domain, nullptr, nullptr), "dds_create_participant")) {}

dds_domainid_t Participant::domain_id() const {
  dds_domainid_t id = 0;
  check(dds_get_domainid(handle_, &id), "dds_get_domainid");
  return id;
}

GuardCondition::GuardCondition(const Participant& owner)
    : Entity(check(dds_create_guardcondition(owner.handle()), "dds_create_guardcondition")) {}

void GuardCondition::set(bool triggered) {
  check(dds_set_guardcondition(handle_, triggered), "dds_set_guardcondition");
}

bool GuardCondition::triggered() const {
  bool value = false;
  check(dds_read_guardcondition(handle_, &value), "dds_read_guardcondition");
  return value;
}

bool GuardCondition::take() {
  bool value = false;
  check(dds_take_guardcondition(handle_, &value), "dds_take_guardcondition");
  return value;
}

ReadCondition::ReadCondition(const Entity& reader, std::uint32_t mask)
    : Entity(check(dds_create_readcondition(reader.handle(), mask), "dds_create_readcondition")) {}

WaitSet::WaitSet(const Participant& owner) : Entity(check(dds_create_waitset(owner.handle()), "dds_create_waitset")) {}

void WaitSet::attach(const Entity& condition, dds_attach_t token) {
  check(dds_waitset_attach(handle_, condition.handle(), token), "dds_waitset_attach");
  triggered_.resize(triggered_.size() + 1);
}

void WaitSet::detach(const Entity& condition) {
  check(dds_waitset_detach(handle_, condition.handle()), "dds_waitset_detach");
  // Keeping the storage is harmless; it only bounds how many results one wait reports.
}

WaitSet::Triggered WaitSet::wait(std::chrono::nanoseconds timeout) {
  const dds_return_t n = check(
      dds_waitset_wait(handle_, triggered_.data(), triggered_.size(), static_cast<dds_duration_t>(timeout.count())),
      "dds_waitset_wait");
  return Triggered{triggered_.data(),
                   static_cast<std::size_t>(n) < triggered_.size() ? static_cast<std::size_t>(n) : triggered_.size()};
}

WaitSet::Triggered WaitSet::wait_until(std::int64_t deadline_ns) {
  const dds_return_t n =
      check(dds_waitset_wait_until(handle_, triggered_.data(), triggered_.size(), static_cast<dds_time_t>(deadline_ns)),
            "dds_waitset_wait_until");
  return Triggered{triggered_.data(),
                   static_cast<std::size_t>(n) < triggered_.size() ? static_cast<std::size_t>(n) : triggered_.size()};
}

std::string guid_hex(const dds_guid_t& guid) {
  static constexpr char hex[] = "0123456789abcdef";
  std::string t;
  t.reserve(2 * sizeof guid.v);
  for (unsigned char b : guid.v) {
    t += hex[b >> 4];
    t += hex[b & 15];
  }
  return t;
}

std::string guid_hex_of(dds_entity_t entity) {
  dds_guid_t g;
  check(dds_get_guid(entity, &g), "dds_get_guid");
  return guid_hex(g);
}

std::vector<dds_instance_handle_t> matched_endpoints(dds_entity_t endpoint, bool is_writer) {
  std::vector<dds_instance_handle_t> handles(64);
  for (;;) {
    const dds_return_t n = is_writer ? dds_get_matched_subscriptions(endpoint, handles.data(), handles.size())
                                     : dds_get_matched_publications(endpoint, handles.data(), handles.size());
    if (n < 0) return {};
    const bool fits = static_cast<std::size_t>(n) <= handles.size();
    handles.resize(static_cast<std::size_t>(n));
    if (fits) return handles;
  }
}

bool matched_with(dds_entity_t endpoint, bool is_writer, const std::string& remote_guid_hex) {
  for (dds_instance_handle_t h : matched_endpoints(endpoint, is_writer)) {
    dds_builtintopic_endpoint_t* ep =
        is_writer ? dds_get_matched_subscription_data(endpoint, h) : dds_get_matched_publication_data(endpoint, h);
    if (ep == nullptr) continue;
    dds_guid_t g;
    std::memcpy(g.v, ep->key.v, sizeof g.v);
    dds_builtintopic_free_endpoint(ep);
    if (guid_hex(g) == remote_guid_hex) return true;
  }
  return false;
}

dds_guid_t Entity::guid() const {
  dds_guid_t g;
  check(dds_get_guid(handle_, &g), "dds_get_guid");
  return g;
}

std::optional<MatchedWriter> matched_writer(dds_entity_t reader, dds_instance_handle_t writer) {
  dds_builtintopic_endpoint_t* ep = dds_get_matched_publication_data(reader, writer);
  if (ep == nullptr) return std::nullopt;
  MatchedWriter w;
  std::memcpy(w.guid.v, ep->key.v, sizeof w.guid.v);
  void* value = nullptr;
  std::size_t size = 0;
  if (ep->qos != nullptr && dds_qget_userdata(ep->qos, &value, &size) && value != nullptr) {
    w.user_data.assign(static_cast<const char*>(value), size);
    dds_free(value);
  }
  dds_builtintopic_free_endpoint(ep);
  return w;
}

void batch_writes(bool enable) { dds_write_set_batch(enable); }

bool service_endpoints_matched(dds_entity_t status_reader, dds_instance_handle_t status_writer,
                               dds_entity_t measurement_writer, dds_entity_t move_reader) {
  if (status_writer == 0) return false;
  dds_builtintopic_endpoint_t* ep = dds_get_matched_publication_data(status_reader, status_writer);
  if (ep == nullptr) return false;
  const std::optional<std::string> endpoints = user_data_field(ep->qos, "armpc-endpoints");
  dds_builtintopic_free_endpoint(ep);
  if (!endpoints) return true;
  std::istringstream in(*endpoints);
  std::string guid;
  for (bool reader = true; in >> guid; reader = false)
    if (!(reader ? matched_with(measurement_writer, true, guid) : matched_with(move_reader, false, guid))) return false;
  return true;
}

}  // namespace armpc::dds
