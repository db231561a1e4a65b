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
  // for lists built in code. Then the table: 10,000 loops start in O(N).
  if (const auto twice = config::duplicate_loop_id(loops))
    throw std::invalid_argument("loop_id \"" + loops[twice->second].loop_id + "\" is defined twice");
  std::size_t slots = 16;
  while (slots < 2 * loops.size()) slots *= 2;
  table_.resize(slots);
  for (std::size_t i = 0; i < loops.size(); ++i) {
    ids_.push_back(loops[i].loop_id);
    const std::uint64_t h = hash_of(loops[i].loop_id);
    std::size_t at = h & (slots - 1);
    while (table_[at].index_plus_one != 0) at = (at + 1) & (slots - 1);
    table_[at] = Entry{h, static_cast<std::uint32_t>(i + 1)};
  }
  build(loops, threads);
}

// FNV-1a, 64 bits: ids are short identifiers from our own configuration, so a simple hash
// spreads them well and nobody on the wire chooses the table (a foreign id costs one probe run).
std::uint64_t LoopRegistry::hash_of(std::string_view id) {
  std::uint64_t h = 14695981039346656037ull;
  for (const char c : id) h = (h ^ static_cast<unsigned char>(c)) * 1099511628211ull;
  return h;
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
  const std::uint64_t h = hash_of(loop_id);
  const std::size_t mask = table_.size() - 1;
  for (std::size_t at = h & mask;; at = (at + 1) & mask) {
    const Entry& e = table_[at];
    if (e.index_plus_one == 0) return loops_.size();
    if (e.hash == h && ids_[e.index_plus_one - 1] == loop_id) return e.index_plus_one - 1;
  }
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
