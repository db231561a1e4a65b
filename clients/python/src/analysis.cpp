// Analysis (thesis chapters 10-11): each controller's closed loop with the true plant, the
// robustness bounds (10.41, 10.52, Table 10.2), the LQG benchmark (10.5), the stability
// certificate of the alpha blends with its level (Lemma 11.1), and the alpha sweep.
#include <pybind11/complex.h>
#include <pybind11/numpy.h>
#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include "bindings.hpp"
#include "config/simulation_config.hpp"
#include "core/analysis/closed_loop_analysis.hpp"
#include "core/analysis/loop_analysis.hpp"
#include "core/analysis/lqg_benchmark.hpp"
#include "core/control/certificate.hpp"
#include "core/ident/era.hpp"
#include "core/model/realization.hpp"

namespace py = pybind11;
using namespace pybind11::literals;  // "name"_a = value: a dict entry, a keyword argument

namespace armpc::python {

namespace {

analysis::NoiseModel noise_model(double disturbance_variance, double measurement_variance) {
  analysis::NoiseModel n{disturbance_variance, measurement_variance};
  if (auto e = n.validate()) throw DesignError("noise: " + *e);
  return n;
}

analysis::Mismatch mismatch(const std::string& name) {
  for (analysis::Mismatch m : analysis::kAllMismatches)
    if (name == analysis::to_string(m)) return m;
  std::string names;
  for (analysis::Mismatch m : analysis::kAllMismatches)
    names += std::string(names.empty() ? "" : ", ") + analysis::to_string(m);
  throw DesignError("mismatch must be one of " + names + ", got \"" + name + "\"");
}

Realization realization(const ident::StateSpaceRealization& s) { return {s.A, s.B, s.C, s.D}; }

py::tuple bound(const analysis::RobustnessBound& b) { return py::make_tuple(b.rho, b.frequency); }

py::dict norms(const NormSet& n) { return py::dict("one"_a = n.one, "two"_a = n.two, "inf"_a = n.inf); }

void bind_loops(py::module_& m) {
  using L = analysis::LoopMatrices;
  py::class_<L>(m, "LoopMatrices", "One unconstrained loop with the plant's minimal realization (10.43)")
      .def_readonly("a_cl", &L::a_cl)
      .def_readonly("a_cl_thesis", &L::a_cl_thesis)
      .def_readonly("k_first", &L::k_first)
      .def_readonly("k_obs", &L::k_obs)
      .def_property_readonly("plant_states", &L::np);
  m.def(
      "controller_loops", [](const config::SimulationConfig& s) { return analysis::controller_loops(s.scenario); },
      py::arg("simulation"), "Each controller's closed loop with the file's plant (deadbeat observer)");
  m.def(
      "loop_matrices",
      [](const ArmarkovModel& plant, const ArmarkovModel& model, const ControllerDesign& design) {
        return analysis::loop_matrices(minimal_realization(plant), model, design);
      },
      py::arg("plant"), py::arg("model"), py::arg("design"),
      "The loop of a design of `model` with `plant` (its minimal realization; deadbeat observer)");
  m.def(
      "loop_matrices",
      [](const ident::StateSpaceRealization& plant, const ArmarkovModel& model, const ControllerDesign& design) {
        return analysis::loop_matrices(realization(plant), model, design);
      },
      py::arg("plant"), py::arg("model"), py::arg("design"), "The same with a plant realized by era()");
  m.def("blended_loop", &analysis::blended_loop, py::arg("loop0"), py::arg("loop1"), py::arg("alpha"));
  m.def("eigenvalues", &analysis::closed_loop_eigenvalues, py::arg("a_cl"), "Largest modulus first");
  m.def("spectral_radius", &spectral_radius, py::arg("a"));
  m.def(
      "induced_norms", [](const Matrix& a) { return norms(induced_norms(a)); }, py::arg("a"));
  m.def(
      "rho_rb", [](const Matrix& a) { return bound(analysis::robustness_bound(a)); }, py::arg("a_cl"),
      "(rho_rb, w): min over w of sigma_min(A_cl - e^jw I) (10.41)");
  m.def("unstructured_margin", &analysis::unstructured_margin_at, py::arg("a_cl"), py::arg("w"),
        "sigma_min(A_cl - e^jw I) at one frequency (10.38)");
  m.def(
      "robustness_bound",
      [](const L& l, const std::string& mm) { return bound(analysis::robustness_bound(l, mismatch(mm))); },
      py::arg("loop"), py::arg("mismatch") = "unstructured", "(rho, w) for the mismatch of Table 10.2");
  m.def(
      "closed_loop_variances",
      [](const L& l, double dv, double mv) {
        const analysis::LoopVariances v = analysis::closed_loop_variances(l, noise_model(dv, mv));
        return py::make_tuple(v.var_y, v.var_du);
      },
      py::arg("loop"), py::arg("disturbance_variance") = 1.0, py::arg("measurement_variance") = 0.1,
      "(var y per output, var du per input), stationary under the type-I disturbance and measurement noise");
}

py::array_t<double> curve_rows(const analysis::LqgCurve& c) {
  py::array_t<double> out({static_cast<py::ssize_t>(c.points.size()), py::ssize_t{3}});
  auto v = out.mutable_unchecked<2>();
  for (std::size_t i = 0; i < c.points.size(); ++i) {
    const auto r = static_cast<py::ssize_t>(i);
    v(r, 0) = c.points[i].weight;
    v(r, 1) = c.points[i].var_du;
    v(r, 2) = c.points[i].var_y;
  }
  return out;
}

void bind_lqg(py::module_& m) {
  m.def(
      "lqg_tradeoff",
      [](const ArmarkovModel& plant, const Vector& q, double lambda_min, double lambda_max, int points, double dv,
         double mv) {
        const Realization r = minimal_realization(plant);
        return curve_rows(analysis::lqg_tradeoff_curve(r, r, q, noise_model(dv, mv), {lambda_min, lambda_max, points}));
      },
      py::arg("plant"), py::arg("output_weight"), py::arg("lambda_min") = 1e-5, py::arg("lambda_max") = 1e3,
      py::arg("points") = 17, py::arg("disturbance_variance") = 1.0, py::arg("measurement_variance") = 0.1,
      "LQG trade-off curve (10.5) of a plant model: rows [lambda, var_du, var_y]");
  m.def(
      "lqg_tradeoff",
      [](const ident::StateSpaceRealization& plant, const Vector& q, double lambda_min, double lambda_max, int points,
         double dv, double mv) {
        const Realization r = realization(plant);
        return curve_rows(analysis::lqg_tradeoff_curve(r, r, q, noise_model(dv, mv), {lambda_min, lambda_max, points}));
      },
      py::arg("plant"), py::arg("output_weight"), py::arg("lambda_min") = 1e-5, py::arg("lambda_max") = 1e3,
      py::arg("points") = 17, py::arg("disturbance_variance") = 1.0, py::arg("measurement_variance") = 0.1,
      "The same with a plant realized by era()");
  m.def(
      "lqg_curve",
      [](const config::SimulationConfig& s, double lambda_min, double lambda_max, int points, double dv, double mv) {
        const auto loops = analysis::controller_loops(s.scenario);
        const Vector q = s.scenario.loop.controllers[0].q(s.scenario.plant.ny);
        const analysis::LqgCurve c = analysis::lqg_tradeoff_curve(
            loops[0].plant, loops[0].plant, q, noise_model(dv, mv), {lambda_min, lambda_max, points});
        return curve_rows(c);
      },
      py::arg("simulation"), py::arg("lambda_min") = 1e-5, py::arg("lambda_max") = 1e3, py::arg("points") = 17,
      py::arg("disturbance_variance") = 1.0, py::arg("measurement_variance") = 0.1,
      "LQG trade-off curve (10.5) on the file's plant, Q of controller 0: rows [lambda, var_du, var_y]");
}

void bind_certificate(py::module_& m) {
  py::class_<BlendStability>(m, "BlendStability", "The certificate level of the blends and what proved it")
      .def_property_readonly("level", [](const BlendStability& b) { return std::string(to_string(b.level)); })
      .def_readonly("method", &BlendStability::method)
      .def_readonly("rho", &BlendStability::rho)
      .def_property_readonly("margin", &BlendStability::margin)
      .def_readonly("alpha_rate_limit", &BlendStability::alpha_rate_limit)
      .def_readonly("detail", &BlendStability::detail)
      .def_property_readonly("lyapunov_matrix", [](const BlendStability& b) { return b.lyapunov.p; })
      .def(
          "summary", [](const BlendStability& b, double ts) { return summary(b, ts); }, py::arg("sample_time") = 0.0);
  py::class_<AlphaCertificate>(m, "AlphaCertificate", "Lemma 11.1 for a pair of closed loops, with the level")
      .def_readonly("stability", &AlphaCertificate::stability)
      .def_property_readonly("level",
                             [](const AlphaCertificate& c) { return std::string(to_string(c.stability.level)); })
      .def_property_readonly("norms0", [](const AlphaCertificate& c) { return norms(c.norms0); })
      .def_property_readonly("norms1", [](const AlphaCertificate& c) { return norms(c.norms1); })
      .def_readonly("radius0", &AlphaCertificate::radius0)
      .def_readonly("radius1", &AlphaCertificate::radius1)
      .def_readonly("certified_plain", &AlphaCertificate::certified_plain)
      .def_readonly("plain_norm", &AlphaCertificate::plain_norm)
      .def_readonly("certified_weighted", &AlphaCertificate::certified_weighted)
      .def_readonly("weighted_norm0", &AlphaCertificate::weighted_norm0)
      .def_readonly("weighted_norm1", &AlphaCertificate::weighted_norm1)
      .def_property_readonly("segment_stable", [](const AlphaCertificate& c) { return c.segment.stable; })
      .def_property_readonly("unstable_from", [](const AlphaCertificate& c) { return c.segment.unstable_from; })
      .def_readonly("alpha_grid", &AlphaCertificate::alpha_grid)
      .def_readonly("radius_grid", &AlphaCertificate::radius_grid)
      .def("certified", &AlphaCertificate::certified);
  m.def(
      "certify_alpha_pair",
      [](const Matrix& a0, const Matrix& a1, int grid) { return certify_alpha_pair(a0, a1, grid); }, py::arg("a_cl0"),
      py::arg("a_cl1"), py::arg("grid_points") = 11,
      "Certificate of every blend (1 - alpha) A0 + alpha A1: switching, frozen or none");
  m.def(
      "certify_blend", [](const std::vector<Matrix>& v) { return certify_blend(v); }, py::arg("vertices"),
      "Level of the blends of 2 (segment) or 3 (tuning surface) closed-loop matrices");
}

void bind_sweeps(py::module_& m) {
  m.def(
      "alpha_sweep",
      [](const config::SimulationConfig& s, int points, double dv, double mv) {
        analysis::AlphaSweepOptions o;
        o.points = points;
        o.noise = noise_model(dv, mv);
        o.cost_input_weight = s.cost_input_weight;
        py::list out;
        for (const auto& p : analysis::alpha_sweep(s.scenario, o)) {
          out.append(py::dict("alpha"_a = p.alpha, "spectral_radius"_a = p.spectral_radius, "rho_rb"_a = p.rho_rb.rho,
                              "rho_rb_thesis"_a = p.rho_rb_thesis.rho, "rho_gain"_a = p.rho_gain.rho,
                              "var_y"_a = p.variances ? py::cast(p.variances->sum_y()) : py::none(),
                              "var_du"_a = p.variances ? py::cast(p.variances->sum_du()) : py::none(),
                              "cost_j"_a = p.simulated ? py::cast(p.simulated->cost_j) : py::none()));
        }
        return out;
      },
      py::arg("simulation"), py::arg("points") = 11, py::arg("disturbance_variance") = 1.0,
      py::arg("measurement_variance") = 0.1, "Controllers 0 -> 1 over alpha (Figures 11.5, 11.6)");
}

}  // namespace

void bind_analysis(py::module_& m) {
  bind_loops(m);
  bind_lqg(m);
  bind_certificate(m);
  bind_sweeps(m);
}

}  // namespace armpc::python
