// One loop's life (docs/design.md section 6), free of DDS: validate a sample at the edge, step the
// controllers, and say what happened as a MoveSample or a StatusSample. The DDS layer
// (runtime/service.hpp) only moves these samples on and off the wire, so everything here is
// unit-testable without a network.
//
// Life of a loop:
//   waiting  --first valid measurement-->  running   (LoopController::reset on it, then step)
//   running  --no accepted measurement for hold_after_missing intervals, a seq gap,
//              hold_after_missing consecutive rejected samples, or Tuning.hold-->  holding
//   holding  --valid measurement (and no supervisor hold)-->  running, re-anchored: reset on the
//              applied input and the current output before the step, so the first move is bumpless
//   faulted  when the loop cannot go on (its configuration failed at start-up); it answers nothing
//
// Contract kept by on_measurement():
//   - accepted (Outcome::move): exactly one MoveSample carrying the measurement's seq;
//   - rejected (Outcome::rejected): no controller state, sequence number or reference changes,
//     the reject counter of the reason is incremented and status() says why (reason, seq, text).
// A loop under a supervisor-ordered hold still answers every accepted measurement, with a Move
// that holds the input (du = 0, u = u_applied, state holding, solver path none): no new control
// action, yet no plant waits for an answer that never comes.
//
// Variables in and out of service: a bad output of a loop with several leaves the objective
// (a reduced design precomputed at setup takes over the same history) instead of the sample
// being refused, and returns after output_service.return_after good samples; an operator's
// Limits sample takes an input out (held, its moves zero). A Limits sample with new weights is
// designed and certified off the sampling thread and swapped in at the next measurement or tick.
//
// Tuning and Setpoint samples are applied when they are handed in, which is between two steps
// (the caller never steps a loop concurrently): an interval boundary, atomically. The last by seq
// wins: a sample whose seq is not above the last applied one of its topic is rejected (duplicate
// when equal, reordered when lower), whoever wrote it; so is one whose seq lies beyond the
// topic's plausibility window (seq-jump, LoopConfig::seq_window), which would otherwise lock
// out every later sample.
#pragma once

#include <array>
#include <cstdint>
#include <future>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "config/loop_config.hpp"
#include "core/control/certificate.hpp"
#include "core/control/loop_controller.hpp"
#include "wire/messages.hpp"

namespace armpc::runtime {

class CertificateCache;

enum class Outcome : std::uint8_t {
  move,      ///< accepted: move() holds the answer
  rejected,  ///< refused: status() says why
  applied,   ///< (tuning, setpoint) accepted and in force from the next step
};

/// A certificate of one unordered controller pair (or, with `surface`, of the three
/// controllers' tuning surface), computed at configuration time.
struct PairCertificate {
  std::uint32_t low = 0, high = 1;
  bool surface = false;
  Certificate certificate;   ///< index 0 is `low`, 1 is `high` (wire summary)
  BlendStability stability;  ///< level (switching, frozen, none), rho, method, alpha rate limit
  std::string error;         ///< non-empty when the certificate could not be computed
  CertificateLevel level() const { return error.empty() ? stability.level : CertificateLevel::none; }
};

class LoopRuntime {
 public:
  /// Setup: designs the controllers (LoopController) and certifies every controller pair
  /// (certify_alpha_pair) and, with three, the tuning surface (certify_blend). Throws
  /// config::ConfigError (naming the loop's file:line and key) when the configured alpha blends
  /// controllers whose certificate is weaker than certification.require. With a `cache`, loops
  /// whose closed loops and certificate options are equal share one computation (thread-safe).
  explicit LoopRuntime(const config::LoopConfig& config, CertificateCache* cache = nullptr);

  const std::string& loop_id() const { return config_.loop_id; }
  const config::LoopConfig& config() const { return config_; }
  double sample_time() const { return config_.sample_time; }
  /// Sample age limit in ns (timeouts.max_sample_age, default 2 Ts).
  std::int64_t max_sample_age_ns() const { return max_age_ns_; }
  LoopState state() const { return state_; }
  const LoopController& controller() const { return *full_; }
  const std::vector<PairCertificate>& certificates() const { return certificates_; }
  /// Three controllers: the certificate of the whole tuning surface (surface = true).
  const std::optional<PairCertificate>& surface_certificate() const { return surface_certificate_; }
  /// Largest |alpha(k+1) - alpha(k)| per sample of the blend in force: 1 unless the loop
  /// requires `frozen` and its pair is certified `frozen` only, when alpha ramps toward an
  /// ordered value at the certificate's slowly-varying rate limit (alpha_target()).
  double alpha_rate_limit() const;
  double alpha_target() const { return alpha_target_; }

  /// One measurement arriving at `now_ns` (DDS clock, the plant's source stamps use the same one).
  /// No heap allocation once the sample sizes have been seen.
  /// `writer` identifies the sample's writer (the DDS publication handle; 0 when unknown) and
  /// `writer_plant` the plant name it gives (USER_DATA of its writer; empty when none). A loop
  /// with a configured `plant` refuses (not-permitted) every writer that does not give that
  /// name. seq is a per-writer counter: a new writer (a restarted plant) starts a new sequence,
  /// accepted when the loop is not running or the previous writer has been silent for
  /// hold_after_missing intervals (then re-anchored); while another writer feeds a running
  /// loop it is refused (not-permitted). A refused writer's handle is refused_writer_handle().
  /// A seq beyond seq_window ahead of the last accepted one is refused (seq-jump), unless
  /// seq_window.resync consecutive ones continue each other. A writer's first accepted seq s
  /// counts s - 1 samples lost (when s - 1 is within the window).
  Outcome on_measurement(const MeasurementSample& m, std::int64_t now_ns, std::uint64_t writer = 0,
                         std::string_view writer_plant = {});
  /// Handle of the last Measurement writer refused as not-permitted (0: none yet).
  std::uint64_t refused_writer_handle() const { return refused_writer_handle_; }
  /// How Status names that writer (GUID, plant name: at most name_max_length characters).
  void note_refused_writer(const std::string& identity);
  /// Another service writes Moves for this loop (solo services, runtime/service.hpp): Status
  /// says so (move_writer_conflict, and `why` in last_error when not empty).
  void set_move_writer_conflict(bool conflict, const std::string& why);
  bool move_writer_conflict() const { return move_writer_conflict_; }
  /// Measurement writers naming this loop that the service's reader has matched (Status.plant_writers).
  void set_plant_writers(std::uint32_t n) { plant_writers_ = n; }
  std::uint32_t plant_writers() const { return plant_writers_; }
  /// `writer`: the Tuning's DDS publication handle (0 when unknown); the writer of the last
  /// applied Tuning is the loop's supervisor for on_supervisor_lost().
  Outcome on_tuning(const TuningSample& t, std::int64_t now_ns, std::uint64_t writer = 0);
  /// A Tuning writer was deleted (its supervisor ended normally, e.g. after `armpc-supervisor
  /// set`): when it is the loop's supervisor the loop has none any more, without a loss. The
  /// applied tuning stays. Returns true when it was the loop's supervisor.
  bool on_supervisor_ended(std::uint64_t writer);
  /// A Tuning writer lost its DDS liveliness. When it is the loop's supervisor (or
  /// `every_writer_lost`: no Tuning writer is alive any more), the loop applies its
  /// supervisor.on_liveliness_lost policy (keep / failsafe / hold) at this interval boundary,
  /// logs it with the supervisor's name and says so in last_error(). Returns true when it was
  /// the loop's supervisor (a Status should go out).
  bool on_supervisor_lost(std::uint64_t writer, bool every_writer_lost, std::int64_t now_ns);
  /// Writer of the last applied Tuning (0: none yet, or lost).
  std::uint64_t supervisor_writer() const { return tuning_writer_; }
  const std::string& requester() const { return requester_; }
  Outcome on_setpoint(const SetpointSample& s, std::int64_t now_ns);
  /// An operator's new limits (empty vectors: unchanged), applied from the next step when valid
  /// (last by seq; seq window seq_window.tuning); otherwise refused with the reason, nothing
  /// changed. Input limits must stay inside measurement_range's u_applied span.
  Outcome on_limits(const LimitsSample& s, std::int64_t now_ns);
  /// Time passing without samples: goes to holding when no measurement was accepted for
  /// hold_after_missing intervals while running. Returns true when the state changed.
  bool on_tick(std::int64_t now_ns);
  /// Measurement deadlines DDS reported missed since the last call (counted in Status).
  void add_deadline_missed(std::uint64_t n) { counters_.deadline_missed += n; }
  void add_samples_lost(std::uint64_t n) { counters_.samples_lost += n; }

  /// The answer to the last accepted measurement.
  const MoveSample& move() const { return move_; }
  /// Adds the lines the next on_measurement reads first (the worker's look-ahead, core/prefetch.hpp),
  /// valid while design_generation() stays the same.
  void plan_prefetch(PrefetchPlan& plan) const;
  /// Changes whenever the loop steps with another design (a swap, outputs out of service).
  std::uint64_t design_generation() const { return design_generation_; }
  /// solver.mode audit, called after the move was published (off the sampling path): when
  /// this interval is due, Ipopt re-solves each controller's last problem; the audits and the
  /// disagreements beyond solver.audit_tolerance are counted in Status, each disagreement
  /// logged with its problem. Does nothing in the other modes or after a held move.
  void audit_last_move();
  /// A fresh Status (next seq and heartbeat, stamped now_ns). Valid until the next call.
  const StatusSample& status(std::int64_t now_ns);
  /// What the next status() will say, without advancing seq/heartbeat.
  const StatusCounters& counters() const { return counters_; }
  RejectReason last_reject_reason() const { return last_reason_; }
  const std::string& last_error() const { return last_error_; }
  double alpha() const { return alpha_; }
  double alpha1() const { return alpha1_; }
  const Vector& setpoint() const { return setpoint_; }
  bool supervisor_hold() const { return supervisor_hold_; }
  /// Outputs out of the objective now (bit i: output i + 1): a bad value (NaN or infinite,
  /// outside measurement_range) takes one out, output_service.return_after consecutive good
  /// samples bring it back. Inputs an operator took out of service (Limits.input_in_service).
  std::uint32_t outputs_out_of_service() const { return outputs_out_; }
  std::uint32_t inputs_out_of_service() const { return inputs_out_; }
  /// A live weight change is being designed and certified (off the sampling thread).
  bool redesign_pending() const { return redesign_.valid(); }
  /// Blocks until that redesign is done and swaps it in (or refuses it): for tests and tools,
  /// never on a sampling thread (the service swaps at the next measurement or tick).
  void wait_for_redesign();
  /// The design in force (the full one, or a reduced one while outputs are out of service).
  const LoopController& active_controller() const { return *active_; }

 private:
  Outcome reject(RejectReason reason, std::uint64_t seq, const std::string& why, bool counts_as_missing);
  Outcome refuse_writer(std::uint64_t seq, std::uint64_t writer, const std::string& why);
  void count(RejectReason reason);
  /// Highest plausible measurement seq at now_ns (seq_window.measurement).
  std::uint64_t measurement_seq_ceiling(std::int64_t now_ns) const;
  void set_state(LoopState s) { state_ = s; }
  const PairCertificate* certificate_of(std::uint32_t a, std::uint32_t b) const;
  /// The certificate of a blend: the surface, or the pair (a, b).
  const PairCertificate* blend_certificate(bool surface, std::uint32_t a, std::uint32_t b) const;
  /// Whether the blend's certificate meets certification.require.
  bool blend_permitted(bool surface, std::uint32_t a, std::uint32_t b) const;
  /// Orders a blend: applied at once, or (frozen certificate) ramped from the current blend's
  /// position on the new pair. False when a ramp cannot start there (a different pair while
  /// the current blend mixes controllers).
  bool command_blend(bool surface, std::uint32_t low, std::uint32_t high, double alpha, double alpha1);
  /// One sample of the ramp toward the ordered blend (no allocation).
  void ramp_alpha();
  /// alpha / failsafe for LoopController::step from the active pair (or surface).
  void controller_weights(double& alpha, double& failsafe) const;
  // on_measurement's parts: validate -> step -> guard -> fill.
  /// What the edge found of an accepted sample.
  struct Admission {
    std::uint32_t bad = 0;          ///< outputs with a bad value (they leave the objective)
    std::uint32_t outputs_out = 0;  ///< the outputs out of service from this sample on
    bool new_writer = false;        ///< a new Measurement writer takes the loop over
    bool resync = false;            ///< the writer's seq really jumped (seq_window.resync)
  };
  std::optional<Outcome> refusal(const MeasurementSample& m, std::int64_t now_ns, std::uint64_t writer,
                                 std::string_view writer_plant, Admission& admitted);
  void check_measurement_range();
  void set_initial_blend(std::size_t n);
  void set_up_audits(std::size_t n);
  void check_configured_blends(std::size_t n);
  void size_loop_state();
  std::optional<Outcome> content_refusal(const MeasurementSample& m, Admission& admitted);
  std::optional<Outcome> origin_refusal(const MeasurementSample& m, std::int64_t now_ns, std::uint64_t writer,
                                        std::string_view writer_plant, Admission& admitted);
  void accept(const MeasurementSample& m, std::int64_t now_ns, std::uint64_t writer, const Admission& admitted);
  Outcome answer_holding(const MeasurementSample& m, std::int64_t now_ns);
  const LoopMove& step(LoopController& controller, std::uint64_t seq);
  /// outside: the guard replaced the move (du_, u_); clipped: beyond rounding; saturated: an
  /// input on one of its limits, or a controller steering u(k-1) back inside them.
  struct MoveGuard {
    bool outside = false, clipped = false, saturated = false;
  };
  MoveGuard guard(const LoopMove& mv);
  /// changed: the runtime's limit guard replaced the move (du_, u_); clipped: beyond rounding.
  void fill_move(const MeasurementSample& m, const LoopMove& mv, std::int64_t now_ns, std::int64_t solve_ns,
                 bool changed, bool clipped);
  void record_metrics(std::int64_t solve_ns, const Vector& prediction_error, bool saturated);
  /// The reference step() gets for the measurement with this seq: setpoint_, or with a
  /// trajectory in force the preview r(k+1..k+N) from it (rows past its end hold the last one).
  /// No allocation.
  const Vector& reference_for(std::uint64_t seq);

  // Outputs in and out of service: one precomputed reduced design per set of outputs out.
  struct ReducedDesign {
    std::uint32_t outputs_out = 0;
    std::unique_ptr<LoopController> controller;
  };
  static std::vector<ReducedDesign> reduced_designs(const LoopController& full, const std::string& loop_id);
  /// The design for the outputs in `out` out of service (nullptr: none precomputed).
  LoopController* design_for(std::uint32_t outputs_out);
  /// Outputs of `m` that cannot be used (the first one's problem in `why`, when asked).
  std::uint32_t bad_outputs(const MeasurementSample& m, RejectReason* reason, std::string* why) const;
  /// Outputs out of service at this sample, given its bad ones (no state changes).
  std::uint32_t outputs_out_after(std::uint32_t bad) const;
  /// An accepted sample: counts and the good-sample runs; y_ holds the last value used in
  /// place of each bad output. Returns the design to step.
  LoopController& take_outputs(std::uint32_t bad, std::uint32_t out);
  // A live weight change: designed and certified off the sampling thread (redesign()), swapped
  // in between intervals (swap_design()) when its certificate meets certification.require.
  struct Redesign {
    std::uint64_t seq = 0;
    std::string what;  // "weights seq N from R: controller 'id' ..." for the log and Status
    LoopDesign design;
    std::unique_ptr<LoopController> full;
    std::vector<ReducedDesign> reduced;
    std::vector<PairCertificate> certificates;
    std::optional<PairCertificate> surface;
    std::vector<qp::MoveAudit> audits;
    std::string error;  // non-empty: the design or its certificate failed
  };
  static Redesign redesign(config::LoopConfig config, Redesign r);
  Outcome on_weights(const LimitsSample& s, const std::string& what, std::int64_t now_ns);
  /// The finished redesign, if any: swapped in, or refused with the reason (nothing changed).
  void poll_redesign();
  void swap_design(Redesign& r);
  /// The operator's limits with the inputs out of service held (du = 0), into every design.
  Validation apply_limits(const MoveLimits& operator_limits, std::uint32_t inputs_out, const Vector& y_min,
                          const Vector& y_max);

  config::LoopConfig config_;
  std::unique_ptr<LoopController> full_;  // the full design (a weight change swaps it)
  std::vector<PairCertificate> certificates_;
  std::optional<PairCertificate> surface_certificate_;
  int ny_ = 0, nu_ = 0, nd_ = 0;  // nd_: measured disturbances (feed-forward) of the model
  std::int64_t max_age_ns_ = 0;
  std::int64_t ts_ns_ = 0;

  LoopState state_ = LoopState::waiting;
  bool supervisor_hold_ = false;
  bool reanchor_ = true;        // reset the controller on the next accepted measurement
  std::uint64_t last_seq_ = 0;  // last accepted measurement seq
  std::uint64_t writer_ = 0;    // writer of the last accepted measurement
  std::uint64_t jump_seq_ = 0;  // last seq refused as a jump, and how many consecutive ones led to it
  int jump_run_ = 0;
  std::uint64_t tuning_seq_ = 0;     // last applied tuning seq
  std::uint64_t tuning_writer_ = 0;  // writer of the last applied tuning (the supervisor)
  std::uint64_t setpoint_seq_ = 0;
  std::uint64_t limits_seq_ = 0;
  std::int64_t last_accept_ns_ = 0;
  int consecutive_bad_ = 0;

  double alpha_ = 0.0, alpha1_ = 0.0;
  double alpha_target_ = 0.0, alpha1_target_ = 0.0;  // where a rate-limited ramp goes
  std::uint32_t low_ = 0, high_ = 1;
  bool surface_ = false;
  std::string requester_;
  Vector setpoint_;
  // Setpoint preview (reference_preview): the trajectory in force, step-major as on the wire,
  // row i the reference at k0 + 1 + i, k0 the first measurement taken after it was applied
  // (its seq in trajectory_base_seq_; 0 until then). Empty: the constant setpoint_.
  std::vector<double> trajectory_;
  std::uint32_t trajectory_steps_ = 0;
  std::uint64_t trajectory_base_seq_ = 0;
  Vector preview_;  // reference_steps() ny, sized at setup

  Vector y_, u_prev_, du_, u_, d_;  // workspaces sized at setup (d_: the measured disturbances)
  Vector y_used_;                   // the outputs the last accepted sample stepped with
  StatusCounters counters_;
  RejectReason last_reason_ = RejectReason::none;
  std::uint64_t last_reject_seq_ = 0;
  std::string last_error_;
  std::uint64_t refused_writer_handle_ = 0;
  std::string refused_writer_;
  bool move_writer_conflict_ = false;
  std::uint32_t plant_writers_ = 0;

  // Running metrics: sums and a ring of the latest solve times for the p99.
  static constexpr std::size_t metric_window = 1024;
  std::array<double, metric_window> solve_us_{};
  std::array<double, metric_window> sort_scratch_{};
  std::size_t solve_count_ = 0;
  double solve_sum_us_ = 0.0, solve_max_us_ = 0.0, cost_sum_ = 0.0, abs_error_sum_ = 0.0;
  // Recent prediction residual (mean square) and saturation share for Status (idl/armpc.idl).
  static constexpr double recent_forgetting = 0.9;
  double recent_residual_sq_ = 0.0, recent_saturation_ = 0.0;

  MoveSample move_;
  // Its variables-in-service events and samples and its weight changes are counted in place.
  StatusSample status_;

  std::vector<ReducedDesign> reduced_;
  LoopController* active_ = nullptr;     // full_ or a reduced design
  std::uint64_t design_generation_ = 1;  // counts the changes of active_ (plan_prefetch)
  std::uint32_t outputs_out_ = 0, inputs_out_ = 0;
  std::array<int, max_service_signals> good_run_{};  // consecutive good samples of an output out
  MoveLimits operator_limits_;                       // as the configuration or the last Limits set them

  std::future<Redesign> redesign_;  // valid while a weight change is being designed

  std::vector<qp::MoveAudit> audits_;  // one per constrained controller in audit mode
  bool audit_pending_ = false;         // the last accepted measurement ran the controllers
};

/// Up to this many outputs a loop precomputes a design for every set of outputs out of service
/// (2^ny - 2 of them); beyond, one per single output out.
inline constexpr int max_outputs_every_reduced_set = 4;

/// Longest reference trajectory a Setpoint may carry (trajectory_steps): beyond the horizon only
/// the timing of later changes matters, and this bounds what one sample can make a loop store.
inline constexpr std::uint32_t max_trajectory_steps = 100000;

/// Text of a whole measurement-reject decision, for logs.
std::string describe(RejectReason reason, std::uint64_t seq, const std::string& why);

}  // namespace armpc::runtime
