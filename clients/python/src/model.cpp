// Models: discrete and continuous transfer functions, their exact ARMarkov form (2.11-2.18),
// the ARMarkov model itself (2.18, 2.29), realizations and model files.
#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include "bindings.hpp"
#include "config/model_config.hpp"
#include "core/model/armarkov_model.hpp"
#include "core/model/realization.hpp"
#include "core/model/transfer_function.hpp"

namespace py = pybind11;
using namespace pybind11::literals;  // "name"_a = value: a dict entry, a keyword argument

namespace armpc::python {

namespace {

ArmarkovModel make_model(std::vector<Matrix> markov, std::vector<Matrix> ar, std::vector<Matrix> input) {
  ArmarkovModel model;  // no measured disturbances from Python
  model.markov_blocks = std::move(markov);
  model.ar_blocks = std::move(ar);
  model.input_blocks = std::move(input);
  if (auto e = model.validate()) throw DesignError("ArmarkovModel: " + *e);
  return model;
}

// A transfer matrix from rows of channels: [[G11, G12], [G21, G22]].
TransferMatrix make_transfer_matrix(const std::vector<std::vector<DiscreteTransferFunction>>& rows) {
  TransferMatrix tm;
  tm.ny = static_cast<int>(rows.size());
  tm.nu = rows.empty() ? 0 : static_cast<int>(rows[0].size());
  for (const auto& row : rows) {
    if (static_cast<int>(row.size()) != tm.nu)
      throw DesignError("TransferMatrix: every row needs " + std::to_string(tm.nu) + " channels, a row has " +
                        std::to_string(row.size()));
    tm.channels.insert(tm.channels.end(), row.begin(), row.end());
  }
  if (auto e = tm.validate()) throw DesignError("TransferMatrix: " + *e);
  return tm;
}

py::dict metadata_dict(const config::ModelMetadata& meta) {
  return py::dict("sample_time"_a = meta.sample_time, "input_names"_a = meta.input_names,
                  "output_names"_a = meta.output_names, "description"_a = meta.description);
}

}  // namespace

// DiscreteTransferFunction, c2d and TransferMatrix.
static void bind_transfer_functions(py::module_& m) {
  py::class_<DiscreteTransferFunction>(m, "DiscreteTransferFunction",
                                       "G(z) = z^-delay num(z^-1) / den(z^-1), coefficients in powers of z^-1")
      .def(py::init([](Polynomial num, Polynomial den, int delay) {
             DiscreteTransferFunction tf{std::move(num), std::move(den), delay};
             if (auto e = tf.validate()) throw DesignError("DiscreteTransferFunction: " + *e);
             return tf;
           }),
           py::arg("numerator"), py::arg("denominator"), py::arg("delay") = 0)
      .def_readonly("numerator", &DiscreteTransferFunction::numerator)
      .def_readonly("denominator", &DiscreteTransferFunction::denominator)
      .def_readonly("delay", &DiscreteTransferFunction::delay)
      .def("impulse_response", &DiscreteTransferFunction::impulse_response, py::arg("length"));

  m.def("c2d", &c2d_zero_order_hold, py::arg("num_s"), py::arg("den_s"), py::arg("sample_time"),
        py::arg("delay_samples") = 0,
        "Zero-order-hold discretization of num(s)/den(s) (descending powers of s) at the sample time");

  py::class_<TransferMatrix>(m, "TransferMatrix", "ny x nu channels; TransferMatrix([[G11, G12], [G21, G22]])")
      .def(py::init(&make_transfer_matrix), py::arg("rows"))
      .def_readonly("ny", &TransferMatrix::ny)
      .def_readonly("nu", &TransferMatrix::nu)
      .def("channel", py::overload_cast<int, int>(&TransferMatrix::channel, py::const_), py::arg("output"),
           py::arg("input"))
      .def("minimum_residual_order", &minimum_residual_order)
      .def(
          "impulse_response", [](const TransferMatrix& tm, int length) { return impulse_response(tm, length); },
          py::arg("length"));
}

// ArmarkovModel and the functions that make and read one.
static void bind_armarkov_model(py::module_& m) {
  py::class_<ArmarkovModel>(m, "ArmarkovModel",
                            "y(k) = -sum A_j y(k-mu-j+1) + sum H_j u(k-j) + sum B_j u(k-mu-j+1) (2.18)")
      .def(py::init(&make_model), py::arg("markov"), py::arg("ar") = std::vector<Matrix>{},
           py::arg("input") = std::vector<Matrix>{})
      .def_readonly("markov", &ArmarkovModel::markov_blocks)
      .def_readonly("ar", &ArmarkovModel::ar_blocks)
      .def_readonly("input", &ArmarkovModel::input_blocks)
      .def_property_readonly("ny", &ArmarkovModel::ny)
      .def_property_readonly("nu", &ArmarkovModel::nu)
      .def_property_readonly("mu", &ArmarkovModel::mu)
      .def_property_readonly("n", &ArmarkovModel::n)
      .def(
          "impulse_response", [](const ArmarkovModel& a, int length) { return impulse_response(a, length); },
          py::arg("length"))
      .def("step_response", &step_response, py::arg("length"))
      .def("steady_state_gain", [](const ArmarkovModel& a) { return steady_state_gain(a); })
      .def(
          "simulate", [](const ArmarkovModel& a, const Matrix& u) { return simulate(a, u); }, py::arg("inputs"),
          "Output over inputs (nu x N), zero initial conditions")
      .def(
          "minimal_realization",
          [](const ArmarkovModel& a, double tol) {
            const Realization r = minimal_realization(a, tol);
            return py::make_tuple(r.a, r.b, r.c, r.d);
          },
          py::arg("tol") = 1e-9, "(A, B, C, D) of the model's minimal realization");

  m.def(
      "model_from_transfer_function",
      [](const TransferMatrix& tm, int mu, std::optional<int> n) {
        return armarkov_from_transfer_matrix(tm, mu, n ? *n : minimum_residual_order(tm));
      },
      py::arg("plant"), py::arg("mu"), py::arg("n") = py::none(),
      "Exact ARMarkov form with mu Markov blocks and residual order n (None: the smallest exact one)");

  m.def(
      "load_model",
      [](const std::string& path) {
        const config::ModelFile f = config::read_model_file(path);
        return py::make_tuple(f.model, metadata_dict(f.metadata));
      },
      py::arg("path"), "(model, metadata) of a model file (armpc-model-1, as armpc identify writes it)");
  m.def(
      "write_model",
      [](const std::string& path, const ArmarkovModel& model, double sample_time, std::vector<std::string> inputs,
         std::vector<std::string> outputs, std::string description) {
        config::ModelMetadata md;
        md.sample_time = sample_time;
        md.input_names = std::move(inputs);
        md.output_names = std::move(outputs);
        md.description = std::move(description);
        config::write_model_file(path, model, md);
      },
      py::arg("path"), py::arg("model"), py::arg("sample_time"), py::arg("input_names") = std::vector<std::string>{},
      py::arg("output_names") = std::vector<std::string>{}, py::arg("description") = "");
}

void bind_model(py::module_& m) {
  bind_transfer_functions(m);
  bind_armarkov_model(m);
}

}  // namespace armpc::python
