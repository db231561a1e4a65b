// The one writer of Tuning samples of the clients (armpc-supervisor set / schedule / auto, and
// the alpha slider of armpc-monitor serve): last by seq wins, so every seq is above the highest
// already on the topic for the loop (read from its transient-local history first, and whatever
// other writers wrote since) and never behind the clock in microseconds, so a restarted or
// second writer is not ignored as "older".
#pragma once

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <map>
#include <string>

#include "config/identifier.hpp"
#include "dds/qos.hpp"
#include "dds/sample_endpoints.hpp"

namespace armpc::supervisor {

class TuningWriter {
 public:
  /// Creates the Tuning topic, writer and history reader: under DDS Security this throws unless
  /// the participant's permissions grant Tuning (the supervisor's identity).
  explicit TuningWriter(const dds::Participant& participant)
      : topic_(participant),
        writer_(participant, topic_, dds::tuning_qos()),
        history_(participant, topic_, dds::tuning_qos()) {}

  /// Writes t with the next seq of its loop, the given stamp and requester; t.seq is set.
  void publish(TuningSample& t, std::int64_t stamp_ns, const std::string& requester) {
    read_history();
    seq_[t.loop_id] = next_command_seq(seq_[t.loop_id], dds::now_ns());
    t.seq = seq_[t.loop_id];
    t.source_stamp_ns = stamp_ns;
    t.requester = requester;
    writer_.write(t);
  }

  /// The highest-seq Tuning seen on the topic for the loop (another writer's, or ours), or null.
  const TuningSample* newest(const std::string& loop) {
    read_history();
    const auto it = newest_.find(loop);
    return it == newest_.end() ? nullptr : &it->second;
  }

 private:
  void read_history() {
    if (!history_read_) history_.reader().wait_for_historical_data(std::chrono::seconds(1));
    history_read_ = true;
    history_.take_each([&](const TuningSample& t, const dds_sample_info_t&) {
      // A seq the services refuse as implausible (seq-jump) must not become ours.
      if (t.seq > command_seq_ceiling(dds::now_ns(), default_command_seq_window_s)) {
        spdlog::warn("loop {}: ignoring Tuning seq {} from '{}' on the topic: beyond the seq window", t.loop_id, t.seq,
                     config::escaped(t.requester));
        return;
      }
      seq_[t.loop_id] = std::max(seq_[t.loop_id], t.seq);
      auto& n = newest_[t.loop_id];
      if (t.seq > n.seq) n = t;
    });
  }

  dds::Topic<armpc_Tuning> topic_;
  dds::SampleWriter<TuningSample> writer_;
  dds::SampleReader<TuningSample> history_;
  std::map<std::string, std::uint64_t> seq_;
  std::map<std::string, TuningSample> newest_;
  bool history_read_ = false;
};

}  // namespace armpc::supervisor
