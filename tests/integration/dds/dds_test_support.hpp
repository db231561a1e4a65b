// Helpers shared by the DDS integration tests.
#pragma once

#include <dds/dds.h>

#include <chrono>
#include <cstdlib>
#include <string>
#include <thread>

namespace armpc::dds::testing {

// Polls pred until it holds or the bound passes. Discovery and delivery are asynchronous,
// so tests wait for a condition, never for a fixed time.
template <class Predicate>
bool eventually(Predicate&& pred, std::chrono::milliseconds bound = std::chrono::milliseconds(10000)) {
  const auto deadline = std::chrono::steady_clock::now() + bound;
  while (!pred()) {
    if (std::chrono::steady_clock::now() >= deadline) {
      return pred();
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return true;
}

// Runs a timing-sensitive attempt with a time base that doubles on each failed try, the way
// Cyclone's own deadline and liveliness tests absorb scheduler jitter on a loaded machine:
// a failure that persists at 8x the time base is a real failure.
template <class Attempt>
bool with_growing_time_base(std::chrono::milliseconds base, Attempt&& attempt, int tries = 4) {
  for (int i = 0; i < tries; ++i) {
    if (attempt(base)) {
      return true;
    }
    base *= 2;
  }
  return false;
}

// A loop id unique to this test, so tests sharing a domain never share instances.
inline std::string unique_loop_id(const char* what) {
  return std::string(what) + "-" + std::to_string(static_cast<long long>(dds_time() % 1000000007));
}

}  // namespace armpc::dds::testing
