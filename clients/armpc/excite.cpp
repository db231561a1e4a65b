// armpc excite --out TEST.csv [--signal prbs|steps] [--inputs NU] [--amplitude A1,..] [--offset U1,..]
//              [--switching-time S] [--samples N] [--sample-time TS] [--seed N]
// An open-loop test signal for identification (core/ident/excitation.hpp) as a CSV with
// columns k, t, u1..u_nu: what `armpc-plant --open-loop` applies to the plant (the service off),
// whose trace CSV `armpc identify` then reads.
#include <cmath>
#include <iostream>
#include <memory>
#include <sstream>

#include "config/config_error.hpp"
#include "config/limits.hpp"
#include "config/model_config.hpp"
#include "config/trace_csv.hpp"
#include "core/ident/excitation.hpp"
#include "subcommand.hpp"

namespace armpc::tool {

namespace {

struct ExciteOptions {
  std::string out, signal = "prbs", amplitude = "1", offset = "0";
  int inputs = 1;
  long samples = 1000;
  double switching_time = 1.0, sample_time = 1.0;
  std::uint32_t seed = 1;
  bool quiet = false;
};

// "a" (one value for every input) or "a1,..,a_nu".
Vector per_input(const std::string& text, int inputs, const char* option) {
  std::vector<double> v;
  std::stringstream in(text);
  for (std::string cell; std::getline(in, cell, ',');) {
    std::size_t used = 0;
    double x = 0.0;
    try {
      x = std::stod(cell, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != cell.size() || !std::isfinite(x))
      throw config::ConfigError("", 0, option,
                                "entry " + std::to_string(v.size() + 1) + " is \"" + cell + "\", not a finite number");
    v.push_back(x);
  }
  if (v.size() == 1) return Vector::Constant(inputs, v[0]);
  if (static_cast<int>(v.size()) != inputs)
    throw config::ConfigError(
        "", 0, option,
        "give one value, or one per input (" + std::to_string(inputs) + "), got " + std::to_string(v.size()));
  return Eigen::Map<const Vector>(v.data(), inputs);
}

ident::ExcitationOptions parse(const ExciteOptions& o) {
  ident::ExcitationOptions e;
  e.shape = *parse_name(ident::kExcitationShapeNames, o.signal);  // --signal's IsMember checked it
  e.inputs = o.inputs;
  e.samples = o.samples;
  e.amplitude = per_input(o.amplitude, o.inputs, "--amplitude");
  e.offset = per_input(o.offset, o.inputs, "--offset");
  e.seed = o.seed;
  const double hold = o.switching_time / o.sample_time;
  if (std::abs(hold - std::round(hold)) > 1e-9 * std::max(1.0, hold) || std::round(hold) < 1.0)
    throw config::ConfigError(
        "", 0, "--switching-time",
        "must be a whole number (>= 1) of sample times (Ts = " + config::format_number(o.sample_time) + ")");
  e.switching_samples = static_cast<int>(std::round(hold));
  if (auto err = e.validate()) throw config::ConfigError("", 0, "--amplitude", *err);
  return e;
}

int run_excite(const ExciteOptions& o) {
  const ident::ExcitationOptions e = parse(o);
  const Matrix u = ident::excitation_signal(e);
  std::vector<config::CsvColumn> cols;
  std::vector<long> k(static_cast<std::size_t>(u.cols()));
  std::vector<double> t(k.size());
  for (std::size_t i = 0; i < k.size(); ++i) {
    k[i] = static_cast<long>(i);
    t[i] = static_cast<double>(i) * o.sample_time;
  }
  cols.push_back({"k", k});
  cols.push_back({"t", t});
  for (Eigen::Index j = 0; j < u.rows(); ++j) {
    std::vector<double> v(static_cast<std::size_t>(u.cols()));
    for (Eigen::Index i = 0; i < u.cols(); ++i) v[static_cast<std::size_t>(i)] = u(j, i);
    cols.push_back({"u" + std::to_string(j + 1), std::move(v)});
  }
  config::write_csv_file(o.out, cols);
  if (!o.quiet)
    std::cout << "armpc excite: " << o.signal << ", " << o.inputs << " input(s), " << o.samples
              << " samples, switching every " << e.switching_samples << " sample(s)"
              << (o.signal == "prbs" ? ", seed " + std::to_string(o.seed) : "") << "\n  " << o.out << " (columns k, t, "
              << (o.inputs == 1 ? std::string("u1") : "u1..u" + std::to_string(o.inputs)) << ")\n";
  return exit_ok;
}

}  // namespace

Subcommand add_excite_command(CLI::App& app) {
  auto o = std::make_shared<ExciteOptions>();
  CLI::App* cmd =
      app.add_subcommand("excite", "Write an open-loop test signal (PRBS or steps) for armpc-plant --open-loop");
  cmd->add_option("--out,-o", o->out, "CSV file to write (columns k, t, u1..u_nu)")->required();
  cmd->add_option("--signal", o->signal, "prbs (maximal-length sequence) or steps (one input at a time)")
      ->check(CLI::IsMember(names_of(ident::kExcitationShapeNames)))
      ->capture_default_str();
  cmd->add_option("--inputs", o->inputs, "Number of inputs nu")->check(CLI::Range(1, 64))->capture_default_str();
  cmd->add_option("--amplitude", o->amplitude, "Amplitude around the offset: one value or one per input")
      ->capture_default_str();
  cmd->add_option("--offset", o->offset, "Operating point the signal moves around: one value or one per input")
      ->capture_default_str();
  cmd->add_option("--switching-time", o->switching_time, "PRBS bit length / step hold, seconds (a multiple of Ts)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--samples", o->samples, "Length of the signal in samples")
      ->check(CLI::Range(1L, 100000000L))
      ->capture_default_str();
  cmd->add_option("--sample-time", o->sample_time, "Sample time Ts, seconds")
      ->check(CLI::Range(config::min_duration_s, config::max_duration_s))
      ->capture_default_str();
  cmd->add_option("--seed", o->seed, "PRBS register start")->capture_default_str();
  cmd->add_flag("-q,--quiet", o->quiet, "Print nothing but errors");
  return {cmd, [o]() { return run_excite(*o); }};
}

}  // namespace armpc::tool
