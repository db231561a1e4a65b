#include "fault_injector.hpp"

#include <cmath>
#include <stdexcept>

namespace armpc::plant {

namespace {

Validation probability(const char* name, double p) {
  if (!(p >= 0.0 && p <= 1.0)) return std::string(name) + " must be a probability in [0, 1], got " + std::to_string(p);
  return std::nullopt;
}

}  // namespace

bool FaultOptions::any() const {
  return drop > 0.0 || burst_loss > 0.0 || ((delay > 0.0 || delay_jitter > 0.0) && delay_probability > 0.0) ||
         duplicate > 0.0 || reorder > 0.0 || nan > 0.0 || inf > 0.0 || spike > 0.0 || wrong_length > 0.0 ||
         stale > 0.0 || (freeze_at >= 0 && freeze_samples > 0);
}

Validation FaultOptions::validate() const {
  for (const auto& [name, p] : {std::pair<const char*, double>{"drop", drop},
                                {"burst_loss", burst_loss},
                                {"delay_probability", delay_probability},
                                {"duplicate", duplicate},
                                {"reorder", reorder},
                                {"nan", nan},
                                {"inf", inf},
                                {"spike", spike},
                                {"wrong_length", wrong_length},
                                {"stale", stale}})
    if (auto e = probability(name, p)) return e;
  if (burst_loss >= 1.0)
    return std::string("burst_loss must be below 1 (a plant that loses every sample says nothing)");
  if (!(burst_length >= 1.0 && burst_length <= 1e6))
    return "burst_length must be in [1, 1e6] samples, got " + std::to_string(burst_length);
  if (!(delay >= 0.0 && delay <= 3600.0)) return "delay must be in [0, 3600] s, got " + std::to_string(delay);
  if (!(delay_jitter >= 0.0 && delay_jitter <= 3600.0))
    return "delay_jitter must be in [0, 3600] s, got " + std::to_string(delay_jitter);
  if (!(stale_age > 0.0 && stale_age <= 1e6))
    return "stale_age must be in (0, 1e6] s, got " + std::to_string(stale_age);
  if (!std::isfinite(spike_value))
    return "spike_value must be finite (NaN and Inf are the nan and inf faults), got " + std::to_string(spike_value);
  if (start < 0) return "start must be >= 0, got " + std::to_string(start);
  if (freeze_at < -1) return "freeze_at must be a sample index >= 0 (or -1: none), got " + std::to_string(freeze_at);
  if (freeze_samples < 0) return "freeze_samples must be >= 0, got " + std::to_string(freeze_samples);
  if (freeze_samples > 0 && freeze_at < 0) return std::string("freeze_samples needs freeze_at");
  return std::nullopt;
}

const char* to_string(Fault f) {
  switch (f) {
    case Fault::none: return "none";
    case Fault::freeze: return "freeze";
    case Fault::burst: return "burst";
    case Fault::drop: return "drop";
    case Fault::reorder: return "reorder";
    case Fault::duplicate: return "duplicate";
    case Fault::nan: return "nan";
    case Fault::inf: return "inf";
    case Fault::spike: return "spike";
    case Fault::wrong_length: return "wrong-length";
    case Fault::stale: return "stale";
    case Fault::delay: return "delay";
  }
  return "unknown";
}

FaultInjector::FaultInjector(const FaultOptions& options, long samples)
    : options_(options), samples_(samples), rng_(options.seed), spike_rng_(options.seed ^ 0x5b1ce5b1ce5b1ceULL) {
  if (auto e = options_.validate()) throw std::invalid_argument("fault options: " + *e);
}

bool FaultInjector::frozen(long k) const {
  return options_.freeze_at >= 0 && k >= options_.freeze_at && k < options_.freeze_at + options_.freeze_samples;
}

SampleFault FaultInjector::next(long k) {
  SampleFault f;
  if (frozen(k)) {
    f.kind = Fault::freeze;
    previous_held_ = false;
    return f;
  }
  // The same number of draws for every sample, so one option does not shift another's faults.
  const double u_burst = uniform_(rng_), u_drop = uniform_(rng_), u_reorder = uniform_(rng_),
               u_duplicate = uniform_(rng_), u_nan = uniform_(rng_), u_inf = uniform_(rng_), u_length = uniform_(rng_),
               u_stale = uniform_(rng_), u_delay = uniform_(rng_), u_jitter = uniform_(rng_);
  // Gilbert model: leave a burst with 1/L, enter one with f / ((1 - f) L), so bursts have mean
  // length L and cover the fraction f of the samples.
  if (options_.burst_loss > 0.0) {
    const double exit = 1.0 / options_.burst_length;
    const double enter = options_.burst_loss / ((1.0 - options_.burst_loss) * options_.burst_length);
    in_burst_ = in_burst_ ? !(u_burst < exit) : (u_burst < enter);
  }
  const double u_spike = uniform_(spike_rng_);
  const bool after_hold = previous_held_;
  previous_held_ = false;
  if (k < options_.start || after_hold) return f;  // warm-up; the sample after a held one goes intact
  if (in_burst_) f.kind = Fault::burst;
  else if (u_drop < options_.drop) f.kind = Fault::drop;
  else if (u_reorder < options_.reorder && k + 1 < samples_ && !frozen(k + 1)) f.kind = Fault::reorder;
  else if (u_duplicate < options_.duplicate) f.kind = Fault::duplicate;
  else if (u_nan < options_.nan) f.kind = Fault::nan;
  else if (u_inf < options_.inf) f.kind = Fault::inf;
  else if (u_spike < options_.spike) f.kind = Fault::spike;
  else if (u_length < options_.wrong_length) f.kind = Fault::wrong_length;
  else if (u_stale < options_.stale) f.kind = Fault::stale;
  else if ((options_.delay > 0.0 || options_.delay_jitter > 0.0) && u_delay < options_.delay_probability) {
    f.kind = Fault::delay;
    f.delay_s = options_.delay + u_jitter * options_.delay_jitter;
  }
  previous_held_ = f.kind == Fault::reorder;
  return f;
}

}  // namespace armpc::plant
