// The DDS wiring of armpc-service: a thin layer over LoopRuntime.
//
// One participant; `workers` threads, each owning a disjoint set of loops (LoopRegistry::
// partition), so one loop is never stepped concurrently. Every worker has its own topic
// entities with a content filter on loop_id (Cyclone's topic filter: a worker's readers only
// ever see its own loops' samples), its own Measurement/Tuning/Setpoint readers, Move writers
// (one per distinct sampling interval: the Move lifespan is Ts) and a Status writer, and a
// waitset that wakes on measurement, tuning and setpoint arrival, on stop, and on its tick.
//
// Per wake-up a worker first applies tunings and setpoints (between two steps: an interval
// boundary), then answers measurements: Move for an accepted one, Status for a rejected one.
// Status is also published on every tuning/setpoint decision, on every state change and at
// least every status_period (heartbeat; it also asserts the Status writer's liveliness).
// Worker 0 also answers samples for loop ids nobody hosts, with a Status keyed by that id
// (state faulted, reason unknown-loop, counted per id) unless the service is arbitrated: then
// other services may host those loops, and the ids are only logged.
//
// Hot standby (options.standby, runtime/standby.hpp): an arbitrated worker also reads the other
// services' Moves of its loops, holds its own move while it tracks a loop, and publishes it when
// nobody answered within its wait (takeover); its Move writers carry its rank in USER_DATA.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <thread>
#include <vector>

#include "runtime/registry.hpp"
#include "runtime/standby.hpp"

namespace armpc::runtime {

struct ServiceOptions {
  std::size_t workers = 1;
  std::chrono::milliseconds status_period{1000};
  std::chrono::milliseconds liveliness_lease{3000};
  /// DDS domain; -1: the one CYCLONEDDS_URI / ARMPC_DDS_DOMAIN selects.
  int domain = -1;
  /// Moves and Status written in one wake-up of a worker leave in as few datagrams as they fit
  /// (dds::batch_writes, flushed at the end of the wake-up) instead of one datagram each.
  /// Process-wide: only for a process whose every DDS writer is the service's. Each worker
  /// flushes its Move writers first, then the rest. Without it every Move was a system call of
  /// its own: 1.12 sendmsg a sample, about half of the service's CPU at 2000 loops
  /// (docs/performance-notes.md, "Scale, second pass").
  bool batch_writes = true;
  /// A worker of at least `gather_min_loops` loops that answered measurements sleeps this long
  /// before it waits again, so that the next wake-up answers what arrived meanwhile in one go
  /// (one wake-up, one take, one flush for many samples instead of one each: at thousands of
  /// loops the per-sample wake-up is most of the service's CPU). At most Ts / 100 of the
  /// worker's fastest loop; 0: wake for every sample. A worker of fewer loops always wakes at
  /// once (lock-step latency).
  std::chrono::microseconds gather{1000};
  std::size_t gather_min_loops = 16;
  /// Role and rank among the services hosting the same loops (hot standby).
  StandbyOptions standby;
  /// Empty when usable, else what is wrong.
  Validation validate() const;
  /// The same, and for every loop of `registry` what the options need of it (a standby's
  /// answer wait below its sampling interval): the one check of the options that --check-config
  /// and start-up (the Service's constructor) both make. Needs no DDS.
  Validation validate(const LoopRegistry& registry) const;
};

class Worker;

class Service {
 public:
  /// Creates the participant, topics, readers and writers (throws dds::Error). The registry
  /// must outlive the service. Throws std::invalid_argument when the options do not fit a loop
  /// (a standby wait not below its sampling interval).
  Service(LoopRegistry& registry, ServiceOptions options);
  ~Service();
  Service(const Service&) = delete;
  Service& operator=(const Service&) = delete;

  /// Runs the workers until stop(); returns when they have all finished. Rethrows the first
  /// exception a worker ended with.
  void run();
  /// Thread-safe; wakes every worker.
  void stop();
  std::size_t workers() const;
  /// The oldest of the workers' last wake-ups (dds::now_ns), 0 while a worker has not yet
  /// entered its loop. Every worker wakes at least once per tick (half the status period, or
  /// half the shortest Ts), so a stale value means a hung worker. Thread-safe.
  std::int64_t oldest_worker_wake_ns() const;

 private:
  void make_routes(const LoopRegistry& registry);
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace armpc::runtime
