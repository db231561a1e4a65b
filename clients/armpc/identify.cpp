// armpc identify DATA.csv --inputs u1,u2 --outputs y1,y2 --mu 26 --n 2|auto --out MODEL.yaml
// ARMarkov identification from logged data (thesis chapters 2-4): AUDI loss table for every
// residual order, batch least squares of the chosen order, Markov blocks with confidence
// bounds, fit on a held-out validation split, and a model file for `armpc simulate` and the
// service.
#include <spdlog/spdlog.h>

#include <iomanip>
#include <iostream>
#include <memory>
#include <sstream>

#include "config/config_error.hpp"
#include "config/csv_table.hpp"
#include "config/limits.hpp"
#include "config/model_config.hpp"
#include "core/ident/audi.hpp"
#include "core/ident/data.hpp"
#include "core/ident/fit.hpp"
#include "core/ident/identified_model.hpp"
#include "core/ident/least_squares.hpp"
#include "subcommand.hpp"
#include "table.hpp"

namespace armpc::tool {

namespace {

struct IdentifyOptions {
  std::string data, out, inputs, outputs, n = "auto", detrend = "mean";
  int mu = 1, n_max = 4;
  double sample_time = 1.0, validation = 0.3, confidence = 0.95;
  bool type_i = false, scale = false, quiet = false;
};

std::vector<std::string> split_names(const std::string& s, const char* what) {
  std::vector<std::string> out;
  std::stringstream in(s);
  std::string item;
  while (std::getline(in, item, ','))
    if (!item.empty()) out.push_back(item);
  if (out.empty()) throw config::ConfigError("", 0, what, "name at least one column");
  return out;
}

std::string num(double v, int precision = 4) {
  std::ostringstream o;
  o << std::setprecision(precision) << v;
  return o.str();
}

int run_identify(const IdentifyOptions& o) {
  auto progress = [&](const std::string& what) {
    if (!o.quiet) std::cout << "  .. " << what << std::endl;
  };
  const auto input_names = split_names(o.inputs, "--inputs"), output_names = split_names(o.outputs, "--outputs");
  if (o.mu < 1) throw config::ConfigError("", 0, "--mu", "mu must be >= 1");
  if (!(o.validation >= 0.0 && o.validation < 0.9)) throw config::ConfigError("", 0, "--validation", "must be in [0, 0.9)");
  const bool automatic = o.n == "auto";
  int n_fixed = 0;
  if (!automatic) {
    try {
      std::size_t used = 0;
      n_fixed = std::stoi(o.n, &used);
      if (used != o.n.size() || n_fixed < 0 || n_fixed > config::max_residual_order) throw std::invalid_argument("n");
    } catch (const std::exception&) {
      throw config::ConfigError("", 0, "--n", "expected a whole number in 0.." + std::to_string(config::max_residual_order) +
                                                  " or auto, got \"" + o.n + "\"");
    }
  }
  if (!o.quiet) std::cout << "armpc identify " << o.data << "\n";
  progress("reading " + o.data);
  const config::CsvTable table = config::read_csv_table(o.data);
  const Matrix u_raw = table.signals(input_names), y_raw = table.signals(output_names);
  const int ny = static_cast<int>(y_raw.rows()), nu = static_cast<int>(u_raw.rows());
  const Eigen::Index samples = y_raw.cols();
  if (!o.quiet)
    std::cout << "  " << samples << " samples, " << ny << " outputs, " << nu << " inputs, Ts = " << o.sample_time << "\n";

  // Split first, so trends and scales come from the training part only.
  const ident::DataSplit split = ident::split_train_validation(y_raw, u_raw, 1.0 - o.validation);
  ident::check_excitation(split.train_outputs, split.train_inputs, output_names, input_names);
  const ident::DetrendKind kind = o.detrend == "none"   ? ident::DetrendKind::kNone
                                  : o.detrend == "linear" ? ident::DetrendKind::kLinear
                                                          : ident::DetrendKind::kMean;
  const ident::Detrended yd = ident::detrend(split.train_outputs, kind), ud = ident::detrend(split.train_inputs, kind);
  Matrix y_train = yd.signals, u_train = ud.signals;
  Vector y_scale = Vector::Ones(ny), u_scale = Vector::Ones(nu);
  if (o.scale) {
    y_scale = ident::unit_variance_scaling(y_train).scale;
    u_scale = ident::unit_variance_scaling(u_train).scale;
    y_train = y_scale.cwiseInverse().asDiagonal() * y_train;
    u_train = u_scale.cwiseInverse().asDiagonal() * u_train;
  }
  ident::check_data(y_train, u_train, 1, output_names, input_names);

  // AUDI: the loss of every residual order 0..n_max in one factorization (chapter 3).
  progress("AUDI order selection, residual orders 0.." + std::to_string(std::max(o.n_max, n_fixed)));
  ident::AudiOptions audi_opt;
  audi_opt.mu = o.mu;
  audi_opt.max_order = std::max(o.n_max, n_fixed);
  audi_opt.type_I = o.type_i;
  const ident::AudiResult audi = ident::audi_order_selection(y_train, u_train, audi_opt);
  const int n = automatic ? audi.suggested_order : n_fixed;
  if (!o.quiet) {
    std::cout << "\nAUDI loss per residual order (mu = " << o.mu << ", " << audi.samples << " samples)\n";
    TextTable t;
    t.column("n").column("parameters").column("loss J/N").column("FPE").column("AIC").column("", TextTable::Align::left);
    for (const auto& row : audi.losses)
      t.row({std::to_string(row.order), std::to_string(row.parameters), num(row.loss), num(row.fpe),
             num(row.aic, 6),
             row.order == n ? (automatic ? "<- chosen (knee)" : "<- chosen (--n)") : ""});
    t.print(std::cout);
  }

  progress("least squares, mu = " + std::to_string(o.mu) + ", n = " + std::to_string(n));
  ident::LeastSquaresOptions ls;
  ls.regressor.mu = o.mu;
  ls.regressor.n = n;
  ls.regressor.type_I = o.type_i;
  ls.confidence_level = o.confidence;
  const ident::LeastSquaresResult fit = ident::estimate_armarkov(y_train, u_train, ls);
  const ArmarkovModel model = ident::to_engineering_units(fit.model, y_scale, u_scale);
  if (auto e = config::inert_signal(model)) throw DesignError("the identified model is unusable: " + *e);

  if (!o.quiet) {
    std::cout << "\nMarkov blocks with " << num(100 * o.confidence, 3) << " % confidence bounds (H_0 fixed at 0)\n";
    TextTable t;
    t.column("j").column("output", TextTable::Align::left).column("input", TextTable::Align::left).column("h_j")
        .column("+-");
    for (int j = 0; j < o.mu; ++j)
      for (int i = 0; i < ny; ++i)
        for (int c = 0; c < nu; ++c) {
          const double scale = y_scale(i) / u_scale(c);
          t.row({std::to_string(j), output_names[static_cast<std::size_t>(i)], input_names[static_cast<std::size_t>(c)],
                 num(model.markov_blocks[static_cast<std::size_t>(j)](i, c)),
                 num(scale * (fit.markov_upper[static_cast<std::size_t>(j)](i, c) - fit.model.markov_blocks[static_cast<std::size_t>(j)](i, c)))});
        }
    t.print(std::cout);
  }

  // Fit on the held-out part, with the training trend removed.
  progress("fit on the validation split");
  ident::FitOptions fo;
  fo.type_I = o.type_i;
  const ident::FitReport train_fit = ident::evaluate_fit(model, yd.trend.remove(split.train_outputs), ud.trend.remove(split.train_inputs), fo);
  if (!o.quiet) {
    std::cout << "\nFit (NRMSE %, lower is better; prediction = the model's own " << (o.mu == 1 ? "one" : "mu")
              << "-step predictor, simulation = free run)\n";
    TextTable t;
    t.column("output", TextTable::Align::left).column("train pred").column("train sim").column("valid pred").column("valid sim");
    ident::FitReport valid_fit;
    const bool have_valid = split.validation_outputs.cols() > o.mu + n + 2;
    if (have_valid)
      valid_fit = ident::evaluate_fit(model, yd.trend.remove(split.validation_outputs, split.split),
                                      ud.trend.remove(split.validation_inputs, split.split), fo);
    bool diverged = false;
    auto cell = [&diverged](const ident::FitReport& r, const Vector& v, int i) {
      // A free run far off the data (NRMSE above 1000 %) is a diverging run, not a fit figure.
      if (&v == &r.simulation_nrmse_percent && (!r.simulation_finite || !(v(i) < 1e3))) {
        diverged = true;
        return std::string("diverges");
      }
      return v.size() ? num(v(i)) : std::string("-");
    };
    for (int i = 0; i < ny; ++i)
      t.row({output_names[static_cast<std::size_t>(i)], cell(train_fit, train_fit.prediction_nrmse_percent, i),
             cell(train_fit, train_fit.simulation_nrmse_percent, i),
             have_valid ? cell(valid_fit, valid_fit.prediction_nrmse_percent, i) : "-",
             have_valid ? cell(valid_fit, valid_fit.simulation_nrmse_percent, i) : "-"});
    t.print(std::cout);
    if (diverged)
      std::cout << "  note: an ARMarkov model carries mu - 1 extra poles that cancel against zeros only for exact data;\n"
                   "  identified from noisy data, some lie outside the unit circle and no longer cancel, so a long free\n"
                   "  run diverges. MPC uses the model over its prediction horizon from measured data, where the\n"
                   "  prediction column is the figure that matters.\n";
  }

  config::ModelMetadata meta;
  meta.sample_time = o.sample_time;
  meta.input_names = input_names;
  meta.output_names = output_names;
  std::ostringstream d;
  d << "identified by armpc identify from " << o.data << ": ARMarkov least squares, mu = " << o.mu << ", n = " << n
    << (o.type_i ? ", differenced (type-I) form" : "") << ", detrend " << o.detrend << ", " << split.train_outputs.cols()
    << " training samples";
  meta.description = d.str();
  config::write_model_file(o.out, model, meta);
  if (!o.quiet) std::cout << "\nmodel file: " << o.out << " (mu = " << o.mu << ", n = " << n << ")\n";
  return exit_ok;
}

}  // namespace

Subcommand add_identify_command(CLI::App& app) {
  auto o = std::make_shared<IdentifyOptions>();
  CLI::App* cmd = app.add_subcommand("identify", "Identify an ARMarkov model from logged input/output data (CSV)");
  cmd->add_option("data", o->data, "CSV file with a header line, one row per sample")->required();
  cmd->add_option("--inputs", o->inputs, "Input columns, comma separated (e.g. u1,u2)")->required();
  cmd->add_option("--outputs", o->outputs, "Output columns, comma separated (e.g. y1,y2)")->required();
  cmd->add_option("--mu", o->mu, "Number of Markov blocks mu")->required()->check(CLI::Range(1, config::max_markov_blocks));
  cmd->add_option("--n", o->n, "Residual order n, or auto (AUDI knee)")->capture_default_str();
  cmd->add_option("--n-max", o->n_max, "Largest residual order in the AUDI table")
      ->check(CLI::Range(0, config::max_residual_order))
      ->capture_default_str();
  cmd->add_option("--out,-o", o->out, "Model file to write (YAML, armpc-model-1)")->required();
  cmd->add_option("--sample-time", o->sample_time, "Sample time Ts of the data, seconds")
      ->check(CLI::Range(config::min_duration_s, config::max_duration_s))
      ->capture_default_str();
  cmd->add_option("--validation", o->validation, "Share of samples held out for validation (the last ones)")
      ->capture_default_str();
  cmd->add_option("--detrend", o->detrend, "Remove none, mean or linear trend (fitted on the training part)")
      ->check(CLI::IsMember({"none", "mean", "linear"}))
      ->capture_default_str();
  cmd->add_flag("--scale", o->scale, "Scale signals to unit variance for the fit (the model is written unscaled)");
  cmd->add_flag("--type-i", o->type_i, "Differenced form (6.4) for data with trends or drifting disturbances");
  cmd->add_option("--confidence", o->confidence, "Confidence level of the Markov-parameter bounds")
      ->check(CLI::Range(0.5, 0.9999))
      ->capture_default_str();
  cmd->add_flag("-q,--quiet", o->quiet, "Print nothing but errors");
  return {cmd, [o]() {
            try {
              return run_identify(*o);
            } catch (const DesignError& e) {
              spdlog::error("{}: {}", o->data, e.what());  // bad data: the message names the signal and sample
              return int(exit_configuration_error);
            }
          }};
}

}  // namespace armpc::tool
