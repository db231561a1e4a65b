// Identification (thesis chapters 2-4, 7.2, 9.2): data checks, detrending and the split, batch
// least squares with confidence bounds, recursive least squares, AUDI order selection, the
// C polynomial of the disturbance model, ERA, and the fit on held-out data.
#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include "bindings.hpp"
#include "config/csv_table.hpp"
#include "core/ident/audi.hpp"
#include "core/ident/data.hpp"
#include "core/ident/disturbance.hpp"
#include "core/ident/era.hpp"
#include "core/ident/fit.hpp"
#include "core/ident/identified_model.hpp"
#include "core/ident/least_squares.hpp"
#include "core/ident/recursive_least_squares.hpp"
#include "core/ident/regressor.hpp"

namespace py = pybind11;
using namespace pybind11::literals;  // "name"_a = value: a dict entry, a keyword argument

namespace armpc::python {

namespace {

ident::RegressorOptions regressor(int mu, int n, bool type_I, bool feedthrough) {
  ident::RegressorOptions r{mu, n, type_I, feedthrough};
  if (auto e = r.validate()) throw DesignError(*e);
  return r;
}

// The kind by its one name (armpc identify --detrend reads the same table).
ident::DetrendKind detrend_kind(const std::string& kind) {
  if (const auto k = parse_name(ident::kDetrendNames, kind)) return *k;
  const std::vector<std::string> names = names_of(ident::kDetrendNames);
  std::string choices;
  for (std::size_t i = 0; i < names.size(); ++i)
    choices += (i == 0 ? "" : i + 1 == names.size() ? " or " : ", ") + names[i];
  throw DesignError("detrend: kind must be " + choices + ", got \"" + kind + "\"");
}

py::dict audi_row(const ident::AudiLossRow& r) {
  return py::dict("order"_a = r.order, "parameters"_a = r.parameters, "sse"_a = r.sse, "loss"_a = r.loss,
                  "fpe"_a = r.fpe, "aic"_a = r.aic, "full_rank"_a = r.full_rank);
}

void bind_data(py::module_& m) {
  m.def(
      "read_csv",
      [](const std::string& path, const std::vector<std::string>& columns) {
        return config::read_csv_table(path).signals(columns);
      },
      py::arg("path"), py::arg("columns"), "The named CSV columns as a signals x samples array");
  m.def("check_data", &ident::check_data, py::arg("outputs"), py::arg("inputs"), py::arg("min_samples") = 1,
        py::arg("output_names") = std::vector<std::string>{}, py::arg("input_names") = std::vector<std::string>{});
  m.def("check_excitation", &ident::check_excitation, py::arg("outputs"), py::arg("inputs"),
        py::arg("output_names") = std::vector<std::string>{}, py::arg("input_names") = std::vector<std::string>{});
  py::class_<ident::Trend>(m, "Trend", "offset + slope k per signal, as detrend() removed it")
      .def_readonly("offset", &ident::Trend::offset)
      .def_readonly("slope", &ident::Trend::slope)
      .def("remove", &ident::Trend::remove, py::arg("signals"), py::arg("first") = 0)
      .def("restore", &ident::Trend::restore, py::arg("signals"), py::arg("first") = 0);
  m.def(
      "detrend",
      [](const Matrix& s, const std::string& kind) {
        ident::Detrended d = ident::detrend(s, detrend_kind(kind));
        return py::make_tuple(d.signals, d.trend);
      },
      py::arg("signals"), py::arg("kind") = "mean", "(detrended signals, Trend); kind none, mean or linear");
  m.def(
      "unit_variance_scaling", [](const Matrix& s) { return ident::unit_variance_scaling(s).scale; },
      py::arg("signals"), "Per-signal scale to unit standard deviation");
  m.def(
      "split_train_validation",
      [](const Matrix& y, const Matrix& u, double fraction) {
        const ident::DataSplit s = ident::split_train_validation(y, u, fraction);
        return py::dict("train_outputs"_a = s.train_outputs, "train_inputs"_a = s.train_inputs,
                        "validation_outputs"_a = s.validation_outputs, "validation_inputs"_a = s.validation_inputs,
                        "split"_a = s.split);
      },
      py::arg("outputs"), py::arg("inputs"), py::arg("train_fraction"));
  m.def(
      "regression",
      [](const Matrix& y, const Matrix& u, int mu, int n, bool type_I) {
        const ident::Regression r = ident::build_regression(y, u, regressor(mu, n, type_I, false));
        return py::make_tuple(r.regressors, r.targets, r.first_sample);
      },
      py::arg("outputs"), py::arg("inputs"), py::arg("mu"), py::arg("n"), py::arg("type_I") = false,
      "(Phi rows x p, targets rows x ny, first sample) of the ARMarkov regression (2.19, 2.30)");
}

void bind_least_squares(py::module_& m) {
  using R = ident::LeastSquaresResult;
  py::class_<R>(m, "LeastSquaresResult")
      .def_readonly("model", &R::model)
      .def_readonly("weights", &R::weights)
      .def_readonly("samples", &R::samples)
      .def_readonly("parameters", &R::parameters)
      .def_readonly("residuals", &R::residuals)
      .def_readonly("sse", &R::sse)
      .def_readonly("loss", &R::loss)
      .def_readonly("residual_covariance", &R::residual_covariance)
      .def_readonly("standard_errors", &R::standard_errors)
      .def_readonly("t_quantile", &R::t_quantile)
      .def_readonly("markov_standard_errors", &R::markov_standard_errors)
      .def_readonly("markov_lower", &R::markov_lower)
      .def_readonly("markov_upper", &R::markov_upper)
      .def("parameter_covariance", &R::parameter_covariance, py::arg("output"));
  m.def(
      "least_squares",
      [](const Matrix& y, const Matrix& u, int mu, int n, bool type_I, double confidence, bool feedthrough) {
        ident::LeastSquaresOptions o;
        o.regressor = regressor(mu, n, type_I, feedthrough);
        o.confidence_level = confidence;
        if (auto e = o.validate()) throw DesignError(*e);
        return ident::estimate_armarkov(y, u, o);
      },
      py::arg("outputs"), py::arg("inputs"), py::arg("mu"), py::arg("n"), py::arg("type_I") = false,
      py::arg("confidence") = 0.95, py::arg("include_feedthrough") = false,
      "Batch ARMarkov least squares (2.28, 2.32) with the statistics of chapter 4");
  m.def("to_engineering_units", &ident::to_engineering_units, py::arg("scaled_model"), py::arg("output_scale"),
        py::arg("input_scale"));

  using Rls = ident::RecursiveLeastSquares;
  py::class_<Rls>(m, "RecursiveLeastSquares", "Recursive ARMarkov least squares with forgetting (2.36)")
      .def(py::init([](int p, int ny, double forgetting) {
             ident::RecursiveLeastSquaresOptions o{forgetting};
             if (auto e = o.validate()) throw DesignError(*e);
             return Rls(p, ny, o);
           }),
           py::arg("parameters"), py::arg("outputs"), py::arg("forgetting_factor") = 1.0)
      .def_static(
          "from_batch", [](const R& batch, double forgetting) { return Rls::from_batch(batch, {forgetting}); },
          py::arg("batch"), py::arg("forgetting_factor") = 1.0)
      .def("initialize", &Rls::initialize, py::arg("P0"), py::arg("W0"))
      .def(
          "update", [](Rls& r, const Vector& y, const Vector& phi) { return r.update(y, phi); }, py::arg("y"),
          py::arg("phi"), "One step; False (estimate unchanged) for a rejected sample")
      .def_property_readonly("weights", &Rls::weights)
      .def_property_readonly("covariance", &Rls::covariance)
      .def_property_readonly("prediction_error", &Rls::prediction_error)
      .def_property_readonly("updates", &Rls::updates)
      .def(
          "model",
          [](const Rls& r, int nu, int mu, int n, bool type_I) {
            return r.model(ident::RegressorLayout::of(regressor(mu, n, type_I, false), r.outputs(), nu));
          },
          py::arg("nu"), py::arg("mu"), py::arg("n"), py::arg("type_I") = false);
}

void bind_orders_and_realization(py::module_& m) {
  using A = ident::AudiResult;
  py::class_<A>(m, "AudiResult", "Losses of every residual order from one factorization (chapter 3)")
      .def_property_readonly("losses",
                             [](const A& a) {
                               py::list l;
                               for (const auto& r : a.losses) l.append(audi_row(r));
                               return l;
                             })
      .def_readonly("suggested_order", &A::suggested_order)
      .def_readonly("samples", &A::samples)
      .def("model", &A::model, py::arg("order"))
      .def("weights", &A::weights, py::arg("order"));
  m.def(
      "audi",
      [](const Matrix& y, const Matrix& u, int mu, int max_order, bool type_I) {
        ident::AudiOptions o;
        o.mu = mu;
        o.max_order = max_order;
        o.type_I = type_I;
        return ident::audi_order_selection(y, u, o);
      },
      py::arg("outputs"), py::arg("inputs"), py::arg("mu"), py::arg("max_order") = 4, py::arg("type_I") = false);

  using S = ident::StateSpaceRealization;
  py::class_<S>(m, "EraRealization")
      .def_readonly("A", &S::A)
      .def_readonly("B", &S::B)
      .def_readonly("C", &S::C)
      .def_readonly("D", &S::D)
      .def_readonly("singular_values", &S::singular_values)
      .def_readonly("order", &S::order)
      .def_readonly("share", &S::share)
      .def("markov_blocks", &S::markov_blocks, py::arg("length"));
  m.def(
      "era",
      [](const std::vector<Matrix>& blocks, int order, double share, int rows, int cols) {
        ident::EraOptions o;
        o.order = order;
        o.singular_value_share = share;
        o.block_rows = rows;
        o.block_cols = cols;
        if (auto e = o.validate()) throw DesignError(*e);
        return ident::era_realization(blocks, o);
      },
      py::arg("markov_blocks"), py::arg("order") = 0, py::arg("singular_value_share") = 0.99, py::arg("block_rows") = 0,
      py::arg("block_cols") = 0, "Eigensystem Realization Algorithm (9.5-9.10)");

  m.def(
      "disturbance_model",
      [](const Matrix& y, const Matrix& u, int mu, int n, int c_order, bool type_I) {
        ident::DisturbanceModelOptions o;
        o.least_squares.regressor = regressor(mu, n, type_I, false);
        o.c_order = c_order;
        if (auto e = o.validate()) throw DesignError(*e);
        const ident::DisturbanceModelResult r = ident::estimate_disturbance_model(y, u, o);
        return py::dict("model"_a = r.model, "c_polynomials"_a = r.c_polynomials,
                        "innovation_variance"_a = r.innovation_variance, "iterations"_a = r.iterations,
                        "converged"_a = r.converged, "loss_history"_a = r.loss_history);
      },
      py::arg("outputs"), py::arg("inputs"), py::arg("mu"), py::arg("n"), py::arg("c_order") = 1,
      py::arg("type_I") = false, "Plant model and per-output C polynomial by the prediction-error steps of 7.2");

  m.def(
      "evaluate_fit",
      [](const ArmarkovModel& model, const Matrix& y, const Matrix& u, bool type_I) {
        const ident::FitReport f = ident::evaluate_fit(model, y, u, {type_I});
        return py::dict("prediction"_a = f.prediction, "simulation"_a = f.simulation,
                        "prediction_nrmse_percent"_a = f.prediction_nrmse_percent,
                        "simulation_nrmse_percent"_a = f.simulation_nrmse_percent,
                        "simulation_finite"_a = f.simulation_finite, "first_sample"_a = f.first_sample);
      },
      py::arg("model"), py::arg("outputs"), py::arg("inputs"), py::arg("type_I") = false);
}

}  // namespace

void bind_ident(py::module_& m) {
  bind_data(m);
  bind_least_squares(m);
  bind_orders_and_realization(m);
}

}  // namespace armpc::python
