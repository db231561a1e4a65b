// Plain C++ mirrors of the wire types in idl/armpc.idl. The runtime, the clients and the
// tests work with these; only service/dds (convert.hpp) knows the generated C types, so
// nothing here includes a DDS header.
//
// Field meanings are documented once, in idl/armpc.idl. Vectors and strings are reused
// across samples by the converters (assign, not reallocate), so keeping one sample object
// per reader keeps the hot path free of heap growth once it has seen the largest sample.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "config/identifier.hpp"
#include "core/enum_names.hpp"
#include "core/qp/solve_outcome.hpp"
#include "core/control/certificate_level.hpp"

namespace armpc {

// Longest loop id and requester name the wire carries (bounded strings in the IDL); their
// syntax is config::is_identifier.
inline constexpr std::size_t loop_id_max_length = config::identifier_max_length;
inline constexpr std::size_t name_max_length = config::identifier_max_length;
// At most three controllers take part in one move (two blended plus the fail-safe).
inline constexpr std::size_t max_controllers_per_move = 3;
// Outputs and inputs Status accounts for one by one (config::max_signals, the IDL's arrays).
inline constexpr std::size_t max_service_signals = 16;

// Tuning and Setpoint writers number their samples max(highest seq on the topic + 1, the clock
// in us), so that a restarted writer is newer than its last run. A seq more than a window of
// that clock ahead of now is implausible (LoopConfig::seq_window): refused by the service, and
// ignored by a client reading the topic's history for its next seq. The window is counted from
// the clock, not from the applied seq, so a run of samples cannot ratchet it forward.
inline constexpr double default_command_seq_window_s = 600.0;
inline std::uint64_t command_seq_ceiling(std::int64_t now_ns, double window_s) {
  const std::uint64_t now_us = now_ns > 0 ? static_cast<std::uint64_t>(now_ns / 1000) : 0;
  return now_us + static_cast<std::uint64_t>(window_s * 1e6);
}
inline std::uint64_t next_command_seq(std::uint64_t highest_on_topic, std::int64_t now_ns) {
  const std::uint64_t now_us = now_ns > 0 ? static_cast<std::uint64_t>(now_ns / 1000) : 0;
  return highest_on_topic + 1 > now_us ? highest_on_topic + 1 : now_us;
}

enum class Quality : std::uint8_t { good, uncertain, bad };

enum class LoopState : std::uint8_t { waiting, running, holding, faulted };

enum class SolverPath : std::uint8_t { none, unconstrained, shortcut, active_set, ipopt, nlopt, clip };

enum class SolverStatus : std::uint8_t {
  solved,
  solved_inaccurate,
  infeasible,
  iteration_limit,
  time_limit,
  numerical_error,
  invalid_input,
  fallback,
};

enum class RejectReason : std::uint8_t {
  none,
  dimension,
  nonfinite,
  duplicate,
  reordered,
  stale,
  unknown_loop,
  bad_alpha,
  bad_controller,
  bad_quality,
  not_permitted,
  out_of_range,  ///< finite, but outside the loop's measurement_range (sensor span, actuator travel)
  seq_jump,      ///< seq beyond the loop's plausibility window (LoopConfig::seq_window)
};

// One name table per enum (core/enum_names.hpp): lower-case words, hyphenated ("active-set",
// "bad-alpha"), as logs, the monitor, /metrics and files print them.
inline constexpr std::array<EnumName<Quality>, 3> kQualityNames{
    {{Quality::good, "good"}, {Quality::uncertain, "uncertain"}, {Quality::bad, "bad"}}};
inline constexpr std::array<EnumName<LoopState>, 4> kLoopStateNames{{{LoopState::waiting, "waiting"},
                                                                     {LoopState::running, "running"},
                                                                     {LoopState::holding, "holding"},
                                                                     {LoopState::faulted, "faulted"}}};
// The solver stages' paths spelled as the stages (qp::kStageNames), after the two that are no
// stage; a whole solve's outcomes numbered and spelled as qp::SolveStatus's first eight.
static_assert(static_cast<int>(SolverPath::shortcut) == 2 + static_cast<int>(qp::Stage::shortcut) &&
              static_cast<int>(SolverPath::clip) == 2 + static_cast<int>(qp::Stage::clip));
static_assert(static_cast<int>(SolverStatus::fallback) == static_cast<int>(qp::SolveStatus::fallback));
inline constexpr std::array<EnumName<SolverPath>, 7> kSolverPathNames = mirrored_names(
    qp::kStageNames,
    std::array<EnumName<SolverPath>, 7>{{{SolverPath::none, "none"}, {SolverPath::unconstrained, "unconstrained"}}}, 2);
inline constexpr std::array<EnumName<SolverStatus>, 8> kSolverStatusNames =
    mirrored_names(qp::kSolveStatusNames, std::array<EnumName<SolverStatus>, 8>{}, 0);
inline constexpr std::array<EnumName<RejectReason>, 13> kRejectReasonNames{{
    {RejectReason::none, "none"},
    {RejectReason::dimension, "dimension"},
    {RejectReason::nonfinite, "nonfinite"},
    {RejectReason::duplicate, "duplicate"},
    {RejectReason::reordered, "reordered"},
    {RejectReason::stale, "stale"},
    {RejectReason::unknown_loop, "unknown-loop"},
    {RejectReason::bad_alpha, "bad-alpha"},
    {RejectReason::bad_controller, "bad-controller"},
    {RejectReason::bad_quality, "bad-quality"},
    {RejectReason::not_permitted, "not-permitted"},
    {RejectReason::out_of_range, "out-of-range"},
    {RejectReason::seq_jump, "seq-jump"},
}};

// A value outside its table (a cast from a foreign number) is "unknown".
constexpr const char* to_string(Quality q) noexcept { return name_in(kQualityNames, q, "unknown"); }
constexpr const char* to_string(LoopState s) noexcept { return name_in(kLoopStateNames, s, "unknown"); }
constexpr const char* to_string(SolverPath p) noexcept { return name_in(kSolverPathNames, p, "unknown"); }
constexpr const char* to_string(SolverStatus s) noexcept { return name_in(kSolverStatusNames, s, "unknown"); }
constexpr const char* to_string(RejectReason r) noexcept { return name_in(kRejectReasonNames, r, "unknown"); }

struct MeasurementSample {
  std::string loop_id;
  std::uint64_t seq = 0;
  std::int64_t source_stamp_ns = 0;
  std::vector<double> y;
  std::vector<double> u_applied;
  std::vector<double> measured_disturbance;  // empty when the loop has none
  Quality quality = Quality::good;
};

struct SetpointSample {
  std::string loop_id;
  std::uint64_t seq = 0;
  std::int64_t source_stamp_ns = 0;
  std::vector<double> r;
  std::vector<double> r_trajectory;    // step-major, trajectory_steps * ny values
  std::uint32_t trajectory_steps = 0;  // 0: constant reference r
};

struct ControllerSolve {
  std::uint32_t controller = 0;
  SolverPath path = SolverPath::none;
  SolverStatus status = SolverStatus::solved;
  std::uint32_t iterations = 0;
  std::int64_t solve_time_ns = 0;
};

struct MoveSample {
  std::string loop_id;
  std::uint64_t seq = 0;  // the measurement this move answers
  std::int64_t source_stamp_ns = 0;
  std::int64_t measurement_stamp_ns = 0;
  std::vector<double> du;
  std::vector<double> u;
  double alpha = 0.0;
  double alpha1 = 0.0;
  std::vector<ControllerSolve> controllers;  // at most max_controllers_per_move
  std::int64_t total_solve_time_ns = 0;
  LoopState state = LoopState::waiting;
};

// An operator's change of a loop's limits (idl/armpc.idl, Limits): empty vectors leave that
// limit as it is.
struct LimitsSample {
  std::string loop_id;
  std::uint64_t seq = 0;
  std::int64_t source_stamp_ns = 0;
  std::string requester;
  std::vector<double> du_min, du_max, u_min, u_max, y_min, y_max;
  std::vector<bool> input_in_service;  ///< empty: unchanged; else nu entries, false: held
  std::uint32_t weights_controller = 0;
  std::vector<double> move_weight, output_weight;  ///< empty: unchanged; else nu / ny entries
};

struct TuningSample {
  std::string loop_id;
  std::uint64_t seq = 0;
  std::int64_t source_stamp_ns = 0;
  std::string requester;
  double alpha = 0.0;
  std::uint32_t controller_low = 0;
  std::uint32_t controller_high = 1;
  bool surface = false;
  double alpha1 = 0.0;
  bool hold = false;
};

// One counter per RejectReason (but none), in the enumeration's order.
struct RejectCounters {
  std::uint64_t dimension = 0, nonfinite = 0, duplicate = 0, reordered = 0, stale = 0, unknown_loop = 0;
  std::uint64_t bad_alpha = 0, bad_controller = 0, bad_quality = 0, not_permitted = 0, out_of_range = 0;
  std::uint64_t seq_jump = 0;
  /// Every refusal, whatever its reason: a client sees its sample refused when this grows.
  std::uint64_t total() const {
    return dimension + nonfinite + duplicate + reordered + stale + unknown_loop + bad_alpha + bad_controller +
           bad_quality + not_permitted + out_of_range + seq_jump;
  }
};

struct StatusCounters {
  std::uint64_t accepted = 0;
  std::uint64_t answered = 0;
  RejectCounters rejected;
  std::uint64_t tunings_applied = 0;
  std::uint64_t setpoints_applied = 0;
  std::uint64_t solver_fallbacks = 0;
  std::uint64_t deadline_missed = 0;
  std::uint64_t samples_lost = 0;
  std::uint64_t solver_audits = 0;               ///< solver.mode audit: intervals Ipopt re-solved
  std::uint64_t solver_audit_disagreements = 0;  ///< ... whose move differed beyond tolerance
  std::uint64_t limits_applied = 0;              ///< Limits samples applied (live limit changes)
};

// Lemma 11.1 certificate; index 0 is the controller at alpha = 0, index 1 the one at 1.
struct Certificate {
  bool certified = false;
  std::array<double, 2> norm_1{};
  std::array<double, 2> norm_2{};
  std::array<double, 2> norm_inf{};
  double max_spectral_radius = 0.0;
  double alpha_at_max_spectral_radius = 0.0;
  std::uint32_t alpha_grid_points = 0;
};

struct RunningMetrics {
  std::uint64_t steps = 0;
  double mean_solve_time_us = 0.0;
  double max_solve_time_us = 0.0;
  double p99_solve_time_us = 0.0;
  double mean_cost = 0.0;
  double mean_abs_tracking_error = 0.0;
  double prediction_residual = 0.0;  // recent RMS of y(k) - y(k|k-1), output units (supervision)
  double saturation = 0.0;           // recent share of intervals with an input on a limit, 0..1
};

struct StatusSample {
  std::string loop_id;
  std::uint64_t seq = 0;
  std::int64_t source_stamp_ns = 0;
  std::uint64_t heartbeat = 0;
  LoopState state = LoopState::waiting;
  StatusCounters counters;
  RejectReason last_reject_reason = RejectReason::none;
  std::uint64_t last_reject_seq = 0;
  std::string last_error;
  std::string refused_writer;  // at most name_max_length characters
  bool move_writer_conflict = false;
  std::uint32_t plant_writers = 0;  // matched Measurement writers naming this loop (idl/armpc.idl)
  double alpha = 0.0;
  double alpha1 = 0.0;
  std::uint32_t controller_low = 0;
  std::uint32_t controller_high = 1;
  Certificate certificate;
  RunningMetrics metrics;
  CertificateLevel certificate_level = CertificateLevel::none;
  double certificate_rho = 0.0;  // 0 when the level is none
  // Variables in and out of service, live weights (idl/armpc.idl, the block at the end of Status).
  std::uint32_t outputs_out_of_service = 0;  // bit i: output i + 1 out of the objective
  std::uint32_t inputs_out_of_service = 0;   // bit j: input j + 1 held by an operator
  std::array<std::uint64_t, max_service_signals> output_out_events{};
  std::array<std::uint64_t, max_service_signals> output_out_samples{};
  std::array<std::uint64_t, max_service_signals> input_out_events{};
  std::uint64_t weights_applied = 0;
  std::uint64_t weights_refused = 0;
};

// ---- Trend: the operator's live view of a loop (idl/armpc.idl, Trend) ----
struct TrendSample {
  std::string loop_id;
  std::uint64_t seq = 0;  // per loop, +1 per Trend sample
  std::int64_t source_stamp_ns = 0;
  std::uint64_t k = 0;     // seq of the measurement and Move of the interval
  std::vector<double> r;   // ny
  std::vector<double> y;   // ny
  std::vector<double> u;   // nu
  std::vector<double> du;  // nu
  double alpha = 0.0;
  double alpha1 = 0.0;
  std::vector<ControllerSolve> controllers;  // at most max_controllers_per_move
  LoopState state = LoopState::waiting;
};

struct PerformanceSample {
  std::string loop_id;
  std::uint64_t seq = 0;
  std::int64_t source_stamp_ns = 0;
  std::uint64_t k = 0;
  std::uint32_t window = 0;
  std::vector<double> harris_index;       // ny
  std::vector<double> harris_half_width;  // ny
  bool harris_multivariable =
      false;  // the multivariable index below is computed (ny > 1, window >= ny x the per-output minimum)
  double harris_multivariable_index = 0.0;
  double var_y = 0.0, var_du = 0.0;
  double lqg_log_distance = 0.0, lqg_variance_ratio = 0.0;
  bool predicted = false;
  double predicted_var_y = 0.0, predicted_var_du = 0.0;
  bool model_mismatch = false;
};

}  // namespace armpc
