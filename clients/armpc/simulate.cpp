// armpc simulate CONFIG.yaml [--csv OUT.csv] [--quiet]: closed loop without a network, metrics
// per setpoint step and over the run, the trace as CSV; with measured disturbances, J with and
// without the feed-forward.
#include <algorithm>
#include <iostream>
#include <memory>
#include <optional>
#include <set>
#include <sstream>

#include <spdlog/spdlog.h>

#include "config/simulation_config.hpp"
#include "config/trace_csv.hpp"
#include "core/analysis/response_metrics.hpp"
#include "subcommand.hpp"
#include "table.hpp"

namespace armpc::tool {

namespace {

struct SimulateOptions {
  std::string config;
  std::string csv;
  bool quiet = false;
};

std::string describe_model(const config::ModelConfig& m) {
  std::ostringstream s;
  s << "mu = " << m.model.mu() << ", n = " << m.model.n() << " (";
  switch (m.form) {
    case config::ModelForm::markov: s << "ARMarkov blocks"; break;
    case config::ModelForm::transfer_function: s << "exact from the transfer function"; break;
    case config::ModelForm::model_file: s << m.model_file; break;
  }
  return s.str() + ")";
}

std::string describe_controller(const ControllerTuning& t) {
  std::ostringstream s;
  s << t.id << ": N2 = " << t.prediction_horizon << ", M = " << t.control_horizon;
  if (t.move_weight.size()) s << ", lambda = " << format_value(t.move_weight.maxCoeff(), 3);
  if (t.steady_state_weight > 0.0) s << ", gamma_inf = " << format_value(t.steady_state_weight, 3);
  return s.str();
}

void print_report(std::ostream& out, const config::SimulationConfig& sc, const sim::ClosedLoopTrace& tr,
                  const std::string& csv, std::size_t csv_columns) {
  const auto& s = sc.scenario;
  const int ny = s.plant.ny, nu = s.plant.nu;
  out << "armpc simulate " << sc.file << "\n";
  if (!sc.description.empty()) out << "  " << sc.description << "\n";
  out << "  plant " << ny << "x" << nu << " (outputs x inputs), Ts = " << format_value(sc.sample_time) << ", "
      << s.samples << " samples\n";
  out << "  model " << describe_model(sc.model) << "\n";
  for (std::size_t i = 0; i < s.loop.controllers.size(); ++i) {
    const char* role = s.loop.controllers.size() == 1 ? ""
                       : i == 0                       ? "  (alpha = 0)"
                       : i == 1                       ? "  (alpha = 1)"
                                                      : "  (fail-safe)";
    out << "  controller " << describe_controller(s.loop.controllers[i]) << role << "\n";
  }

  // Windows of the step metrics end at the next event of any kind.
  std::vector<long> boundaries;
  for (const auto& d : s.disturbances) boundaries.push_back(d.start);
  for (const auto& d : s.measured_disturbances) boundaries.push_back(d.start);
  for (const auto& p : s.alpha.points) boundaries.push_back(p.first);
  for (const auto& p : s.failsafe.points) boundaries.push_back(p.first);
  const Vector r_before = Vector::Zero(ny);  // the setpoint schedule is zero before its first point
  const auto steps = analysis::setpoint_step_metrics(tr.r, tr.y, boundaries, &r_before);

  out << "\nSetpoint steps (times in samples; rise 10-90 %, settling into the 2 % band)\n";
  if (steps.empty()) {
    out << "  none: the setpoint does not change\n";
  } else {
    TextTable t;
    t.column("output", TextTable::Align::left)
        .column("k")
        .column("r from")
        .column("r to")
        .column("rise")
        .column("settling")
        .column("overshoot %")
        .column("window");
    for (const auto& m : steps) {
      const long window = m.end - m.step.k;
      t.row({"y" + std::to_string(m.step.output + 1), std::to_string(m.step.k), format_value(m.step.from),
             format_value(m.step.to), m.rise_time ? format_value(*m.rise_time, 3) : "not reached",
             m.settling_time ? std::to_string(*m.settling_time) : "> " + std::to_string(window),
             format_value(m.overshoot_percent, 3), std::to_string(m.step.k) + ".." + std::to_string(m.end - 1)});
    }
    t.print(out);
  }

  out << "\nInputs over the run\n";
  const Vector var_u = analysis::row_variance(tr.u), var_du = analysis::row_variance(tr.du);
  TextTable ti;
  ti.column("input", TextTable::Align::left)
      .column("var(u)")
      .column("var(du)")
      .column("min u")
      .column("max u")
      .column("max |du|");
  for (int i = 0; i < nu; ++i)
    ti.row({"u" + std::to_string(i + 1), format_value(var_u(i)), format_value(var_du(i)),
            format_value(tr.u.row(i).minCoeff()), format_value(tr.u.row(i).maxCoeff()),
            format_value(tr.du.row(i).cwiseAbs().maxCoeff())});
  ti.print(out);

  const double lambda = sc.cost_input_weight;
  const double j = analysis::performance_cost(tr.r, tr.y, tr.u, lambda);
  const std::string last = std::to_string(tr.y.cols() - 1);
  out << "\nCost J (6.35), samples i = 1.." << last
      << ": sum (r(i-1) - y(i))'(r(i-1) - y(i)) + lambda u(i)'u(i) = " << format_value(j, 6)
      << "   (lambda = cost_input_weight = " << format_value(lambda) << ")\n"
      << "  as the thesis counts it: y(i) against the setpoint r(i-1) the controller aimed it at, so the sample at\n"
      << "  which a setpoint step arrives (no controller can react to it) does not count\n"
      << "  same-sample sum over k = 0.." << last
      << ", (r(k) - y(k))'(r(k) - y(k)) + lambda u(k)'u(k), which counts it: "
      << format_value(analysis::same_sample_cost(tr.r, tr.y, tr.u, lambda), 6) << "\n";
  if (!csv.empty()) out << "CSV: " << csv << " (" << tr.k.size() << " rows, " << csv_columns << " columns)\n";
}

// Solver path and status of every controller per sample: "path_<id>", "status_<id>" (and the
// solve time in microseconds when the loop is constrained).
std::vector<config::CsvColumn> solver_columns(const LoopDesign& loop, const sim::ClosedLoopTrace& tr) {
  std::vector<config::CsvColumn> cols;
  for (std::size_t c = 0; c < loop.controllers.size(); ++c) {
    std::vector<std::string> path, status;
    std::vector<double> time_us;
    for (const auto& reps : tr.reports) {
      path.emplace_back(solver_path_name(reps[c]));
      status.emplace_back(reps[c].constrained ? qp::to_string(reps[c].status) : "solved");
      time_us.push_back(double(reps[c].time_ns) * 1e-3);
    }
    const std::string& id = loop.controllers[c].id;
    cols.push_back({"path_" + id, std::move(path)});
    cols.push_back({"status_" + id, std::move(status)});
    if (loop.limits.any_finite()) cols.push_back({"solve_us_" + id, std::move(time_us)});
  }
  return cols;
}

// How often each solver stage answered, per controller (constrained loops only).
void print_solver_summary(std::ostream& out, const LoopDesign& loop, const sim::ClosedLoopTrace& tr) {
  if (!loop.limits.any_finite() || tr.reports.empty()) return;
  out << "\nSolver stages that answered (share of intervals)\n";
  TextTable t;
  t.column("controller", TextTable::Align::left);
  for (int s = 0; s < qp::kStageCount; ++s) t.column(qp::to_string(static_cast<qp::Stage>(s)));
  t.column("recovering");
  for (std::size_t c = 0; c < loop.controllers.size(); ++c) {
    std::vector<long> count(qp::kStageCount, 0);
    long recovering = 0;
    for (const auto& reps : tr.reports) {
      ++count[static_cast<std::size_t>(reps[c].stage)];
      recovering += reps[c].recovering ? 1 : 0;
    }
    std::vector<std::string> row{loop.controllers[c].id};
    for (long n : count) row.push_back(format_value(100.0 * double(n) / double(tr.reports.size()), 3) + " %");
    row.push_back(std::to_string(recovering));
    t.row(row);
  }
  t.print(out);
}

// J (6.35) of the run with the feed-forward and of the same run without it: the plant driven by
// the same d, the controller not told it (its d blocks add nothing: plain feedback).
void print_feed_forward(std::ostream& out, const config::SimulationConfig& sc, const sim::ClosedLoopTrace& with,
                        const sim::ClosedLoopTrace& without) {
  const double lambda = sc.cost_input_weight;
  const double j_ff = analysis::performance_cost(with.r, with.y, with.u, lambda);
  const double j_noff = analysis::performance_cost(without.r, without.y, without.u, lambda);
  out << "\nMeasured-disturbance feed-forward (" << sc.scenario.loop.model.nd()
      << " measured disturbance(s), the same d on the plant in both runs)\n";
  TextTable t;
  t.column("run", TextTable::Align::left).column("J (6.35)").column("max |r - y|");
  t.row({"with feed-forward", format_value(j_ff, 6), format_value((with.r - with.y).cwiseAbs().maxCoeff(), 4)});
  t.row({"without (feedback only)", format_value(j_noff, 6),
         format_value((without.r - without.y).cwiseAbs().maxCoeff(), 4)});
  t.print(out);
  out << "  J_ff / J_noff = " << (j_noff > 0.0 ? format_value(j_ff / j_noff, 4) : std::string("-")) << "\n";
}

}  // namespace

Subcommand add_simulate_command(CLI::App& app) {
  auto opt = std::make_shared<SimulateOptions>();
  CLI::App* cmd = app.add_subcommand("simulate", "Run a closed-loop simulation from a simulation file");
  cmd->add_option("config", opt->config, "Simulation file (YAML; docs/configuration.md)")->required();
  cmd->add_option("--csv", opt->csv, "Write the trace to this CSV file (one row per sample)");
  cmd->add_flag("-q,--quiet", opt->quiet, "Print nothing but errors");
  return {cmd, [opt]() {
            const config::SimulationConfig sc = config::load_simulation(opt->config);
            // run_simulation: a design that fails is a configuration error at the file's controllers.
            const sim::ClosedLoopTrace tr = config::run_simulation(sc);
            std::optional<sim::ClosedLoopTrace> without_feed_forward;
            if (sc.scenario.loop.model.nd() > 0) {
              config::SimulationConfig plain = sc;
              plain.scenario.feed_forward = false;
              without_feed_forward = config::run_simulation(plain);
            }
            const bool failsafe = sc.scenario.loop.controllers.size() == 3;
            std::size_t columns = 0;
            if (!opt->csv.empty()) {
              const auto extra = solver_columns(sc.scenario.loop, tr);
              config::write_trace_csv(opt->csv, tr, failsafe, extra);
              columns = config::trace_columns(tr, failsafe).size() + extra.size();
            }
            if (!opt->quiet) {
              print_report(std::cout, sc, tr, opt->csv, columns);
              print_solver_summary(std::cout, sc.scenario.loop, tr);
              if (without_feed_forward) print_feed_forward(std::cout, sc, tr, *without_feed_forward);
            }
            if (!tr.y.allFinite() || !tr.u.allFinite()) {
              spdlog::error("the closed loop produced non-finite values (unstable or diverging loop)");
              return int(exit_runtime_failure);
            }
            return int(exit_ok);
          }};
}

}  // namespace armpc::tool
