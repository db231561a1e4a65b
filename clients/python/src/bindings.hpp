// The parts of the armpc Python module (_armpc), one per core area. Each adds its classes and
// functions to the module; numpy arrays come in and go out as Eigen matrices (pybind11/eigen.h),
// signals as rows x samples like the core's.
#pragma once

#include <pybind11/pybind11.h>

namespace armpc::python {

void bind_model(pybind11::module_& m);     // models: transfer functions, ARMarkov, model files
void bind_ident(pybind11::module_& m);     // identification: data, LS, RLS, AUDI, ERA, C polynomial
void bind_control(pybind11::module_& m);   // tunings, designs, loops, the move solver, simulation
void bind_analysis(pybind11::module_& m);  // closed loops, robustness, LQG, certificates, sweeps

}  // namespace armpc::python
