// Controller design (6.21-6.24, 8.64-8.77), a loop of two or three blended controllers (11.1),
// the constrained move problem's solver chain, and closed-loop simulation of scenario files.
#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include "bindings.hpp"
#include "config/simulation_config.hpp"
#include "core/control/controller.hpp"
#include "core/control/loop_controller.hpp"
#include "core/qp/move_solver_chain.hpp"
#include "core/sim/closed_loop.hpp"

namespace py = pybind11;
using namespace pybind11::literals;  // "name"_a = value: a dict entry, a keyword argument

namespace armpc::python {

namespace {

// Sizes are checked here: the core's per-interval calls take them on trust (no throw, no check).
void require_size(const Vector& v, Eigen::Index n, const std::string& what) {
  if (v.size() != n)
    throw DesignError(what + " needs " + std::to_string(n) + " values, got " + std::to_string(v.size()));
}

// Absent limits (None) are unbounded: +-infinity for each of the nu inputs.
MoveLimits loop_limits(int nu, std::optional<Vector> du_min, std::optional<Vector> du_max, std::optional<Vector> u_min,
                       std::optional<Vector> u_max) {
  MoveLimits l = MoveLimits::unlimited(nu);
  if (du_min) l.du_min = *du_min;
  if (du_max) l.du_max = *du_max;
  if (u_min) l.u_min = *u_min;
  if (u_max) l.u_max = *u_max;
  if (auto e = l.validate(nu)) throw DesignError("limits: " + *e);
  return l;
}

// Each controller's solver path of one interval, by name.
std::vector<std::string> solver_paths(const std::vector<ControllerSolveReport>& reports) {
  std::vector<std::string> paths;
  for (const auto& r : reports) paths.emplace_back(solver_path_name(r));
  return paths;
}

py::dict move_dict(const LoopMove& mv) {
  return py::dict("du"_a = mv.du, "u"_a = mv.u, "alpha"_a = mv.alpha, "failsafe"_a = mv.failsafe,
                  "controller_moves"_a = mv.controller_moves, "solver_paths"_a = solver_paths(mv.reports));
}

py::dict trace_dict(const sim::ClosedLoopTrace& tr) {
  std::vector<std::vector<std::string>> paths;
  for (const auto& reports : tr.reports) paths.push_back(solver_paths(reports));
  return py::dict("k"_a = tr.k, "r"_a = tr.r, "y"_a = tr.y, "u"_a = tr.u, "du"_a = tr.du, "alpha"_a = tr.alpha,
                  "failsafe"_a = tr.failsafe, "solver_paths"_a = paths);
}

// ControllerTuning and ControllerDesign.
static void bind_tuning_and_design(py::module_& m) {
  py::class_<ControllerTuning>(m, "ControllerTuning", "Tuning of one ARM-MPC controller (chapters 6-8)")
      .def(py::init([](std::string id, int n2, int m_, std::optional<Vector> q, std::optional<Vector> lambda,
                       double gamma_inf, double gamma_inf2, std::vector<Polynomial> c, int nd) {
             ControllerTuning t;
             t.id = std::move(id);
             t.prediction_horizon = n2;
             t.control_horizon = m_;
             if (q) t.output_weight = *q;
             if (lambda) t.move_weight = *lambda;
             t.steady_state_weight = gamma_inf;
             t.steady_state_weight_2 = gamma_inf2;
             t.observer_polynomial = std::move(c);
             t.disturbance_horizon = nd;
             return t;
           }),
           py::arg("id") = "C0", py::arg("prediction_horizon") = 10, py::arg("control_horizon") = 1,
           py::arg("output_weight") = py::none(), py::arg("move_weight") = py::none(),
           py::arg("steady_state_weight") = 0.0, py::arg("steady_state_weight_2") = -1.0,
           py::arg("observer_polynomial") = std::vector<Polynomial>{}, py::arg("disturbance_horizon") = 0)
      .def_readwrite("id", &ControllerTuning::id)
      .def_readwrite("prediction_horizon", &ControllerTuning::prediction_horizon)
      .def_readwrite("control_horizon", &ControllerTuning::control_horizon)
      .def_readwrite("output_weight", &ControllerTuning::output_weight)
      .def_readwrite("move_weight", &ControllerTuning::move_weight)
      .def_readwrite("steady_state_weight", &ControllerTuning::steady_state_weight)
      .def_readwrite("observer_polynomial", &ControllerTuning::observer_polynomial)
      .def(
          "validate", [](const ControllerTuning& t, int ny, int nu) { return t.validate(ny, nu); }, py::arg("ny"),
          py::arg("nu"), "None when usable with ny outputs and nu inputs, else what is wrong");

  py::class_<ControllerDesign>(m, "ControllerDesign", "Dynamic matrix, Hessian and unconstrained gains")
      .def(py::init<const ArmarkovModel&, const ControllerTuning&>(), py::arg("model"), py::arg("tuning"))
      .def_property_readonly("tuning", &ControllerDesign::tuning)
      .def_property_readonly("dynamic", &ControllerDesign::dynamic)
      .def_property_readonly("hessian", &ControllerDesign::hessian)
      .def_property_readonly("gain_error", &ControllerDesign::gain_error)
      .def_property_readonly("gain_steady_state", &ControllerDesign::gain_steady_state)
      .def_property_readonly("steady_state_gain", &ControllerDesign::steady_state_gain)
      .def(
          "unconstrained_moves",
          [](const ControllerDesign& d, const Vector& error, const Vector& steady_error) {
            require_size(error, d.n2() * d.ny(), "unconstrained_moves: error (N2 ny)");
            require_size(steady_error, d.ny(), "unconstrained_moves: steady_error (ny)");
            Vector du(d.moves_size());
            d.unconstrained_moves(error, steady_error, du);
            return du;
          },
          py::arg("error"), py::arg("steady_error"), "dU* = K_e (R - f) + K_inf e_inf (8.65, 8.74)");
}

// LoopController.
static void bind_loop_controller(py::module_& m) {
  py::class_<LoopController>(m, "LoopController", "One loop: shared history, each controller's move, the alpha blend")
      .def(py::init([](const ArmarkovModel& model, std::vector<ControllerTuning> controllers,
                       std::optional<Vector> du_min, std::optional<Vector> du_max, std::optional<Vector> u_min,
                       std::optional<Vector> u_max) {
             LoopDesign d;
             d.model = model;
             d.controllers = std::move(controllers);
             d.limits = loop_limits(model.nu(), du_min, du_max, u_min, u_max);
             return std::make_unique<LoopController>(std::move(d));
           }),
           py::arg("model"), py::arg("controllers"), py::arg("du_min") = py::none(), py::arg("du_max") = py::none(),
           py::arg("u_min") = py::none(), py::arg("u_max") = py::none())
      .def(
          "reset",
          [](LoopController& l, const Vector& y, const Vector& u) {
            require_size(y, l.ny(), "reset: y");
            require_size(u, l.nu(), "reset: u_applied");
            l.reset(y, u);
          },
          py::arg("y"), py::arg("u_applied"))
      .def(
          "step",
          [](LoopController& l, const Vector& y, const Vector& u_prev, const Vector& r, double alpha, double failsafe) {
            require_size(y, l.ny(), "step: y");
            require_size(u_prev, l.nu(), "step: u_applied");
            require_size(r, l.ny(), "step: setpoint");
            return move_dict(l.step(y, u_prev, r, alpha, failsafe));
          },
          py::arg("y"), py::arg("u_applied"), py::arg("setpoint"), py::arg("alpha") = 0.0, py::arg("failsafe") = 0.0)
      .def("controller", &LoopController::controller, py::arg("index"), py::return_value_policy::reference_internal)
      .def_property_readonly("ny", &LoopController::ny)
      .def_property_readonly("nu", &LoopController::nu);
}

void bind_design(py::module_& m) {
  bind_tuning_and_design(m);
  bind_loop_controller(m);
}

void bind_move_solver(py::module_& m) {
  using qp::MoveSolverChain;
  py::class_<MoveSolverChain>(m, "MoveSolver",
                              "min 1/2 dU'P dU + q'dU under rate and absolute input limits: the solver chain "
                              "(shortcut, active set, Ipopt, NLopt, clip)")
      .def(py::init([](const Matrix& hessian, int nu, int horizon, const Vector& du_min, const Vector& du_max,
                       const Vector& u_min, const Vector& u_max) {
             auto chain = std::make_unique<MoveSolverChain>();
             qp::MoveProblemDims dims{nu, horizon, 0, 0};
             qp::MoveLimits limits{du_min, du_max, u_min, u_max, {}, {}};
             for (qp::MoveSolverError e : {chain->setup(dims, limits), chain->update_hessian(hessian)})
               if (e != qp::MoveSolverError::none)
                 throw DesignError(std::string("MoveSolver: ") + qp::to_string(e) + " (" + dims.validate() +
                                   limits.validate(dims) + ")");
             return chain;
           }),
           py::arg("hessian"), py::arg("nu"), py::arg("control_horizon"), py::arg("du_min"), py::arg("du_max"),
           py::arg("u_min"), py::arg("u_max"))
      .def(
          "solve",
          [](MoveSolverChain& c, const Vector& q, const Vector& u_prev) {
            require_size(q, c.dims().n_moves(), "MoveSolver.solve: q (M nu)");
            require_size(u_prev, c.dims().nu, "MoveSolver.solve: u_prev (nu)");
            const qp::MoveSolution& s = c.solve(q, u_prev);
            return py::dict("dU"_a = s.dU, "status"_a = qp::to_string(s.status), "stage"_a = qp::to_string(s.stage),
                            "objective"_a = s.objective, "recovering"_a = s.recovering);
          },
          py::arg("q"), py::arg("u_prev"));
}

void bind_simulation(py::module_& m) {
  py::class_<config::SimulationConfig>(m, "Simulation", "A simulation file: plant, loop, schedules (armpc simulate)")
      .def_readonly("file", &config::SimulationConfig::file)
      .def_readonly("description", &config::SimulationConfig::description)
      .def_readonly("sample_time", &config::SimulationConfig::sample_time)
      .def_readonly("cost_input_weight", &config::SimulationConfig::cost_input_weight)
      .def_property_readonly("model", [](const config::SimulationConfig& s) { return s.scenario.loop.model; })
      .def_property_readonly("controllers",
                             [](const config::SimulationConfig& s) { return s.scenario.loop.controllers; })
      .def_property_readonly("plant", [](const config::SimulationConfig& s) { return s.scenario.plant; })
      .def_property_readonly("samples", [](const config::SimulationConfig& s) { return s.scenario.samples; });
  m.def("load_simulation", &config::load_simulation, py::arg("path"));
  m.def(
      "simulate", [](const config::SimulationConfig& s) { return trace_dict(config::run_simulation(s)); },
      py::arg("simulation"), "The closed loop of the file: k, r, y, u, du (rows x samples), alpha, solver paths");
}

}  // namespace

void bind_control(py::module_& m) {
  bind_design(m);
  bind_move_solver(m);
  bind_simulation(m);
}

}  // namespace armpc::python
