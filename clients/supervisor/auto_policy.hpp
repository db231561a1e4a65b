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
//
// With `assessment` on, the nominal alpha is not fixed: AssessmentTuner moves it, from the
// loop's Performance (thesis chapter 10, section 11.4), toward the point of the design's LQG
// trade-off curve, i.e. the alpha whose measured (var du, var y) lies nearest the curve
// (smallest lqg_log_distance). It searches [min, max] of (nominal_alpha, safe_alpha) only, so it
// never goes past the fail-safe end, and the fail-safe policy above it still wins: in alarm
// alpha goes to safe_alpha whatever the tuner says. It waits for an assessment of data taken
// entirely at the alpha it tried, keeps a step that lowered the distance by more than
// assessment_tolerance, otherwise goes back to the best alpha so far and tries the other side
// with half the step, and stops once the step is below min_step. An assessment that flags
// model mismatch, a loop not running, or a pair whose blends are not certified (Status'
// certificate level none) freezes it: nothing is tuned on a model the data contradict or on an
// uncertified blend.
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
#include "wire/messages.hpp"

namespace armpc::supervisor {

struct AutoOptions {
  std::vector<std::string> loops;  ///< loop ids steered (each by its own policy)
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
  bool assessment = false;          ///< nominal alpha from the Performance assessment (AssessmentTuner)
  double assessment_step = 0.25;    ///< the tuner's first trial step of alpha
  double assessment_tolerance = 0.05;  ///< a change of lqg_log_distance below this is no change
  double duration = 0.0;               ///< seconds to run; 0 until SIGINT / SIGTERM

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
      return "residual_enter must be above residual_leave (the hysteresis band), got " +
             std::to_string(residual_enter) + " <= " + std::to_string(residual_leave);
    if (!(in01(saturation_leave) && in01(saturation_enter) && saturation_enter > saturation_leave))
      return "saturation_leave < saturation_enter, both in [0, 1], are needed; got " +
             std::to_string(saturation_leave) + " and " + std::to_string(saturation_enter);
    if (!(std::isfinite(calm_time) && calm_time >= 0.0 && calm_time <= config::max_duration_s))
      return "calm_time must be in [0, 1e6] s, got " + std::to_string(calm_time);
    if (!(std::isfinite(max_rate) && max_rate > 0.0))
      return "max_rate must be > 0 per s, got " + std::to_string(max_rate);
    if (!(std::isfinite(min_step) && min_step > 0.0 && min_step <= 1.0))
      return "min_step must be in (0, 1], got " + std::to_string(min_step);
    if (!(std::isfinite(period) && period >= 0.001 && period <= 60.0))
      return "period must be in [0.001, 60] s, got " + std::to_string(period);
    if (assessment && failsafe)
      return std::string("assessment tunes the blend of a pair: it cannot be combined with failsafe");
    if (!(std::isfinite(assessment_step) && assessment_step >= min_step && assessment_step <= 1.0))
      return "assessment_step must be in [min_step, 1], got " + std::to_string(assessment_step);
    if (!(std::isfinite(assessment_tolerance) && assessment_tolerance >= 0.0))
      return "assessment_tolerance must be >= 0, got " + std::to_string(assessment_tolerance);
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
  /// The alpha commanded when calm (AssessmentTuner moves it); the safe one is not affected.
  void set_nominal(double alpha) { o_.nominal_alpha = alpha; }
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
      else if (saturation > o_.saturation_enter)
        why = "saturation " + fmt(saturation) + " > " + fmt(o_.saturation_enter);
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

/// The assessment's search of one loop's nominal alpha (see the top of this file). Feed it every
/// Status (for the loop's state and certificate) and every Performance sample; it returns the
/// new nominal alpha when it decides one.
class AssessmentTuner {
 public:
  struct Decision {
    double nominal = 0.0;
    std::string why;
  };

  explicit AssessmentTuner(const AutoOptions& o)
      : lo_(std::min(o.nominal_alpha, o.safe_alpha)),
        hi_(std::max(o.nominal_alpha, o.safe_alpha)),
        tolerance_(o.assessment_tolerance),
        min_step_(o.min_step),
        trial_(o.nominal_alpha),
        // The first trial goes from the nominal end toward the safe one.
        step_(o.safe_alpha > o.nominal_alpha ? o.assessment_step : -o.assessment_step) {}

  double nominal() const { return trial_; }
  /// Why the last assessment was not used ("" when it was, or only waited for a settled window).
  const std::string& paused() const { return paused_; }
  bool converged() const { return converged_; }
  std::optional<double> best_alpha() const { return best_ ? std::optional<double>(best_alpha_) : std::nullopt; }

  void on_status(const StatusSample& s) {
    usable_ = s.state == LoopState::running && s.certificate_level != CertificateLevel::none;
    applied_ = s.alpha == trial_;
    if (!applied_) settled_after_.reset();  // not (or no longer: an alarm) at the trial's alpha
  }

  /// A Performance sample of the loop. It counts for the trial only when its window starts
  /// after the first assessment seen at the trial's alpha ended: it holds no interval from
  /// before the trial.
  std::optional<Decision> on_performance(const PerformanceSample& p) {
    if (p.seq == last_seq_) return std::nullopt;
    last_seq_ = p.seq;
    paused_ = !usable_           ? "the loop is not running, or its pair's blends are not certified"
              : p.model_mismatch ? "the assessment flags a model mismatch"
                                 : "";
    if (converged_ || !paused_.empty() || !applied_) return std::nullopt;
    if (!settled_after_) {  // the first assessment at the trial: its window is mixed
      settled_after_ = p.k;
      return std::nullopt;
    }
    if (p.k < *settled_after_ + p.window || !std::isfinite(p.lqg_log_distance)) return std::nullopt;
    const double d = p.lqg_log_distance;
    std::string why = "LQG distance " + fmt(d) + " at alpha " + fmt(trial_);
    if (!best_ || d < best_distance_ - tolerance_) {
      why += best_ ? " (better than " + fmt(best_distance_) + ")" : " (first)";
      best_ = true;
      best_alpha_ = trial_;
      best_distance_ = d;
    } else {
      why += " (not better than " + fmt(best_distance_) + " at " + fmt(best_alpha_) + ")";
      step_ = -step_ / 2.0;
    }
    double next = std::clamp(best_alpha_ + step_, lo_, hi_);
    if (next == best_alpha_) {  // at an end of the range: the other side
      step_ = -step_ / 2.0;
      next = std::clamp(best_alpha_ + step_, lo_, hi_);
    }
    if (std::abs(step_) < min_step_ || next == best_alpha_) {
      converged_ = true;
      next = best_alpha_;
      why += "; converged";
    }
    trial_ = next;
    settled_after_.reset();
    applied_ = false;
    return Decision{trial_, why};
  }

 private:
  static std::string fmt(double v) {
    char b[32];
    std::snprintf(b, sizeof b, "%.4g", v);
    return b;
  }

  double lo_, hi_, tolerance_, min_step_;
  double trial_, step_;
  bool best_ = false;
  double best_alpha_ = 0.0, best_distance_ = 0.0;
  bool usable_ = false, applied_ = false, converged_ = false;
  std::optional<std::uint64_t> settled_after_;
  std::uint64_t last_seq_ = 0;
  std::string paused_;
};

}  // namespace armpc::supervisor
