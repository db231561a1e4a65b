// armpc identify DATA.csv --inputs u1,u2 --outputs y1,y2 [--disturbances d1,..] --mu 26 --n 2|auto --out MODEL.yaml
//                [--method ls|rls|era] [--noise-model NC] [--era-order N|auto] [--plots DIR]
// ARMarkov identification from logged data (thesis chapters 2-4, 7, 9): AUDI loss table for
// every residual order, the estimate of the chosen order (batch least squares, recursive least
// squares, or the ERA realization of the least-squares Markov blocks), optionally with the
// disturbance polynomial C (chapter 7), Markov blocks with confidence bounds, a minimal
// state-space realization (ERA, chapter 9) for free-run simulation, fit on a held-out
// validation split, plots, and a model file for `armpc simulate` and the service.
#include <spdlog/spdlog.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <filesystem>
#include <fstream>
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
#include "core/ident/disturbance.hpp"
#include "core/ident/era.hpp"
#include "core/ident/fit.hpp"
#include "core/ident/identified_model.hpp"
#include "core/ident/least_squares.hpp"
#include "core/ident/recursive_least_squares.hpp"
#include "gnuplot.hpp"
#include "subcommand.hpp"
#include "table.hpp"

namespace armpc::tool {

namespace {

struct IdentifyOptions {
  std::string data, out, inputs, outputs, disturbances, n = "auto", detrend = "mean", method = "ls", era_order = "auto",
                                                        plots;
  int mu = 1, n_max = 4, noise_order = 0;
  double sample_time = 1.0, validation = 0.3, confidence = 0.95, forgetting = 1.0, era_share = 0.99;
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

// "auto" (nullopt) or a whole number in [lo, hi].
std::optional<int> auto_or_int(const std::string& text, const char* option, int lo, int hi) {
  if (text == "auto") return std::nullopt;
  try {
    std::size_t used = 0;
    const int v = std::stoi(text, &used);
    if (used == text.size() && v >= lo && v <= hi) return v;
  } catch (const std::exception&) {}
  throw config::ConfigError("", 0, option,
                            "expected a whole number in " + std::to_string(lo) + ".." + std::to_string(hi) +
                                " or auto, got \"" + text + "\"");
}

// The training data in the identification's variables (detrended, optionally scaled) and what
// was done to them.
// With --disturbances the measured disturbances are extra exogenous inputs of the regression:
// input_names and the input rows are the inputs', then the disturbances' (nu of them inputs).
struct PreparedData {
  std::vector<std::string> input_names, output_names, disturbance_names;
  int nu = 0;
  ident::DataSplit split;
  ident::Detrended yd, ud;
  Matrix y_train, u_train;
  Vector y_scale, u_scale;
};

PreparedData prepare(const IdentifyOptions& o, const config::CsvTable& table) {
  PreparedData p;
  p.input_names = split_names(o.inputs, "--inputs");
  p.output_names = split_names(o.outputs, "--outputs");
  p.nu = static_cast<int>(p.input_names.size());
  if (!o.disturbances.empty()) {
    p.disturbance_names = split_names(o.disturbances, "--disturbances");
    for (const std::string& name : p.disturbance_names) {
      for (const auto* group : {&p.input_names, &p.output_names})
        if (std::find(group->begin(), group->end(), name) != group->end())
          throw config::ConfigError("", 0, "--disturbances",
                                    "column " + name + " is also an " + (group == &p.input_names ? "input" : "output") +
                                        "; a measured disturbance is a column of its own");
      if (std::count(p.disturbance_names.begin(), p.disturbance_names.end(), name) > 1)
        throw config::ConfigError("", 0, "--disturbances", "column " + name + " is named twice");
    }
    if (p.nu + static_cast<int>(p.disturbance_names.size()) > config::max_signals)
      throw config::ConfigError("", 0, "--disturbances",
                                "inputs and measured disturbances together exceed the limit of " +
                                    std::to_string(config::max_signals) + " signals");
    p.input_names.insert(p.input_names.end(), p.disturbance_names.begin(), p.disturbance_names.end());
  }
  const Matrix u_raw = table.signals(p.input_names), y_raw = table.signals(p.output_names);
  // Split first, so trends and scales come from the training part only.
  p.split = ident::split_train_validation(y_raw, u_raw, 1.0 - o.validation);
  ident::check_excitation(p.split.train_outputs, p.split.train_inputs, p.output_names, p.input_names);
  const ident::DetrendKind kind = *parse_name(ident::kDetrendNames, o.detrend);  // --detrend's IsMember checked it
  p.yd = ident::detrend(p.split.train_outputs, kind);
  p.ud = ident::detrend(p.split.train_inputs, kind);
  p.y_train = p.yd.signals;
  p.u_train = p.ud.signals;
  p.y_scale = Vector::Ones(p.y_train.rows());
  p.u_scale = Vector::Ones(p.u_train.rows());
  if (o.scale) {
    p.y_scale = ident::unit_variance_scaling(p.y_train).scale;
    p.u_scale = ident::unit_variance_scaling(p.u_train).scale;
    p.y_train = p.y_scale.cwiseInverse().asDiagonal() * p.y_train;
    p.u_train = p.u_scale.cwiseInverse().asDiagonal() * p.u_train;
  }
  ident::check_data(p.y_train, p.u_train, 1, p.output_names, p.input_names);
  return p;
}

// AUDI: the loss of every residual order 0..n_max in one factorization (chapter 3); the order used.
int choose_order(const IdentifyOptions& o, const PreparedData& d, std::optional<int> n_fixed) {
  ident::AudiOptions audi_opt;
  audi_opt.mu = o.mu;
  audi_opt.max_order = std::max(o.n_max, n_fixed.value_or(0));
  audi_opt.type_I = o.type_i;
  const ident::AudiResult audi = ident::audi_order_selection(d.y_train, d.u_train, audi_opt);
  const int n = n_fixed.value_or(audi.suggested_order);
  if (!o.quiet) {
    std::cout << "\nAUDI loss per residual order (mu = " << o.mu << ", " << audi.samples << " samples)\n";
    TextTable t;
    t.column("n")
        .column("parameters")
        .column("loss J/N")
        .column("FPE")
        .column("AIC")
        .column("", TextTable::Align::left);
    for (const auto& row : audi.losses)
      t.row({std::to_string(row.order), std::to_string(row.parameters), num(row.loss), num(row.fpe), num(row.aic, 6),
             row.order == n ? (n_fixed ? "<- chosen (--n)" : "<- chosen (knee)") : ""});
    t.print(std::cout);
  }
  return n;
}

// Least-squares statistics of one output row: its fit and the row of W it holds.
struct RowStatistics {
  const ident::LeastSquaresResult* fit = nullptr;
  Eigen::Index row = 0;
};

// An estimate in the identification's (scaled) variables.
struct Estimate {
  ArmarkovModel model;
  std::vector<RowStatistics> rows;              ///< per output; empty: no confidence bounds (rls)
  std::vector<ident::LeastSquaresResult> fits;  ///< what rows point into
  std::vector<Polynomial> noise_model;          ///< per output C_i; empty: C = 1
  std::string description;
};

ident::LeastSquaresOptions ls_options(const IdentifyOptions& o, int n) {
  ident::LeastSquaresOptions ls;
  ls.regressor.mu = o.mu;
  ls.regressor.n = n;
  ls.regressor.type_I = o.type_i;
  ls.confidence_level = o.confidence;
  return ls;
}

// Batch least squares (2.32), or with --noise-model the prediction-error steps of 7.2.
Estimate estimate_least_squares(const IdentifyOptions& o, const PreparedData& d, int n) {
  Estimate e;
  const int ny = static_cast<int>(d.y_train.rows());
  e.fits.reserve(static_cast<std::size_t>(ny));
  if (o.noise_order == 0) {
    e.fits.push_back(ident::estimate_armarkov(d.y_train, d.u_train, ls_options(o, n)));
    e.model = e.fits[0].model;
    for (int i = 0; i < ny; ++i) e.rows.push_back({&e.fits[0], i});
    e.description = "ARMarkov least squares (2.32)";
    return e;
  }
  ident::DisturbanceModelOptions dm;
  dm.least_squares = ls_options(o, n);
  dm.c_order = o.noise_order;
  ident::DisturbanceModelResult r = ident::estimate_disturbance_model(d.y_train, d.u_train, dm);
  e.fits = std::move(r.output_fits);
  for (int i = 0; i < ny; ++i) e.rows.push_back({&e.fits[static_cast<std::size_t>(i)], 0});
  e.model = r.model;
  e.noise_model = r.c_polynomials;
  e.description = "ARMarkov least squares with the noise model C of order " + std::to_string(o.noise_order) +
                  " (7.2, " + std::to_string(r.iterations) + " iterations" + (r.converged ? "" : ", not converged") +
                  ")";
  if (!o.quiet) {
    std::cout << "\nNoise model C_i(z^-1) (7.1), " << r.iterations << " prediction-error iterations"
              << (r.converged ? "" : " (not converged)") << "\n";
    for (int i = 0; i < ny; ++i) {
      std::cout << "  " << d.output_names[static_cast<std::size_t>(i)] << ": [";
      for (std::size_t j = 0; j < e.noise_model[static_cast<std::size_t>(i)].size(); ++j)
        std::cout << (j ? ", " : "") << num(e.noise_model[static_cast<std::size_t>(i)][j]);
      std::cout << "], innovation variance " << num(r.innovation_variance(i) * d.y_scale(i) * d.y_scale(i)) << "\n";
    }
  }
  return e;
}

// Recursive least squares (2.36) over the training data from P = 1e6 I, W = 0.
Estimate estimate_recursive(const IdentifyOptions& o, const PreparedData& d, int n) {
  const ident::Regression reg = ident::build_regression(d.y_train, d.u_train, ls_options(o, n).regressor);
  ident::RecursiveLeastSquaresOptions ro;
  ro.forgetting_factor = o.forgetting;
  ident::RecursiveLeastSquares rls(static_cast<int>(reg.regressors.cols()), static_cast<int>(reg.targets.cols()), ro);
  long rejected = 0;
  for (Eigen::Index row = 0; row < reg.regressors.rows(); ++row)
    if (!rls.update(reg.targets.row(row).transpose(), reg.regressors.row(row).transpose())) ++rejected;
  if (rejected > 0) throw DesignError("recursive least squares rejected " + std::to_string(rejected) + " updates");
  Estimate e;
  e.model = rls.model(reg.layout);
  e.description = "ARMarkov recursive least squares (2.36), forgetting factor " + num(o.forgetting, 6) + ", " +
                  std::to_string(rls.updates()) + " updates";
  return e;
}

ident::EraOptions era_options(const IdentifyOptions& o) {
  ident::EraOptions eo;
  eo.order = auto_or_int(o.era_order, "--era-order", 1, config::max_model_memory).value_or(0);
  eo.singular_value_share = o.era_share;
  return eo;
}

void print_realization(const ident::StateSpaceRealization& r, bool quiet) {
  if (quiet) return;
  std::cout << "\nERA realization (9.9) of the Markov blocks: Hankel " << r.block_rows << "x" << r.block_cols
            << " blocks, singular values";
  for (Eigen::Index i = 0; i < std::min<Eigen::Index>(12, r.singular_values.size()); ++i)
    std::cout << (i ? " " : " ") << num(r.singular_values(i), 3) << (i + 1 == r.order ? " |" : "");
  std::cout << (r.singular_values.size() > 12 ? " ..." : "") << "\n  order " << r.order << " (share "
            << num(100 * r.share, 5) << " % of the singular values, 9.10)\n";
}

double spectral_radius(const Matrix& a) { return a.rows() ? a.eigenvalues().cwiseAbs().maxCoeff() : 0.0; }

// ERA with the order from the singular values (9.10); with --era-order auto, the largest order
// up to that one whose realization is stable: the last states of a short, noisy record of
// Markov blocks can model the noise with a pole outside the unit circle.
ident::StateSpaceRealization stable_era(const IdentifyOptions& o, const std::vector<Matrix>& blocks) {
  ident::EraOptions eo = era_options(o);
  ident::StateSpaceRealization r = ident::era_realization(blocks, eo);
  const int share_order = r.order;
  while (eo.order == 0 && r.order > 1 && spectral_radius(r.A) >= 1.0) {
    ident::EraOptions lower = eo;
    lower.order = r.order - 1;
    r = ident::era_realization(blocks, lower);
  }
  if (r.order < share_order && !o.quiet)
    std::cout << "\n  the share's order " << share_order
              << " gave an unstable realization; the largest stable order is " << r.order << "\n";
  if (spectral_radius(r.A) >= 1.0 && !o.quiet)
    std::cout << "  note: the realization is unstable (spectral radius " << num(spectral_radius(r.A))
              << "): the Markov blocks do not\n  cover the plant's slow dynamics; identify with a larger --mu\n";
  return r;
}

// ERA from the least-squares Markov blocks; the model is the realization's exact ARMarkov form
// with the same mu (its residual order the realization's minimum), so its mu - 1 extra poles
// cancel exactly and its free run is the realization's.
Estimate estimate_era(const IdentifyOptions& o, const PreparedData& d, int n) {
  Estimate e = estimate_least_squares(o, d, n);
  const ident::StateSpaceRealization r = stable_era(o, e.model.markov_blocks);
  print_realization(r, o.quiet);
  const TransferMatrix tm = transfer_matrix(r.system());
  const int n_era = minimum_residual_order(tm);
  if (n_era > config::max_residual_order || tm.ny * (o.mu + n_era) > config::max_model_memory)
    throw config::ConfigError("", 0, "--era-order",
                              "the realization of order " + std::to_string(r.order) +
                                  " needs residual order n = " + std::to_string(n_era) +
                                  ", more than the model limits allow; give a smaller --era-order");
  e.model = armarkov_from_transfer_matrix(tm, o.mu, n_era);
  e.description = "ERA realization (9.9) of order " + std::to_string(r.order) + " from the Markov blocks of " +
                  e.description + ", converted exactly (2.11-2.18) with n = " + std::to_string(n_era);
  return e;
}

Estimate estimate(const IdentifyOptions& o, const PreparedData& d, int n) {
  if (o.method == "rls") return estimate_recursive(o, d, n);
  if (o.method == "era") return estimate_era(o, d, n);
  return estimate_least_squares(o, d, n);
}

// Half-width t * se of Markov parameter h_lag(i, c) in the scaled variables.
double markov_halfwidth(const Estimate& e, int i, int c, int lag) {
  const RowStatistics& s = e.rows[static_cast<std::size_t>(i)];
  const int col = s.fit->layout.input_block_column(lag) + c;
  return s.fit->t_quantile * s.fit->standard_errors(s.row, col);
}

// Half-width of the step response sum_{j=1..k} h_j(i, c): t * sqrt(1' Cov 1) over those parameters (4.27).
double step_halfwidth(const Estimate& e, int i, int c, int k) {
  const RowStatistics& s = e.rows[static_cast<std::size_t>(i)];
  const Matrix cov = s.fit->parameter_covariance(static_cast<int>(s.row));
  double var = 0.0;
  for (int a = 1; a <= k; ++a)
    for (int b = 1; b <= k; ++b)
      var += cov(s.fit->layout.input_block_column(a) + c, s.fit->layout.input_block_column(b) + c);
  return s.fit->t_quantile * std::sqrt(std::max(0.0, var));
}

void print_markov_table(const IdentifyOptions& o, const PreparedData& d, const Estimate& e,
                        const ArmarkovModel& model) {
  if (o.quiet) return;
  const bool bounds = !e.rows.empty() && o.method != "era";
  std::cout << "\nMarkov blocks" << (bounds ? " with " + num(100 * o.confidence, 3) + " % confidence bounds" : "")
            << " (H_0 fixed at 0)\n";
  TextTable t;
  t.column("j")
      .column("output", TextTable::Align::left)
      .column("input", TextTable::Align::left)
      .column("h_j")
      .column("+-");
  for (int j = 0; j < model.mu(); ++j)
    for (int i = 0; i < model.ny(); ++i)
      for (int c = 0; c < model.nu(); ++c)
        t.row({std::to_string(j), d.output_names[static_cast<std::size_t>(i)],
               d.input_names[static_cast<std::size_t>(c)], num(model.markov_blocks[static_cast<std::size_t>(j)](i, c)),
               bounds && j > 0 ? num(d.y_scale(i) / d.u_scale(c) * markov_halfwidth(e, i, c, j)) : "-"});
  t.print(std::cout);
}

// Fit figures of one record (training or validation), in plant units with the training trend removed.
struct RecordFit {
  ident::FitReport armarkov;
  Matrix realization_run;  ///< free run of the realization (empty when there is none)
  Vector realization_nrmse;
  Matrix measured;
  bool scored = false;
};

RecordFit fit_record(const ArmarkovModel& model, const std::optional<Realization>& realization, const Matrix& y,
                     const Matrix& u, bool type_i) {
  RecordFit f;
  f.measured = y;
  if (y.cols() <= model.memory() + 2) return f;
  ident::FitOptions fo;
  fo.type_I = type_i;
  f.armarkov = ident::evaluate_fit(model, y, u, fo);
  if (realization) {
    f.realization_run = ident::free_run(*realization, y, u, f.armarkov.first_sample, type_i);
    f.realization_nrmse = ident::nrmse_percent(y, f.realization_run, f.armarkov.first_sample);
  }
  f.scored = true;
  return f;
}

void print_fit_table(const PreparedData& d, const RecordFit& train, const RecordFit& valid, int mu) {
  std::cout << "\nFit (NRMSE %, lower is better; prediction = the model's own " << (mu == 1 ? "one" : "mu")
            << "-step predictor, simulation = free run of the ARMarkov model, ERA = free run of the realization)\n";
  TextTable t;
  t.column("output", TextTable::Align::left)
      .column("train pred")
      .column("train sim")
      .column("valid pred")
      .column("valid sim")
      .column("train ERA")
      .column("valid ERA");
  bool diverged = false;
  auto sim_cell = [&diverged](const RecordFit& f, int i) {
    if (!f.scored) return std::string("-");
    // A free run far off the data (NRMSE above 1000 %) is a diverging run, not a fit figure.
    if (!f.armarkov.simulation_finite || !(f.armarkov.simulation_nrmse_percent(i) < 1e3)) {
      diverged = true;
      return std::string("diverges");
    }
    return num(f.armarkov.simulation_nrmse_percent(i));
  };
  auto pred_cell = [](const RecordFit& f, int i) {
    return f.scored ? num(f.armarkov.prediction_nrmse_percent(i)) : "-";
  };
  auto era_cell = [](const RecordFit& f, int i) {
    if (!f.scored || f.realization_nrmse.size() == 0) return std::string("-");
    return f.realization_nrmse(i) < 1e3 ? num(f.realization_nrmse(i)) : std::string("diverges");
  };
  for (int i = 0; i < static_cast<int>(d.output_names.size()); ++i)
    t.row({d.output_names[static_cast<std::size_t>(i)], pred_cell(train, i), sim_cell(train, i), pred_cell(valid, i),
           sim_cell(valid, i), era_cell(train, i), era_cell(valid, i)});
  t.print(std::cout);
  if (diverged)
    std::cout << "  note: an ARMarkov model carries mu - 1 extra poles that cancel against zeros only for exact data;\n"
                 "  identified from noisy data, some lie outside the unit circle and no longer cancel, so a long free\n"
                 "  run diverges. MPC uses the model over its prediction horizon from measured data, where the\n"
                 "  prediction column is the figure that matters; the ERA realization (model file: realization)\n"
                 "  is the model to simulate with.\n";
}

// The step responses in figures: the identified Markov blocks summed to k = mu - 1 (the data's
// estimate, with its band) and the realization's steady-state gain C (I - A)^-1 B.
void print_step_table(const IdentifyOptions& o, const PreparedData& d, const Estimate& e, const ArmarkovModel& model,
                      const std::optional<Realization>& realization) {
  if (o.quiet) return;
  const int last = model.mu() - 1;
  Matrix step = Matrix::Zero(model.ny(), model.nu());
  for (const Matrix& h : model.markov_blocks) step += h;
  const bool stable = realization && spectral_radius(realization->a) < 1.0;
  const Matrix gain =
      stable ? Matrix(realization->c *
                          (Matrix::Identity(realization->a.rows(), realization->a.rows()) - realization->a).inverse() *
                          realization->b +
                      realization->d)
             : Matrix();
  const bool band = !e.rows.empty() && o.method == "ls" && last > 0;
  std::cout << "\nStep responses (" << (o.plots.empty() ? "--plots DIR draws them" : "steps.png")
            << "): at k = " << last << " from the Markov blocks, and the realization's steady-state gain\n";
  TextTable t;
  t.column("output", TextTable::Align::left)
      .column("input", TextTable::Align::left)
      .column("step(" + std::to_string(last) + ")")
      .column("+-")
      .column("realization gain");
  for (int i = 0; i < model.ny(); ++i)
    for (int c = 0; c < model.nu(); ++c)
      t.row({d.output_names[static_cast<std::size_t>(i)], d.input_names[static_cast<std::size_t>(c)], num(step(i, c)),
             band ? num(d.y_scale(i) / d.u_scale(c) * step_halfwidth(e, i, c, last)) : "-",
             stable ? num(gain(i, c)) : "-"});
  t.print(std::cout);
}

// The minimal realization written beside the ARMarkov model: ERA of the model's Markov blocks
// (plant units). None when the blocks are too few for a Hankel matrix (mu < 3).
std::optional<Realization> realize(const IdentifyOptions& o, const ArmarkovModel& model) {
  if (model.mu() < 3) {
    if (!o.quiet) std::cout << "\nno realization: ERA needs mu >= 3 Markov blocks (9.2.1)\n";
    return std::nullopt;
  }
  const ident::StateSpaceRealization r = stable_era(o, model.markov_blocks);
  if (o.method != "era") print_realization(r, o.quiet);
  return r.system();
}

// Plots in dir: fit.png (validation record: measured, predictor, free runs) and steps.png (the
// identified step responses against the data's own estimate, the cumulated least-squares Markov
// blocks with their confidence band). Data and scripts stay beside them.
void write_plots(const IdentifyOptions& o, const PreparedData& d, const Estimate& e, const ArmarkovModel& model,
                 const std::optional<Realization>& realization, const RecordFit& valid) {
  namespace fs = std::filesystem;
  const fs::path dir(o.plots);
  fs::create_directories(dir);
  const int ny = model.ny(), nu = model.nu();
  if (valid.scored) {
    std::ofstream f(dir / "fit.dat");
    f.precision(10);
    f << "# k then per output: measured predictor armarkov_free_run realization_free_run\n";
    for (Eigen::Index k = valid.armarkov.first_sample; k < valid.measured.cols(); ++k) {
      f << k + d.split.split;
      for (int i = 0; i < ny; ++i)
        f << ' ' << valid.measured(i, k) << ' ' << valid.armarkov.prediction(i, k) << ' '
          << (valid.armarkov.simulation_finite && std::abs(valid.armarkov.simulation(i, k)) < 1e6
                  ? valid.armarkov.simulation(i, k)
                  : NAN)
          << ' ' << (valid.realization_run.size() ? valid.realization_run(i, k) : NAN);
      f << '\n';
    }
    std::ofstream s(dir / "fit.gp");
    s << "set terminal pngcairo size 1000," << 300 * ny << "\nset output 'fit.png'\nset multiplot layout " << ny
      << ",1 title ARG1\nset xlabel 'sample k'\nset key outside right\n";
    for (int i = 0; i < ny; ++i) {
      const int c = 2 + 4 * i;
      s << "set ylabel '"
        << "y" << i + 1 << " (deviation)'\nplot 'fit.dat' u 1:" << c
        << " w l lw 2 lc 'black' t 'measured', '' u 1:" << c + 1 << " w l lc 'blue' t 'predictor', '' u 1:" << c + 2
        << " w l lc 'orange' t 'ARMarkov free run', '' u 1:" << c + 3 << " w l lc 'red' t 'realization free run'\n";
    }
    s << "unset multiplot\n";
  }
  const int length = std::max(3 * model.mu(), 40);
  const auto steps = step_response(model, model.mu());
  const auto real_h = realization ? markov_blocks(*realization, length) : std::vector<Matrix>{};
  {
    std::ofstream f(dir / "steps.dat");
    f.precision(10);
    f << "# k then per (output, input): data_estimate data_halfwidth realization\n";
    std::vector<Matrix> real_step(static_cast<std::size_t>(length), Matrix::Zero(ny, nu));
    for (int k = 1; k < length && realization; ++k)
      real_step[static_cast<std::size_t>(k)] =
          real_step[static_cast<std::size_t>(k - 1)] + real_h[static_cast<std::size_t>(k)];
    for (int k = 0; k < length; ++k) {
      f << k;
      for (int i = 0; i < ny; ++i)
        for (int c = 0; c < nu; ++c) {
          const bool in_data = k < model.mu();
          const bool band = in_data && k > 0 && !e.rows.empty() && o.method == "ls";
          f << ' ' << (in_data ? steps[static_cast<std::size_t>(k)](i, c) : NAN) << ' '
            << (band ? d.y_scale(i) / d.u_scale(c) * step_halfwidth(e, i, c, k) : 0.0) << ' '
            << (realization ? real_step[static_cast<std::size_t>(k)](i, c) : NAN);
        }
      f << '\n';
    }
    std::ofstream s(dir / "steps.gp");
    s << "set terminal pngcairo size " << 450 * nu << "," << 320 * ny
      << "\nset output 'steps.png'\nset multiplot layout " << ny << "," << nu
      << " title ARG1\nset xlabel 'sample k'\nset key bottom right\n";
    for (int i = 0; i < ny; ++i)
      for (int c = 0; c < nu; ++c) {
        const int col = 2 + 3 * (i * nu + c);
        s << "set title '"
          << "u" << c + 1 << " -> y" << i + 1 << "'\nplot 'steps.dat' u 1:($" << col << "-$" << col + 1 << "):($" << col
          << "+$" << col + 1 << ") w filledcurves lc 'light-blue' t 'confidence band', '' u 1:" << col
          << " w lp pt 7 ps 0.5 lc 'blue' t 'identified (Markov blocks)', '' u 1:" << col + 2
          << " w l lw 2 lc 'red' t 'realization'\n";
      }
    s << "unset multiplot\n";
  }
  const std::string title = "armpc identify " + fs::path(o.data).filename().string() + " (" + o.method + ")";
  for (const char* script : {"fit.gp", "steps.gp"}) {
    if (!fs::exists(dir / script)) continue;
    if (!clients::run_gnuplot({"gnuplot", "-c", script, title}, dir.string()))
      spdlog::warn("gnuplot failed on {}; the data and script are kept", (dir / script).string());
  }
  if (!o.quiet) std::cout << "plots: " << (dir / "fit.png").string() << ", " << (dir / "steps.png").string() << "\n";
}

void check_options(const IdentifyOptions& o) {
  if (o.mu < 1) throw config::ConfigError("", 0, "--mu", "mu must be >= 1");
  if (!(o.validation >= 0.0 && o.validation < 0.9))
    throw config::ConfigError("", 0, "--validation", "must be in [0, 0.9)");
  if (o.method == "rls" && o.noise_order > 0)
    throw config::ConfigError("", 0, "--noise-model",
                              "the noise model is estimated by the least-squares steps of 7.2: "
                              "use --method ls or era");
  if (o.method == "era" && o.mu < 3)
    throw config::ConfigError("", 0, "--mu", "--method era needs mu >= 3 Markov blocks for a Hankel matrix (9.2.1)");
  auto_or_int(o.n, "--n", 0, config::max_residual_order);
  auto_or_int(o.era_order, "--era-order", 1, config::max_model_memory);
}

int run_identify(const IdentifyOptions& o) {
  check_options(o);
  auto progress = [&](const std::string& what) {
    if (!o.quiet) std::cout << "  .. " << what << std::endl;
  };
  if (!o.quiet) std::cout << "armpc identify " << o.data << "\n";
  progress("reading " + o.data);
  const PreparedData d = prepare(o, config::read_csv_table(o.data));
  if (!o.quiet)
    std::cout << "  " << d.split.train_outputs.cols() + d.split.validation_outputs.cols() << " samples, "
              << d.output_names.size() << " outputs, " << d.input_names.size() << " inputs, Ts = " << o.sample_time
              << "\n";
  const int n = choose_order(o, d, auto_or_int(o.n, "--n", 0, config::max_residual_order));
  progress(o.method + ", mu = " + std::to_string(o.mu) + ", n = " + std::to_string(n));
  const Estimate e = estimate(o, d, n);
  // The model of y from [u; d] (d: --disturbances); split into input and disturbance blocks for the file.
  const ArmarkovModel model = ident::to_engineering_units(e.model, d.y_scale, d.u_scale);
  if (auto err = config::inert_signal(model)) throw DesignError("the identified model is unusable: " + *err);
  print_markov_table(o, d, e, model);
  const bool disturbances = !d.disturbance_names.empty();
  const ArmarkovModel written = disturbances ? split_measured_disturbances(model, d.nu) : model;
  // A model file's realization maps the inputs alone; a free run without d would misjudge it.
  if (disturbances && !o.quiet)
    std::cout << "\nno realization: with measured disturbances the model file carries the ARMarkov blocks only\n";
  const std::optional<Realization> realization = disturbances ? std::nullopt : realize(o, model);

  progress("fit on the validation split");
  const RecordFit train = fit_record(model, realization, d.yd.trend.remove(d.split.train_outputs),
                                     d.ud.trend.remove(d.split.train_inputs), o.type_i);
  const RecordFit valid = fit_record(model, realization, d.yd.trend.remove(d.split.validation_outputs, d.split.split),
                                     d.ud.trend.remove(d.split.validation_inputs, d.split.split), o.type_i);
  if (!o.quiet) print_fit_table(d, train, valid, o.mu);
  print_step_table(o, d, e, model, realization);
  if (!o.plots.empty()) write_plots(o, d, e, model, realization, valid);

  config::ModelMetadata meta;
  meta.sample_time = o.sample_time;
  meta.input_names.assign(d.input_names.begin(), d.input_names.begin() + d.nu);
  meta.disturbance_names = d.disturbance_names;
  meta.output_names = d.output_names;
  meta.noise_model = e.noise_model;
  meta.realization = realization;
  std::ostringstream desc;
  desc << "identified by armpc identify from " << o.data << ": " << e.description << ", mu = " << model.mu()
       << ", n = " << model.n() << (o.type_i ? ", differenced (type-I) form" : "") << ", detrend " << o.detrend << ", "
       << d.split.train_outputs.cols() << " training samples"
       << (disturbances ? ", measured disturbances as exogenous inputs" : "");
  meta.description = desc.str();
  config::write_model_file(o.out, written, meta);
  if (!o.quiet)
    std::cout << "\nmodel file: " << o.out << " (mu = " << model.mu() << ", n = " << model.n()
              << (disturbances ? ", " + std::to_string(written.nd()) + " measured disturbance(s)" : std::string())
              << (realization ? ", realization of order " + std::to_string(realization->a.rows()) : std::string())
              << (e.noise_model.empty() ? "" : ", noise model") << ")\n";
  return exit_ok;
}

void add_options(CLI::App* cmd, IdentifyOptions& o) {
  cmd->add_option("data", o.data, "CSV file with a header line, one row per sample")->required();
  cmd->add_option("--inputs", o.inputs, "Input columns, comma separated (e.g. u1,u2)")->required();
  cmd->add_option("--outputs", o.outputs, "Output columns, comma separated (e.g. y1,y2)")->required();
  cmd->add_option("--disturbances", o.disturbances,
                  "Measured-disturbance columns, comma separated (feed-forward): extra exogenous inputs of the "
                  "regression, written as the model's disturbance blocks");
  cmd->add_option("--mu", o.mu, "Number of Markov blocks mu")
      ->required()
      ->check(CLI::Range(1, config::max_markov_blocks));
  cmd->add_option("--n", o.n, "Residual order n, or auto (AUDI knee)")->capture_default_str();
  cmd->add_option("--n-max", o.n_max, "Largest residual order in the AUDI table")
      ->check(CLI::Range(0, config::max_residual_order))
      ->capture_default_str();
  cmd->add_option("--out,-o", o.out, "Model file to write (YAML, armpc-model-1)")->required();
  cmd->add_option("--method", o.method,
                  "ls: batch least squares (2.32); rls: recursive least squares (2.36); era: the ERA realization (9.9) "
                  "of the least-squares Markov blocks, in exact ARMarkov form")
      ->check(CLI::IsMember({"ls", "rls", "era"}))
      ->capture_default_str();
  cmd->add_option("--forgetting", o.forgetting, "Forgetting factor lambda of --method rls")
      ->check(CLI::Range(0.9, 1.0))
      ->capture_default_str();
  cmd->add_option("--noise-model", o.noise_order,
                  "Order nc of the disturbance polynomial C_i per output (7.1-7.2); 0: none")
      ->check(CLI::Range(0, 10))
      ->capture_default_str();
  cmd->add_option("--era-order", o.era_order, "Order of the ERA realization, or auto (singular-value share, 9.10)")
      ->capture_default_str();
  cmd->add_option("--era-share", o.era_share, "Share eta of the singular values the automatic ERA order keeps (9.10)")
      ->check(CLI::Range(0.5, 1.0))
      ->capture_default_str();
  cmd->add_option("--plots", o.plots, "Directory for fit.png (validation) and steps.png (step responses), gnuplot");
  cmd->add_option("--sample-time", o.sample_time, "Sample time Ts of the data, seconds")
      ->check(CLI::Range(config::min_duration_s, config::max_duration_s))
      ->capture_default_str();
  cmd->add_option("--validation", o.validation, "Share of samples held out for validation (the last ones)")
      ->capture_default_str();
  cmd->add_option("--detrend", o.detrend, "Remove none, mean or linear trend (fitted on the training part)")
      ->check(CLI::IsMember(names_of(ident::kDetrendNames)))
      ->capture_default_str();
  cmd->add_flag("--scale", o.scale, "Scale signals to unit variance for the fit (the model is written unscaled)");
  cmd->add_flag("--type-i", o.type_i, "Differenced form (6.4) for data with trends or drifting disturbances");
  cmd->add_option("--confidence", o.confidence, "Confidence level of the Markov-parameter bounds")
      ->check(CLI::Range(0.5, 0.9999))
      ->capture_default_str();
  cmd->add_flag("-q,--quiet", o.quiet, "Print nothing but errors");
}

}  // namespace

Subcommand add_identify_command(CLI::App& app) {
  auto o = std::make_shared<IdentifyOptions>();
  CLI::App* cmd = app.add_subcommand("identify", "Identify an ARMarkov model from logged input/output data (CSV)");
  add_options(cmd, *o);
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
