// Loop definitions: what the DDS service (and the offline tools) need to run one loop, parsed and
// validated from YAML. A loops file is `loops: [<loop>, ...]`; a loop is self-contained (docs/configuration.md
// lists every key).
#pragma once

#include <algorithm>
#include <cstdint>
#include <optional>
#include <utility>
#include <string>
#include <vector>

#include "config/config_node.hpp"
#include "config/model_config.hpp"
#include "core/analysis/loop_assessment.hpp"
#include "core/control/certificate.hpp"
#include "core/control/loop_controller.hpp"
#include "core/qp/move_audit.hpp"

namespace armpc::config {

/// When a loop stops trusting its input (docs/design.md section 6).
struct LoopTimeouts {
  /// A measurement older than this (seconds, source stamp to arrival) is stale. Default 2 Ts.
  double max_sample_age = 0.0;
  /// Consecutive missing or rejected samples after which the loop goes to `holding`.
  int hold_after_missing = 2;
};

/// How far a sample's seq may jump ahead before it is refused as implausible (reason seq-jump):
/// one sample with seq 1000000 or UINT64_MAX must never stall a loop or lock out later Tunings.
struct SeqWindows {
  /// Measurement: a seq above last + 1 + (intervals elapsed since the last accepted sample) +
  /// `measurement` is refused. A writer's first sample (a new plant run) starts a new sequence.
  std::uint64_t measurement = 100;
  /// Tuning and Setpoint writers number their samples max(highest on the topic + 1, clock in
  /// us): a seq more than this many seconds of that clock ahead of now is refused.
  double tuning = 600.0;
  double setpoint = 600.0;
  /// That many consecutive Measurements of the loop's writer, each the previous one's seq + 1,
  /// all beyond the window, re-synchronise the loop on the new sequence (re-anchored): the
  /// writer's counter really jumped. One stray sample never does.
  int resync = 3;
};

/// Where a measurement can physically be: the sensors' spans and the actuators' travel. A
/// sample outside is refused at the edge like a NaN (docs/design.md section 6), before any
/// mathematics: a finite but absurd value (a wrapped counter, 1e200) would otherwise enter
/// the loop's history and drive every solve of the next intervals to the fallback.
/// Always ny (y) and nu (u_applied) entries, +-inf where unbounded (the default).
struct MeasurementRange {
  Vector y_min, y_max;                  ///< per measured output
  Vector u_applied_min, u_applied_max;  ///< per applied input u(k-1)
  static MeasurementRange unbounded(int ny, int nu);
};

/// `output_service`: an output whose measurement is bad (NaN or infinite, outside its
/// measurement_range) leaves the objective instead of the whole sample being refused; the
/// loop goes on with the others (LoopRuntime, docs/design.md section 6).
struct OutputService {
  /// Consecutive good samples after which an output out of service returns.
  int return_after = 10;
};

/// The certificate a blend of controllers needs (certificate.hpp): `switching` (a common
/// Lyapunov function: any alpha(k)), `frozen` (every constant alpha stable; alpha then moves
/// at most the pair's rate limit per sample) or `none` (blends are not checked). The YAML
/// aliases: true = frozen (some certificate), false = none.
struct CertificationPolicy {
  CertificateLevel require = CertificateLevel::frozen;
  CertificateOptions options;  ///< `sdp_max_states` from the file; the rest are defaults
  bool required() const { return require != CertificateLevel::none; }
};

/// What a loop does when the writer of its last applied Tuning (its supervisor) loses DDS
/// liveliness: the supervisor process died or left (Tuning liveliness lease, dds/qos.hpp).
enum class SupervisorLostAction { keep, failsafe, hold };
inline constexpr std::array<EnumName<SupervisorLostAction>, 3> kSupervisorLostActionNames{
    {{SupervisorLostAction::keep, "keep"},
     {SupervisorLostAction::failsafe, "failsafe"},
     {SupervisorLostAction::hold, "hold"}}};
struct SupervisorPolicy {
  /// keep: alpha and the pair stay as last ordered (logged). failsafe: two controllers go to
  /// alpha = failsafe_alpha on the pair (0, 1); three go entirely to the fail-safe controller
  /// (surface with failsafe weight 1). hold: a supervisor-ordered hold (moves keep the input)
  /// until a new Tuning releases it.
  SupervisorLostAction on_liveliness_lost = SupervisorLostAction::keep;
  double failsafe_alpha = 0.0;
};
const char* to_string(SupervisorLostAction a);

/// `performance`: the live assessment of chapter 10 (runtime/performance_monitor.hpp).
struct PerformanceConfig {
  /// Intervals in the sliding window; 0: no assessment (and no Performance topic samples).
  std::uint32_t window = 0;
  /// Intervals between two assessments; 0: a quarter of the window.
  std::uint32_t every = 0;
  analysis::LoopAssessmentOptions assessment;
  /// The noise model of the design's predicted variances (should describe the plant's).
  analysis::NoiseModel noise;
  /// The LQG curve's lambda range and points: those of `armpc analyze`'s defaults.
  analysis::LqgCurveOptions lqg_curve{1e-5, 1e3, 17};
  std::uint64_t every_intervals() const { return every > 0 ? every : std::max<std::uint32_t>(1, window / 4); }
};

struct LoopConfig {
  std::string loop_id;
  /// The loop's plant: the name its Measurement writer gives (armpc-plant --requester, USER_DATA
  /// "armpc-plant=NAME"). Empty: any writer, by the takeover rule (LoopRuntime::on_measurement).
  std::string plant;
  double sample_time = 0.0;  ///< Ts (seconds)
  /// Model, controllers (1-3; [0] at alpha = 0, [1] at alpha = 1, [2] the fail-safe) and limits
  /// (always four vectors of nu entries, +-inf where unlimited). Designed once at load time.
  LoopDesign design;
  ModelConfig model;      ///< how the model was given (design.model is the model itself)
  double alpha = 0.0;     ///< alpha at start
  double failsafe = 0.0;  ///< fail-safe weight at start (three controllers)
  LoopTimeouts timeouts;
  SeqWindows seq_window;
  OutputService output_service;
  MeasurementRange measurement_range;
  /// The reference r in force from the start until the first Setpoint sample (ny entries, inside
  /// measurement_range's y span; zero when not given). Empty in a LoopConfig built in code: zero.
  Vector setpoint;
  CertificationPolicy certification;
  /// `solver.mode` (chain, ipopt, audit) and, for audit, the share of intervals Ipopt
  /// re-solves and the disagreement tolerance (`solver.audit_share`, `solver.audit_tolerance`).
  qp::SolverMode solver_mode = qp::SolverMode::chain;
  qp::AuditOptions audit;
  SupervisorPolicy supervisor;
  /// `trend.decimation`: the loop publishes a Trend (r, y, u, du, alpha, solver path, state)
  /// every this many answered intervals, starting with the first; 0: no Trend.
  std::uint32_t trend_decimation = 1;
  PerformanceConfig performance;
  std::vector<std::string> input_names;   ///< nu names (default: the model file's, else u1 ..)
  std::vector<std::string> output_names;  ///< ny names (default: the model file's, else y1 ..)
  /// nd names of the measured disturbances, nd being the model's (default: the model file's, else d1 ..)
  std::vector<std::string> disturbance_names;
  std::string description;
  /// Where the loop is defined (its mapping), and where its controllers are: a check made when
  /// the loop is designed and certified (LoopRuntime) names the same file, line and key a
  /// parser would. Empty in a LoopConfig built in code.
  SourceLocation source;
  SourceLocation controllers_source;
};

/// A loop's one design, made where the loop runs (LoopRuntime, a simulation's run), not by its
/// parser: `design()`'s DesignError becomes a configuration error at the loop's controllers,
/// "the controller design failed: ...", the file, line and key a parser would name; a design
/// built in code (no location) keeps its DesignError.
template <class Design>
auto designed_at(const SourceLocation& controllers, Design&& design) -> decltype(design()) {
  try {
    return design();
  } catch (const DesignError& e) {
    if (controllers.file.empty()) throw;
    throw ConfigError(controllers, std::string("the controller design failed: ") + e.what());
  }
}

/// Where a bare YAML node came from, for parse_loop on a document read elsewhere.
struct ParseContext {
  std::string file;                ///< name used in messages
  std::filesystem::path base_dir;  ///< resolves relative model_file paths
  std::string key_path;            ///< key path of the node, e.g. `loops[3]`
};

/// One controller mapping (index is its position, for the default id C<index>).
ControllerTuning parse_controller(const ConfigNode& node, std::size_t index, int ny, int nu);
/// A list of 1-3 controllers with distinct ids.
std::vector<ControllerTuning> parse_controllers(const ConfigNode& node, int ny, int nu);
/// gamma_inf weights the predicted steady state (8.64), which an integrating model does not have:
/// a controller with steady_state_weight > 0 on such a model fails at its steady_state_weight key.
void check_steady_state_weights(const ConfigNode& controllers, const std::vector<ControllerTuning>& tunings,
                                const ArmarkovModel& model);
/// The keys a loop and a simulation share (design.model set first): `controllers` (with the
/// steady-state weight check), `limits` (input and soft output) and `reference_preview`, into
/// design. Returns the controllers node (where a design error is reported).
ConfigNode parse_controllers_and_limits(const ConfigNode& node, LoopDesign& design);
/// du_min, du_max, u_min, u_max (each a number for all inputs or one per input; .inf allowed).
/// An absent node gives unlimited limits.
MoveLimits parse_limits(const ConfigNode& node, int nu);
/// The soft output limits of the same `limits` node: y_min, y_max (a number for all outputs or one
/// per output; .inf allowed) and their weights y_min_weight, y_max_weight (> 0, default
/// kDefaultOutputLimitWeight). An absent node gives no output limits.
OutputLimits parse_output_limits(const ConfigNode& node, int ny);
/// y_min, y_max (ny entries), u_applied_min, u_applied_max (nu entries), each a number for all
/// entries or one per entry, .inf allowed; min <= max. An absent node gives an unbounded range.
MeasurementRange parse_measurement_range(const ConfigNode& node, int ny, int nu);

/// One loop mapping: every check a loop's keys need on their own and together. The checks that
/// need the design itself (the controllers' design, the audit's chain, the certificates a blend
/// needs) are made once, where the loop is designed (LoopRuntime, shared by --check-config and
/// start-up), and name `source` / `controllers_source`.
LoopConfig parse_loop(const ConfigNode& node);
LoopConfig parse_loop(const YAML::Node& node, const ParseContext& context);
/// Indices (first, second) of the first loop_id used twice (second the later one), in
/// O(N log N); nullopt when every loop_id is distinct. The one duplicate check, for parsed
/// lists (parse_loops) and lists built in code (runtime::LoopRegistry).
std::optional<std::pair<std::size_t, std::size_t>> duplicate_loop_id(const std::vector<LoopConfig>& loops);
/// A list of loops with distinct loop_id.
std::vector<LoopConfig> parse_loops(const ConfigNode& list);
/// A loops file: a mapping with the single key `loops`.
std::vector<LoopConfig> load_loops_file(const std::string& path);
/// The same from a document read elsewhere (e.g. ConfigNode::load_string on a buffer).
std::vector<LoopConfig> parse_loops_file(const ConfigNode& root);

}  // namespace armpc::config
