#include "runtime/registry.hpp"

#include <algorithm>
#include <atomic>
#include <exception>
#include <system_error>
#include <thread>
#include <stdexcept>

namespace armpc::runtime {

LoopRegistry::LoopRegistry(const std::vector<config::LoopConfig>& loops, std::size_t threads) {
  // Duplicates first (before any design work): the parser's check (a parsed list has none), here
  // for lists built in code. Then one sort: 10,000 loops start in O(N log N).
  if (const auto twice = config::duplicate_loop_id(loops))
    throw std::invalid_argument("loop_id \"" + loops[twice->second].loop_id + "\" is defined twice");
  for (std::size_t i = 0; i < loops.size(); ++i) sorted_.emplace_back(loops[i].loop_id, i);
  std::sort(sorted_.begin(), sorted_.end());
  build(loops, threads);
}

void LoopRegistry::build(const std::vector<config::LoopConfig>& loops, std::size_t threads) {
  loops_.resize(loops.size());
  std::vector<std::exception_ptr> failures(loops.size());
  std::atomic<std::size_t> next{0};
  const auto work = [&] {
    for (std::size_t i = next++; i < loops.size(); i = next++) try {
        loops_[i] = std::make_unique<LoopRuntime>(loops[i], &certificates_);
      } catch (...) {
        failures[i] = std::current_exception();
      }
  };
  std::vector<std::thread> pool;
  for (std::size_t t = 1; t < std::min(threads, loops.size()); ++t) try {
      pool.emplace_back(work);
    } catch (const std::system_error&) {
      break;  // no more threads: the ones there are do all the work
    }
  work();
  for (auto& t : pool) t.join();
  for (const auto& f : failures)
    if (f) std::rethrow_exception(f);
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
