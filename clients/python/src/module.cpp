// _armpc: the armpc core for Python (the package armpc re-exports it). Core errors become
// Python exceptions with the same message: DesignError and ConfigError (both ValueError).
#include <pybind11/pybind11.h>

#include "bindings.hpp"
#include "config/config_error.hpp"
#include "core/common.hpp"

PYBIND11_MODULE(_armpc, m) {
  m.doc() = "armpc: ARMarkov model predictive control (models, identification, design, simulation, analysis)";
  pybind11::register_exception<armpc::DesignError>(m, "DesignError", PyExc_ValueError);
  pybind11::register_exception<armpc::config::ConfigError>(m, "ConfigError", PyExc_ValueError);
  armpc::python::bind_model(m);
  armpc::python::bind_ident(m);
  armpc::python::bind_control(m);
  armpc::python::bind_analysis(m);
}
