#include "runtime/loop_runtime.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <string>

#include "config/config_error.hpp"
#include "config/identifier.hpp"
#include "runtime/certificate_cache.hpp"

namespace armpc::runtime {
namespace {

bool finite(const std::vector<double>& v) {
  for (double x : v)
    if (!std::isfinite(x)) return false;
  return true;
}

// "field[i] (name) = v is outside measurement_range [lo, hi]" for the first entry of v outside
// its range, else empty (no allocation on the good path).
std::string range_violation(const char* field, const std::vector<double>& v, const Vector& lo, const Vector& hi,
                            const std::vector<std::string>& names) {
  for (std::size_t i = 0; i < v.size(); ++i) {
    const auto e = static_cast<Eigen::Index>(i);
    if (v[i] >= lo(e) && v[i] <= hi(e)) continue;
    // A LoopConfig built in code may have no names.
    const std::string name = i < names.size() ? " (" + names[i] + ")" : std::string();
    return std::string(field) + "[" + std::to_string(i) + "]" + name + " = " + config::format_number(v[i]) +
           " is outside measurement_range [" + config::format_number(lo(e)) + ", " + config::format_number(hi(e)) + "]";
  }
  return std::string();
}

Certificate swapped(Certificate c) {
  std::swap(c.norm_1[0], c.norm_1[1]);
  std::swap(c.norm_2[0], c.norm_2[1]);
  std::swap(c.norm_inf[0], c.norm_inf[1]);
  c.alpha_at_max_spectral_radius = 1.0 - c.alpha_at_max_spectral_radius;
  return c;
}

// A refusal of the loop's configuration at its key `key` (relative to the loop), at the line
// the loop is defined on (LoopConfig::source).
config::ConfigError config_error(const config::LoopConfig& c, const std::string& key, const std::string& message) {
  return config::ConfigError(c.source, key, message);
}

// The loop's one design (what --check-config and start-up both print when it fails).
std::unique_ptr<LoopController> design_loop(const config::LoopConfig& c) {
  return config::designed_at(c.controllers_source, [&] { return std::make_unique<LoopController>(c.design); });
}

bool strictly_between(double a) { return a > 0.0 && a < 1.0; }

// Certificates of every controller pair (and of the three controllers' surface) of a design.
// One controller: the pair (0, 0), its own closed loop (nothing to blend). Loops sharing a
// design share its certificates when a cache is given (runtime/certificate_cache.hpp).
void certify_design(const config::LoopConfig& config, const LoopController& controller, CertificateCache* cache,
                    std::vector<PairCertificate>& pairs, std::optional<PairCertificate>& surface) {
  const std::size_t n = controller.controllers();
  // A loop that requires no certificate skips the SDP (start-up time): its level is what the
  // cheap norms and the exact segment test prove.
  CertificateOptions options = config.certification.options;
  if (!config.certification.required()) options.sdp_max_states = 0;
  std::vector<Matrix> loops;
  std::string loop_error;
  try {
    for (std::size_t i = 0; i < n; ++i)
      loops.push_back(design_closed_loop(controller.design().model, controller.controller(i)));
  } catch (const std::exception& e) {
    loop_error = e.what();
    loops.resize(n);  // one (empty) entry per controller: each certificate says why
  }
  LoopCertificates lc =
      cache ? cache->certify(loops, loop_error, options) : certify_controllers(loops, loop_error, options);
  pairs = std::move(lc.pairs);
  surface = std::move(lc.surface);
}

}  // namespace

LoopRuntime::LoopRuntime(const config::LoopConfig& config, CertificateCache* cache)
    : config_(config), full_(design_loop(config)) {
  ny_ = full_->ny();
  nu_ = full_->nu();
  nd_ = full_->nd();
  ts_ns_ = static_cast<std::int64_t>(std::llround(config_.sample_time * 1e9));
  const double age =
      config_.timeouts.max_sample_age > 0.0 ? config_.timeouts.max_sample_age : 2.0 * config_.sample_time;
  max_age_ns_ = static_cast<std::int64_t>(std::llround(age * 1e9));
  check_measurement_range();
  // Certificates of every controller pair (and of the three controllers' surface), at
  // configuration time.
  certify_design(config_, *full_, cache, certificates_, surface_certificate_);
  const std::size_t n = full_->controllers();
  set_initial_blend(n);
  set_up_audits(n);
  check_configured_blends(n);
  size_loop_state();
}

// measurement_range: one entry per output and input (a LoopConfig built in code may leave it empty).
void LoopRuntime::check_measurement_range() {
  // A LoopConfig built in code may leave the range empty: unbounded.
  config::MeasurementRange& range = config_.measurement_range;
  if (range.y_min.size() == 0 && range.y_max.size() == 0 && range.u_applied_min.size() == 0 &&
      range.u_applied_max.size() == 0)
    range = config::MeasurementRange::unbounded(ny_, nu_);
  if (range.y_min.size() != ny_ || range.y_max.size() != ny_ || range.u_applied_min.size() != nu_ ||
      range.u_applied_max.size() != nu_)
    throw config_error(
        config_, "measurement_range",
        "needs ny = " + std::to_string(ny_) + " output and nu = " + std::to_string(nu_) + " input entries");
}

void LoopRuntime::set_initial_blend(std::size_t n) {
  // Initial blend from the configuration.
  if (n == 3 && config_.failsafe != 0.0) {
    surface_ = true;
    alpha1_ = config_.alpha;
    alpha_ = config_.failsafe;
  } else {
    alpha_ = n >= 2 ? config_.alpha : 0.0;
  }
  alpha_target_ = alpha_;
  alpha1_target_ = alpha1_;
  low_ = 0;
  high_ = n >= 2 ? 1 : 0;
  requester_ = "configuration";
}

// solver.mode audit: an Ipopt chain beside each constrained controller.
void LoopRuntime::set_up_audits(std::size_t n) {
  if (config_.solver_mode == qp::SolverMode::audit)
    for (std::size_t i = 0; i < n; ++i) {
      const qp::MoveSolverChain* chain = full_->chain(i);
      if (chain == nullptr) continue;  // unconstrained: no move problem to audit
      qp::MoveAudit a;
      if (const auto e = a.setup(*chain, config_.audit); e != qp::MoveSolverError::none)
        throw config_error(config_, "solver", std::string("the audit's Ipopt chain: ") + qp::to_string(e));
      audits_.push_back(std::move(a));
    }
}

// A configured alpha (or failsafe alpha) strictly between controllers needs a certified pair.
void LoopRuntime::check_configured_blends(std::size_t n) {
  const bool blends =
      surface_ ? (strictly_between(alpha1_) && alpha_ < 1.0) || strictly_between(alpha_) : strictly_between(alpha_);
  if (blends && !blend_permitted(surface_, 0, 1)) {
    const PairCertificate* pc = blend_certificate(surface_, 0, 1);
    throw config_error(config_, "alpha",
                       "alpha = " + std::to_string(surface_ ? alpha1_ : alpha_) + " blends controllers whose " +
                           (surface_ ? "tuning surface" : "pair (0, 1)") + " is certified '" +
                           to_string(pc ? pc->level() : CertificateLevel::none) +
                           (pc && !pc->error.empty() ? "' (" + pc->error + ")" : "'") + ", certification.require is '" +
                           to_string(config_.certification.require) +
                           "'; use 0 or 1, another controller pair, or certification: {require: none}");
  }

  if (n == 2 && config_.supervisor.on_liveliness_lost == config::SupervisorLostAction::failsafe &&
      strictly_between(config_.supervisor.failsafe_alpha) && !blend_permitted(false, 0, 1))
    throw config_error(config_, "supervisor.failsafe_alpha",
                       "failsafe_alpha = " + std::to_string(config_.supervisor.failsafe_alpha) +
                           " blends controllers whose pair is certified '" + to_string(certificate_of(0, 1)->level()) +
                           "', certification.require is '" + to_string(config_.certification.require) + "'");
}

// The state vectors and samples at their sizes, at setup: the step allocates nothing.
void LoopRuntime::size_loop_state() {
  // The configured reference until the first Setpoint sample (a LoopConfig built in code may
  // leave it empty: zero).
  if (config_.setpoint.size() == 0) config_.setpoint = Vector::Zero(ny_);
  if (config_.setpoint.size() != ny_)
    throw config_error(config_, "setpoint", "needs ny = " + std::to_string(ny_) + " entries");
  setpoint_ = config_.setpoint;
  preview_ = Vector::Zero(full_->reference_steps() * ny_);
  y_ = Vector::Zero(ny_);
  y_used_ = Vector::Zero(ny_);
  u_prev_ = Vector::Zero(nu_);
  d_ = Vector::Zero(nd_);
  du_ = Vector::Zero(nu_);
  u_ = Vector::Zero(nu_);

  active_ = full_.get();
  operator_limits_ = full_->design().limits;
  reduced_ = reduced_designs(*full_, config_.loop_id);

  move_.loop_id = config_.loop_id;
  move_.du.assign(static_cast<std::size_t>(nu_), 0.0);
  move_.u.assign(static_cast<std::size_t>(nu_), 0.0);
  move_.controllers.reserve(max_controllers_per_move);
  status_.loop_id = config_.loop_id;
  last_error_.reserve(256);
  refused_writer_.reserve(name_max_length);
  status_.refused_writer.reserve(name_max_length);
}

const PairCertificate* LoopRuntime::certificate_of(std::uint32_t a, std::uint32_t b) const {
  const std::uint32_t lo = std::min(a, b), hi = std::max(a, b);
  for (const auto& pc : certificates_)
    if (pc.low == lo && pc.high == hi) return &pc;
  return nullptr;
}

const PairCertificate* LoopRuntime::blend_certificate(bool surface, std::uint32_t a, std::uint32_t b) const {
  if (surface) return surface_certificate_ ? &*surface_certificate_ : nullptr;
  return certificate_of(a, b);
}

bool LoopRuntime::blend_permitted(bool surface, std::uint32_t a, std::uint32_t b) const {
  if (!config_.certification.required()) return true;
  const PairCertificate* pc = blend_certificate(surface, a, b);
  return pc && pc->level() >= config_.certification.require;
}

double LoopRuntime::alpha_rate_limit() const {
  if (config_.certification.require != CertificateLevel::frozen) return 1.0;  // switching or unchecked
  const PairCertificate* pc = full_->controllers() >= 2 ? blend_certificate(surface_, low_, high_) : nullptr;
  return pc && pc->level() == CertificateLevel::frozen ? pc->stability.alpha_rate_limit : 1.0;
}

bool LoopRuntime::command_blend(bool surface, std::uint32_t low, std::uint32_t high, double alpha, double alpha1) {
  const std::size_t n = full_->controllers();
  const PairCertificate* next = n >= 2 ? blend_certificate(surface, low, high) : nullptr;
  alpha_target_ = alpha;
  alpha1_target_ = alpha1;
  if (!next || next->level() != CertificateLevel::frozen || config_.certification.require != CertificateLevel::frozen) {
    alpha_ = alpha;
    alpha1_ = alpha1;
  } else if (surface != surface_ || (!surface && !(low == low_ && high == high_))) {
    // A frozen ramp is proved along one pair (or the surface): start it where the current
    // blend sits on the new one, which it can only do at a single controller.
    if (!surface && low == high_ && high == low_) {
      alpha_ = 1.0 - alpha_;
    } else {
      double a = 0.0, f = 0.0;
      controller_weights(a, f);
      const double w[3] = {(1.0 - a) * (1.0 - f), a * (1.0 - f), f};
      int at = -1;
      for (int i = 0; i < 3; ++i)
        if (w[i] == 1.0) at = i;
      if (at < 0) return false;
      if (surface) {
        alpha1_ = at == 1 ? 1.0 : at == 2 ? alpha1 : 0.0;
        alpha_ = at == 2 ? 1.0 : 0.0;
      } else if (static_cast<std::uint32_t>(at) == low || static_cast<std::uint32_t>(at) == high) {
        alpha_ = static_cast<std::uint32_t>(at) == low ? 0.0 : 1.0;
      } else {
        return false;
      }
    }
  }
  surface_ = surface;
  if (!surface && n >= 2) {
    low_ = low;
    high_ = high;
  }
  return true;
}

void LoopRuntime::ramp_alpha() {
  if (alpha_ == alpha_target_ && alpha1_ == alpha1_target_) return;
  // The last step lands on the target exactly (a + (b - a) need not be b in floating point).
  const double r = alpha_rate_limit();
  auto toward = [r](double now, double target) {
    return std::abs(target - now) <= r ? target : now + std::clamp(target - now, -r, r);
  };
  alpha_ = toward(alpha_, alpha_target_);
  alpha1_ = toward(alpha1_, alpha1_target_);
}

void LoopRuntime::controller_weights(double& alpha, double& failsafe) const {
  const std::size_t n = full_->controllers();
  alpha = 0.0;
  failsafe = 0.0;
  if (n == 1) return;
  if (surface_) {  // alpha1 between controllers 0 and 1, alpha toward the fail-safe 2 (11.8)
    alpha = alpha1_;
    failsafe = alpha_;
    return;
  }
  // (1 - a) C[low] + a C[high], written as LoopController's (alpha, failsafe) weights
  // (1 - alpha)(1 - failsafe) C0 + alpha (1 - failsafe) C1 + failsafe C2.
  const double a = alpha_;
  const std::uint32_t lo = low_, hi = high_;
  if (lo == 0 && hi == 1) alpha = a;
  else if (lo == 1 && hi == 0) alpha = 1.0 - a;
  else if (lo == 0 && hi == 2) failsafe = a;
  else if (lo == 2 && hi == 0) failsafe = 1.0 - a;
  else if (lo == 1 && hi == 2) {
    alpha = 1.0;
    failsafe = a;
  } else if (lo == 2 && hi == 1) {
    alpha = 1.0;
    failsafe = 1.0 - a;
  }
}

std::uint64_t LoopRuntime::measurement_seq_ceiling(std::int64_t now_ns) const {
  // One seq per interval since the last accepted sample, plus the window.
  const std::int64_t silent = std::max<std::int64_t>(now_ns - last_accept_ns_, 0);
  const auto elapsed = static_cast<std::uint64_t>(ts_ns_ > 0 ? silent / ts_ns_ : 0);
  const std::uint64_t ahead = elapsed + config_.seq_window.measurement + 1;
  return last_seq_ > UINT64_MAX - ahead ? UINT64_MAX : last_seq_ + ahead;
}

// One case per reason and its counter: the cases alike in shape are the enumeration, not repeated logic.
void LoopRuntime::count(RejectReason reason) {
  RejectCounters& r = counters_.rejected;
  switch (reason) {
    case RejectReason::dimension: ++r.dimension; break;
    case RejectReason::nonfinite: ++r.nonfinite; break;
    case RejectReason::duplicate: ++r.duplicate; break;
    case RejectReason::reordered: ++r.reordered; break;
    case RejectReason::stale: ++r.stale; break;
    case RejectReason::unknown_loop: ++r.unknown_loop; break;
    case RejectReason::bad_alpha: ++r.bad_alpha; break;
    case RejectReason::bad_controller: ++r.bad_controller; break;
    case RejectReason::bad_quality: ++r.bad_quality; break;
    case RejectReason::not_permitted: ++r.not_permitted; break;
    case RejectReason::out_of_range: ++r.out_of_range; break;
    case RejectReason::seq_jump: ++r.seq_jump; break;
    case RejectReason::none: break;
  }
}

Outcome LoopRuntime::reject(RejectReason reason, std::uint64_t seq, const std::string& why, bool counts_as_missing) {
  count(reason);
  last_reason_ = reason;
  last_reject_seq_ = seq;
  last_error_ = why;
  if (counts_as_missing && state_ == LoopState::running && ++consecutive_bad_ >= config_.timeouts.hold_after_missing) {
    set_state(LoopState::holding);
    reanchor_ = true;
  }
  return Outcome::rejected;
}

Outcome LoopRuntime::refuse_writer(std::uint64_t seq, std::uint64_t writer, const std::string& why) {
  refused_writer_handle_ = writer;
  return reject(RejectReason::not_permitted, seq, why, false);
}

void LoopRuntime::note_refused_writer(const std::string& identity) {
  refused_writer_.assign(identity, 0, std::min(identity.size(), name_max_length));
}

void LoopRuntime::set_move_writer_conflict(bool conflict, const std::string& why) {
  move_writer_conflict_ = conflict;
  if (!why.empty()) last_error_ = why;
}

// The edge (docs/design.md section 6): everything that refuses a sample, before any
// mathematics. nullopt: accepted, with what the acceptance needs in `admitted`.
std::optional<Outcome> LoopRuntime::refusal(const MeasurementSample& m, std::int64_t now_ns, std::uint64_t writer,
                                            std::string_view writer_plant, Admission& admitted) {
  admitted = Admission{};
  if (state_ == LoopState::faulted) return reject(RejectReason::not_permitted, m.seq, "loop is faulted", false);
  if (auto refused = content_refusal(m, admitted)) return refused;
  return origin_refusal(m, now_ns, writer, writer_plant, admitted);
}

// What the sample carries: sizes, finite values, ranges, the outputs' validity, its quality.
std::optional<Outcome> LoopRuntime::content_refusal(const MeasurementSample& m, Admission& admitted) {
  if (m.y.size() != static_cast<std::size_t>(ny_) || m.u_applied.size() != static_cast<std::size_t>(nu_))
    return reject(RejectReason::dimension, m.seq,
                  "measurement has " + std::to_string(m.y.size()) + " outputs and " +
                      std::to_string(m.u_applied.size()) + " applied inputs; the loop needs " + std::to_string(ny_) +
                      " and " + std::to_string(nu_),
                  true);
  // The feed-forward's measured disturbances: exactly the model's number (none: empty).
  if (m.measured_disturbance.size() != static_cast<std::size_t>(nd_))
    return reject(RejectReason::dimension, m.seq,
                  "measurement for loop " + config_.loop_id + ": measured_disturbance has " +
                      std::to_string(m.measured_disturbance.size()) + " values; the loop's model has " +
                      std::to_string(nd_) + " measured disturbance(s)" +
                      (nd_ ? fmt::format(" ({})", fmt::join(config_.disturbance_names, ", ")) : std::string()),
                  true);
  if (!finite(m.measured_disturbance))
    return reject(
        RejectReason::nonfinite, m.seq,
        "measurement for loop " + config_.loop_id + " carries a NaN or infinite value in measured_disturbance", true);
  if (!finite(m.u_applied))
    return reject(RejectReason::nonfinite, m.seq, "measurement carries a NaN or infinite value in u_applied", true);
  const config::MeasurementRange& range = config_.measurement_range;
  const std::string violation =
      range_violation("u_applied", m.u_applied, range.u_applied_min, range.u_applied_max, config_.input_names);
  if (!violation.empty()) return reject(RejectReason::out_of_range, m.seq, "measurement " + violation, true);
  // A bad output leaves the objective (its sensor out of service) while a design for the
  // outputs left exists; the whole sample is refused only when none is.
  const std::uint32_t bad = bad_outputs(m, nullptr, nullptr);
  const std::uint32_t outputs_out = bad ? outputs_out_after(bad) : outputs_out_after(0);
  admitted.bad = bad;
  admitted.outputs_out = outputs_out;
  if (bad != 0 && (bad == (1u << ny_) - 1u || state_ == LoopState::waiting || design_for(outputs_out) == nullptr)) {
    RejectReason reason = RejectReason::none;
    std::string why;
    bad_outputs(m, &reason, &why);
    const std::string because = bad == (1u << ny_) - 1u ? std::string()
                                : state_ == LoopState::waiting
                                    ? "; a loop starts only with every output valid"
                                    : "; no reduced design for these outputs out of service (output_service)";
    return reject(reason, m.seq, "measurement " + why + because, true);
  }
  if (m.quality == Quality::bad) return reject(RejectReason::bad_quality, m.seq, "measurement quality is bad", true);
  return std::nullopt;
}

// Where and when the sample comes from: its writer, its seq, its age.
std::optional<Outcome> LoopRuntime::origin_refusal(const MeasurementSample& m, std::int64_t now_ns,
                                                   std::uint64_t writer, std::string_view writer_plant,
                                                   Admission& admitted) {
  // The loop's plant (config `plant`): only its Measurement writers feed the loop.
  if (!config_.plant.empty() && writer_plant != config_.plant)
    return refuse_writer(m.seq, writer,
                         "measurement from a writer that is not the loop's plant '" + config_.plant + "' (it names " +
                             (writer_plant.empty() ? std::string("no plant") : "'" + std::string(writer_plant) + "'") +
                             ")");
  const bool new_writer = writer != writer_ && last_seq_ != 0;
  admitted.new_writer = new_writer;
  if (new_writer) {
    // Takeover rule: another writer (a restarted plant) gets the loop once its writer has been
    // silent for hold_after_missing intervals, or when the loop is not running.
    const std::int64_t silent = now_ns - last_accept_ns_;
    const std::int64_t limit = static_cast<std::int64_t>(config_.timeouts.hold_after_missing) * ts_ns_;
    if (state_ == LoopState::running && silent < limit)
      return refuse_writer(m.seq, writer, "measurement from a second writer while the loop's writer is active");
  }
  if (!new_writer && m.seq == last_seq_)
    return reject(RejectReason::duplicate, m.seq, "measurement seq " + std::to_string(m.seq) + " already answered",
                  false);
  if (!new_writer && last_seq_ != 0 && m.seq > measurement_seq_ceiling(now_ns)) {
    // One implausible seq must not become the loop's last (every later sample would be
    // "reordered"): refused, unless the writer's counter really moved (seq_window.resync).
    jump_run_ = m.seq == jump_seq_ + 1 && jump_run_ > 0 ? jump_run_ + 1 : 1;
    jump_seq_ = m.seq;
    if (jump_run_ < config_.seq_window.resync)
      return reject(RejectReason::seq_jump, m.seq,
                    "measurement seq " + std::to_string(m.seq) + " jumps beyond the seq window (last accepted " +
                        std::to_string(last_seq_) + ", at most " + std::to_string(measurement_seq_ceiling(now_ns)) +
                        " now)",
                    false);
    admitted.resync = true;
  }
  if (!new_writer && m.seq < last_seq_)
    return reject(RejectReason::reordered, m.seq,
                  "measurement seq " + std::to_string(m.seq) + " arrived after seq " + std::to_string(last_seq_),
                  false);
  const std::int64_t age = now_ns - m.source_stamp_ns;
  if (age > max_age_ns_ || age < -max_age_ns_)
    return reject(RejectReason::stale, m.seq,
                  "measurement seq " + std::to_string(m.seq) + " is " +
                      std::to_string(static_cast<double>(age) * 1e-9) + " s old; the limit is " +
                      std::to_string(static_cast<double>(max_age_ns_) * 1e-9) + " s",
                  true);
  return std::nullopt;
}

// An accepted sample: counters, the sequence (gaps and takeovers re-anchor), y(k) and u(k-1).
void LoopRuntime::accept(const MeasurementSample& m, std::int64_t now_ns, std::uint64_t writer,
                         const Admission& admitted) {
  ++counters_.accepted;
  jump_run_ = 0;
  if (admitted.new_writer || last_seq_ == 0) {
    // A writer's first accepted sample: the seqs before it never reached the loop (refused, or
    // lost at start-up) unless the plant ran before this service came (beyond the window).
    if (m.seq > 1 && m.seq - 1 <= config_.seq_window.measurement) counters_.samples_lost += m.seq - 1;
    if (admitted.new_writer) {  // a new plant connection: a new sequence and a gap
      reanchor_ = true;
      spdlog::warn(
          "loop {}: measurement writer {:x} takes the loop over from {:x} at seq {} (takeover rule: the loop "
          "was not running or its writer silent for hold_after_missing intervals)",
          config_.loop_id, writer, writer_, m.seq);
    }
  } else if (admitted.resync) {
    spdlog::warn("loop {}: measurement seq re-synchronised from {} to {} ({} consecutive samples beyond the window)",
                 config_.loop_id, last_seq_, m.seq, config_.seq_window.resync);
    reanchor_ = true;
  } else if (m.seq > last_seq_ + 1) {
    // Samples missing in between: the controller's history has a gap, so re-anchor.
    counters_.samples_lost += m.seq - last_seq_ - 1;
    reanchor_ = true;
  }
  last_seq_ = m.seq;
  writer_ = writer;
  last_accept_ns_ = now_ns;
  consecutive_bad_ = 0;
  for (int i = 0; i < ny_; ++i) y_(i) = m.y[static_cast<std::size_t>(i)];
  for (int j = 0; j < nu_; ++j) u_prev_(j) = m.u_applied[static_cast<std::size_t>(j)];
  for (int j = 0; j < nd_; ++j) d_(j) = m.measured_disturbance[static_cast<std::size_t>(j)];
}

// Hold (ordered, or no input left in service): no new control action; the move keeps the
// applied input. Re-anchor on release.
Outcome LoopRuntime::answer_holding(const MeasurementSample& m, std::int64_t now_ns) {
  set_state(LoopState::holding);
  reanchor_ = true;
  du_.setZero();
  u_ = u_prev_;
  LoopMove hold;  // not on the hot path of a running loop
  hold.du = du_;
  hold.u = u_;
  hold.alpha = alpha_;
  fill_move(m, hold, now_ns, 0, false, false);
  ++counters_.answered;
  return Outcome::move;
}

// The interval's mathematics: re-anchor after a gap, the alpha ramp, every controller's move
// and the blend (LoopController::step; no allocation).
const LoopMove& LoopRuntime::step(LoopController& controller, std::uint64_t seq) {
  if (reanchor_) {
    // Bumpless start / return from a gap: the model is anchored on the applied input and the
    // current output as a steady operating point.
    controller.reset(y_, u_prev_, d_);
    reanchor_ = false;
  }
  ramp_alpha();
  double alpha = 0.0, failsafe = 0.0;
  controller_weights(alpha, failsafe);
  return controller.step(y_, u_prev_, d_, reference_for(seq), alpha, failsafe);
}

// The runtime's guard of the applied move (du_, u_ where it changed it) and what it found.
LoopRuntime::MoveGuard LoopRuntime::guard(const LoopMove& mv) {
  MoveGuard result;
  // Each controller's move is feasible (the QP chain of core/qp when a limit is finite), and so
  // is their convex blend. The runtime still guards the applied move: it never leaves the
  // limits. A violation beyond rounding is reported as a clip fallback; rounding-level ones
  // (the blend of two moves on a bound) are clamped silently.
  const MoveLimits& lim = full_->design().limits;
  bool& outside = result.outside;
  bool& clipped = result.clipped;
  for (int j = 0; j < nu_; ++j) {
    const double du = mv.du(j), u = mv.u(j);
    auto excess = [](double v, double lo, double hi) { return std::max({lo - v, v - hi, 0.0}); };
    const double e = std::max(excess(du, lim.du_min(j), lim.du_max(j)), excess(u, lim.u_min(j), lim.u_max(j)));
    if (!(e == 0.0)) outside = true;
    if (!(e <= 1e-9 * (1.0 + std::abs(u)))) clipped = true;
  }
  if (outside)
    for (int j = 0; j < nu_; ++j) {
      const double target = std::clamp(u_prev_(j) + mv.du(j), lim.u_min(j), lim.u_max(j));
      du_(j) = std::clamp(target - u_prev_(j), lim.du_min(j), lim.du_max(j));
    }
  if (outside)  // u = u(k-1) + du exactly when the move was changed.
    for (int j = 0; j < nu_; ++j) u_(j) = u_prev_(j) + du_(j);
  // Saturated: the applied move puts an input on one of its limits (rate or absolute), or a
  // controller is steering u(k-1) back inside them.
  bool& saturated = result.saturated;
  for (const auto& r : mv.reports) saturated = saturated || r.recovering;
  for (int j = 0; j < nu_; ++j) {
    const double du = outside ? du_(j) : mv.du(j), u = outside ? u_(j) : mv.u(j);
    auto on = [](double v, double bound) {
      return std::isfinite(bound) && std::abs(v - bound) <= 1e-9 * (1.0 + std::abs(bound));
    };
    saturated =
        saturated || on(du, lim.du_min(j)) || on(du, lim.du_max(j)) || on(u, lim.u_min(j)) || on(u, lim.u_max(j));
  }
  return result;
}

Outcome LoopRuntime::on_measurement(const MeasurementSample& m, std::int64_t now_ns, std::uint64_t writer,
                                    std::string_view writer_plant) {
  audit_pending_ = false;
  poll_redesign();  // a finished weight change goes in before this interval
  // validate -> step -> guard -> fill.
  Admission admitted;
  if (const std::optional<Outcome> refused = refusal(m, now_ns, writer, writer_plant, admitted)) return *refused;
  accept(m, now_ns, writer, admitted);
  LoopController& controller = take_outputs(admitted.bad, admitted.outputs_out);
  if (supervisor_hold_ || inputs_out_ == (1u << nu_) - 1u) return answer_holding(m, now_ns);

  const auto t0 = std::chrono::steady_clock::now();
  const LoopMove& mv = step(controller, m.seq);
  const MoveGuard guarded = guard(mv);
  const auto solve_ns =
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - t0).count();
  bool fallback = guarded.clipped;
  for (const auto& r : mv.reports) fallback = fallback || (r.constrained && r.stage == qp::Stage::clip);
  if (fallback) ++counters_.solver_fallbacks;
  set_state(LoopState::running);
  fill_move(m, mv, now_ns, solve_ns, guarded.outside, guarded.clipped);
  record_metrics(solve_ns, mv.prediction_error, guarded.saturated);
  audit_pending_ = !audits_.empty() && active_ == full_.get();  // the audits re-solve the full design's problems
  ++counters_.answered;
  return Outcome::move;
}

void LoopRuntime::audit_last_move() {
  if (!audit_pending_) return;
  audit_pending_ = false;
  for (std::size_t i = 0; i < audits_.size(); ++i) {
    qp::MoveAudit& audit = audits_[i];
    if (!audit.due()) continue;
    const qp::MoveSolverChain& chain = *full_->chain(i);
    const qp::AuditResult& r = audit.audit(chain);
    if (!r.ran) {
      spdlog::warn("loop {}: audit of controller {} at seq {}: Ipopt gave no answer ({}); not counted", config_.loop_id,
                   i, move_.seq, qp::to_string(r.ipopt_status));
      continue;
    }
    ++counters_.solver_audits;
    if (!r.disagrees) continue;
    ++counters_.solver_audit_disagreements;
    const auto q = chain.last_linear_term();
    const auto up = chain.last_u_prev();
    const auto& mine = chain.last_solution().dU;
    const auto& ipopt = audit.ipopt_solution().dU;
    spdlog::warn(
        "loop {}: audit of controller {} at seq {}: the chain's move ({}) and Ipopt's differ by {:.3g} "
        "(tolerance {:.3g}); q = [{}], u(k-1) = [{}], chain dU = [{}], Ipopt dU = [{}]",
        config_.loop_id, i, move_.seq, qp::to_string(r.chain_stage), r.max_difference, audit.options().tolerance,
        fmt::join(q.begin(), q.end(), ", "), fmt::join(up.begin(), up.end(), ", "),
        fmt::join(mine.begin(), mine.end(), ", "), fmt::join(ipopt.begin(), ipopt.end(), ", "));
  }
}

namespace {

SolverPath path_of(const ControllerSolveReport& r) {
  if (!r.constrained) return SolverPath::unconstrained;
  switch (r.stage) {
    case qp::Stage::shortcut: return SolverPath::shortcut;
    case qp::Stage::active_set: return SolverPath::active_set;
    case qp::Stage::ipopt: return SolverPath::ipopt;
    case qp::Stage::nlopt: return SolverPath::nlopt;
    case qp::Stage::clip: return SolverPath::clip;
  }
  return SolverPath::none;
}

SolverStatus status_of(qp::SolveStatus s) {
  switch (s) {
    case qp::SolveStatus::solved: return SolverStatus::solved;
    case qp::SolveStatus::solved_inaccurate: return SolverStatus::solved_inaccurate;
    case qp::SolveStatus::infeasible: return SolverStatus::infeasible;
    case qp::SolveStatus::iteration_limit: return SolverStatus::iteration_limit;
    case qp::SolveStatus::time_limit: return SolverStatus::time_limit;
    case qp::SolveStatus::numerical_error: return SolverStatus::numerical_error;
    case qp::SolveStatus::invalid_input: return SolverStatus::invalid_input;
    case qp::SolveStatus::fallback: return SolverStatus::fallback;
    case qp::SolveStatus::declined:
    case qp::SolveStatus::not_run: return SolverStatus::numerical_error;  // never the outcome of a whole solve
  }
  return SolverStatus::invalid_input;
}

}  // namespace

void LoopRuntime::fill_move(const MeasurementSample& m, const LoopMove& mv, std::int64_t now_ns, std::int64_t solve_ns,
                            bool changed, bool clipped) {
  move_.seq = m.seq;
  move_.measurement_stamp_ns = m.source_stamp_ns;
  move_.source_stamp_ns = now_ns;
  for (int j = 0; j < nu_; ++j) {
    move_.du[static_cast<std::size_t>(j)] = changed ? du_(j) : mv.du(j);
    move_.u[static_cast<std::size_t>(j)] = changed ? u_(j) : mv.u(j);
  }
  move_.alpha = alpha_;
  move_.alpha1 = surface_ ? alpha1_ : 0.0;
  move_.total_solve_time_ns = solve_ns;
  move_.state = state_;
  move_.controllers.clear();  // keeps capacity (reserved at setup)
  auto add = [&](std::uint32_t c) {
    ControllerSolve s;
    s.controller = c;
    if (c < mv.reports.size()) {
      const ControllerSolveReport& r = mv.reports[c];
      s.path = path_of(r);
      s.status = r.constrained ? status_of(r.status) : SolverStatus::solved;
      s.iterations = static_cast<std::uint32_t>(std::max(r.iterations, 0));
      s.solve_time_ns = r.time_ns;
    } else {  // a held move: no controller ran
      s.path = SolverPath::none;
      s.status = SolverStatus::solved;
    }
    if (clipped) {  // the runtime's guard changed the blended move
      s.path = SolverPath::clip;
      s.status = SolverStatus::fallback;
    }
    move_.controllers.push_back(s);
  };
  const std::size_t n = full_->controllers();
  if (n == 1) {
    add(0);
  } else if (surface_) {
    add(0);
    add(1);
    add(2);
  } else {
    add(low_);
    add(high_);
  }
}

void LoopRuntime::record_metrics(std::int64_t solve_ns, const Vector& prediction_error, bool saturated) {
  // Exponentially weighted over about 1 / (1 - recent_forgetting) intervals: recent enough for
  // a supervisor to react within a second or two, smooth enough not to follow every sample.
  recent_residual_sq_ = recent_forgetting * recent_residual_sq_ +
                        (1.0 - recent_forgetting) * prediction_error.squaredNorm() / static_cast<double>(ny_);
  recent_saturation_ = recent_forgetting * recent_saturation_ + (1.0 - recent_forgetting) * (saturated ? 1.0 : 0.0);
  const double us = static_cast<double>(solve_ns) * 1e-3;
  solve_us_[solve_count_ % metric_window] = us;
  ++solve_count_;
  solve_sum_us_ += us;
  solve_max_us_ = std::max(solve_max_us_, us);
  double cost = 0.0, abs_err = 0.0;
  for (int i = 0; i < ny_; ++i) {
    const double e = setpoint_(i) - y_(i);
    cost += e * e;
    abs_err += std::abs(e);
  }
  cost_sum_ += cost;
  abs_error_sum_ += abs_err / ny_;
}

Outcome LoopRuntime::on_tuning(const TuningSample& t, std::int64_t now_ns, std::uint64_t writer) {
  const std::size_t n = full_->controllers();
  // The requester is logged and shown in Status: one syntax with loop ids, checked first.
  if (auto e = config::identifier_problem(t.requester, "requester"))
    return reject(RejectReason::not_permitted, t.seq, "tuning seq " + std::to_string(t.seq) + " refused: " + *e, false);
  if (!std::isfinite(t.alpha) || t.alpha < 0.0 || t.alpha > 1.0 || !std::isfinite(t.alpha1) || t.alpha1 < 0.0 ||
      t.alpha1 > 1.0)
    return reject(RejectReason::bad_alpha, t.seq, "tuning from " + t.requester + ": alpha and alpha1 must be in [0, 1]",
                  false);
  if (t.surface && n != 3)
    return reject(
        RejectReason::bad_controller, t.seq,
        "tuning from " + t.requester + ": a tuning surface needs three controllers, the loop has " + std::to_string(n),
        false);
  if (!t.surface && n >= 2 &&
      (t.controller_low >= n || t.controller_high >= n || t.controller_low == t.controller_high))
    return reject(RejectReason::bad_controller, t.seq,
                  "tuning from " + t.requester + ": controller pair (" + std::to_string(t.controller_low) + ", " +
                      std::to_string(t.controller_high) + ") is not two distinct controllers of " + std::to_string(n),
                  false);
  if (n == 1 && t.alpha != 0.0)
    return reject(RejectReason::bad_alpha, t.seq, "tuning from " + t.requester + ": the loop has one controller",
                  false);
  if (t.seq == tuning_seq_)
    return reject(RejectReason::duplicate, t.seq, "tuning seq " + std::to_string(t.seq) + " already applied", false);
  if (t.seq > command_seq_ceiling(now_ns, config_.seq_window.tuning))
    return reject(RejectReason::seq_jump, t.seq,
                  "tuning seq " + std::to_string(t.seq) + " from " + t.requester + " is beyond the seq window (" +
                      config::format_number(config_.seq_window.tuning) + " s ahead of the clock in us)",
                  false);
  if (t.seq < tuning_seq_)
    return reject(RejectReason::reordered, t.seq,
                  "tuning seq " + std::to_string(t.seq) + " from " + t.requester + " is older than the applied seq " +
                      std::to_string(tuning_seq_),
                  false);
  if (n >= 2) {
    const bool blends = t.surface ? (t.alpha < 1.0 && strictly_between(t.alpha1)) || strictly_between(t.alpha)
                                  : strictly_between(t.alpha);
    if (blends && !blend_permitted(t.surface, t.controller_low, t.controller_high)) {
      const PairCertificate* pc = blend_certificate(t.surface, t.controller_low, t.controller_high);
      return reject(RejectReason::not_permitted, t.seq,
                    "tuning from " + t.requester + ": alpha " + std::to_string(t.alpha) + " blends controllers whose " +
                        (t.surface ? std::string("tuning surface") : "pair") + " is certified '" +
                        to_string(pc ? pc->level() : CertificateLevel::none) + "' and the loop requires '" +
                        to_string(config_.certification.require) + "'",
                    false);
    }
  }
  // Applied atomically, between two steps (a frozen-certified blend ramps from here).
  if (!command_blend(t.surface, n >= 2 ? t.controller_low : 0, n >= 2 ? t.controller_high : 0, t.alpha, t.alpha1))
    return reject(RejectReason::not_permitted, t.seq,
                  "tuning from " + t.requester +
                      ": the new blend is certified 'frozen' only (its alpha ramps along one pair) and the current "
                      "blend mixes controllers outside it: order a single controller of the new pair first",
                  false);
  tuning_seq_ = t.seq;
  requester_ = t.requester;
  tuning_writer_ = writer;
  const bool was_hold = supervisor_hold_;
  supervisor_hold_ = t.hold;
  if (t.hold && state_ == LoopState::running) {
    set_state(LoopState::holding);
    reanchor_ = true;
  }
  if (was_hold && !t.hold && state_ == LoopState::holding) reanchor_ = true;
  ++counters_.tunings_applied;
  spdlog::info("loop {}: tuning seq {} from '{}' applied: alpha {} alpha1 {} pair ({}, {}){}{}", config_.loop_id, t.seq,
               t.requester, alpha_, alpha1_, low_, high_, surface_ ? " surface" : "", t.hold ? " HOLD" : "");
  return Outcome::applied;
}

Outcome LoopRuntime::on_setpoint(const SetpointSample& s, std::int64_t now_ns) {
  const bool trajectory = s.trajectory_steps != 0 || !s.r_trajectory.empty();
  if (trajectory && !config_.design.reference_preview)
    return reject(RejectReason::dimension, s.seq,
                  "setpoint seq " + std::to_string(s.seq) +
                      " carries a reference trajectory; this loop takes a constant reference r (set reference_preview: "
                      "true on the loop to accept one)",
                  false);
  const std::size_t ny = static_cast<std::size_t>(ny_);
  if (trajectory && (s.trajectory_steps == 0 || s.trajectory_steps > max_trajectory_steps ||
                     s.r_trajectory.size() != std::size_t{s.trajectory_steps} * ny))
    return reject(RejectReason::dimension, s.seq,
                  "setpoint seq " + std::to_string(s.seq) + ": r_trajectory has " +
                      std::to_string(s.r_trajectory.size()) + " entries for trajectory_steps " +
                      std::to_string(s.trajectory_steps) + "; it needs trajectory_steps x ny = " + std::to_string(ny_) +
                      " entries, 1 <= trajectory_steps <= " + std::to_string(max_trajectory_steps),
                  false);
  if (!trajectory && s.r.size() != ny)
    return reject(
        RejectReason::dimension, s.seq,
        "setpoint has " + std::to_string(s.r.size()) + " entries, the loop has " + std::to_string(ny_) + " outputs",
        false);
  const std::vector<double>& values = trajectory ? s.r_trajectory : s.r;
  if (!finite(values))
    return reject(RejectReason::nonfinite, s.seq,
                  std::string("setpoint carries a NaN or infinite value") + (trajectory ? " in r_trajectory" : ""),
                  false);
  // A reference the sensors cannot read is a mistake, not a target.
  const config::MeasurementRange& range = config_.measurement_range;
  std::vector<double> row(ny);
  for (std::size_t i = 0; i < values.size(); i += ny) {
    std::copy_n(values.begin() + static_cast<std::ptrdiff_t>(i), ny, row.begin());
    const std::string violation =
        range_violation(trajectory ? "r_trajectory" : "r", row, range.y_min, range.y_max, config_.output_names);
    if (!violation.empty())
      return reject(RejectReason::out_of_range, s.seq,
                    "setpoint " + violation + (trajectory ? " at step " + std::to_string(i / ny + 1) : std::string()),
                    false);
  }
  if (s.seq == setpoint_seq_)
    return reject(RejectReason::duplicate, s.seq, "setpoint seq " + std::to_string(s.seq) + " already applied", false);
  if (s.seq > command_seq_ceiling(now_ns, config_.seq_window.setpoint))
    return reject(RejectReason::seq_jump, s.seq,
                  "setpoint seq " + std::to_string(s.seq) + " is beyond the seq window (" +
                      config::format_number(config_.seq_window.setpoint) + " s ahead of the clock in us)",
                  false);
  if (s.seq < setpoint_seq_)
    return reject(
        RejectReason::reordered, s.seq,
        "setpoint seq " + std::to_string(s.seq) + " is older than the applied seq " + std::to_string(setpoint_seq_),
        false);
  setpoint_seq_ = s.seq;
  // A trajectory's first row is the reference one sample ahead of the next measurement; until
  // then (and once it is used up) setpoint_ holds the row in force.
  for (int i = 0; i < ny_; ++i) setpoint_(i) = values[static_cast<std::size_t>(i)];
  trajectory_steps_ = trajectory ? s.trajectory_steps : 0;
  trajectory_.assign(values.begin(), trajectory ? values.end() : values.begin());
  trajectory_base_seq_ = 0;
  ++counters_.setpoints_applied;
  return Outcome::applied;
}

bool LoopRuntime::on_supervisor_ended(std::uint64_t writer) {
  if (tuning_writer_ == 0 || writer != tuning_writer_) return false;
  tuning_writer_ = 0;
  return true;
}

Outcome LoopRuntime::on_limits(const LimitsSample& s, std::int64_t now_ns) {
  // The requester is logged and shown in Status: the identifier rule of Tuning, checked first.
  if (auto e = config::identifier_problem(s.requester, "requester"))
    return reject(RejectReason::not_permitted, s.seq, "limits seq " + std::to_string(s.seq) + " refused: " + *e, false);
  const std::string what = "limits seq " + std::to_string(s.seq) + " from " + s.requester;
  if (redesign_pending())  // its design carries the limits in force: nothing may change them meanwhile
    return reject(RejectReason::not_permitted, s.seq, what + ": a weight change is still being designed; send it again",
                  false);
  if (!s.move_weight.empty() || !s.output_weight.empty()) return on_weights(s, what, now_ns);
  MoveLimits in = operator_limits_;
  Vector y_min = full_->design().output_limits.y_min, y_max = full_->design().output_limits.y_max;
  const std::pair<const char*, const std::vector<double>*> fields[] = {{"du_min", &s.du_min}, {"du_max", &s.du_max},
                                                                       {"u_min", &s.u_min},   {"u_max", &s.u_max},
                                                                       {"y_min", &s.y_min},   {"y_max", &s.y_max}};
  Vector* targets[] = {&in.du_min, &in.du_max, &in.u_min, &in.u_max, &y_min, &y_max};
  for (std::size_t f = 0; f < 6; ++f) {
    const std::vector<double>& v = *fields[f].second;
    if (v.empty()) continue;
    const std::size_t n = static_cast<std::size_t>(targets[f]->size());
    if (v.size() != n)
      return reject(RejectReason::dimension, s.seq,
                    what + ": " + fields[f].first + " has " + std::to_string(v.size()) + " entries, the loop needs " +
                        std::to_string(n) + " (or none: unchanged)",
                    false);
    for (std::size_t i = 0; i < n; ++i) {
      if (std::isnan(v[i]))
        return reject(RejectReason::nonfinite, s.seq,
                      what + ": " + fields[f].first + "[" + std::to_string(i) + "] is NaN", false);
      (*targets[f])(static_cast<Eigen::Index>(i)) = v[i];
    }
  }
  std::uint32_t inputs_out = inputs_out_;
  if (!s.input_in_service.empty()) {
    if (s.input_in_service.size() != static_cast<std::size_t>(nu_))
      return reject(RejectReason::dimension, s.seq,
                    what + ": input_in_service has " + std::to_string(s.input_in_service.size()) +
                        " entries, the loop needs " + std::to_string(nu_) + " (or none: unchanged)",
                    false);
    inputs_out = 0;
    for (int j = 0; j < nu_; ++j)
      if (!s.input_in_service[static_cast<std::size_t>(j)]) inputs_out |= 1u << j;
  }
  if (s.seq == limits_seq_) return reject(RejectReason::duplicate, s.seq, what + " already applied", false);
  if (s.seq > command_seq_ceiling(now_ns, config_.seq_window.tuning))
    return reject(RejectReason::seq_jump, s.seq, what + " is beyond the seq window", false);
  if (s.seq < limits_seq_)
    return reject(RejectReason::reordered, s.seq,
                  what + " is older than the applied seq " + std::to_string(limits_seq_), false);
  // As at configuration: never command an input the plant's reports would then be refused for.
  const config::MeasurementRange& range = config_.measurement_range;
  for (int j = 0; j < nu_; ++j)
    if (in.u_min(j) < range.u_applied_min(j) || in.u_max(j) > range.u_applied_max(j))
      return reject(RejectReason::out_of_range, s.seq,
                    what + ": [u_min, u_max] of input " + std::to_string(j + 1) + " leaves measurement_range [" +
                        config::format_number(range.u_applied_min(j)) + ", " +
                        config::format_number(range.u_applied_max(j)) + "]",
                    false);
  if (const auto e = apply_limits(in, inputs_out, y_min, y_max)) {
    apply_limits(operator_limits_, inputs_out_, full_->design().output_limits.y_min,
                 full_->design().output_limits.y_max);  // nothing changed (a reduced design may have)
    return reject(RejectReason::out_of_range, s.seq, what + ": " + *e, false);
  }
  for (int j = 0; j < nu_; ++j) {
    const std::uint32_t bit = 1u << j;
    if ((inputs_out & bit) == (inputs_out_ & bit)) continue;
    if (inputs_out & bit) ++status_.input_out_events[static_cast<std::size_t>(j)];
    spdlog::info("loop {}: input {} {} by {}", config_.loop_id, j + 1,
                 (inputs_out & bit) ? "out of service (held at its value)" : "back in service", s.requester);
  }
  operator_limits_ = in;
  inputs_out_ = inputs_out;
  limits_seq_ = s.seq;
  ++counters_.limits_applied;
  spdlog::info("loop {}: {} applied", config_.loop_id, what);
  return Outcome::applied;
}

std::vector<LoopRuntime::ReducedDesign> LoopRuntime::reduced_designs(const LoopController& full,
                                                                     const std::string& loop_id) {
  std::vector<ReducedDesign> reduced;
  const int ny = full.ny();
  if (ny < 2 || ny > static_cast<int>(max_service_signals)) return reduced;
  const std::uint32_t all = (1u << ny) - 1u;
  std::vector<std::uint32_t> sets;
  if (ny <= max_outputs_every_reduced_set) {
    for (std::uint32_t s = 1; s < all; ++s) sets.push_back(s);
  } else {
    for (int o = 0; o < ny; ++o) sets.push_back(1u << o);
  }
  for (const std::uint32_t s : sets) try {
      reduced.push_back({s, std::make_unique<LoopController>(without_outputs(full.design(), s))});
    } catch (const DesignError& e) {
      // E.g. no move weight: the outputs left cannot determine every move. Such a sample is refused.
      spdlog::warn("loop {}: no design with outputs {:#x} out of service ({}); a sample with them bad is refused",
                   loop_id, s, e.what());
    }
  return reduced;
}

namespace {

template <class Reduced>
LoopController* find_design(LoopController* full, const std::vector<Reduced>& reduced, std::uint32_t outputs_out) {
  if (outputs_out == 0) return full;
  for (const auto& r : reduced)
    if (r.outputs_out == outputs_out) return r.controller.get();
  return nullptr;
}

}  // namespace

LoopController* LoopRuntime::design_for(std::uint32_t outputs_out) {
  return find_design(full_.get(), reduced_, outputs_out);
}

Outcome LoopRuntime::on_weights(const LimitsSample& s, const std::string& what, std::int64_t now_ns) {
  const std::string weights = "weights seq " + std::to_string(s.seq) + " from " + s.requester;
  if (!s.du_min.empty() || !s.du_max.empty() || !s.u_min.empty() || !s.u_max.empty() || !s.y_min.empty() ||
      !s.y_max.empty() || !s.input_in_service.empty())
    return reject(RejectReason::dimension, s.seq,
                  weights + ": a weight change carries no limits (send them in another sample)", false);
  LoopDesign design = full_->design();
  if (s.weights_controller >= design.controllers.size())
    return reject(RejectReason::bad_controller, s.seq,
                  weights + ": weights_controller " + std::to_string(s.weights_controller) +
                      " is not one of the loop's " + std::to_string(design.controllers.size()) + " controllers",
                  false);
  ControllerTuning& tuning = design.controllers[s.weights_controller];
  const std::pair<const char*, const std::vector<double>*> fields[] = {{"move_weight", &s.move_weight},
                                                                       {"output_weight", &s.output_weight}};
  Vector* targets[] = {&tuning.move_weight, &tuning.output_weight};
  const int sizes[] = {nu_, ny_};
  for (std::size_t f = 0; f < 2; ++f) {
    const std::vector<double>& v = *fields[f].second;
    if (v.empty()) continue;
    if (v.size() != static_cast<std::size_t>(sizes[f]))
      return reject(RejectReason::dimension, s.seq,
                    weights + ": " + fields[f].first + " has " + std::to_string(v.size()) +
                        " entries, the loop needs " + std::to_string(sizes[f]) + " (or none: unchanged)",
                    false);
    for (std::size_t i = 0; i < v.size(); ++i)
      if (!std::isfinite(v[i]) || v[i] < 0.0)
        return reject(std::isfinite(v[i]) ? RejectReason::out_of_range : RejectReason::nonfinite, s.seq,
                      weights + ": " + fields[f].first + "[" + std::to_string(i) +
                          "] = " + config::format_number(v[i]) + " (a weight is finite and >= 0)",
                      false);
    *targets[f] = Eigen::Map<const Vector>(v.data(), sizes[f]);
  }
  if (s.seq == limits_seq_) return reject(RejectReason::duplicate, s.seq, what + " already applied", false);
  if (s.seq > command_seq_ceiling(now_ns, config_.seq_window.tuning))
    return reject(RejectReason::seq_jump, s.seq, what + " is beyond the seq window", false);
  if (s.seq < limits_seq_)
    return reject(RejectReason::reordered, s.seq,
                  what + " is older than the applied seq " + std::to_string(limits_seq_), false);
  limits_seq_ = s.seq;
  Redesign r;
  r.seq = s.seq;
  r.what = weights + ": controller '" + tuning.id + "'" +
           (s.move_weight.empty() ? std::string()
                                  : " move_weight [" + fmt::format("{}", fmt::join(s.move_weight, ", ")) + "]") +
           (s.output_weight.empty() ? std::string()
                                    : " output_weight [" + fmt::format("{}", fmt::join(s.output_weight, ", ")) + "]");
  r.design = std::move(design);
  spdlog::info("loop {}: {}: designing and certifying it off the sampling thread", config_.loop_id, r.what);
  redesign_ = std::async(std::launch::async, &LoopRuntime::redesign, config_, std::move(r));
  return Outcome::applied;
}

LoopRuntime::Redesign LoopRuntime::redesign(config::LoopConfig config, Redesign r) {
  try {
    r.full = std::make_unique<LoopController>(r.design);
    for (std::size_t i = 0; i < r.full->controllers(); ++i) {  // a hostile weight (1e300) must not reach a move
      const ControllerDesign& d = r.full->controller(i);
      if (!d.hessian().allFinite() || !d.gain_error().allFinite() || !d.gain_steady_state().allFinite())
        throw DesignError("controller '" + d.tuning().id +
                          "': the design with these weights is not finite (a weight too large)");
    }
    certify_design(config, *r.full, nullptr, r.certificates, r.surface);  // a new design: nothing to share
    r.reduced = reduced_designs(*r.full, config.loop_id);
    if (config.solver_mode == qp::SolverMode::audit)
      for (std::size_t i = 0; i < r.full->controllers(); ++i) {
        const qp::MoveSolverChain* chain = r.full->chain(i);
        if (chain == nullptr) continue;
        qp::MoveAudit a;
        if (const auto e = a.setup(*chain, config.audit); e != qp::MoveSolverError::none)
          throw DesignError(std::string("the audit's Ipopt chain: ") + qp::to_string(e));
        r.audits.push_back(std::move(a));
      }
  } catch (const std::exception& e) {
    r.error = e.what();
  }
  return r;
}

void LoopRuntime::poll_redesign() {
  if (!redesign_.valid() || redesign_.wait_for(std::chrono::seconds(0)) != std::future_status::ready) return;
  Redesign r = redesign_.get();
  swap_design(r);
}  // the replaced design is freed here, between two intervals

void LoopRuntime::wait_for_redesign() {
  if (!redesign_.valid()) return;
  redesign_.wait();
  poll_redesign();
}

void LoopRuntime::swap_design(Redesign& r) {
  LoopController* next = r.error.empty() ? find_design(r.full.get(), r.reduced, outputs_out_) : nullptr;
  if (r.error.empty() && next == nullptr) r.error = "no design for the outputs out of service now";
  if (r.error.empty() && config_.certification.required()) {
    // The blend in force (one controller: its own closed loop) must stay certified.
    const std::size_t n = r.full->controllers();
    const std::uint32_t a = n == 1 ? 0 : low_, b = n == 1 ? 0 : high_;
    const PairCertificate* pc = nullptr;
    if (n == 3 && surface_) pc = r.surface ? &*r.surface : nullptr;
    for (const auto& c : r.certificates)
      if (!(n == 3 && surface_) && c.low == std::min(a, b) && c.high == std::max(a, b)) pc = &c;
    const CertificateLevel level = pc ? pc->level() : CertificateLevel::none;
    if (level < config_.certification.require)
      r.error = std::string("the new design's ") +
                (n == 1     ? "closed loop"
                 : surface_ ? "tuning surface"
                            : "controller pair") +
                " is certified '" + to_string(level) + "'" + (pc && !pc->error.empty() ? " (" + pc->error + ")" : "") +
                " and the loop requires '" + to_string(config_.certification.require) + "'";
  }
  if (!r.error.empty()) {
    ++status_.weights_refused;
    spdlog::warn("loop {}: {} refused, nothing changed: {}", config_.loop_id, r.what, r.error);
    reject(RejectReason::not_permitted, r.seq, r.what + " refused, nothing changed: " + r.error, false);
    return;
  }
  // Between two intervals: the new design continues the history (bumpless; the next move's
  // rate limit counts from the input the plant reports).
  if (!reanchor_) next->continue_from(*active_);
  std::swap(full_, r.full);
  std::swap(reduced_, r.reduced);
  certificates_.swap(r.certificates);
  std::swap(surface_certificate_, r.surface);
  if (config_.solver_mode == qp::SolverMode::audit) audits_.swap(r.audits);
  active_ = next;
  ++design_generation_;
  config_.design = r.design;
  ++status_.weights_applied;
  spdlog::info("loop {}: {} swapped in", config_.loop_id, r.what);
}

std::uint32_t LoopRuntime::bad_outputs(const MeasurementSample& m, RejectReason* reason, std::string* why) const {
  const config::MeasurementRange& range = config_.measurement_range;
  std::uint32_t bad = 0;
  for (int o = 0; o < ny_; ++o) {
    const double v = m.y[static_cast<std::size_t>(o)];
    const bool nonfinite = !std::isfinite(v);
    if (!nonfinite && v >= range.y_min(o) && v <= range.y_max(o)) continue;
    if (bad == 0 && why) {  // the first bad output says why (the refusal path only: it allocates)
      *reason = nonfinite ? RejectReason::nonfinite : RejectReason::out_of_range;
      const std::string name = static_cast<std::size_t>(o) < config_.output_names.size()
                                   ? " (" + config_.output_names[static_cast<std::size_t>(o)] + ")"
                                   : std::string();
      *why = nonfinite ? "carries a NaN or infinite value in y[" + std::to_string(o) + "]" + name
                       : range_violation("y", m.y, range.y_min, range.y_max, config_.output_names);
    }
    bad |= 1u << o;
  }
  return bad;
}

std::uint32_t LoopRuntime::outputs_out_after(std::uint32_t bad) const {
  std::uint32_t out = bad;
  for (int o = 0; o < ny_; ++o) {
    const std::uint32_t bit = 1u << o;
    if ((outputs_out_ & bit) && !(bad & bit) &&
        good_run_[static_cast<std::size_t>(o)] + 1 < config_.output_service.return_after)
      out |= bit;
  }
  return out;
}

LoopController& LoopRuntime::take_outputs(std::uint32_t bad, std::uint32_t out) {
  for (int o = 0; o < ny_; ++o) {
    const std::uint32_t bit = 1u << o;
    const auto i = static_cast<std::size_t>(o);
    if (bad & bit) {
      // The sensor is out: the history holds its last value. Bounded, where the model's own
      // prediction would be the ARMarkov free run, which need not be (its mu - 1 extra poles).
      y_(o) = y_used_(o);
      good_run_[i] = 0;
      if (!(outputs_out_ & bit)) {
        ++status_.output_out_events[i];
        spdlog::warn("loop {}: output {} out of service (bad measurement at seq {}); the others keep controlling",
                     config_.loop_id, o + 1, last_seq_);
      }
    } else if (outputs_out_ & bit) {
      ++good_run_[i];
      if (!(out & bit)) {
        good_run_[i] = 0;
        spdlog::info("loop {}: output {} back in service after {} good samples", config_.loop_id, o + 1,
                     config_.output_service.return_after);
      }
    }
    if (out & bit) ++status_.output_out_samples[i];
  }
  y_used_ = y_;
  outputs_out_ = out;
  LoopController* next = design_for(out);  // exists: on_measurement checked before accepting
  // Switching designs at this interval boundary: the new one continues the same history.
  if (next != active_) {
    if (!reanchor_) next->continue_from(*active_);
    ++design_generation_;
  }
  active_ = next;
  return *active_;
}

Validation LoopRuntime::apply_limits(const MoveLimits& operator_limits, std::uint32_t inputs_out, const Vector& y_min,
                                     const Vector& y_max) {
  MoveLimits limits = operator_limits;
  for (int j = 0; j < nu_; ++j)
    if ((inputs_out >> j) & 1u) limits.du_min(j) = limits.du_max(j) = 0.0;  // held: its moves fixed at zero
  if (auto e = full_->update_limits(limits, y_min, y_max)) return e;
  for (auto& r : reduced_)  // the same problems with fewer objective rows: the same limits fit
    if (auto e = r.controller->update_limits(limits, y_min, y_max)) return "a reduced design: " + *e;
  return std::nullopt;
}

const Vector& LoopRuntime::reference_for(std::uint64_t seq) {
  if (trajectory_steps_ == 0) return setpoint_;
  if (trajectory_base_seq_ == 0 || seq < trajectory_base_seq_) trajectory_base_seq_ = seq;
  // Measurement seq counts sampling intervals: the sample k0 + j reads rows j, j + 1, ...
  const std::uint64_t offset = seq - trajectory_base_seq_;
  const std::uint64_t last = trajectory_steps_ - 1;
  const Eigen::Index steps = full_->reference_steps();
  for (Eigen::Index t = 0; t < steps; ++t) {
    const std::uint64_t row = std::min<std::uint64_t>(offset + static_cast<std::uint64_t>(t), last);
    for (int i = 0; i < ny_; ++i)
      preview_(t * ny_ + i) = trajectory_[row * static_cast<std::uint64_t>(ny_) + static_cast<std::uint64_t>(i)];
  }
  setpoint_ = preview_.head(ny_);
  if (offset >= last) trajectory_steps_ = 0;  // used up: its last row is the constant setpoint_ from now on
  return preview_;
}

bool LoopRuntime::on_supervisor_lost(std::uint64_t writer, bool every_writer_lost, std::int64_t /*now_ns*/) {
  if (tuning_writer_ == 0 || !(writer == tuning_writer_ || every_writer_lost)) return false;
  tuning_writer_ = 0;
  const std::size_t n = full_->controllers();
  const double alpha_before = alpha_;
  switch (config_.supervisor.on_liveliness_lost) {
    case config::SupervisorLostAction::keep: break;
    case config::SupervisorLostAction::failsafe:
      // alpha 0 or 1 selects one controller; a blend was certified at configuration time.
      // A frozen-certified blend ramps there; a blend it cannot ramp from goes at once (the
      // fail-safe controller is the safe one).
      if (n == 3 && !command_blend(true, 0, 2, 1.0, 0.0)) {
        surface_ = true;
        alpha1_ = alpha1_target_ = 0.0;
        alpha_ = alpha_target_ = 1.0;  // the fail-safe weight: controller 2 alone
      } else if (n == 2) {
        command_blend(false, 0, 1, config_.supervisor.failsafe_alpha, 0.0);
      }
      break;
    case config::SupervisorLostAction::hold:
      supervisor_hold_ = true;
      if (state_ == LoopState::running) set_state(LoopState::holding);
      reanchor_ = true;
      break;
  }
  last_error_ = "supervisor '" + requester_ + "' lost (Tuning writer liveliness); policy " +
                to_string(config_.supervisor.on_liveliness_lost) + ": alpha " + std::to_string(alpha_before) + " -> " +
                std::to_string(alpha_) + (supervisor_hold_ ? ", holding" : "");
  spdlog::warn("loop {}: {}", config_.loop_id, last_error_);
  if (config_.supervisor.on_liveliness_lost != config::SupervisorLostAction::keep) requester_ = "liveliness-policy";
  return true;
}

bool LoopRuntime::on_tick(std::int64_t now_ns) {
  poll_redesign();
  if (state_ != LoopState::running) return false;
  const std::int64_t limit = (static_cast<std::int64_t>(config_.timeouts.hold_after_missing) + 1) * ts_ns_;
  if (now_ns - last_accept_ns_ > limit) {
    set_state(LoopState::holding);
    reanchor_ = true;
    last_error_ = "no measurement for " + std::to_string(static_cast<double>(now_ns - last_accept_ns_) * 1e-9) + " s";
    return true;
  }
  return false;
}

// Field by field from the runtime's own figures: runs alike in shape, each copying other fields (no shared logic).
const StatusSample& LoopRuntime::status(std::int64_t now_ns) {
  ++status_.seq;
  ++status_.heartbeat;
  status_.source_stamp_ns = now_ns;
  status_.state = state_;
  status_.counters = counters_;
  status_.last_reject_reason = last_reason_;
  status_.last_reject_seq = last_reject_seq_;
  status_.last_error = last_error_;
  status_.refused_writer = refused_writer_;
  status_.move_writer_conflict = move_writer_conflict_;
  status_.plant_writers = plant_writers_;
  status_.alpha = alpha_;
  status_.alpha1 = surface_ ? alpha1_ : 0.0;
  status_.controller_low = surface_ ? 0 : low_;
  status_.controller_high = surface_ ? 2 : high_;
  const std::uint32_t a = surface_ ? 0 : low_, b = surface_ ? 1 : high_;
  if (const PairCertificate* pc = certificate_of(a, b)) {
    status_.certificate = (a > b) ? swapped(pc->certificate) : pc->certificate;
  }
  const PairCertificate* blend = blend_certificate(surface_, low_, high_);
  status_.certificate_level = blend ? blend->level() : CertificateLevel::none;
  status_.certificate_rho = status_.certificate_level == CertificateLevel::none ? 0.0 : blend->stability.rho;
  RunningMetrics& mt = status_.metrics;
  mt.steps = solve_count_;
  if (solve_count_ > 0) {
    const double n = static_cast<double>(solve_count_);
    mt.mean_solve_time_us = solve_sum_us_ / n;
    mt.max_solve_time_us = solve_max_us_;
    mt.mean_cost = cost_sum_ / n;
    mt.mean_abs_tracking_error = abs_error_sum_ / n;
    const std::size_t w = std::min(solve_count_, metric_window);
    std::copy(solve_us_.begin(), solve_us_.begin() + static_cast<std::ptrdiff_t>(w), sort_scratch_.begin());
    const std::size_t idx = std::min(w - 1, static_cast<std::size_t>(std::ceil(0.99 * static_cast<double>(w))) - 1);
    std::nth_element(sort_scratch_.begin(), sort_scratch_.begin() + static_cast<std::ptrdiff_t>(idx),
                     sort_scratch_.begin() + static_cast<std::ptrdiff_t>(w));
    mt.p99_solve_time_us = sort_scratch_[idx];
  }
  mt.prediction_residual = std::sqrt(recent_residual_sq_);
  mt.saturation = recent_saturation_;
  status_.outputs_out_of_service = outputs_out_;
  status_.inputs_out_of_service = inputs_out_;
  return status_;
}

std::string describe(RejectReason reason, std::uint64_t seq, const std::string& why) {
  return std::string("rejected seq ") + std::to_string(seq) + " (" + to_string(reason) + "): " + why;
}

void LoopRuntime::plan_prefetch(PrefetchPlan& plan) const {
  plan.add(this, sizeof(*this), 8 * cache_line);
  // The per-sample scalars, declared together from max_age_ns_ to counters_ (loop_runtime.hpp).
  const char* first = reinterpret_cast<const char*>(&max_age_ns_);
  plan.add(first, static_cast<std::size_t>(reinterpret_cast<const char*>(&counters_ + 1) - first), 12 * cache_line);
  plan.add(&move_, sizeof(move_));
  plan.add(move_.du.data(), move_.du.size() * sizeof(double), cache_line);
  plan.add(move_.u.data(), move_.u.size() * sizeof(double), cache_line);
  for (const auto* v : {&setpoint_, &y_, &y_used_, &u_prev_, &du_, &u_}) plan.add_data(*v, cache_line);
  plan.add(&active_, sizeof(active_));
  if (active_) active_->plan_prefetch(plan);
}

}  // namespace armpc::runtime
