// The look-ahead's cache hints: while the service computes one sample, it fetches the lines the
// next sample's loop will read (docs/performance-notes.md, "Scale, fourth pass": at 10,000
// loops every loop's data is cold, and each of its small blocks is a cache miss of its own, paid
// one after the other). A prefetch never faults and never writes: a plan cannot change a result,
// and a stale one (a block that moved) costs only the miss it did not save.
#pragma once

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>

namespace armpc {

inline constexpr std::size_t cache_line = 64;

/// The cache lines one step of a loop reads, gathered once where the blocks are allocated
/// (setup, a design swap): their addresses do not change between. Fixed capacity, so a plan
/// lives in an array the look-ahead can reach without following pointers; lines beyond it are
/// left out.
struct PrefetchPlan {
  static constexpr std::size_t capacity = 128;
  std::array<const void*, capacity> lines{};
  std::uint32_t count = 0;
  std::uint64_t generation = 0;  // the owner's design generation the lines were gathered for

  /// Up to max_bytes of the block at p, one entry per cache line.
  void add(const void* p, std::size_t bytes, std::size_t max_bytes = 4 * cache_line) {
    const char* c = static_cast<const char*>(p);
    const std::size_t n = std::min(bytes, max_bytes);
    for (std::size_t o = 0; o < n && count < capacity; o += cache_line) lines[count++] = c + o;
  }
  /// The leading lines of an Eigen matrix's or vector's storage (none when it is empty).
  template <class Dense>
  void add_data(const Dense& m, std::size_t max_bytes = 4 * cache_line) {
    if (m.size() > 0) add(m.data(), static_cast<std::size_t>(m.size()) * sizeof(typename Dense::Scalar), max_bytes);
  }
  void clear() { count = 0; }
  /// Issues every hint (the look-ahead, one sample before the step that reads them).
  void issue() const {
    for (std::uint32_t i = 0; i < count; ++i) __builtin_prefetch(lines[i]);
  }
  /// Hints for the plan's own lines (two samples ahead: the plan is read one sample ahead).
  void issue_self() const {
    const char* c = reinterpret_cast<const char*>(this);
    const std::size_t used = offsetof(PrefetchPlan, lines) + count * sizeof(const void*);
    for (std::size_t o = 0; o < used; o += cache_line) __builtin_prefetch(c + o);
    __builtin_prefetch(&count);
  }
};

}  // namespace armpc
