#include "dds/convert.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "config/limits.hpp"

namespace armpc::dds {

namespace {

static_assert(sizeof(armpc_LoopId) == loop_id_max_length + 1,
              "messages.hpp and armpc.idl disagree on the loop id bound");
static_assert(sizeof(armpc_Name) == name_max_length + 1, "messages.hpp and armpc.idl disagree on the name bound");
static_assert(armpc_MAX_CONTROLLERS_PER_MOVE == max_controllers_per_move,
              "messages.hpp and armpc.idl disagree on controllers per move");
static_assert(armpc_MAX_TREND_SIGNALS == static_cast<unsigned>(config::max_signals),
              "config/limits.hpp and armpc.idl disagree on the signals a Trend carries");
static_assert(max_service_signals == static_cast<std::size_t>(config::max_signals) &&
                  sizeof(armpc_Status::output_out_events) / sizeof(armpc_Status::output_out_events[0]) ==
                      max_service_signals,
              "messages.hpp, config/limits.hpp and armpc.idl disagree on the signals Status accounts for");

template <std::size_t N>
void copy_bounded(const std::string& in, char (&out)[N], const char* field) {
  if (in.size() >= N) {
    throw ConversionError(std::string(field) + " is " + std::to_string(in.size()) +
                          " characters, the wire carries at most " + std::to_string(N - 1));
  }
  std::memcpy(out, in.data(), in.size());
  out[in.size()] = '\0';
}

template <std::size_t N>
void assign_bounded(const char (&in)[N], std::string& out) {
  // A conforming writer terminates within the bound; strnlen keeps a broken one from
  // running past it.
  out.assign(in, strnlen(in, N));
}

// The sequence points into the vector; _release = false tells Cyclone it owns nothing.
void borrow_sequence(const std::vector<double>& in, dds_sequence_double& out) {
  out._maximum = static_cast<uint32_t>(in.size());
  out._length = static_cast<uint32_t>(in.size());
  out._buffer = const_cast<double*>(in.data());
  out._release = false;
}

void assign_sequence(const dds_sequence_double& in, std::vector<double>& out) {
  if (in._length == 0 || in._buffer == nullptr) {
    out.clear();
    return;
  }
  out.assign(in._buffer, in._buffer + in._length);
}

const char* string_or_empty(const char* s) { return s == nullptr ? "" : s; }

// A Trend vector within the IDL bound (sequence<double, MAX_TREND_SIGNALS>).
void borrow_trend_signals(const std::vector<double>& in, dds_sequence_double& out, const char* field) {
  if (in.size() > armpc_MAX_TREND_SIGNALS)
    throw ConversionError(std::string(field) + " has " + std::to_string(in.size()) +
                          " entries, the wire carries at most " + std::to_string(armpc_MAX_TREND_SIGNALS));
  borrow_sequence(in, out);
}

// Received: at most the bound is taken, whatever a foreign writer sent.
void assign_trend_signals(const dds_sequence_double& in, std::vector<double>& out) {
  dds_sequence_double bounded = in;
  bounded._length = std::min<uint32_t>(in._length, armpc_MAX_TREND_SIGNALS);
  assign_sequence(bounded, out);
}

// A Move's or Trend's controllers fit the wire (sequence<ControllerSolve, 3>), before anything is written.
void check_controllers(const std::vector<ControllerSolve>& in, const char* field) {
  if (in.size() > max_controllers_per_move)
    throw ConversionError(std::string(field) + " has " + std::to_string(in.size()) +
                          " entries, the wire carries at most " + std::to_string(max_controllers_per_move));
}

// ControllerSolve differs in layout from its C counterpart: copied into `storage`, which the
// sequence then points into.
void borrow_controllers(const std::vector<ControllerSolve>& in,
                        std::array<armpc_ControllerSolve, max_controllers_per_move>& storage,
                        dds_sequence_armpc_ControllerSolve& out) {
  for (std::size_t i = 0; i < in.size(); ++i) {
    const ControllerSolve& c = in[i];
    storage[i] = armpc_ControllerSolve{c.controller, to_wire(c.path), to_wire(c.status), c.iterations, c.solve_time_ns};
  }
  out._maximum = static_cast<uint32_t>(storage.size());
  out._length = static_cast<uint32_t>(in.size());
  out._buffer = storage.data();
  out._release = false;
}

// The controllers of a Move or Trend, at most max_controllers_per_move of them.
void assign_controllers(const dds_sequence_armpc_ControllerSolve& in, std::vector<ControllerSolve>& out) {
  const std::size_t n = in._buffer == nullptr ? 0 : std::min<std::size_t>(in._length, max_controllers_per_move);
  out.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const armpc_ControllerSolve& c = in._buffer[i];
    out[i] = ControllerSolve{c.controller, from_wire(c.path), from_wire(c.status), c.iterations, c.solve_time_ns};
  }
}

}  // namespace

Quality from_wire(armpc_Quality q) noexcept {
  switch (q) {
    case armpc_QUALITY_GOOD: return Quality::good;
    case armpc_QUALITY_UNCERTAIN: return Quality::uncertain;
    case armpc_QUALITY_BAD: return Quality::bad;
  }
  return Quality::bad;
}

CertificateLevel from_wire(armpc_CertificateLevel l) noexcept {
  switch (l) {
    case armpc_CERTIFICATE_LEVEL_SWITCHING: return CertificateLevel::switching;
    case armpc_CERTIFICATE_LEVEL_FROZEN: return CertificateLevel::frozen;
    case armpc_CERTIFICATE_LEVEL_NONE: break;
  }
  return CertificateLevel::none;
}

armpc_CertificateLevel to_wire(CertificateLevel l) noexcept {
  switch (l) {
    case CertificateLevel::switching: return armpc_CERTIFICATE_LEVEL_SWITCHING;
    case CertificateLevel::frozen: return armpc_CERTIFICATE_LEVEL_FROZEN;
    case CertificateLevel::none: break;
  }
  return armpc_CERTIFICATE_LEVEL_NONE;
}

LoopState from_wire(armpc_LoopState s) noexcept {
  switch (s) {
    case armpc_LOOP_STATE_WAITING: return LoopState::waiting;
    case armpc_LOOP_STATE_RUNNING: return LoopState::running;
    case armpc_LOOP_STATE_HOLDING: return LoopState::holding;
    case armpc_LOOP_STATE_FAULTED: return LoopState::faulted;
  }
  return LoopState::faulted;
}

SolverPath from_wire(armpc_SolverPath p) noexcept {
  switch (p) {
    case armpc_SOLVER_PATH_NONE: return SolverPath::none;
    case armpc_SOLVER_PATH_UNCONSTRAINED: return SolverPath::unconstrained;
    case armpc_SOLVER_PATH_SHORTCUT: return SolverPath::shortcut;
    case armpc_SOLVER_PATH_ACTIVE_SET: return SolverPath::active_set;
    case armpc_SOLVER_PATH_IPOPT: return SolverPath::ipopt;
    case armpc_SOLVER_PATH_NLOPT: return SolverPath::nlopt;
    case armpc_SOLVER_PATH_CLIP: return SolverPath::clip;
  }
  return SolverPath::none;
}

SolverStatus from_wire(armpc_SolverStatus s) noexcept {
  switch (s) {
    case armpc_SOLVER_STATUS_SOLVED: return SolverStatus::solved;
    case armpc_SOLVER_STATUS_SOLVED_INACCURATE: return SolverStatus::solved_inaccurate;
    case armpc_SOLVER_STATUS_INFEASIBLE: return SolverStatus::infeasible;
    case armpc_SOLVER_STATUS_ITERATION_LIMIT: return SolverStatus::iteration_limit;
    case armpc_SOLVER_STATUS_TIME_LIMIT: return SolverStatus::time_limit;
    case armpc_SOLVER_STATUS_NUMERICAL_ERROR: return SolverStatus::numerical_error;
    case armpc_SOLVER_STATUS_INVALID_INPUT: return SolverStatus::invalid_input;
    case armpc_SOLVER_STATUS_FALLBACK: return SolverStatus::fallback;
  }
  return SolverStatus::invalid_input;
}

RejectReason from_wire(armpc_RejectReason r) noexcept {
  switch (r) {
    case armpc_REJECT_REASON_NONE: return RejectReason::none;
    case armpc_REJECT_REASON_DIMENSION: return RejectReason::dimension;
    case armpc_REJECT_REASON_NONFINITE: return RejectReason::nonfinite;
    case armpc_REJECT_REASON_DUPLICATE: return RejectReason::duplicate;
    case armpc_REJECT_REASON_REORDERED: return RejectReason::reordered;
    case armpc_REJECT_REASON_STALE: return RejectReason::stale;
    case armpc_REJECT_REASON_UNKNOWN_LOOP: return RejectReason::unknown_loop;
    case armpc_REJECT_REASON_BAD_ALPHA: return RejectReason::bad_alpha;
    case armpc_REJECT_REASON_BAD_CONTROLLER: return RejectReason::bad_controller;
    case armpc_REJECT_REASON_BAD_QUALITY: return RejectReason::bad_quality;
    case armpc_REJECT_REASON_NOT_PERMITTED: return RejectReason::not_permitted;
    case armpc_REJECT_REASON_OUT_OF_RANGE: return RejectReason::out_of_range;
    case armpc_REJECT_REASON_SEQ_JUMP: return RejectReason::seq_jump;
  }
  return RejectReason::none;
}

armpc_Quality to_wire(Quality q) noexcept {
  switch (q) {
    case Quality::good: return armpc_QUALITY_GOOD;
    case Quality::uncertain: return armpc_QUALITY_UNCERTAIN;
    case Quality::bad: return armpc_QUALITY_BAD;
  }
  return armpc_QUALITY_BAD;
}

armpc_LoopState to_wire(LoopState s) noexcept {
  switch (s) {
    case LoopState::waiting: return armpc_LOOP_STATE_WAITING;
    case LoopState::running: return armpc_LOOP_STATE_RUNNING;
    case LoopState::holding: return armpc_LOOP_STATE_HOLDING;
    case LoopState::faulted: return armpc_LOOP_STATE_FAULTED;
  }
  return armpc_LOOP_STATE_FAULTED;
}

armpc_SolverPath to_wire(SolverPath p) noexcept {
  switch (p) {
    case SolverPath::none: return armpc_SOLVER_PATH_NONE;
    case SolverPath::unconstrained: return armpc_SOLVER_PATH_UNCONSTRAINED;
    case SolverPath::shortcut: return armpc_SOLVER_PATH_SHORTCUT;
    case SolverPath::active_set: return armpc_SOLVER_PATH_ACTIVE_SET;
    case SolverPath::ipopt: return armpc_SOLVER_PATH_IPOPT;
    case SolverPath::nlopt: return armpc_SOLVER_PATH_NLOPT;
    case SolverPath::clip: return armpc_SOLVER_PATH_CLIP;
  }
  return armpc_SOLVER_PATH_NONE;
}

armpc_SolverStatus to_wire(SolverStatus s) noexcept {
  switch (s) {
    case SolverStatus::solved: return armpc_SOLVER_STATUS_SOLVED;
    case SolverStatus::solved_inaccurate: return armpc_SOLVER_STATUS_SOLVED_INACCURATE;
    case SolverStatus::infeasible: return armpc_SOLVER_STATUS_INFEASIBLE;
    case SolverStatus::iteration_limit: return armpc_SOLVER_STATUS_ITERATION_LIMIT;
    case SolverStatus::time_limit: return armpc_SOLVER_STATUS_TIME_LIMIT;
    case SolverStatus::numerical_error: return armpc_SOLVER_STATUS_NUMERICAL_ERROR;
    case SolverStatus::invalid_input: return armpc_SOLVER_STATUS_INVALID_INPUT;
    case SolverStatus::fallback: return armpc_SOLVER_STATUS_FALLBACK;
  }
  return armpc_SOLVER_STATUS_INVALID_INPUT;
}

armpc_RejectReason to_wire(RejectReason r) noexcept {
  switch (r) {
    case RejectReason::none: return armpc_REJECT_REASON_NONE;
    case RejectReason::dimension: return armpc_REJECT_REASON_DIMENSION;
    case RejectReason::nonfinite: return armpc_REJECT_REASON_NONFINITE;
    case RejectReason::duplicate: return armpc_REJECT_REASON_DUPLICATE;
    case RejectReason::reordered: return armpc_REJECT_REASON_REORDERED;
    case RejectReason::stale: return armpc_REJECT_REASON_STALE;
    case RejectReason::unknown_loop: return armpc_REJECT_REASON_UNKNOWN_LOOP;
    case RejectReason::bad_alpha: return armpc_REJECT_REASON_BAD_ALPHA;
    case RejectReason::bad_controller: return armpc_REJECT_REASON_BAD_CONTROLLER;
    case RejectReason::bad_quality: return armpc_REJECT_REASON_BAD_QUALITY;
    case RejectReason::not_permitted: return armpc_REJECT_REASON_NOT_PERMITTED;
    case RejectReason::out_of_range: return armpc_REJECT_REASON_OUT_OF_RANGE;
    case RejectReason::seq_jump: return armpc_REJECT_REASON_SEQ_JUMP;
  }
  return armpc_REJECT_REASON_NONE;
}

// ---- receiving ----

void from_wire(const armpc_Measurement& in, MeasurementSample& out) {
  assign_bounded(in.loop_id, out.loop_id);
  out.seq = in.seq;
  out.source_stamp_ns = in.source_stamp_ns;
  assign_sequence(in.y, out.y);
  assign_sequence(in.u_applied, out.u_applied);
  assign_sequence(in.measured_disturbance, out.measured_disturbance);
  out.quality = from_wire(in.quality);
}

void from_wire(const armpc_Setpoint& in, SetpointSample& out) {
  assign_bounded(in.loop_id, out.loop_id);
  out.seq = in.seq;
  out.source_stamp_ns = in.source_stamp_ns;
  assign_sequence(in.r, out.r);
  assign_sequence(in.r_trajectory, out.r_trajectory);
  out.trajectory_steps = in.trajectory_steps;
}

void from_wire(const armpc_Limits& in, LimitsSample& out) {
  assign_bounded(in.loop_id, out.loop_id);
  out.seq = in.seq;
  out.source_stamp_ns = in.source_stamp_ns;
  assign_bounded(in.requester, out.requester);
  assign_sequence(in.du_min, out.du_min);
  assign_sequence(in.du_max, out.du_max);
  assign_sequence(in.u_min, out.u_min);
  assign_sequence(in.u_max, out.u_max);
  assign_sequence(in.y_min, out.y_min);
  assign_sequence(in.y_max, out.y_max);
  out.input_in_service.assign(in.input_in_service._buffer, in.input_in_service._buffer + in.input_in_service._length);
  out.weights_controller = in.weights_controller;
  assign_sequence(in.move_weight, out.move_weight);
  assign_sequence(in.output_weight, out.output_weight);
}

void from_wire(const armpc_Move& in, MoveSample& out) {
  assign_bounded(in.loop_id, out.loop_id);
  out.seq = in.seq;
  out.source_stamp_ns = in.source_stamp_ns;
  out.measurement_stamp_ns = in.measurement_stamp_ns;
  assign_sequence(in.du, out.du);
  assign_sequence(in.u, out.u);
  out.alpha = in.alpha;
  out.alpha1 = in.alpha1;
  assign_controllers(in.controllers, out.controllers);
  out.total_solve_time_ns = in.total_solve_time_ns;
  out.state = from_wire(in.state);
}

void from_wire(const armpc_Tuning& in, TuningSample& out) {
  assign_bounded(in.loop_id, out.loop_id);
  out.seq = in.seq;
  out.source_stamp_ns = in.source_stamp_ns;
  assign_bounded(in.requester, out.requester);
  out.alpha = in.alpha;
  out.controller_low = in.controller_low;
  out.controller_high = in.controller_high;
  out.surface = in.surface;
  out.alpha1 = in.alpha1;
  out.hold = in.hold;
}

void from_wire(const armpc_Status& in, StatusSample& out) {
  assign_bounded(in.loop_id, out.loop_id);
  out.seq = in.seq;
  out.source_stamp_ns = in.source_stamp_ns;
  out.heartbeat = in.heartbeat;
  out.state = from_wire(in.state);

  const armpc_Counters& c = in.counters;
  StatusCounters& oc = out.counters;
  oc.accepted = c.accepted;
  oc.answered = c.answered;
  oc.rejected.dimension = c.rejected.dimension;
  oc.rejected.nonfinite = c.rejected.nonfinite;
  oc.rejected.duplicate = c.rejected.duplicate;
  oc.rejected.reordered = c.rejected.reordered;
  oc.rejected.stale = c.rejected.stale;
  oc.rejected.unknown_loop = c.rejected.unknown_loop;
  oc.rejected.bad_alpha = c.rejected.bad_alpha;
  oc.rejected.bad_controller = c.rejected.bad_controller;
  oc.rejected.bad_quality = c.rejected.bad_quality;
  oc.rejected.not_permitted = c.rejected.not_permitted;
  oc.rejected.out_of_range = c.rejected.out_of_range;
  oc.rejected.seq_jump = c.rejected.seq_jump;
  oc.tunings_applied = c.tunings_applied;
  oc.setpoints_applied = c.setpoints_applied;
  oc.solver_fallbacks = c.solver_fallbacks;
  oc.deadline_missed = c.deadline_missed;
  oc.samples_lost = c.samples_lost;
  oc.solver_audits = c.solver_audits;
  oc.solver_audit_disagreements = c.solver_audit_disagreements;
  oc.limits_applied = c.limits_applied;

  out.last_reject_reason = from_wire(in.last_reject_reason);
  out.last_reject_seq = in.last_reject_seq;
  out.last_error.assign(string_or_empty(in.last_error));
  assign_bounded(in.refused_writer, out.refused_writer);
  out.move_writer_conflict = in.move_writer_conflict;
  out.plant_writers = in.plant_writers;
  out.alpha = in.alpha;
  out.alpha1 = in.alpha1;
  out.controller_low = in.controller_low;
  out.controller_high = in.controller_high;

  const armpc_Certificate& k = in.certificate;
  Certificate& ok = out.certificate;
  ok.certified = k.certified;
  for (std::size_t i = 0; i < 2; ++i) {
    ok.norm_1[i] = k.norm_1[i];
    ok.norm_2[i] = k.norm_2[i];
    ok.norm_inf[i] = k.norm_inf[i];
  }
  ok.max_spectral_radius = k.max_spectral_radius;
  ok.alpha_at_max_spectral_radius = k.alpha_at_max_spectral_radius;
  ok.alpha_grid_points = k.alpha_grid_points;

  const armpc_Metrics& m = in.metrics;
  RunningMetrics& om = out.metrics;
  om.steps = m.steps;
  om.mean_solve_time_us = m.mean_solve_time_us;
  om.max_solve_time_us = m.max_solve_time_us;
  om.p99_solve_time_us = m.p99_solve_time_us;
  om.mean_cost = m.mean_cost;
  om.mean_abs_tracking_error = m.mean_abs_tracking_error;
  om.prediction_residual = m.prediction_residual;
  om.saturation = m.saturation;
  // A level the enum does not know reads as none; a rho that is not a finite contraction
  // figure (hostile or garbled) as none with 0.
  out.certificate_level = from_wire(in.certificate_level);
  const bool rho_ok = std::isfinite(in.certificate_rho) && in.certificate_rho > 0.0;
  if (!rho_ok) out.certificate_level = CertificateLevel::none;
  out.certificate_rho = out.certificate_level == CertificateLevel::none ? 0.0 : in.certificate_rho;
  out.outputs_out_of_service = in.outputs_out_of_service;
  out.inputs_out_of_service = in.inputs_out_of_service;
  for (std::size_t i = 0; i < max_service_signals; ++i) {
    out.output_out_events[i] = in.output_out_events[i];
    out.output_out_samples[i] = in.output_out_samples[i];
    out.input_out_events[i] = in.input_out_events[i];
  }
  out.weights_applied = in.weights_applied;
  out.weights_refused = in.weights_refused;
}

// ---- sending ----

template <>
const armpc_Measurement& WireView<MeasurementSample>::borrow(const MeasurementSample& in) {
  copy_bounded(in.loop_id, wire_.loop_id, "Measurement.loop_id");
  wire_.seq = in.seq;
  wire_.source_stamp_ns = in.source_stamp_ns;
  borrow_sequence(in.y, wire_.y);
  borrow_sequence(in.u_applied, wire_.u_applied);
  borrow_sequence(in.measured_disturbance, wire_.measured_disturbance);
  wire_.quality = to_wire(in.quality);
  return wire_;
}

template <>
const armpc_Setpoint& WireView<SetpointSample>::borrow(const SetpointSample& in) {
  copy_bounded(in.loop_id, wire_.loop_id, "Setpoint.loop_id");
  wire_.seq = in.seq;
  wire_.source_stamp_ns = in.source_stamp_ns;
  borrow_sequence(in.r, wire_.r);
  borrow_sequence(in.r_trajectory, wire_.r_trajectory);
  wire_.trajectory_steps = in.trajectory_steps;
  return wire_;
}

template <>
const armpc_Limits& WireView<LimitsSample>::borrow(const LimitsSample& in) {
  copy_bounded(in.loop_id, wire_.loop_id, "Limits.loop_id");
  copy_bounded(in.requester, wire_.requester, "Limits.requester");
  wire_.seq = in.seq;
  wire_.source_stamp_ns = in.source_stamp_ns;
  borrow_sequence(in.du_min, wire_.du_min);
  borrow_sequence(in.du_max, wire_.du_max);
  borrow_sequence(in.u_min, wire_.u_min);
  borrow_sequence(in.u_max, wire_.u_max);
  borrow_sequence(in.y_min, wire_.y_min);
  borrow_sequence(in.y_max, wire_.y_max);
  // std::vector<bool> is packed: copied into this view's own buffer (a command, not the hot path).
  const std::size_t n_in = in.input_in_service.size();
  copies_.input_in_service = std::make_unique<bool[]>(std::max<std::size_t>(n_in, 1));
  std::copy(in.input_in_service.begin(), in.input_in_service.end(), copies_.input_in_service.get());
  wire_.input_in_service._buffer = n_in ? copies_.input_in_service.get() : nullptr;
  wire_.input_in_service._length = wire_.input_in_service._maximum = static_cast<std::uint32_t>(n_in);
  wire_.input_in_service._release = false;
  wire_.weights_controller = in.weights_controller;
  borrow_sequence(in.move_weight, wire_.move_weight);
  borrow_sequence(in.output_weight, wire_.output_weight);
  return wire_;
}

template <>
const armpc_Move& WireView<MoveSample>::borrow(const MoveSample& in) {
  copy_bounded(in.loop_id, wire_.loop_id, "Move.loop_id");
  check_controllers(in.controllers, "Move.controllers");
  wire_.seq = in.seq;
  wire_.source_stamp_ns = in.source_stamp_ns;
  wire_.measurement_stamp_ns = in.measurement_stamp_ns;
  borrow_sequence(in.du, wire_.du);
  borrow_sequence(in.u, wire_.u);
  wire_.alpha = in.alpha;
  wire_.alpha1 = in.alpha1;
  borrow_controllers(in.controllers, copies_.controllers, wire_.controllers);
  wire_.total_solve_time_ns = in.total_solve_time_ns;
  wire_.state = to_wire(in.state);
  return wire_;
}

template <>
const armpc_Tuning& WireView<TuningSample>::borrow(const TuningSample& in) {
  copy_bounded(in.loop_id, wire_.loop_id, "Tuning.loop_id");
  copy_bounded(in.requester, wire_.requester, "Tuning.requester");
  wire_.seq = in.seq;
  wire_.source_stamp_ns = in.source_stamp_ns;
  wire_.alpha = in.alpha;
  wire_.controller_low = in.controller_low;
  wire_.controller_high = in.controller_high;
  wire_.surface = in.surface;
  wire_.alpha1 = in.alpha1;
  wire_.hold = in.hold;
  return wire_;
}

template <>
const armpc_Status& WireView<StatusSample>::borrow(const StatusSample& in) {
  copy_bounded(in.loop_id, wire_.loop_id, "Status.loop_id");
  wire_.seq = in.seq;
  wire_.source_stamp_ns = in.source_stamp_ns;
  wire_.heartbeat = in.heartbeat;
  wire_.state = to_wire(in.state);

  const StatusCounters& c = in.counters;
  armpc_Counters& wc = wire_.counters;
  wc.accepted = c.accepted;
  wc.answered = c.answered;
  wc.rejected.dimension = c.rejected.dimension;
  wc.rejected.nonfinite = c.rejected.nonfinite;
  wc.rejected.duplicate = c.rejected.duplicate;
  wc.rejected.reordered = c.rejected.reordered;
  wc.rejected.stale = c.rejected.stale;
  wc.rejected.unknown_loop = c.rejected.unknown_loop;
  wc.rejected.bad_alpha = c.rejected.bad_alpha;
  wc.rejected.bad_controller = c.rejected.bad_controller;
  wc.rejected.bad_quality = c.rejected.bad_quality;
  wc.rejected.not_permitted = c.rejected.not_permitted;
  wc.rejected.out_of_range = c.rejected.out_of_range;
  wc.rejected.seq_jump = c.rejected.seq_jump;
  wc.tunings_applied = c.tunings_applied;
  wc.setpoints_applied = c.setpoints_applied;
  wc.solver_fallbacks = c.solver_fallbacks;
  wc.deadline_missed = c.deadline_missed;
  wc.samples_lost = c.samples_lost;
  wc.solver_audits = c.solver_audits;
  wc.solver_audit_disagreements = c.solver_audit_disagreements;
  wc.limits_applied = c.limits_applied;

  wire_.last_reject_reason = to_wire(in.last_reject_reason);
  wire_.last_reject_seq = in.last_reject_seq;
  // Serialization only reads the string; the cast does not let anything write to it.
  wire_.last_error = const_cast<char*>(in.last_error.c_str());
  copy_bounded(in.refused_writer, wire_.refused_writer, "Status.refused_writer");
  wire_.move_writer_conflict = in.move_writer_conflict;
  wire_.plant_writers = in.plant_writers;
  wire_.alpha = in.alpha;
  wire_.alpha1 = in.alpha1;
  wire_.controller_low = in.controller_low;
  wire_.controller_high = in.controller_high;

  const Certificate& k = in.certificate;
  armpc_Certificate& wk = wire_.certificate;
  wk.certified = k.certified;
  for (std::size_t i = 0; i < 2; ++i) {
    wk.norm_1[i] = k.norm_1[i];
    wk.norm_2[i] = k.norm_2[i];
    wk.norm_inf[i] = k.norm_inf[i];
  }
  wk.max_spectral_radius = k.max_spectral_radius;
  wk.alpha_at_max_spectral_radius = k.alpha_at_max_spectral_radius;
  wk.alpha_grid_points = k.alpha_grid_points;

  const RunningMetrics& m = in.metrics;
  armpc_Metrics& wm = wire_.metrics;
  wm.steps = m.steps;
  wm.mean_solve_time_us = m.mean_solve_time_us;
  wm.max_solve_time_us = m.max_solve_time_us;
  wm.p99_solve_time_us = m.p99_solve_time_us;
  wm.mean_cost = m.mean_cost;
  wm.mean_abs_tracking_error = m.mean_abs_tracking_error;
  wm.prediction_residual = m.prediction_residual;
  wm.saturation = m.saturation;
  wire_.certificate_level = to_wire(in.certificate_level);
  wire_.certificate_rho = std::isfinite(in.certificate_rho) ? in.certificate_rho : 0.0;
  wire_.outputs_out_of_service = in.outputs_out_of_service;
  wire_.inputs_out_of_service = in.inputs_out_of_service;
  for (std::size_t i = 0; i < max_service_signals; ++i) {
    wire_.output_out_events[i] = in.output_out_events[i];
    wire_.output_out_samples[i] = in.output_out_samples[i];
    wire_.input_out_events[i] = in.input_out_events[i];
  }
  wire_.weights_applied = in.weights_applied;
  wire_.weights_refused = in.weights_refused;
  return wire_;
}

void from_wire(const armpc_Trend& in, TrendSample& out) {
  assign_bounded(in.loop_id, out.loop_id);
  out.seq = in.seq;
  out.source_stamp_ns = in.source_stamp_ns;
  out.k = in.k;
  assign_trend_signals(in.r, out.r);
  assign_trend_signals(in.y, out.y);
  assign_trend_signals(in.u, out.u);
  assign_trend_signals(in.du, out.du);
  out.alpha = in.alpha;
  out.alpha1 = in.alpha1;
  assign_controllers(in.controllers, out.controllers);
  out.state = from_wire(in.state);
}

template <>
const armpc_Trend& WireView<TrendSample>::borrow(const TrendSample& in) {
  copy_bounded(in.loop_id, wire_.loop_id, "Trend.loop_id");
  check_controllers(in.controllers, "Trend.controllers");
  wire_.seq = in.seq;
  wire_.source_stamp_ns = in.source_stamp_ns;
  wire_.k = in.k;
  borrow_trend_signals(in.r, wire_.r, "Trend.r");
  borrow_trend_signals(in.y, wire_.y, "Trend.y");
  borrow_trend_signals(in.u, wire_.u, "Trend.u");
  borrow_trend_signals(in.du, wire_.du, "Trend.du");
  wire_.alpha = in.alpha;
  wire_.alpha1 = in.alpha1;
  borrow_controllers(in.controllers, copies_.controllers, wire_.controllers);
  wire_.state = to_wire(in.state);
  return wire_;
}

void from_wire(const armpc_Performance& in, PerformanceSample& out) {
  assign_bounded(in.loop_id, out.loop_id);
  out.seq = in.seq;
  out.source_stamp_ns = in.source_stamp_ns;
  out.k = in.k;
  out.window = in.window;
  assign_trend_signals(in.harris_index, out.harris_index);
  assign_trend_signals(in.harris_half_width, out.harris_half_width);
  out.harris_multivariable = in.harris_multivariable;
  out.harris_multivariable_index = in.harris_multivariable_index;
  out.var_y = in.var_y;
  out.var_du = in.var_du;
  out.lqg_log_distance = in.lqg_log_distance;
  out.lqg_variance_ratio = in.lqg_variance_ratio;
  out.predicted = in.predicted;
  out.predicted_var_y = in.predicted_var_y;
  out.predicted_var_du = in.predicted_var_du;
  out.model_mismatch = in.model_mismatch;
}

template <>
const armpc_Performance& WireView<PerformanceSample>::borrow(const PerformanceSample& in) {
  copy_bounded(in.loop_id, wire_.loop_id, "Performance.loop_id");
  wire_.seq = in.seq;
  wire_.source_stamp_ns = in.source_stamp_ns;
  wire_.k = in.k;
  wire_.window = in.window;
  borrow_trend_signals(in.harris_index, wire_.harris_index, "Performance.harris_index");
  borrow_trend_signals(in.harris_half_width, wire_.harris_half_width, "Performance.harris_half_width");
  wire_.harris_multivariable = in.harris_multivariable;
  wire_.harris_multivariable_index = in.harris_multivariable_index;
  wire_.var_y = in.var_y;
  wire_.var_du = in.var_du;
  wire_.lqg_log_distance = in.lqg_log_distance;
  wire_.lqg_variance_ratio = in.lqg_variance_ratio;
  wire_.predicted = in.predicted;
  wire_.predicted_var_y = in.predicted_var_y;
  wire_.predicted_var_du = in.predicted_var_du;
  wire_.model_mismatch = in.model_mismatch;
  return wire_;
}

}  // namespace armpc::dds
