// Hot standby (docs/deploy.md, "Hot standby"): which of the services hosting a loop answers its measurements.
//
// Roles (armpc-service --role): `solo` (the default: the only service of its loops; answers every
// accepted measurement at once and reads no Moves), `primary` and `standby` (arbitrated). An
// arbitrated service has a rank (--rank; primary 0, standby 1 by default; lower is preferred) and,
// for each of its loops, is either *answering* or *tracking* it.
//
// The rule, per loop:
//  1. Every service steps its controller on every accepted measurement, answering or not. The
//     controller's history is made of the measured outputs and of the inputs the plant reports it
//     applied (u_applied, which is the answering service's previous Move), so a tracking service's
//     LoopController is the answering one's, and its move is the move the answering one sends.
//  2. Answering: the Move is published at once.
//     Tracking: the move is held. If another service's Move for that measurement (same seq and
//     measurement stamp) arrives within wait = (rank + 1) * answer_slot of accepting it, it is
//     dropped; otherwise the held move is published when the wait is over and the service answers
//     the loop from then on (takeover: the first move continues from the applied input and is the
//     one the lost service would have sent, so it is bumpless). wait < Ts (checked at start-up), so
//     a measurement left unanswered by a lost service is answered within its own interval.
//     A held move is dropped, never sent late, when the next measurement is accepted (and if its
//     wait was over by then, the service takes over with that next measurement).
//     While another service answers (its Move for this loop came within the peer window), the
//     wait is (Ts + wait) / 2 instead: an answer late by more than the short wait (a loaded
//     host, the namespace test) is not taken for a lost service. A restarted primary (rank 0,
//     wait Ts/4) tracking a standby once took over when one of the standby's answers took longer
//     than Ts/4 to reach it, and that measurement was answered twice. Still within Ts, and the
//     order of the ranks' waits is kept.
//  3. Every arbitrated service starts tracking. A restarted primary therefore finds the standby
//     answering within its wait and keeps tracking: the answering service keeps the loop until its
//     answers stop (no automatic failback: handing a loop back is a second handover, with its own
//     risk, that an operator orders by stopping the standby). Exactly one service writes Moves.
//     A service that has just started cannot know yet whether another one answers: DDS discovery
//     of the other service's Move writer takes up to about two SPDP intervals (1 s in the shipped
//     configurations). So during its first discovery_grace (default 3 s) a tracking service
//     never takes over: a held move whose wait ends unanswered is dropped. Without this, a
//     primary restarted while the standby answers can take over before it has seen the standby's
//     Moves, and one measurement is answered twice (seen under ASan across namespaces). The
//     price: when no service answers at all, an arbitrated service's first answer comes one grace
//     after its start.
//  4. Two services answering at once (both took over in the same interval, or a network partition
//     healed): when an answering service sees another service's Move for its loop, the higher rank
//     yields (equal ranks: the larger writer GUID). The plant can meanwhile see one measurement
//     answered twice; it applies the first (armpc-plant takes the first Move of a seq).
//  5. A tracking service publishes no Status for a loop while another service answers it (a Move
//     from another service within the last (hold_after_missing + 1) Ts, and that service's Status
//     writer alive: its liveliness lease, --liveliness-lease-ms, not expired): the loop's Status
//     comes from the service whose Moves the plant applies.
//
// Everything here is free of DDS (the wiring is in service.cpp) and does not allocate per step.
#pragma once

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdint>
#include <optional>
#include <string>

#include "core/common.hpp"
#include "core/enum_names.hpp"

namespace armpc::runtime {

enum class Role : std::uint8_t { solo, primary, standby };
inline constexpr std::array<EnumName<Role>, 3> kRoleNames{
    {{Role::solo, "solo"}, {Role::primary, "primary"}, {Role::standby, "standby"}}};

constexpr const char* to_string(Role r) noexcept { return name_in(kRoleNames, r, "unknown"); }

struct StandbyOptions {
  Role role = Role::solo;
  /// Arbitration rank; lower is preferred. -1: from the role (primary 0, standby 1).
  int rank = -1;
  /// Unit of a tracking service's wait for another service's answer; 0: Ts / 4 of each loop.
  std::chrono::milliseconds answer_slot{0};
  /// How long after its start a tracking service never takes over (rule 3); -1: the default.
  std::chrono::milliseconds discovery_grace{-1};
  static constexpr std::chrono::milliseconds default_discovery_grace{3000};

  bool arbitrated() const { return role != Role::solo; }
  int effective_rank() const { return rank >= 0 ? rank : (role == Role::standby ? 1 : 0); }
  std::chrono::milliseconds effective_discovery_grace() const {
    return discovery_grace.count() >= 0 ? discovery_grace : default_discovery_grace;
  }
  /// A tracking service's wait for another service's answer on a loop of sampling interval ts_ns.
  std::int64_t answer_wait_ns(std::int64_t ts_ns) const;
  Validation validate() const;
  /// Checks the wait against a loop's sampling interval: it must end within the interval.
  Validation validate_for(const std::string& loop_id, std::int64_t ts_ns) const;
};

/// A measurement as both services see it: its seq and its source stamp (the Move echoes both).
/// The stamp tells a restarted plant's seq 1 from the previous plant's.
struct MeasurementId {
  std::uint64_t seq = 0;
  std::int64_t stamp_ns = 0;
  bool operator==(const MeasurementId& o) const { return seq == o.seq && stamp_ns == o.stamp_ns; }
};

struct ArbiterCounters {
  std::uint64_t takeovers = 0;            ///< tracking -> answering (an answer was missing)
  std::uint64_t yields = 0;               ///< answering -> tracking (a preferred service answers too)
  std::uint64_t held = 0;                 ///< moves held while tracking
  std::uint64_t answered_by_peer = 0;     ///< held moves dropped because another service answered
  std::uint64_t superseded = 0;           ///< held moves dropped because the next measurement came first
  std::uint64_t unanswered_in_grace = 0;  ///< held moves nobody answered, dropped in the discovery grace
};

/// One loop's side of the arbitration in one service (rule 2 to 5 above).
class LoopArbiter {
 public:
  /// wait_ns: (rank + 1) * answer slot; peer_window_ns: how long a peer's Move keeps this service's
  /// Status silent while tracking.
  /// takeover_not_before_ns: end of the discovery grace (rule 3); no takeover before it.
  /// answering_peer_wait_ns: the wait while another service answers (its Move within the peer
  /// window); 0: wait_ns. The service gives (Ts + wait) / 2: longer than wait, still within Ts,
  /// in the same order of ranks.
  LoopArbiter(std::int64_t wait_ns, std::int64_t peer_window_ns, std::int64_t takeover_not_before_ns = 0,
              std::int64_t answering_peer_wait_ns = 0)
      : wait_ns_(wait_ns),
        window_ns_(peer_window_ns),
        not_before_ns_(takeover_not_before_ns),
        peer_wait_ns_(std::max(wait_ns, answering_peer_wait_ns)) {}

  bool answering() const { return answering_; }
  std::int64_t wait_ns() const { return wait_ns_; }
  /// The wait of the last held move (wait_ns, or the longer one while another service answers).
  std::int64_t held_wait_ns() const { return held_wait_ns_; }

  /// A measurement was accepted and the runtime's move answers it. True: publish it now. False:
  /// held until deadline() (take_over_due) unless another service answers it (on_peer_move).
  bool on_accepted(const MeasurementId& id, std::int64_t now_ns);
  /// Another service's Move of this loop. peer_preferred: that service wins a conflict (rule 4).
  /// Returns true when this service yields (answering -> tracking).
  bool on_peer_move(const MeasurementId& answered, bool peer_preferred, std::int64_t now_ns);

  bool pending() const { return pending_; }
  const MeasurementId& pending_id() const { return pending_id_; }
  std::int64_t deadline_ns() const { return deadline_ns_; }
  /// The wait of the held move is over and nobody answered it: this service takes over. True:
  /// publish the held move now. Within the discovery grace the move is dropped instead (false,
  /// counters().unanswered_in_grace counts it).
  bool take_over_due(std::int64_t now_ns);
  /// The next measurement was accepted: the held move is dropped (never sent late). When its
  /// wait was already over, nobody answered it: this service takes over from this measurement on
  /// (returns true), unless that is within the discovery grace.
  bool supersede(std::int64_t now_ns);
  std::int64_t takeover_not_before_ns() const { return not_before_ns_; }

  /// No other service's Status writer of the loop is alive any more (their liveliness lease
  /// expired or they left): this service publishes the loop's Status again, without waiting for
  /// the window of rule 5 to pass.
  void on_peers_lost() { last_peer_ns_ = 0; }
  /// True while this service must not publish the loop's Status (rule 5).
  bool status_silent(std::int64_t now_ns) const {
    return !answering_ && last_peer_ns_ != 0 && now_ns - last_peer_ns_ <= window_ns_;
  }
  const ArbiterCounters& counters() const { return counters_; }

 private:
  bool answered_by_peer(const MeasurementId& id) const;
  /// A held move's wait ended unanswered: take the loop over, or drop it within the grace.
  bool take_over_unless_in_grace(std::int64_t now_ns);

  std::int64_t wait_ns_, window_ns_, not_before_ns_, peer_wait_ns_;
  bool answering_ = false;
  bool pending_ = false;
  MeasurementId pending_id_;
  std::int64_t deadline_ns_ = 0;
  std::int64_t held_wait_ns_ = 0;
  std::int64_t last_peer_ns_ = 0;
  // The latest measurements other services answered (a peer's Move can arrive before this
  // service's copy of the measurement).
  static constexpr std::size_t peer_memory = 8;
  std::array<MeasurementId, peer_memory> peer_answered_{};
  std::size_t peer_next_ = 0;
  ArbiterCounters counters_;
};

}  // namespace armpc::runtime
