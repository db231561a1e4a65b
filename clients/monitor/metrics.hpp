// `GET /metrics` of `armpc-monitor serve`: every loop's Status, Moves and Performance in the
// Prometheus text exposition format (version 0.0.4). The names are documented in docs/cli.md.
// Pure formatting over wire/messages.hpp: no DDS, no HTTP.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "wire/messages.hpp"

namespace armpc::monitor {

/// A histogram with fixed upper bounds (seconds), counted per bucket.
class Histogram {
 public:
  explicit Histogram(std::vector<double> upper_bounds);
  void observe(double value);
  const std::vector<double>& bounds() const { return bounds_; }
  /// Observations <= bounds()[i] (cumulative, as Prometheus wants them).
  std::uint64_t cumulative(std::size_t i) const;
  std::uint64_t count() const { return count_; }
  double sum() const { return sum_; }

 private:
  std::vector<double> bounds_;
  std::vector<std::uint64_t> per_bucket_;
  std::uint64_t count_ = 0;
  double sum_ = 0.0;
};

/// What the monitor knows of one loop.
struct LoopMetrics {
  LoopMetrics();
  std::optional<StatusSample> status;
  double status_age_s = 0.0;
  bool stale = false;
  std::array<std::uint64_t, 7> moves_by_path{};  ///< per SolverPath of each controller, from the Moves seen
  Histogram solve;                               ///< Move.total_solve_time_ns, seconds
  Histogram end_to_end;                          ///< Move.source_stamp_ns - measurement_stamp_ns, seconds
  std::optional<PerformanceSample> performance;

  void on_move(const MoveSample& m);
};

/// The exposition text of every loop (sorted by loop id).
void write_prometheus(std::ostream& out, const std::map<std::string, LoopMetrics>& loops);

/// A label value escaped as the format requires (backslash, double quote, line feed).
std::string escape_label_value(const std::string& value);

}  // namespace armpc::monitor
