// Fault injection on a plant's measurement path (docs/testing.md, the fault suite): what armpc-plant does to the
// samples it publishes when asked (`faults:` in a plant file, --fault-* on the command line).
// The decisions come from one seeded generator, so a run with the same seed and options
// injects the same faults into the same samples.
//
// Per sample k (from FaultOptions::start on; the sample after a reordered one is left intact,
// and at most one fault hits one sample), in this order:
//   freeze     samples freeze_at .. freeze_at + freeze_samples - 1 are never measured on the
//              wire (no seq is used): the plant goes silent for that many intervals
//   burst      lost in a burst (two-state Gilbert model: bursts of mean burst_length samples
//              covering the fraction burst_loss of the samples in the long run)
//   drop       lost on its own, with probability drop
//   reorder    held back and sent right after the next sample (the service sees it late)
//   duplicate  sent twice
//   nan / inf  y1 set to NaN / u_applied1 set to +Inf
//   spike      y1 set to spike_value (default 1e200): finite, but no sensor reads it. Drawn
//              from a stream of its own (seed-derived), so a seed's draws for the other faults
//              are the same with or without it
//   length     one output too many (wrong dimension)
//   stale      source stamp moved stale_age seconds into the past
//   delay      sent delay + U(0, delay_jitter) seconds after its source stamp
// Lost samples keep their seq (the service sees a gap); the plant holds its input over them.
#pragma once

#include <cstdint>
#include <random>
#include <string>

#include "core/common.hpp"

namespace armpc::plant {

struct FaultOptions {
  std::uint64_t seed = 1;
  long start = 0;                  ///< first sample index a fault may hit (a fault-free warm-up before)
  double drop = 0.0;               ///< independent loss probability
  double burst_loss = 0.0;         ///< long-run fraction of samples lost in bursts
  double burst_length = 5.0;       ///< mean burst length (samples, >= 1)
  double delay = 0.0;              ///< seconds between a delayed sample's stamp and its sending
  double delay_jitter = 0.0;       ///< extra uniform delay in [0, delay_jitter] seconds
  double delay_probability = 1.0;  ///< fraction of samples delayed (when delay or jitter > 0)
  double duplicate = 0.0;
  double reorder = 0.0;
  double nan = 0.0;
  double inf = 0.0;
  double spike = 0.0;
  double spike_value = 1e200;  ///< the finite, physically impossible value of a spike
  double wrong_length = 0.0;
  double stale = 0.0;
  double stale_age = 60.0;  ///< seconds a stale sample's stamp lies in the past
  long freeze_at = -1;      ///< first frozen sample (-1: no freeze)
  long freeze_samples = 0;  ///< intervals the plant stays silent

  bool any() const;
  /// Empty when usable, else what is wrong (naming the option).
  Validation validate() const;
};

enum class Fault : std::uint8_t {
  none,
  freeze,
  burst,
  drop,
  reorder,
  duplicate,
  nan,
  inf,
  spike,
  wrong_length,
  stale,
  delay
};
/// The word used in the fault log and in option names ("wrong-length").
const char* to_string(Fault f);

struct SampleFault {
  Fault kind = Fault::none;
  double delay_s = 0.0;  ///< Fault::delay only
  /// Lost on purpose (freeze, burst, drop): nothing of it reaches the wire.
  bool withheld() const { return kind == Fault::freeze || kind == Fault::burst || kind == Fault::drop; }
};

class FaultInjector {
 public:
  /// Throws std::invalid_argument when options.validate() fails. `samples`: the run's length
  /// (no sample is held back for reordering at its end).
  FaultInjector(const FaultOptions& options, long samples);

  /// The fault of sample k; call once per sample, in order (k = 0, 1, ...).
  SampleFault next(long k);
  const FaultOptions& options() const { return options_; }

 private:
  bool frozen(long k) const;

  FaultOptions options_;
  long samples_ = 0;
  std::mt19937_64 rng_;
  std::mt19937_64 spike_rng_;  // its own stream: the other faults of a seed stay where they were
  std::uniform_real_distribution<double> uniform_{0.0, 1.0};
  bool in_burst_ = false;
  bool previous_held_ = false;
};

}  // namespace armpc::plant
