// The message of the error a call throws, for tests that check what a refusal says.
#pragma once

#include <functional>
#include <string>

namespace armpc::test {

// What the `Error` thrown by `f` says, or `none` when `f` returns (another exception type passes
// through and fails the test).
template <class Error>
std::string message_of(const std::function<void()>& f, const std::string& none) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return none;
}

}  // namespace armpc::test
