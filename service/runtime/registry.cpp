#include "runtime/registry.hpp"

#include <algorithm>
#include <stdexcept>

namespace armpc::runtime {

LoopRegistry::LoopRegistry(const std::vector<config::LoopConfig>& loops) {
  for (const auto& c : loops) {
    if (known(c.loop_id)) throw std::invalid_argument("loop_id \"" + c.loop_id + "\" is defined twice");
    loops_.push_back(std::make_unique<LoopRuntime>(c));
    sorted_.emplace_back(c.loop_id, loops_.size() - 1);
    std::sort(sorted_.begin(), sorted_.end());
  }
}

std::size_t LoopRegistry::index_of(std::string_view loop_id) const {
  auto it = std::lower_bound(sorted_.begin(), sorted_.end(), loop_id,
                             [](const auto& entry, std::string_view id) { return std::string_view(entry.first) < id; });
  return it != sorted_.end() && it->first == loop_id ? it->second : loops_.size();
}

bool LoopRegistry::known(std::string_view loop_id) const { return index_of(loop_id) < loops_.size(); }

LoopRuntime* LoopRegistry::find(std::string_view loop_id) {
  const std::size_t i = index_of(loop_id);
  return i < loops_.size() ? loops_[i].get() : nullptr;
}

std::vector<std::vector<std::size_t>> LoopRegistry::partition(std::size_t workers) const {
  const std::size_t w = std::max<std::size_t>(1, std::min(workers, std::max<std::size_t>(1, loops_.size())));
  std::vector<std::vector<std::size_t>> parts(w);
  for (std::size_t i = 0; i < loops_.size(); ++i) parts[i % w].push_back(i);
  return parts;
}

}  // namespace armpc::runtime
