// Helpers shared by the DDS integration tests.
#pragma once

#include <dds/dds.h>

#include <chrono>
#include <cstdlib>
#include <string>
#include <thread>
#include <utility>

#include "../../support/waiting.hpp"

namespace armpc::dds::testing {

// The support library's wait for a condition, bounded by 10 s unless told: the DDS layer's own
// discovery and delivery on loopback take milliseconds.
template <class Predicate>
bool eventually(Predicate&& pred, std::chrono::milliseconds bound = std::chrono::milliseconds(10000)) {
  return armpc::testing::eventually(std::forward<Predicate>(pred), bound);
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
