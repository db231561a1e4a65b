// Samples routed to the worker that owns their loop by instance handle, so that Cyclone's
// receive thread decides without deserializing them.
//
// Each worker's reader has a topic filter. A filter on the sample costs a deserialization of
// every sample for every worker's reader (two workers: two a sample, 0.6 us of the receive
// thread's 2.3 us at 10,000 loops; docs/performance-notes.md, "Scale, fourth pass"). A filter on
// the sample's info sees its instance handle, and Cyclone keeps one handle per key and type in
// the domain for as long as anything holds the instance. So the service registers every loop's
// key once, on a writer of its own that never writes (in a partition no one else uses, so it
// matches nobody), and holds the registrations: every loop's handle is then known before the
// first sample and never changes. The routing table maps handle -> worker; a handle it does not
// hold (a loop id this service does not host) goes to worker 0, as the sample filter did.
//
// Whether the readers see the registered handles is checked, not assumed: a reader of the same
// topic and type (in the same private partition) must find every key at its registered handle;
// if it does not, verified() is false and the workers keep the sample filter.
#pragma once

#include <dds/dds.h>

#include <cstdint>
#include <string>
#include <vector>

#include "dds/convert.hpp"
#include "dds/endpoints.hpp"
#include "dds/qos.hpp"

namespace armpc::dds {

template <class Sample>
class InstanceRoutes {
 public:
  using Wire = WireType<Sample>;

  /// Registers the key of each of `loop_ids` (owner[i]: the worker of loop_ids[i]).
  InstanceRoutes(const Participant& participant, const std::vector<std::string>& loop_ids,
                 const std::vector<std::size_t>& owner)
      : topic_(participant), writer_(participant, topic_, private_qos()) {
    std::size_t slots = 16;
    while (slots < 2 * loop_ids.size()) slots *= 2;
    table_.resize(slots);
    Reader<Wire> probe(participant, topic_, private_qos(), 1);
    verified_ = true;
    WireView<Sample> view;
    Sample key;
    for (std::size_t i = 0; i < loop_ids.size(); ++i) {
      key.loop_id = loop_ids[i];
      const Wire& wire = view.borrow(key);  // ConversionError for an id beyond the IDL bound
      const dds_instance_handle_t h = writer_.register_instance(wire);
      if (h == 0 || probe.lookup_instance(wire) != h || !insert(h, owner[i])) verified_ = false;
    }
  }
  InstanceRoutes(const InstanceRoutes&) = delete;
  InstanceRoutes& operator=(const InstanceRoutes&) = delete;

  /// Every registered key was found at its handle by a reader of the topic.
  bool verified() const { return verified_; }
  /// The worker of the loop whose instance this is; `unknown` for an instance not registered.
  std::size_t owner_of(dds_instance_handle_t h, std::size_t unknown) const {
    const std::size_t mask = table_.size() - 1;
    for (std::size_t at = spread(h) & mask;; at = (at + 1) & mask) {
      const Entry& e = table_[at];
      if (e.handle == 0) return unknown;
      if (e.handle == h) return e.owner;
    }
  }

 private:
  struct Entry {
    dds_instance_handle_t handle = 0;  // 0: empty (Cyclone never hands out 0)
    std::size_t owner = 0;
  };
  static Qos private_qos() {
    Qos q;
    dds_qset_partition1(q.get(), "armpc-service-instance-routes");
    return q;
  }
  // Handles are counters in Cyclone: mixed, so consecutive ones do not cluster.
  static std::uint64_t spread(std::uint64_t h) {
    h ^= h >> 33;
    h *= 0xff51afd7ed558ccdull;
    h ^= h >> 33;
    return h;
  }
  bool insert(dds_instance_handle_t h, std::size_t owner) {
    const std::size_t mask = table_.size() - 1;
    for (std::size_t at = spread(h) & mask;; at = (at + 1) & mask) {
      Entry& e = table_[at];
      if (e.handle == h) return false;  // two keys, one handle: not the instance table assumed
      if (e.handle == 0) {
        e = Entry{h, owner};
        return true;
      }
    }
  }

  Topic<Wire> topic_;
  Writer<Wire> writer_;  // holds the registrations (and so the handles) while the service runs
  std::vector<Entry> table_;
  bool verified_ = false;
};

}  // namespace armpc::dds
