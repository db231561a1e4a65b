#include "config/loop_config.hpp"

#include <cmath>
#include <limits>

#include "config/identifier.hpp"
#include "config/limits.hpp"

namespace armpc::config {

namespace {

std::string num(double v) { return format_number(v); }

// Entry i of a vector key: the list item, or the broadcast number itself.
ConfigNode entry(const ConfigNode& node, const char* key, int i) {
  const ConfigNode v = node[key];
  return v.is_sequence() ? v.at(static_cast<std::size_t>(i)) : v;
}

// A min/max pair must be ordered; the error points at entry i of max_key (of min_key when only it
// is given). `suffix` names the entry when there are several (" for input 2").
void check_ordered(const ConfigNode& node, const char* min_key, const char* max_key, double lo, double hi, int i,
                   const std::string& suffix) {
  if (lo <= hi) return;
  entry(node, node.has(max_key) ? max_key : min_key, i)
      .fail(std::string(min_key) + " = " + num(lo) + " exceeds " + max_key + " = " + num(hi) + suffix);
}

std::vector<std::string> default_names(const char* prefix, int count) {
  std::vector<std::string> names;
  for (int i = 0; i < count; ++i) names.push_back(prefix + std::to_string(i + 1));
  return names;
}

Vector nonnegative_weights(const ConfigNode& node, int size, const std::string& what) {
  const Vector v = node.as_vector(size, true, what);
  for (int i = 0; i < size; ++i)
    if (v(i) < 0.0)
      (node.is_sequence() ? node.at(static_cast<std::size_t>(i)) : node).fail("weights must be >= 0, got " + num(v(i)));
  return v;
}

Polynomial observer(const ConfigNode& node) {
  Polynomial c = node.as_polynomial();
  if (c[0] != 1.0)
    (node.is_sequence() ? node.at(0) : node)
        .fail("an observer polynomial C(z^-1) starts with c_0 = 1, got " + num(c[0]));
  return c;
}

}  // namespace

const char* to_string(SupervisorLostAction a) { return name_in(kSupervisorLostActionNames, a, "unknown"); }

ControllerTuning parse_controller(const ConfigNode& node, std::size_t index, int ny, int nu) {
  node.expect_keys({"id", "prediction_horizon", "control_horizon", "output_weight", "move_weight",
                    "steady_state_weight", "steady_state_weight_2", "observer_polynomial", "disturbance_horizon",
                    "beyond_disturbance_horizon"});
  ControllerTuning t;
  t.id = node.has("id") ? node["id"].as_string() : "C" + std::to_string(index);
  // Controller ids reach Status, plots and logs: the same identifier rule as loop ids.
  if (auto e = identifier_problem(t.id, "controller id")) node["id"].fail(*e);
  const ConfigNode n2 = node.required("prediction_horizon");
  t.prediction_horizon = n2.as_int(1, max_prediction_horizon);
  if (ny * t.prediction_horizon > max_predicted_outputs)
    n2.fail("ny * N2 = " + std::to_string(ny) + " * " + std::to_string(t.prediction_horizon) +
            " predicted outputs exceed the limit of " + std::to_string(max_predicted_outputs));
  const ConfigNode m = node.required("control_horizon");
  t.control_horizon = m.as_int(1, max_control_horizon);
  if (nu * t.control_horizon > max_moves)
    m.fail("nu * M = " + std::to_string(nu) + " * " + std::to_string(t.control_horizon) +
           " moves exceed the limit of " + std::to_string(max_moves));
  if (t.control_horizon > t.prediction_horizon)
    m.fail("control_horizon (M) = " + std::to_string(t.control_horizon) +
           " exceeds prediction_horizon (N2) = " + std::to_string(t.prediction_horizon));
  const std::string per_output = "ny = " + std::to_string(ny) + " entries (one per output)";
  const std::string per_input = "nu = " + std::to_string(nu) + " entries (one per input)";
  if (node.has("output_weight")) t.output_weight = nonnegative_weights(node["output_weight"], ny, per_output);
  if (node.has("move_weight")) t.move_weight = nonnegative_weights(node["move_weight"], nu, per_input);
  if (node.has("steady_state_weight")) {
    const ConfigNode g = node["steady_state_weight"];
    t.steady_state_weight = g.as_double();
    if (t.steady_state_weight < 0.0)
      g.fail("steady_state_weight (gamma_inf) must be >= 0, got " + num(t.steady_state_weight));
  }
  if (node.has("steady_state_weight_2")) {
    const ConfigNode g2 = node["steady_state_weight_2"];
    t.steady_state_weight_2 = g2.as_double();
    if (t.steady_state_weight_2 < 0.0)
      g2.fail("steady_state_weight_2 (gamma_inf2) must be >= 0, got " + num(t.steady_state_weight_2));
    if (t.steady_state_weight_2 > t.steady_state_weight)
      g2.fail("steady_state_weight_2 (gamma_inf2) = " + num(t.steady_state_weight_2) +
              " exceeds steady_state_weight (gamma_inf) = " + num(t.steady_state_weight));
  }
  if (node.has("observer_polynomial")) {
    const ConfigNode c = node["observer_polynomial"];
    if (c.is_sequence() && c.size() > 0 && c.at(0).is_sequence()) {
      if (static_cast<int>(c.size()) != ny)
        c.fail("expected one polynomial per output (ny = " + std::to_string(ny) + "), got " + std::to_string(c.size()));
      for (std::size_t i = 0; i < c.size(); ++i) t.observer_polynomial.push_back(observer(c.at(i)));
    } else {
      t.observer_polynomial.assign(static_cast<std::size_t>(ny), observer(c));
    }
  }
  if (node.has("disturbance_horizon")) {
    const ConfigNode nd = node["disturbance_horizon"];
    t.disturbance_horizon = nd.as_int(0);
    if (t.disturbance_horizon > t.prediction_horizon)
      nd.fail("disturbance_horizon (Nd) = " + std::to_string(t.disturbance_horizon) +
              " exceeds prediction_horizon (N2) = " + std::to_string(t.prediction_horizon) + " (0 means N2)");
  }
  if (node.has("beyond_disturbance_horizon"))
    t.beyond_disturbance_horizon = node["beyond_disturbance_horizon"].as_enum(kDisturbanceBeyondHorizonNames);
  if (auto e = t.validate(ny, nu)) node.fail(*e);
  return t;
}

std::vector<ControllerTuning> parse_controllers(const ConfigNode& node, int ny, int nu) {
  if (!node.is_sequence() || node.size() < 1 || node.size() > 3)
    node.fail("expected a list of one, two or three controllers, got " + node.describe());
  std::vector<ControllerTuning> out;
  for (std::size_t i = 0; i < node.size(); ++i) {
    out.push_back(parse_controller(node.at(i), i, ny, nu));
    for (std::size_t j = 0; j < i; ++j)
      if (out[j].id == out[i].id)
        node.at(i).fail("controller id \"" + out[i].id + "\" is used twice (controllers[" + std::to_string(j) + "])");
  }
  return out;
}

void check_steady_state_weights(const ConfigNode& controllers, const std::vector<ControllerTuning>& tunings,
                                const ArmarkovModel& model) {
  if (!has_singular_steady_state(model)) return;
  for (std::size_t i = 0; i < tunings.size(); ++i)
    if (tunings[i].steady_state_weight > 0.0)
      controllers.at(i)["steady_state_weight"].fail(
          "steady_state_weight (gamma_inf) = " + num(tunings[i].steady_state_weight) +
          " weighs the predicted steady state, but the model integrates (I + sum A_j is singular: relative "
          "sigma_min " +
          num(steady_state_conditioning(model)) + " < " + num(kSingularSteadyState) +
          ", a pole at z = 1) and has none; remove steady_state_weight for an integrating output");
}

MoveLimits parse_limits(const ConfigNode& node, int nu) {
  MoveLimits l = MoveLimits::unlimited(nu);
  if (!node.defined()) return l;
  node.expect_keys({"du_min", "du_max", "u_min", "u_max", "y_min", "y_max", "y_min_weight", "y_max_weight"});
  const std::string per_input = "nu = " + std::to_string(nu) + " entries (one per input)";
  auto read = [&](const char* key, Vector& v) {
    if (node.has(key)) v = node[key].as_vector(nu, true, per_input, true);
  };
  read("du_min", l.du_min);
  read("du_max", l.du_max);
  read("u_min", l.u_min);
  read("u_max", l.u_max);
  for (int i = 0; i < nu; ++i) {
    const std::string in = nu > 1 ? " for input " + std::to_string(i + 1) : "";
    if (l.du_min(i) > 0.0)
      entry(node, "du_min", i)
          .fail("du_min must be <= 0 (holding the input must be allowed), got " + num(l.du_min(i)) + in);
    if (l.du_max(i) < 0.0)
      entry(node, "du_max", i)
          .fail("du_max must be >= 0 (holding the input must be allowed), got " + num(l.du_max(i)) + in);
    check_ordered(node, "u_min", "u_max", l.u_min(i), l.u_max(i), i, in);
  }
  return l;
}

OutputLimits parse_output_limits(const ConfigNode& node, int ny) {
  OutputLimits l = OutputLimits::none(ny);
  if (!node.defined()) return l;
  const std::string per_output = "ny = " + std::to_string(ny) + " entries (one per output)";
  auto read = [&](const char* key, Vector& v, bool infinite) {
    if (node.has(key)) v = node[key].as_vector(ny, true, per_output, infinite);
  };
  read("y_min", l.y_min, true);
  read("y_max", l.y_max, true);
  read("y_min_weight", l.y_min_weight, false);
  read("y_max_weight", l.y_max_weight, false);
  for (int i = 0; i < ny; ++i) {
    const std::string out = ny > 1 ? " for output " + std::to_string(i + 1) : "";
    check_ordered(node, "y_min", "y_max", l.y_min(i), l.y_max(i), i, out);
    if (l.y_min(i) == l.y_max(i))
      entry(node, "y_max", i)
          .fail("y_min = y_max = " + num(l.y_max(i)) + out + ": a soft output band needs width (use a setpoint)");
    for (const char* key : {"y_min_weight", "y_max_weight"}) {
      const double w = std::string(key) == "y_min_weight" ? l.y_min_weight(i) : l.y_max_weight(i);
      if (!(w > 0.0))
        entry(node, key, i)
            .fail(std::string(key) + " must be > 0 (the penalty per unit of violation), got " + num(w) + out);
    }
  }
  for (const char* key : {"y_min", "y_max"})
    if (node.has(std::string(key) + "_weight") && !node.has(key))
      node[std::string(key) + "_weight"].fail(std::string(key) + "_weight weighs " + key + ", which is not given");
  return l;
}

MeasurementRange MeasurementRange::unbounded(int ny, int nu) {
  const double inf = std::numeric_limits<double>::infinity();
  return {Vector::Constant(ny, -inf), Vector::Constant(ny, inf), Vector::Constant(nu, -inf), Vector::Constant(nu, inf)};
}

MeasurementRange parse_measurement_range(const ConfigNode& node, int ny, int nu) {
  MeasurementRange r = MeasurementRange::unbounded(ny, nu);
  if (!node.defined()) return r;
  node.expect_keys({"y_min", "y_max", "u_applied_min", "u_applied_max"});
  auto read = [&](const char* min_key, const char* max_key, Vector& min, Vector& max, int count, const char* what) {
    const std::string per =
        std::string(what[0] == 'o' ? "ny = " : "nu = ") + std::to_string(count) + " entries (one per " + what + ")";
    if (node.has(min_key)) min = node[min_key].as_vector(count, true, per, true);
    if (node.has(max_key)) max = node[max_key].as_vector(count, true, per, true);
    for (int i = 0; i < count; ++i)
      check_ordered(node, min_key, max_key, min(i), max(i), i,
                    count > 1 ? std::string(" for ") + what + " " + std::to_string(i + 1) : std::string());
  };
  read("y_min", "y_max", r.y_min, r.y_max, ny, "output");
  read("u_applied_min", "u_applied_max", r.u_applied_min, r.u_applied_max, nu, "input");
  return r;
}

namespace {

// `performance: {window, every, ar_order, mismatch_ratio, disturbance_variance, measurement_variance}`.
void parse_performance(const ConfigNode& node, PerformanceConfig& p) {
  node.expect_keys({"window", "every", "ar_order", "mismatch_ratio", "disturbance_variance", "measurement_variance"});
  auto& mv = p.assessment.minimum_variance;
  if (node.has("ar_order")) mv.ar_order = node["ar_order"].as_int(1, 50);
  if (node.has("window")) {
    const auto shortest = static_cast<int>(mv.min_samples());
    p.window = static_cast<std::uint32_t>(node["window"].as_int(0, max_performance_window));
    if (p.window > 0 && static_cast<int>(p.window) < shortest)
      node["window"].fail("window must be 0 (off) or at least " + std::to_string(shortest) + " intervals (" +
                          std::to_string(mv.batches) + " batches of 10 ar_order), got " + std::to_string(p.window));
  }
  if (node.has("every")) p.every = static_cast<std::uint32_t>(node["every"].as_int(1, max_performance_window));
  if (node.has("mismatch_ratio")) p.assessment.mismatch_ratio = node["mismatch_ratio"].as_double_in(1.01, 1e6);
  if (node.has("disturbance_variance"))
    p.noise.disturbance_variance = node["disturbance_variance"].as_double_in(1e-12, 1e12);
  if (node.has("measurement_variance"))
    p.noise.measurement_variance = node["measurement_variance"].as_double_in(1e-12, 1e12);
}

// Every input the move problem may command (limits.u_min .. u_max) must be one the plant may
// report back (measurement_range.u_applied_*): otherwise the service commands u = 1.5, refuses
// every sample reporting it as out of range, and the loop holds with u frozen.
void check_limits_inside_range(const ConfigNode& loop, const MoveLimits& l, const MeasurementRange& r) {
  const ConfigNode range = loop["measurement_range"];
  const int nu = static_cast<int>(l.u_min.size());
  for (int i = 0; i < nu; ++i) {
    const std::string in = nu > 1 ? " for input " + std::to_string(i + 1) : "";
    if (r.u_applied_min(i) > l.u_min(i))
      entry(range, "u_applied_min", i)
          .fail("u_applied_min = " + num(r.u_applied_min(i)) + in + " is above limits.u_min = " + num(l.u_min(i)) +
                ": the service could command an input it then refuses when the plant reports it (set limits.u_min >= "
                "u_applied_min)");
    if (r.u_applied_max(i) < l.u_max(i))
      entry(range, "u_applied_max", i)
          .fail("u_applied_max = " + num(r.u_applied_max(i)) + in + " is below limits.u_max = " + num(l.u_max(i)) +
                ": the service could command an input it then refuses when the plant reports it (set limits.u_max <= "
                "u_applied_max)");
  }
}

}  // namespace

static SeqWindows parse_seq_windows(const ConfigNode& node) {
  node.expect_keys({"measurement", "tuning", "setpoint", "resync"});
  SeqWindows w;
  // Bounded so that last seq + window + elapsed intervals stays far below 2^63.
  if (node.has("measurement"))
    w.measurement = static_cast<std::uint64_t>(node["measurement"].as_integer(1, 1'000'000'000));
  if (node.has("tuning")) w.tuning = node["tuning"].as_double_in(1.0, 1e7);
  if (node.has("setpoint")) w.setpoint = node["setpoint"].as_double_in(1.0, 1e7);
  if (node.has("resync")) w.resync = node["resync"].as_int(2, 1000);
  return w;
}

namespace {

// "a, b or c": the choices as a message lists them.
std::string in_words(const std::vector<std::string>& names) {
  std::string words;
  for (std::size_t i = 0; i < names.size(); ++i)
    words += (i == 0 ? "" : i + 1 == names.size() ? " or " : ", ") + names[i];
  return words;
}

// `solver`: the chain's time budget (half of Ts by default), Ipopt's iterations, the mode and
// the audit's share and tolerance.
void parse_solver(const ConfigNode& node, LoopConfig& lc) {
  // A move is due every interval: the solver chain gets half of Ts by default (the rest is for
  // the wire and the other loops of the worker). When the budget is spent the chain stops
  // descending and clips; Ipopt and NLopt get what is left of it as their own time limit.
  double time_budget = 0.5 * lc.sample_time;
  if (node.has("solver")) {
    const ConfigNode s = node["solver"];
    s.expect_keys({"time_budget", "ipopt_max_iterations", "mode", "audit_share", "audit_tolerance"});
    if (s.has("time_budget")) {
      time_budget = s["time_budget"].as_seconds();
      if (!(time_budget > 0.0 && time_budget <= lc.sample_time))
        s["time_budget"].fail("time_budget must be in (0, sample_time = " + num(lc.sample_time) + "] seconds, got " +
                              num(time_budget));
    }
    if (s.has("ipopt_max_iterations"))
      lc.design.solver.ipopt_max_iterations = s["ipopt_max_iterations"].as_int(1, 100000);
    if (s.has("mode") && !qp::parse_solver_mode(s["mode"].as_string(), lc.solver_mode))
      s["mode"].fail("mode must be " + in_words(names_of(qp::kSolverModeNames)) + ", got '" + s["mode"].as_string() +
                     "'");
    lc.design.solver.stages = qp::stages_of(lc.solver_mode);
    if (s.has("audit_share") || s.has("audit_tolerance")) {
      if (lc.solver_mode != qp::SolverMode::audit) s.fail("audit_share and audit_tolerance need mode: audit");
      if (s.has("audit_share")) {
        lc.audit.share = s["audit_share"].as_double();
        if (!(lc.audit.share > 0.0 && lc.audit.share <= 1.0))
          s["audit_share"].fail("audit_share must be in (0, 1], got " + num(lc.audit.share));
      }
      if (s.has("audit_tolerance")) {
        lc.audit.tolerance = s["audit_tolerance"].as_double();
        if (!(lc.audit.tolerance > 0.0 && lc.audit.tolerance < 1.0))
          s["audit_tolerance"].fail("audit_tolerance must be in (0, 1), got " + num(lc.audit.tolerance));
      }
    }
  }
  lc.design.solver.time_budget_ns = static_cast<std::int64_t>(time_budget * 1e9);
  // Every Move reports each controller's solve time (ControllerSolve.solve_time_ns).
  lc.design.solver.measure_time = true;
}

// `certification` (the level a blend needs; true and false are aliases) and `supervisor` (what
// a lost supervisor means).
void parse_certification_and_supervisor(const ConfigNode& node, LoopConfig& lc) {
  if (node.has("certification")) {
    const ConfigNode c = node["certification"];
    c.expect_keys({"require", "sdp_max_states"});
    if (c.has("sdp_max_states")) lc.certification.options.sdp_max_states = c["sdp_max_states"].as_int(0, 1000);
    if (c.has("require")) {
      // A level by its name, or the YAML aliases true (frozen: some certificate) and false (none).
      const ConfigNode r = c["require"];
      const std::string text = r.is_scalar() ? r.yaml().Scalar() : std::string();
      if (text == "true" || text == "false") {
        lc.certification.require = text == "true" ? CertificateLevel::frozen : CertificateLevel::none;
      } else if (const auto level = parse_name(kCertificateLevelNames, text); level && r.is_scalar()) {
        lc.certification.require = *level;
      } else {
        std::vector<std::string> choices = names_of(kCertificateLevelNames);
        std::reverse(choices.begin(), choices.end());  // strongest first, as configuration.md lists them
        choices.insert(choices.end(), {"true", "false"});
        r.fail_choices(choices);
      }
    }
  }
  if (node.has("supervisor")) {
    const ConfigNode sv = node["supervisor"];
    sv.expect_keys({"on_liveliness_lost", "failsafe_alpha"});
    if (sv.has("on_liveliness_lost")) {
      lc.supervisor.on_liveliness_lost = sv["on_liveliness_lost"].as_enum(kSupervisorLostActionNames);
      if (lc.supervisor.on_liveliness_lost == SupervisorLostAction::failsafe && lc.design.controllers.size() == 1)
        sv["on_liveliness_lost"].fail("failsafe needs two or three controllers; this loop has one");
    }
    if (sv.has("failsafe_alpha")) {
      if (lc.design.controllers.size() != 2)
        sv["failsafe_alpha"].fail("failsafe_alpha is for two controllers (three go to the fail-safe controller)");
      lc.supervisor.failsafe_alpha = sv["failsafe_alpha"].as_double_in(0.0, 1.0);
    }
  }
}

// `loop_id`, `plant` (the only writer the loop accepts, when set) and `description`.
void parse_identity(const ConfigNode& node, LoopConfig& lc) {
  const ConfigNode id = node.required("loop_id");
  lc.loop_id = id.as_string();
  if (auto e = identifier_problem(lc.loop_id, "loop_id")) id.fail(*e);
  if (node.has("plant")) {
    // The plant's name (armpc-plant --requester) travels in Status.refused_writer: an identifier too.
    lc.plant = node["plant"].as_string();
    if (auto e = identifier_problem(lc.plant, "plant")) node["plant"].fail(*e);
  }
  if (node.has("description")) lc.description = node["description"].as_string();
}

// `alpha` and `failsafe`, the blend the loop starts with (a single controller blends nothing).
void parse_blend(const ConfigNode& node, LoopConfig& lc) {
  if (node.has("alpha")) lc.alpha = node["alpha"].as_double_in(0.0, 1.0);
  if (node.has("failsafe")) {
    if (lc.design.controllers.size() != 3)
      node["failsafe"].fail("failsafe needs three controllers (the third is the fail-safe)");
    lc.failsafe = node["failsafe"].as_double_in(0.0, 1.0);
  }
  if (lc.design.controllers.size() == 1 && lc.alpha != 0.0)
    node["alpha"].fail("alpha blends two controllers; this loop has one");
}

// `timeouts` (a sample's age limit, default 2 Ts; missing samples before holding), `seq_window`
// and `output_service` (good samples before an output returns).
void parse_timeouts(const ConfigNode& node, LoopConfig& lc) {
  lc.timeouts.max_sample_age = 2.0 * lc.sample_time;
  if (node.has("timeouts")) {
    const ConfigNode t = node["timeouts"];
    t.expect_keys({"max_sample_age", "hold_after_missing"});
    if (t.has("max_sample_age")) {
      lc.timeouts.max_sample_age = t["max_sample_age"].as_seconds();
    }
    if (t.has("hold_after_missing")) lc.timeouts.hold_after_missing = t["hold_after_missing"].as_int(1, 1000000);
  }
  if (node.has("seq_window")) lc.seq_window = parse_seq_windows(node["seq_window"]);
  if (node.has("output_service")) {
    const ConfigNode os = node["output_service"];
    os.expect_keys({"return_after"});
    if (os.has("return_after")) lc.output_service.return_after = os["return_after"].as_int(1, 1000000);
  }
}

// `setpoint`, one per output, each inside its output's measurement range (zero by default).
void parse_setpoint(const ConfigNode& node, LoopConfig& lc) {
  const int ny = lc.design.model.ny();
  lc.setpoint = Vector::Zero(ny);
  if (node.has("setpoint")) {
    lc.setpoint = node["setpoint"].as_vector(ny, true, "ny = " + std::to_string(ny) + " entries (one per output)");
    for (int i = 0; i < ny; ++i) {
      const double lo = lc.measurement_range.y_min(i), hi = lc.measurement_range.y_max(i);
      if (lc.setpoint(i) < lo || lc.setpoint(i) > hi)
        entry(node, "setpoint", i)
            .fail("setpoint " + num(lc.setpoint(i)) +
                  (ny > 1 ? " for output " + std::to_string(i + 1) : std::string()) +
                  " is outside measurement_range [" + num(lo) + ", " + num(hi) +
                  "]: the output cannot be measured there");
    }
  }
}

// `input_names`, `output_names` and `disturbance_names`: as given, else the model file's, else
// u1.., y1.., d1...
void parse_signal_names(const ConfigNode& node, LoopConfig& lc) {
  const int ny = lc.design.model.ny(), nu = lc.design.model.nu();
  const auto names = [&](const char* key, int count, const std::vector<std::string>& from_model, const char* prefix) {
    const ConfigNode n = node[key];
    if (!n.defined()) return from_model.empty() ? default_names(prefix, count) : from_model;
    auto v = n.as_string_list();
    if (static_cast<int>(v.size()) != count)
      n.fail("expected " + std::to_string(count) + " names, got " + std::to_string(v.size()));
    return v;
  };
  lc.input_names = names("input_names", nu, lc.model.metadata.input_names, "u");
  lc.output_names = names("output_names", ny, lc.model.metadata.output_names, "y");
  // Measured disturbances: their number is the model's (its disturbance blocks); only names here.
  const int nd = lc.design.model.nd();
  if (node.has("disturbance_names") && nd == 0)
    node["disturbance_names"].fail(
        "the loop's model has no measured disturbances (no disturbance blocks), so there is nothing to name");
  lc.disturbance_names = names("disturbance_names", nd, lc.model.metadata.disturbance_names, "d");
}

}  // namespace

LoopConfig parse_loop(const ConfigNode& node) {
  node.expect_keys({"loop_id",
                    "plant",
                    "description",
                    "sample_time",
                    "model",
                    "controllers",
                    "limits",
                    "alpha",
                    "failsafe",
                    "timeouts",
                    "seq_window",
                    "measurement_range",
                    "setpoint",
                    "certification",
                    "solver",
                    "supervisor",
                    "input_names",
                    "output_names",
                    "trend",
                    "performance",
                    "reference_preview",
                    "output_service",
                    "disturbance_names"});
  LoopConfig lc;
  lc.source = node.location();
  parse_identity(node, lc);
  lc.sample_time = node.required("sample_time").as_seconds();
  lc.model = parse_model(node.required("model"), lc.sample_time);
  lc.design.model = lc.model.model;
  lc.controllers_source = parse_controllers_and_limits(node, lc.design).location();
  parse_blend(node, lc);
  parse_timeouts(node, lc);
  lc.measurement_range = parse_measurement_range(node["measurement_range"], lc.design.model.ny(), lc.design.model.nu());
  check_limits_inside_range(node, lc.design.limits, lc.measurement_range);
  parse_setpoint(node, lc);
  parse_solver(node, lc);
  parse_certification_and_supervisor(node, lc);
  if (node.has("trend")) {
    const ConfigNode t = node["trend"];
    t.expect_keys({"decimation"});
    if (t.has("decimation"))
      lc.trend_decimation = static_cast<std::uint32_t>(t["decimation"].as_int(0, max_trend_decimation));
  }
  if (node.has("performance")) parse_performance(node["performance"], lc.performance);
  parse_signal_names(node, lc);
  if (auto e = lc.design.validate()) node.fail(*e);
  return lc;
}

ConfigNode parse_controllers_and_limits(const ConfigNode& node, LoopDesign& design) {
  const int ny = design.model.ny(), nu = design.model.nu();
  ConfigNode controllers = node.required("controllers");
  design.controllers = parse_controllers(controllers, ny, nu);
  check_steady_state_weights(controllers, design.controllers, design.model);
  design.limits = parse_limits(node["limits"], nu);
  design.output_limits = parse_output_limits(node["limits"], ny);
  if (node.has("reference_preview")) design.reference_preview = node["reference_preview"].as_bool();
  return controllers;
}

LoopConfig parse_loop(const YAML::Node& node, const ParseContext& context) {
  const std::filesystem::path base = context.base_dir.empty() ? std::filesystem::path(".") : context.base_dir;
  return parse_loop(ConfigNode(node, context.file, base, context.key_path, 0));
}

std::vector<LoopConfig> parse_loops(const ConfigNode& list) {
  if (!list.is_sequence() || list.size() == 0) list.fail("expected a list of loops, got " + list.describe());
  std::vector<LoopConfig> loops;
  for (std::size_t i = 0; i < list.size(); ++i) loops.push_back(parse_loop(list.at(i)));
  if (const auto twice = duplicate_loop_id(loops))
    list.at(twice->second)["loop_id"].fail("loop_id \"" + loops[twice->second].loop_id + "\" is already used at " +
                                           loops[twice->first].source.to_string());
  return loops;
}

std::optional<std::pair<std::size_t, std::size_t>> duplicate_loop_id(const std::vector<LoopConfig>& loops) {
  std::vector<std::size_t> order(loops.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  // By id, then by position: equal ids end up adjacent, the earlier definition first.
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return loops[a].loop_id != loops[b].loop_id ? loops[a].loop_id < loops[b].loop_id : a < b;
  });
  std::optional<std::pair<std::size_t, std::size_t>> first;
  for (std::size_t k = 1; k < order.size(); ++k)
    if (loops[order[k]].loop_id == loops[order[k - 1]].loop_id &&
        (!first || order[k] < first->second))  // the earliest second definition in the file
      first = std::make_pair(order[k - 1], order[k]);
  return first;
}

std::vector<LoopConfig> parse_loops_file(const ConfigNode& root) {
  root.expect_keys({"loops"});
  return parse_loops(root.required("loops"));
}

std::vector<LoopConfig> load_loops_file(const std::string& path) {
  return parse_loops_file(ConfigNode::load_file(path));
}

}  // namespace armpc::config
