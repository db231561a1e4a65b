#include "dds/qos.hpp"

#include <new>
#include <stdexcept>
#include <string>
#include <utility>

namespace armpc::dds {

namespace {

dds_qos_t* create_or_throw() {
  dds_qos_t* qos = dds_create_qos();
  if (qos == nullptr) {
    throw std::bad_alloc();
  }
  return qos;
}

Qos reliable_keep_last(std::int32_t depth, dds_durability_kind_t durability) {
  Qos q;
  dds_qset_reliability(q.get(), DDS_RELIABILITY_RELIABLE, to_duration(reliable_max_blocking));
  dds_qset_history(q.get(), DDS_HISTORY_KEEP_LAST, depth);
  dds_qset_durability(q.get(), durability);
  return q;
}

}  // namespace

Qos::Qos() : qos_(create_or_throw()) {}

Qos::Qos(const Qos& other) : qos_(create_or_throw()) { dds_copy_qos(qos_, other.qos_); }

Qos& Qos::operator=(const Qos& other) {
  if (this != &other) {
    if (qos_ == nullptr) {
      qos_ = create_or_throw();
    }
    dds_copy_qos(qos_, other.qos_);
  }
  return *this;
}

// A moved-from Qos holds nullptr; dds_delete_qos accepts it.
Qos::Qos(Qos&& other) noexcept : qos_(std::exchange(other.qos_, nullptr)) {}

Qos& Qos::operator=(Qos&& other) noexcept {
  std::swap(qos_, other.qos_);
  return *this;
}

Qos::~Qos() { dds_delete_qos(qos_); }

std::int64_t to_duration(std::chrono::nanoseconds d) noexcept { return static_cast<std::int64_t>(d.count()); }

Qos measurement_qos(std::chrono::nanoseconds sampling_interval) {
  Qos q = reliable_keep_last(measurement_history_depth, DDS_DURABILITY_VOLATILE);
  dds_qset_deadline(q.get(), to_duration(2 * sampling_interval));
  return q;
}

Qos setpoint_qos() { return reliable_keep_last(1, DDS_DURABILITY_TRANSIENT_LOCAL); }

Qos limits_qos() { return reliable_keep_last(1, DDS_DURABILITY_TRANSIENT_LOCAL); }

Qos move_qos(std::chrono::nanoseconds sampling_interval) {
  Qos q = reliable_keep_last(1, DDS_DURABILITY_TRANSIENT_LOCAL);
  dds_qset_lifespan(q.get(), to_duration(sampling_interval));
  return q;
}

Qos move_reader_qos(std::chrono::nanoseconds sampling_interval) {
  Qos q = move_qos(sampling_interval);
  dds_qset_history(q.get(), DDS_HISTORY_KEEP_LAST, move_reader_depth);
  return q;
}

Qos with_history_depth(Qos q, std::int32_t depth) {
  dds_qset_history(q.get(), DDS_HISTORY_KEEP_LAST, depth);
  return q;
}

Qos with_user_data(Qos q, const std::string& text) {
  dds_qset_userdata(q.get(), text.data(), text.size());
  return q;
}

Qos move_writer_qos(std::chrono::nanoseconds sampling_interval, int standby_rank) {
  return with_user_data(move_qos(sampling_interval), "armpc-rank=" + std::to_string(standby_rank));
}

Qos solo_move_writer_qos(std::chrono::nanoseconds sampling_interval, std::int64_t started_ns) {
  return with_user_data(move_qos(sampling_interval), "armpc-started=" + std::to_string(started_ns));
}

Qos measurement_writer_qos(std::chrono::nanoseconds sampling_interval, const std::string& plant,
                           const std::string& loop_id) {
  std::string text = "armpc-plant=" + plant;
  if (!loop_id.empty()) text += " armpc-loop=" + loop_id;
  return with_user_data(measurement_qos(sampling_interval), text);
}

std::optional<std::string> user_data_field(const std::string& text, const std::string& key) {
  const std::string prefix = key + "=";
  std::size_t at = 0;
  while (text.compare(at, prefix.size(), prefix) != 0) {
    at = text.find(" " + prefix, at);
    if (at == std::string::npos) return std::nullopt;
    ++at;
  }
  const std::size_t begin = at + prefix.size();
  const std::size_t end = text.find(" armpc-", begin);  // the next field's start, or the end
  return text.substr(begin, end == std::string::npos ? std::string::npos : end - begin);
}

std::optional<std::string> user_data_field(const dds_qos_t* qos, const std::string& key) {
  void* value = nullptr;
  std::size_t size = 0;
  if (qos == nullptr || !dds_qget_userdata(qos, &value, &size) || value == nullptr) return std::nullopt;
  const std::string text(static_cast<const char*>(value), size);
  dds_free(value);
  return user_data_field(text, key);
}

namespace {
int rank_in(const std::optional<std::string>& text) {
  if (!text) return -1;
  try {
    const int rank = std::stoi(*text);
    return rank >= 0 ? rank : -1;
  } catch (const std::exception&) {
    return -1;
  }
}

std::int64_t start_in(const std::optional<std::string>& text) {
  if (!text) return -1;
  try {
    const long long started = std::stoll(*text);
    return started >= 0 ? started : -1;
  } catch (const std::exception&) {
    return -1;
  }
}
}  // namespace

int standby_rank_of(const dds_qos_t* qos) { return rank_in(user_data_field(qos, "armpc-rank")); }
int standby_rank_of(const std::string& user_data) { return rank_in(user_data_field(user_data, "armpc-rank")); }
std::int64_t solo_start_of(const dds_qos_t* qos) { return start_in(user_data_field(qos, "armpc-started")); }
std::int64_t solo_start_of(const std::string& user_data) {
  return start_in(user_data_field(user_data, "armpc-started"));
}

Qos move_tracking_qos(std::chrono::nanoseconds sampling_interval) {
  Qos q = move_qos(sampling_interval);
  dds_qset_history(q.get(), DDS_HISTORY_KEEP_LAST, move_tracking_depth);
  dds_qset_ignorelocal(q.get(), DDS_IGNORELOCAL_PARTICIPANT);
  return q;
}

Qos status_tracking_qos(std::chrono::nanoseconds liveliness_lease) {
  Qos q = status_qos(liveliness_lease);
  dds_qset_liveliness(q.get(), DDS_LIVELINESS_AUTOMATIC, DDS_INFINITY);
  dds_qset_ignorelocal(q.get(), DDS_IGNORELOCAL_PARTICIPANT);
  return q;
}

Qos arbitrated_status_writer_qos(std::chrono::nanoseconds liveliness_lease) {
  Qos q = status_qos(liveliness_lease);
  dds_qset_writer_data_lifecycle(q.get(), false);
  return q;
}

Qos tuning_qos() {
  Qos q = reliable_keep_last(1, DDS_DURABILITY_TRANSIENT_LOCAL);
  dds_qset_liveliness(q.get(), DDS_LIVELINESS_AUTOMATIC, to_duration(tuning_liveliness_lease));
  return q;
}

Qos trend_qos() {
  Qos q;
  dds_qset_reliability(q.get(), DDS_RELIABILITY_BEST_EFFORT, 0);
  dds_qset_history(q.get(), DDS_HISTORY_KEEP_LAST, 1);
  dds_qset_durability(q.get(), DDS_DURABILITY_VOLATILE);
  return q;
}

Qos performance_qos() { return reliable_keep_last(1, DDS_DURABILITY_TRANSIENT_LOCAL); }

Qos status_qos(std::chrono::nanoseconds liveliness_lease) {
  Qos q = reliable_keep_last(1, DDS_DURABILITY_TRANSIENT_LOCAL);
  dds_qset_liveliness(q.get(), DDS_LIVELINESS_MANUAL_BY_TOPIC, to_duration(liveliness_lease));
  return q;
}

}  // namespace armpc::dds
