// Every QoS armpc uses, in one place (docs/design.md section 5). Each topic's readers and writers
// use the same QoS object, which makes them compatible by construction: request/offer
// checks (deadline, durability, liveliness) pass when both sides ask for the same thing.
#pragma once

#include <dds/dds.h>

#include <chrono>
#include <optional>
#include <string>
#include <cstdint>

namespace armpc::dds {

// Owns a dds_qos_t. Copyable, so a QoS function can return one by value.
class Qos {
 public:
  Qos();
  Qos(const Qos& other);
  Qos& operator=(const Qos& other);
  Qos(Qos&& other) noexcept;
  Qos& operator=(Qos&& other) noexcept;
  ~Qos();

  dds_qos_t* get() noexcept { return qos_; }
  const dds_qos_t* get() const noexcept { return qos_; }

 private:
  dds_qos_t* qos_;
};

// Keep-last depth of a measurement reader per loop: a few samples absorb a burst while the
// service is busy without letting an old one be answered long after it was taken.
inline constexpr std::int32_t measurement_history_depth = 4;
// Bound on how long a reliable write may block for a slow reader before it fails.
inline constexpr std::chrono::milliseconds reliable_max_blocking{100};

std::int64_t to_duration(std::chrono::nanoseconds d) noexcept;

// The same QoS with keep-last `depth` per instance.
Qos with_history_depth(Qos qos, std::int32_t depth);

// armpc_Measurement: reliable, volatile, keep-last measurement_history_depth,
// deadline 2 Ts (the reader is told when a plant skips an interval).
Qos measurement_qos(std::chrono::nanoseconds sampling_interval);

// armpc_Setpoint: reliable, transient-local, keep-last 1 (a late service gets the last one).
Qos setpoint_qos();

// armpc_Limits: as Setpoint (reliable, transient-local, keep-last 1): a restarted service gets
// the operator's last limits.
Qos limits_qos();

// armpc_Move: reliable, transient-local, keep-last 1, lifespan Ts (a move older than one
// interval must never be applied, so it expires instead of being delivered late).
// Transient-local because discovery runs separately in each direction: a plant's reader can
// match the service's Move writer before that writer has matched the reader, and a volatile
// reader would then never get the answer to the sample it sent at once (seq 1). The writer
// delivers its last move of each loop to a reader it discovers later, within the lifespan.
Qos move_qos(std::chrono::nanoseconds sampling_interval);
// armpc_Move reader of a plant or a monitor: move_qos with keep-last move_reader_depth per loop.
// During a handover two services can answer the same measurement; the late copy of seq k can
// reach the plant after the answer to seq k+1, and with depth 1 it would replace that answer in
// the reader's cache before the plant takes it (the plant would see a stray move and none for k+1).
inline constexpr std::int32_t move_reader_depth = 8;
Qos move_reader_qos(std::chrono::nanoseconds sampling_interval);

// armpc_Move of an arbitrated armpc-service (runtime/standby.hpp): move_qos with the service's
// arbitration rank in the writer's USER_DATA ("armpc-rank=N"), so that the other services read it
// from discovery (standby_rank_of) without a field on the wire type.
Qos move_writer_qos(std::chrono::nanoseconds sampling_interval, int standby_rank);
// The rank a Move writer announced with move_writer_qos, or -1 when it announced none (a solo
// service). `qos` is the writer's QoS as discovery reports it.
int standby_rank_of(const dds_qos_t* qos);
int standby_rank_of(const std::string& user_data);  // the same from USER_DATA text (MatchedWriter)
// armpc_Move of a solo armpc-service: move_qos with its start time (ns, "armpc-started=NS") in
// USER_DATA. Two solo services answering one loop are a conflict; the one started first keeps
// answering (runtime/service.hpp).
Qos solo_move_writer_qos(std::chrono::nanoseconds sampling_interval, std::int64_t started_ns);
// The start time a Move writer announced with solo_move_writer_qos, or -1 when none.
std::int64_t solo_start_of(const dds_qos_t* qos);
std::int64_t solo_start_of(const std::string& user_data);
// armpc_Measurement of a plant: measurement_qos with the plant's name in USER_DATA
// ("armpc-plant=NAME"): a loop configured with `plant: NAME` accepts only such writers. With a
// loop id ("armpc-plant=NAME armpc-loop=ID"), the service counts the writer as that loop's
// (Status.plant_writers: it has discovered the plant, whose first sample then reaches it).
Qos measurement_writer_qos(std::chrono::nanoseconds sampling_interval, const std::string& plant,
                           const std::string& loop_id = {});
// q with USER_DATA `text` ("KEY=VALUE", fields joined by " "; what discovery shows of an endpoint).
Qos with_user_data(Qos q, const std::string& text);
// The value of "KEY=VALUE" in a writer's USER_DATA as discovery reports it, when it has KEY: the
// text after "KEY=" up to the next " armpc-" field or the end.
std::optional<std::string> user_data_field(const dds_qos_t* qos, const std::string& key);
std::optional<std::string> user_data_field(const std::string& user_data, const std::string& key);
// armpc_Move reader of an arbitrated service: the other services' Moves (its own participant's
// are ignored), keep-last move_tracking_depth per loop so that a busy worker still sees the
// answer to the measurement it holds a move for.
inline constexpr std::int32_t move_tracking_depth = 8;
Qos move_tracking_qos(std::chrono::nanoseconds sampling_interval);
// armpc_Status reader of an arbitrated service: the other services' Status (its own
// participant's ignored), requesting AUTOMATIC liveliness with an infinite lease so that it
// matches every service's writer whatever lease it offers; the writers' own leases still tell
// the reader when they are lost (the instance goes not-alive).
Qos status_tracking_qos(std::chrono::nanoseconds liveliness_lease);
// armpc_Status writer of an arbitrated service: status_qos without auto-dispose on unregister,
// so that a tracking service taking its Status off a loop (unregister) does not dispose the
// loop's instance that the answering service keeps writing.
Qos arbitrated_status_writer_qos(std::chrono::nanoseconds liveliness_lease);

// armpc_Tuning: reliable, transient-local, keep-last 1 (a restarted service gets the last
// supervisor order), liveliness AUTOMATIC with tuning_liveliness_lease: the service learns
// within about one lease that a supervisor process died (its loops then apply their
// supervisor.on_liveliness_lost policy). Readers request the same lease (compatible).
inline constexpr std::chrono::milliseconds tuning_liveliness_lease{2000};
Qos tuning_qos();

// armpc_Status: reliable, transient-local, keep-last 1, liveliness MANUAL_BY_TOPIC with the
// given lease. Manual so that a service whose loop thread hangs is seen as not alive even
// though its process still answers discovery: the writer must write a Status or call
// Writer::assert_liveliness() at least once per lease.
Qos status_qos(std::chrono::nanoseconds liveliness_lease);

// armpc_Trend (writer and readers): best-effort, volatile, keep-last 1 per loop. A write never
// waits for a reader (no acknowledgement, no resend, no history kept for one), so a slow or
// stalled reader cannot hold up a loop; a reader that falls behind sees the newest interval.
Qos trend_qos();

// armpc_Performance: reliable, transient-local, keep-last 1 per loop (a monitor started later
// gets each loop's last assessment). Written once per performance.every intervals.
Qos performance_qos();

}  // namespace armpc::dds
