// The loops one armpc-service hosts, keyed by loop_id, and their partition across workers.
#pragma once

#include <cstddef>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "runtime/loop_runtime.hpp"

namespace armpc::runtime {

class LoopRegistry {
 public:
  /// Builds one LoopRuntime per loop (designs, certificates). Throws config::ConfigError.
  explicit LoopRegistry(const std::vector<config::LoopConfig>& loops);

  std::size_t size() const { return loops_.size(); }
  LoopRuntime& at(std::size_t i) { return *loops_[i]; }
  const LoopRuntime& at(std::size_t i) const { return *loops_[i]; }
  /// nullptr when the id is not hosted here. No allocation (ids kept sorted).
  LoopRuntime* find(std::string_view loop_id);
  bool known(std::string_view loop_id) const;
  /// Index of the loop in the registry, or size() when unknown.
  std::size_t index_of(std::string_view loop_id) const;

  /// Loops of each of `workers` workers (round robin over the configuration order; a worker
  /// never gets none while there are loops left). Every loop belongs to exactly one worker.
  std::vector<std::vector<std::size_t>> partition(std::size_t workers) const;

 private:
  std::vector<std::unique_ptr<LoopRuntime>> loops_;
  std::vector<std::pair<std::string, std::size_t>> sorted_;  // (loop_id, index)
};

}  // namespace armpc::runtime
