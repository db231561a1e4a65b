#include "runtime/standby.hpp"

namespace armpc::runtime {

std::int64_t StandbyOptions::answer_wait_ns(std::int64_t ts_ns) const {
  const std::int64_t slot = answer_slot.count() > 0 ? std::chrono::nanoseconds(answer_slot).count() : ts_ns / 4;
  return (static_cast<std::int64_t>(effective_rank()) + 1) * slot;
}

Validation StandbyOptions::validate() const {
  if (rank < -1 || rank > 99) return "rank must be in 0..99, got " + std::to_string(rank);
  if (answer_slot.count() < 0) return std::string("the answer slot must be >= 0 ms (0: Ts / 4)");
  if (discovery_grace.count() < -1) return std::string("the discovery grace must be >= 0 ms");
  if (!arbitrated() && (rank >= 0 || answer_slot.count() > 0 || discovery_grace.count() >= 0))
    return std::string("--rank, --answer-slot-ms and --discovery-grace-ms need --role primary or --role standby");
  return std::nullopt;
}

Validation StandbyOptions::validate_for(const std::string& loop_id, std::int64_t ts_ns) const {
  if (!arbitrated()) return std::nullopt;
  const std::int64_t wait = answer_wait_ns(ts_ns);
  if (wait >= ts_ns)
    return "loop " + loop_id + ": a " + to_string(role) + " of rank " + std::to_string(effective_rank()) +
           " waits (rank + 1) * answer slot = " + std::to_string(static_cast<double>(wait) * 1e-6) +
           " ms for another service's answer, not less than the sampling interval " +
           std::to_string(static_cast<double>(ts_ns) * 1e-6) + " ms; lower --rank or --answer-slot-ms";
  return std::nullopt;
}

bool LoopArbiter::answered_by_peer(const MeasurementId& id) const {
  for (const MeasurementId& p : peer_answered_)
    if (p == id) return true;
  return false;
}

bool LoopArbiter::on_accepted(const MeasurementId& id, std::int64_t now_ns) {
  pending_ = false;
  if (answering_) return true;
  if (answered_by_peer(id)) {  // the answering service was faster than our copy of the measurement
    ++counters_.answered_by_peer;
    return false;
  }
  pending_ = true;
  pending_id_ = id;
  const bool peer_answers = last_peer_ns_ != 0 && now_ns - last_peer_ns_ <= window_ns_;
  held_wait_ns_ = peer_answers ? peer_wait_ns_ : wait_ns_;
  deadline_ns_ = now_ns + held_wait_ns_;
  ++counters_.held;
  return false;
}

bool LoopArbiter::on_peer_move(const MeasurementId& answered, bool peer_preferred, std::int64_t now_ns) {
  last_peer_ns_ = now_ns;
  peer_answered_[peer_next_] = answered;
  peer_next_ = (peer_next_ + 1) % peer_memory;
  if (pending_ && pending_id_ == answered) {
    pending_ = false;
    ++counters_.answered_by_peer;
  }
  if (answering_ && peer_preferred) {
    answering_ = false;
    ++counters_.yields;
    return true;
  }
  return false;
}

bool LoopArbiter::take_over_due(std::int64_t now_ns) {
  if (!pending_ || now_ns < deadline_ns_) return false;
  pending_ = false;
  return take_over_unless_in_grace(now_ns);
}

bool LoopArbiter::supersede(std::int64_t now_ns) {
  if (!pending_) return false;
  pending_ = false;
  ++counters_.superseded;
  if (now_ns < deadline_ns_) return false;
  return take_over_unless_in_grace(now_ns);
}

bool LoopArbiter::take_over_unless_in_grace(std::int64_t now_ns) {
  if (now_ns < not_before_ns_) {  // another service may answer that this one has not discovered yet
    ++counters_.unanswered_in_grace;
    return false;
  }
  answering_ = true;
  ++counters_.takeovers;
  return true;
}

}  // namespace armpc::runtime
