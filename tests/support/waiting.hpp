// Waiting for a condition, never for a fixed time: discovery, delivery and other processes are
// asynchronous, so a test polls what it expects until a bound passes.
#pragma once

#include <chrono>
#include <thread>

namespace armpc::testing {

// Polls `pred` every 2 ms until it holds (true) or `bound` has passed (then its last value).
template <class Predicate>
bool eventually(Predicate&& pred, std::chrono::milliseconds bound = std::chrono::milliseconds(20000)) {
  const auto deadline = std::chrono::steady_clock::now() + bound;
  while (!pred()) {
    if (std::chrono::steady_clock::now() >= deadline) return pred();
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return true;
}

}  // namespace armpc::testing
