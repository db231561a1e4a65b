// The loops one armpc-service hosts, keyed by loop_id, and their partition across workers.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "runtime/certificate_cache.hpp"
#include "runtime/loop_runtime.hpp"

namespace armpc::runtime {

class LoopRegistry {
 public:
  /// Builds one LoopRuntime per loop (designs, certificates) on `threads` threads, the
  /// certificates once per distinct design (CertificateCache). Throws what the first loop in
  /// configuration order that fails throws (config::ConfigError), as one thread would.
  explicit LoopRegistry(const std::vector<config::LoopConfig>& loops, std::size_t threads = 1);

  std::size_t size() const { return loops_.size(); }
  LoopRuntime& at(std::size_t i) { return *loops_[i]; }
  const LoopRuntime& at(std::size_t i) const { return *loops_[i]; }
  /// nullptr when the id is not hosted here. No allocation (an open-addressing table of the ids).
  LoopRuntime* find(std::string_view loop_id);
  bool known(std::string_view loop_id) const;
  /// Index of the loop in the registry, or size() when unknown.
  std::size_t index_of(std::string_view loop_id) const;

  /// Loops of each of `workers` workers (round robin over the configuration order; a worker
  /// never gets none while there are loops left). Every loop belongs to exactly one worker.
  std::vector<std::vector<std::size_t>> partition(std::size_t workers) const;
  /// Distinct certificate computations made for the loops, and loops that reused one.
  std::size_t certificates_computed() const { return certificates_.computed(); }
  std::size_t certificates_reused() const { return certificates_.reused(); }

 private:
  void build(const std::vector<config::LoopConfig>& loops, std::size_t threads);
  CertificateCache certificates_;
  std::vector<std::unique_ptr<LoopRuntime>> loops_;
  // The ids by index and an open-addressing table over them: every Measurement is looked up
  // by each worker's reader filter and by the worker that answers it, so one lookup costs one
  // or two cache lines of the table and one of ids_ (a binary search over 10,000 ids touched
  // fourteen, docs/performance-notes.md "Scale, fourth pass").
  struct Entry {
    std::uint64_t hash = 0;
    std::uint32_t index_plus_one = 0;  // 0: empty
  };
  static std::uint64_t hash_of(std::string_view id);
  std::vector<std::string> ids_;
  std::vector<Entry> table_;  // a power of two, at most half full
};

}  // namespace armpc::runtime
