// armpc tune CONFIG.yaml --target TARGET: picks alpha (or one controller's lambda or gamma_inf)
// by a derivative-free NLopt search (BOBYQA, or COBYLA with a constraint; chapter 11):
//   min-cost      minimise J (6.35, simulated) [subject to var(du) <= --max-var-du]
//   settling      reach the settling time --settling-time of the first setpoint step
//   lqg-distance  the smallest distance to the LQG curve (10.5)
// var(du) and the LQG distance are the stationary values under the noise model (Lyapunov).
#include <cmath>
#include <iostream>
#include <map>
#include <memory>
#include <vector>

#include "config/command_line.hpp"
#include "config/config_error.hpp"
#include "config/simulation_config.hpp"
#include "core/analysis/loop_analysis.hpp"
#include "core/analysis/parameter_search.hpp"
#include "subcommand.hpp"
#include "table.hpp"

namespace armpc::tool {

namespace {

// A command-line value that cannot be used: exit code 2, like a configuration error.
config::ConfigError usage_error(const std::string& file, const std::string& message) {
  return config::ConfigError(file, 0, "command line", message);
}

enum class Target { min_cost, settling, lqg_distance };
constexpr std::array<EnumName<Target>, 3> kTargetNames{
    {{Target::min_cost, "min-cost"}, {Target::settling, "settling"}, {Target::lqg_distance, "lqg-distance"}}};
enum class Parameter { alpha, lambda, gamma_inf };
constexpr std::array<EnumName<Parameter>, 3> kParameterNames{
    {{Parameter::alpha, "alpha"}, {Parameter::lambda, "lambda"}, {Parameter::gamma_inf, "gamma_inf"}}};

struct TuneOptions {
  std::string config;
  Target target = Target::min_cost;
  Parameter parameter = Parameter::alpha;
  std::string controller;
  double lower = NAN, upper = NAN;
  double max_var_du = NAN;
  double settling_time = NAN;
  int grid_points = 11;
  int max_evaluations = 40;
  analysis::SearchAlgorithm algorithm = analysis::SearchAlgorithm::bobyqa;
  analysis::NoiseModel noise;
};

const char* parameter_name(Parameter p) { return name_in(kParameterNames, p, "unknown"); }

struct Evaluated {
  double j = NAN, var_du = NAN, var_y = NAN, distance = NAN;
  std::optional<long> settling;
  bool stable = false;
};

// The search bounds from the command line, checked before any file is read: alpha in [0, 1],
// a weight (lambda, gamma_inf) >= 0.
analysis::ScalarSearchOptions search_options(const TuneOptions& opt) {
  analysis::ScalarSearchOptions so;
  so.lower = std::isfinite(opt.lower) ? opt.lower : 0.0;
  so.upper = std::isfinite(opt.upper) ? opt.upper : opt.parameter == Parameter::alpha ? 1.0 : 10.0;
  so.grid_points = opt.grid_points;
  so.max_evaluations = opt.max_evaluations;
  so.constrained = opt.target == Target::min_cost && std::isfinite(opt.max_var_du);
  so.algorithm = opt.algorithm;
  if (auto e = so.validate()) throw usage_error(opt.config, *e);
  if (opt.parameter == Parameter::alpha && (so.lower < 0.0 || so.upper > 1.0))
    throw usage_error(opt.config, "tune: alpha bounds must lie in [0, 1]");
  if (opt.parameter != Parameter::alpha && so.lower < 0.0)
    throw usage_error(opt.config, std::string("tune --min: ") + parameter_name(opt.parameter) +
                                      " is a weight and must be >= 0, got " + std::to_string(so.lower));
  if (opt.target == Target::settling && !(opt.settling_time > 0))
    throw usage_error(opt.config, "tune --target settling needs --settling-time > 0");
  return so;
}

// Which controller a lambda or gamma_inf search retunes (the first unless --controller names
// one); an alpha search needs two controllers.
std::size_t tuned_controller(const TuneOptions& opt, const std::vector<ControllerTuning>& tunings) {
  std::size_t index = 0;
  if (opt.parameter == Parameter::alpha) {
    if (tunings.size() < 2) throw usage_error(opt.config, "tune --parameter alpha needs a file with two controllers");
  } else if (!opt.controller.empty()) {
    index = tunings.size();
    for (std::size_t i = 0; i < tunings.size(); ++i)
      if (tunings[i].id == opt.controller) index = i;
    if (index == tunings.size()) throw usage_error(opt.config, "tune: no controller with id '" + opt.controller + "'");
  }
  return index;
}

// One point of the search: the closed loop at the parameter's value, its stationary variances
// and distance to the plant's LQG curve (same noise model; none when unstable), and the
// simulated J (6.35) and settling time.
class TuneEvaluator {
 public:
  TuneEvaluator(const TuneOptions& opt, const config::SimulationConfig& sc, std::size_t index)
      : opt_(opt),
        sc_(sc),
        index_(index),
        // The file's own design, once: a failure is a configuration error at its controllers.
        loops_(config::designed_at(sc.controllers_source, [&] { return analysis::controller_loops(sc.scenario); })),
        curve_(analysis::lqg_tradeoff_curve(loops_[0].plant, loops_[0].plant,
                                            sc.scenario.loop.controllers[0].q(sc.scenario.plant.ny), opt.noise)) {}

  Evaluated operator()(double p) const {
    const sim::ClosedLoopScenario& base = sc_.scenario;
    Evaluated ev;
    sim::ClosedLoopScenario s = base;
    double alpha = 0.0;
    analysis::LoopMatrices loop;
    if (opt_.parameter == Parameter::alpha) {
      alpha = p;
      loop = analysis::blended_loop(loops_[0], loops_[1], p);
    } else {
      ControllerTuning t = base.loop.controllers[index_];
      if (opt_.parameter == Parameter::lambda) t.move_weight = Vector::Constant(base.plant.nu, p);
      else t.steady_state_weight = p;
      s.loop.controllers = {t};  // the controller alone
      loop = analysis::loop_matrices(loops_[0].plant, base.loop.model, ControllerDesign(base.loop.model, t));
    }
    ev.stable = spectral_radius(loop.a_cl) < 1.0;
    if (ev.stable) {
      const analysis::LoopVariances v = analysis::closed_loop_variances(loop, opt_.noise);
      ev.var_du = v.sum_du();
      ev.var_y = v.sum_y();
      ev.distance = analysis::distance_to_curve(curve_, ev.var_du, ev.var_y).log_distance;
    }
    const analysis::SimulatedPerformance sp = analysis::simulated_performance(s, alpha, sc_.cost_input_weight);
    ev.j = sp.finite ? sp.cost_j : INFINITY;
    ev.settling = sp.settling_time;
    return ev;
  }

 private:
  const TuneOptions& opt_;
  const config::SimulationConfig& sc_;
  std::size_t index_;
  std::vector<analysis::LoopMatrices> loops_;
  analysis::LqgCurve curve_;
};

// What is searched, over which interval, for which target, by which algorithm.
void print_tune_header(const config::SimulationConfig& sc, const TuneOptions& opt,
                       const analysis::ScalarSearchOptions& so, std::size_t index, std::ostream& out) {
  out << "armpc tune " << sc.file << ": " << parameter_name(opt.parameter);
  if (opt.parameter != Parameter::alpha) out << " of controller " << sc.scenario.loop.controllers[index].id;
  out << " in [" << format_value(so.lower) << ", " << format_value(so.upper) << "], target ";
  switch (opt.target) {
    case Target::min_cost:
      out << "minimise J (6.35, simulated)";
      if (so.constrained)
        out << " subject to var(du) <= " << format_value(opt.max_var_du) << " (stationary, noise model)";
      break;
    case Target::settling: out << "settling time " << format_value(opt.settling_time) << " samples"; break;
    case Target::lqg_distance: out << "smallest distance to the LQG curve"; break;
  }
  out << "\n  coarse grid of " << so.grid_points << " points, then NLopt "
      << analysis::to_string(so.constrained ? analysis::SearchAlgorithm::cobyla : so.algorithm) << "\n";
}

// The search's objective (and constraint, <= 0 when feasible) at an evaluated point: an unstable
// loop is infinitely bad.
analysis::SearchEvaluation target_value(const TuneOptions& opt, bool constrained, long samples, const Evaluated& ev) {
  analysis::SearchEvaluation e;
  switch (opt.target) {
    case Target::min_cost:
      e.objective = ev.stable ? ev.j : INFINITY;
      e.constraint = constrained ? (ev.stable ? ev.var_du - opt.max_var_du : INFINITY) : -1.0;
      break;
    case Target::settling: {
      const double ts = ev.settling ? double(*ev.settling) : double(samples);
      // Squared miss plus a small share of J: ties on the integer settling time go to the lower cost.
      e.objective = ev.stable ? (ts - opt.settling_time) * (ts - opt.settling_time) + 1e-6 * ev.j : INFINITY;
      break;
    }
    case Target::lqg_distance: e.objective = ev.stable ? ev.distance : INFINITY; break;
  }
  return e;
}

// The value found and its figures; a runtime failure when no value meets the constraint.
int print_tune_result(const TuneOptions& opt, const analysis::ScalarSearchResult& r, const Evaluated& best,
                      std::ostream& out) {
  out << "\nResult: " << parameter_name(opt.parameter) << " = " << format_value(r.x, 6) << " after " << r.evaluations
      << " evaluations (" << analysis::to_string(r.algorithm) << ": " << r.stop_reason << ")\n";
  TextTable t;
  t.column("J sim").column("var(du)").column("var(y)").column("settling").column("LQG distance").column("feasible");
  t.row({format_value(best.j, 6), format_value(best.var_du), format_value(best.var_y),
         best.settling ? std::to_string(*best.settling) : "-", format_value(best.distance, 3),
         r.feasible ? "yes" : "no"});
  t.print(out);
  if (!r.feasible) {
    out << "  no value in the interval meets var(du) <= " << format_value(opt.max_var_du)
        << ": the least violating one is shown\n";
    return exit_runtime_failure;
  }
  return exit_ok;
}

int tune(const TuneOptions& opt, std::ostream& out) {
  if (auto e = opt.noise.validate()) throw usage_error(opt.config, *e);
  const analysis::ScalarSearchOptions so = search_options(opt);
  const config::SimulationConfig sc = config::load_simulation(opt.config);
  const std::size_t index = tuned_controller(opt, sc.scenario.loop.controllers);
  const TuneEvaluator evaluate(opt, sc, index);
  print_tune_header(sc, opt, so, index, out);
  Evaluated last;
  std::map<double, Evaluated> seen;
  auto objective = [&](double p) {
    last = evaluate(p);
    seen[p] = last;
    return target_value(opt, so.constrained, sc.scenario.samples, last);
  };
  auto progress = [&](int n, double p, const analysis::SearchEvaluation& e) {
    out << "  eval " << n << ": " << parameter_name(opt.parameter) << " = " << format_value(p, 6)
        << "  J = " << format_value(last.j, 6) << "  var(du) = " << format_value(last.var_du)
        << "  settling = " << (last.settling ? std::to_string(*last.settling) : "-")
        << "  LQG distance = " << format_value(last.distance, 3) << "  objective = " << format_value(e.objective, 6)
        << (so.constrained ? (e.constraint <= 0 ? "  feasible" : "  infeasible") : "") << "\n";
  };
  const analysis::ScalarSearchResult r = analysis::search_scalar(objective, so, progress);
  const Evaluated best = seen.count(r.x) ? seen[r.x] : evaluate(r.x);
  return print_tune_result(opt, r, best, out);
}

}  // namespace

Subcommand add_tune_command(CLI::App& app) {
  auto opt = std::make_shared<TuneOptions>();
  CLI::App* cmd = app.add_subcommand("tune", "Pick alpha, lambda or gamma_inf for a target by an NLopt search");
  cmd->add_option("config", opt->config, "Simulation file (YAML; docs/configuration.md)")->required();
  cmd->add_option("--target", opt->target, "min-cost | settling | lqg-distance")
      ->required()
      ->transform(CLI::CheckedTransformer(config::cli_choices(kTargetNames), CLI::ignore_case));
  cmd->add_option("--parameter", opt->parameter, "alpha (default) | lambda | gamma_inf")
      ->transform(CLI::CheckedTransformer(config::cli_choices(kParameterNames), CLI::ignore_case));
  cmd->add_option("--controller", opt->controller, "Controller id for lambda / gamma_inf (default: the first)");
  cmd->add_option("--min", opt->lower, "Lower bound (default 0)");
  cmd->add_option("--max", opt->upper, "Upper bound (default 1 for alpha, 10 otherwise)");
  cmd->add_option("--max-var-du", opt->max_var_du, "min-cost: limit on the stationary var(du)");
  cmd->add_option("--settling-time", opt->settling_time, "settling: the settling time to reach (samples)");
  cmd->add_option("--grid", opt->grid_points, "Coarse grid points before NLopt")->capture_default_str();
  cmd->add_option("--max-evaluations", opt->max_evaluations, "NLopt evaluations")->capture_default_str();
  // The table's names are the printed ones (BOBYQA, COBYLA); ignore_case lets bobyqa through.
  cmd->add_option("--algorithm", opt->algorithm, "bobyqa (default) | cobyla; a constraint forces cobyla")
      ->transform(CLI::CheckedTransformer(config::cli_choices(analysis::kSearchAlgorithmNames), CLI::ignore_case));
  cmd->add_option("--disturbance-variance", opt->noise.disturbance_variance, "var w of the type-I disturbance")
      ->capture_default_str();
  cmd->add_option("--measurement-variance", opt->noise.measurement_variance, "var of the measurement noise")
      ->capture_default_str();
  return {cmd, [opt]() { return tune(*opt, std::cout); }};
}

}  // namespace armpc::tool
