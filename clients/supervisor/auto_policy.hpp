// The automatic fail-safe policy of `armpc-supervisor auto`, free of DDS so it can be tested
// sample by sample: from a loop's Status (prediction residual and saturation share, see
// idl/armpc.idl Metrics) it decides the alpha the supervisor commands.
//
//   nominal --residual > residual_enter or saturation > saturation_enter-->  alarm
//   alarm   --residual < residual_leave and saturation < saturation_leave,
//             continuously for calm_time seconds while the loop runs-->      nominal
//
// In alarm alpha moves toward safe_alpha (the conservative controller, or the fail-safe one of a
// three-controller loop), in nominal back toward nominal_alpha. The enter/leave pair is the
// hysteresis band and calm_time the dwell: a residual wandering inside the band changes nothing.
// Alpha never moves faster than max_rate per second between two commands, measured on the
// commands' own stamps, and a command is issued only for a change of at least min_step (or the
// last step onto the target), so the service is not flooded with tiny Tuning samples.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "config/identifier.hpp"
#include "config/limits.hpp"
#include "runtime/messages.hpp"

namespace armpc::supervisor {

struct AutoOptions {
  std::vector<std::string> loops;   ///< loop ids steered (each by its own policy)
  /// false: alpha blends controllers (low, high), nominal = 1 (the aggressive one), safe = 0.
  /// true: three-controller loop as a tuning surface (thesis section 11.8): alpha is the weight of
  /// the fail-safe controller C2, nominal = 0, safe = 1, and alpha1 (C1/C3 blend) is kept.
  bool failsafe = false;
  double nominal_alpha = 1.0;       ///< commanded when calm
  double safe_alpha = 0.0;          ///< commanded under alarm
  std::uint32_t low = 0, high = 1;  ///< controller pair (failsafe = false)
  std::optional<double> alpha1;     ///< surface weight (failsafe = true); default: the loop's current one
  double residual_enter = 0.05;     ///< alarm when Status prediction_residual exceeds this (output units)
  double residual_leave = 0.02;     ///< calm needs the residual below this
  double saturation_enter = 0.5;    ///< alarm when the saturation share exceeds this (0..1)
  double saturation_leave = 0.2;    ///< calm needs the saturation share below this
  double calm_time = 5.0;           ///< seconds of calm before alpha goes back to nominal
  double max_rate = 0.2;            ///< largest |d alpha / dt| in 1/s between two commands
  double min_step = 0.02;           ///< smallest alpha change worth a Tuning (the last step onto the target excepted)
  double period = 0.1;              ///< seconds between two evaluations
  double duration = 0.0;            ///< seconds to run; 0 until SIGINT / SIGTERM

  /// What is wrong, or nothing.
  std::optional<std::string> validate() const {
    auto in01 = [](double v) { return std::isfinite(v) && v >= 0.0 && v <= 1.0; };
    if (loops.empty()) return std::string("auto needs at least one loop (--loop ID)");
    for (const auto& l : loops)
      if (auto e = config::identifier_problem(l, "loop id")) return e;
    if (!in01(nominal_alpha)) return "nominal_alpha must be in [0, 1], got " + std::to_string(nominal_alpha);
    if (!in01(safe_alpha)) return "safe_alpha must be in [0, 1], got " + std::to_string(safe_alpha);
    if (nominal_alpha == safe_alpha) return std::string("nominal_alpha and safe_alpha are equal: nothing to steer");
    if (alpha1 && !in01(*alpha1)) return "alpha1 must be in [0, 1], got " + std::to_string(*alpha1);
    if (alpha1 && !failsafe) return std::string("alpha1 is the tuning-surface weight: it needs failsafe: true");
    if (!failsafe && (low > 2 || high > 2 || low == high))
      return "low and high must be two distinct controllers 0..2, got " + std::to_string(low) + " and " +
             std::to_string(high);
    if (!(std::isfinite(residual_leave) && residual_leave >= 0.0))
      return "residual_leave must be >= 0, got " + std::to_string(residual_leave);
    if (!(std::isfinite(residual_enter) && residual_enter > residual_leave))
      return "residual_enter must be above residual_leave (the hysteresis band), got " + std::to_string(residual_enter) +
             " <= " + std::to_string(residual_leave);
    if (!(in01(saturation_leave) && in01(saturation_enter) && saturation_enter > saturation_leave))
      return "saturation_leave < saturation_enter, both in [0, 1], are needed; got " + std::to_string(saturation_leave) +
             " and " + std::to_string(saturation_enter);
    if (!(std::isfinite(calm_time) && calm_time >= 0.0 && calm_time <= config::max_duration_s))
      return "calm_time must be in [0, 1e6] s, got " + std::to_string(calm_time);
    if (!(std::isfinite(max_rate) && max_rate > 0.0)) return "max_rate must be > 0 per s, got " + std::to_string(max_rate);
    if (!(std::isfinite(min_step) && min_step > 0.0 && min_step <= 1.0))
      return "min_step must be in (0, 1], got " + std::to_string(min_step);
    if (!(std::isfinite(period) && period >= 0.001 && period <= 60.0))
      return "period must be in [0.001, 60] s, got " + std::to_string(period);
    if (!(std::isfinite(duration) && duration >= 0.0 && duration <= config::max_duration_s))
      return "duration must be in [0, 1e6] s, got " + std::to_string(duration);
    return std::nullopt;
  }
};

/// One loop's policy. Feed it every fresh Status with on_status(), then ask command(now).
class AutoPolicy {
 public:
  enum class Mode { nominal, alarm };
  /// Why the last transition happened, for the log.
  struct Transition {
    Mode to = Mode::nominal;
    std::string why;
  };

  explicit AutoPolicy(const AutoOptions& o) : o_(o) {}

  bool started() const { return started_; }
  Mode mode() const { return mode_; }
  double alpha() const { return alpha_; }
  double target() const { return mode_ == Mode::alarm ? o_.safe_alpha : o_.nominal_alpha; }
  std::uint64_t transitions() const { return transitions_; }

  /// A Status of the loop taken at now_ns (any clock, ns; the same one as command()). The first
  /// one starts the policy from the loop's current alpha. Returns a transition when the mode changed.
  std::optional<Transition> on_status(const StatusSample& s, std::int64_t now_ns) {
    if (!started_) {
      started_ = true;
      alpha_ = s.alpha;
      last_command_ns_ = now_ns;
    }
    if (s.seq == last_status_seq_) return std::nullopt;
    last_status_seq_ = s.seq;
    const double residual = s.metrics.prediction_residual, saturation = s.metrics.saturation;
    const bool running = s.state == LoopState::running && s.metrics.steps > 0;
    if (mode_ == Mode::nominal) {
      if (!running) return std::nullopt;
      std::string why;
      if (residual > o_.residual_enter) why = "prediction residual " + fmt(residual) + " > " + fmt(o_.residual_enter);
      else if (saturation > o_.saturation_enter) why = "saturation " + fmt(saturation) + " > " + fmt(o_.saturation_enter);
      if (why.empty()) return std::nullopt;
      mode_ = Mode::alarm;
      calm_since_ns_.reset();
      ++transitions_;
      return Transition{mode_, why};
    }
    const bool calm = running && residual < o_.residual_leave && saturation < o_.saturation_leave;
    if (!calm) {
      calm_since_ns_.reset();
      return std::nullopt;
    }
    if (!calm_since_ns_) calm_since_ns_ = now_ns;
    if (static_cast<double>(now_ns - *calm_since_ns_) * 1e-9 < o_.calm_time) return std::nullopt;
    mode_ = Mode::nominal;
    calm_since_ns_.reset();
    ++transitions_;
    return Transition{mode_, "calm for " + fmt(o_.calm_time) + " s (residual " + fmt(residual) + ", saturation " +
                                 fmt(saturation) + ")"};
  }

  /// The alpha to command at now_ns, or nothing when no Tuning is due. A returned alpha is
  /// taken as commanded at now_ns: stamp the Tuning with that time.
  std::optional<double> command(std::int64_t now_ns) {
    if (!started_) return std::nullopt;
    const double gap = target() - alpha_;
    if (gap == 0.0) {
      last_command_ns_ = now_ns;  // at rest: the rate budget does not pile up
      return std::nullopt;
    }
    const double budget = o_.max_rate * static_cast<double>(now_ns - last_command_ns_) * 1e-9;
    const double step = std::clamp(gap, -budget, budget);
    const bool reaches = std::abs(step) >= std::abs(gap);
    if (!reaches && std::abs(step) < o_.min_step) return std::nullopt;
    alpha_ = reaches ? target() : alpha_ + step;
    last_command_ns_ = now_ns;
    return alpha_;
  }

 private:
  static std::string fmt(double v) {
    char b[32];
    std::snprintf(b, sizeof b, "%.4g", v);
    return b;
  }

  AutoOptions o_;
  bool started_ = false;
  Mode mode_ = Mode::nominal;
  double alpha_ = 0.0;
  std::int64_t last_command_ns_ = 0;
  std::uint64_t last_status_seq_ = 0;
  std::optional<std::int64_t> calm_since_ns_;
  std::uint64_t transitions_ = 0;
};

}  // namespace armpc::supervisor
