// Repeated warnings (a flood of samples for an unknown loop id, a rogue writer refused once per
// sample) are logged once per period with the number left out in between, so that the log
// stays readable and a hostile peer cannot fill the disk. Free of DDS and of allocation.
#pragma once

#include <cstdint>
#include <limits>

namespace armpc::runtime {

class LogThrottle {
 public:
  static constexpr std::int64_t default_period_ns = 10'000'000'000;  // 10 s
  LogThrottle() = default;
  explicit LogThrottle(std::int64_t period_ns) : period_ns_(period_ns) {}

  /// One occurrence at now_ns. True: log it now, and `left_out` is how many occurrences since
  /// the last logged one were not logged. False: counted, to be reported with the next one.
  bool allow(std::int64_t now_ns, std::uint64_t& left_out) {
    if (logged_ && now_ns - last_ns_ < period_ns_) {
      ++left_out_;
      return false;
    }
    logged_ = true;
    last_ns_ = now_ns;
    left_out = left_out_;
    left_out_ = 0;
    return true;
  }

 private:
  std::int64_t period_ns_ = default_period_ns;
  bool logged_ = false;
  std::int64_t last_ns_ = std::numeric_limits<std::int64_t>::min();
  std::uint64_t left_out_ = 0;
};

}  // namespace armpc::runtime
