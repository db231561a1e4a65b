#include "config/simulation_config.hpp"

#include <filesystem>

#include "config/csv_table.hpp"

namespace armpc::config {

namespace {

bool is_schedule(const ConfigNode& node) { return node.is_sequence() && node.size() > 0 && node.at(0).is_map(); }

// Largest |z| among the roots of den(z^-1) = d_0 + d_1 z^-1 + .. (d_0 != 0): the eigenvalues of
// the companion matrix of z^n + (d_1/d_0) z^(n-1) + .. + d_n/d_0. Noise through 1/den is
// stationary only when it is below 1.
double pole_radius(const Polynomial& den) {
  const int n = static_cast<int>(den.size()) - 1;
  if (n < 1) return 0.0;
  Matrix companion = Matrix::Zero(n, n);
  for (int j = 0; j < n; ++j) companion(0, j) = -den[static_cast<std::size_t>(j + 1)] / den[0];
  for (int i = 1; i < n; ++i) companion(i, i - 1) = 1.0;
  return companion.eigenvalues().cwiseAbs().maxCoeff();
}

/// Walk the {k, value} entries, checking k; `read` parses the value of each.
template <typename T, typename Read>
sim::Schedule<T> walk_schedule(const ConfigNode& node, const char* value_key, long samples, Read read) {
  sim::Schedule<T> s;
  for (std::size_t i = 0; i < node.size(); ++i) {
    const ConfigNode e = node.at(i);
    e.expect_keys({"k", value_key});
    const ConfigNode k = e.required("k");
    const long when = k.as_integer(0, samples - 1);
    if (!s.points.empty() && when <= s.points.back().first)
      k.fail("k = " + std::to_string(when) + " must be after the previous entry's k = " +
             std::to_string(s.points.back().first) + " (entries in increasing k)");
    s.points.emplace_back(when, read(e.required(value_key)));
  }
  return s;
}

// Shapes on outputs (`output`, 1-based) or, for measured disturbances, on d (`disturbance`).
std::vector<sim::OutputDisturbance> parse_disturbances(const ConfigNode& node, int ny, long samples,
                                                       const char* index_key = "output") {
  if (!node.is_sequence()) node.fail("expected a list of disturbances, got " + node.describe());
  std::vector<sim::OutputDisturbance> out;
  for (std::size_t i = 0; i < node.size(); ++i) {
    const ConfigNode d = node.at(i);
    d.expect_keys({"shape", index_key, "start", "amplitude", "duration"});
    sim::OutputDisturbance od;
    od.shape = d.required("shape").as_enum(sim::kDisturbanceShapeNames);
    od.output = d.required(index_key).as_int(1, ny) - 1;
    od.start = d.required("start").as_integer(0, samples - 1);
    od.amplitude = d.required("amplitude").as_double();
    if (d.has("duration")) {
      if (od.shape != sim::DisturbanceShape::pulse) d["duration"].fail("duration applies to shape: pulse only");
      od.duration = d["duration"].as_integer(1);
    } else if (od.shape == sim::DisturbanceShape::pulse) {
      d.required("duration");
    }
    out.push_back(od);
  }
  return out;
}

std::vector<sim::NoiseSpec> parse_noise(const ConfigNode& node, int ny) {
  if (!node.is_sequence()) node.fail("expected a list of noise sources, got " + node.describe());
  std::vector<sim::NoiseSpec> out;
  for (std::size_t i = 0; i < node.size(); ++i) {
    const ConfigNode n = node.at(i);
    n.expect_keys({"output", "variance", "num", "den"});
    sim::NoiseSpec s;
    s.output = n.required("output").as_int(1, ny) - 1;
    const ConfigNode var = n.required("variance");
    s.variance = var.as_double();
    if (s.variance < 0.0) var.fail("variance must be >= 0");
    if (n.has("num")) s.numerator = n["num"].as_polynomial();
    if (n.has("den")) {
      s.denominator = n["den"].as_polynomial();
      if (s.denominator[0] == 0.0) n["den"].fail("the first denominator coefficient must be nonzero");
      const double radius = pole_radius(s.denominator);
      if (!(radius < 1.0))
        n["den"].fail(
            "the noise filter 1/den(z^-1) must be stable (poles inside the unit circle), its largest pole has |z| = " +
            format_number(radius));
    }
    out.push_back(s);
  }
  return out;
}

// measured_disturbances: {transfer_function, schedule, csv, columns}: d's paths to the plant's
// outputs (default: the model's disturbance_transfer_function) and its signal d(k), the sum of
// the scheduled shapes and the CSV columns (one row per sample, held after the last).
void parse_measured_disturbances(const ConfigNode& node, const ConfigNode& model, SimulationConfig& sc) {
  auto& s = sc.scenario;
  const int nd = s.loop.model.nd();
  if (nd == 0)
    node.fail(
        "the model has no measured disturbances: give their blocks in the model (disturbance_transfer_function, "
        "disturbance_markov or a model file with them)");
  node.expect_keys({"transfer_function", "schedule", "csv", "columns"});
  if (node.has("transfer_function")) {
    s.disturbance_paths = parse_disturbance_paths(node["transfer_function"], sc.sample_time, s.plant.ny);
    if (s.disturbance_paths.nu != nd)
      node["transfer_function"].fail("the plant's measured-disturbance paths have " +
                                     std::to_string(s.disturbance_paths.nu) + " columns but the model has " +
                                     std::to_string(nd) + " measured disturbance(s)");
  } else if (sc.model.disturbance_transfer_function.nu == nd) {
    s.disturbance_paths = sc.model.disturbance_transfer_function;  // the model's paths are the plant's
  } else {
    node.fail(
        "give the plant's measured-disturbance paths as transfer_function (the model's own are known only when "
        "it is given with disturbance_transfer_function; line " +
        std::to_string(model.line()) + ")");
  }
  if (node.has("schedule"))
    s.measured_disturbances = parse_disturbances(node["schedule"], nd, s.samples, "disturbance");
  if (node.has("columns") && !node.has("csv"))
    node["columns"].fail("columns name the csv file's columns; give csv too");
  if (node.has("csv")) {
    const ConfigNode csv = node["csv"];
    std::filesystem::path p(csv.as_string());
    if (p.is_relative()) p = csv.base_dir() / p;
    const ConfigNode columns = node.required("columns");
    const std::vector<std::string> names = columns.as_string_list();
    if (static_cast<int>(names.size()) != nd)
      columns.fail("expected " + std::to_string(nd) + " column names (one per measured disturbance), got " +
                   std::to_string(names.size()));
    try {
      s.measured_disturbance_samples = read_csv_table(p.lexically_normal().string()).signals(names);
    } catch (const ConfigError&) {
      throw;
    } catch (const std::exception& e) {
      csv.fail(e.what());
    }
  }
  if (!node.has("schedule") && !node.has("csv"))
    node.fail("give the disturbance's signal: schedule, csv (with columns), or both");
}

}  // namespace

sim::Schedule<double> parse_scalar_schedule(const ConfigNode& node, const char* value_key, double min, double max,
                                            long samples) {
  if (node.is_scalar()) return sim::Schedule<double>{{{0L, node.as_double_in(min, max)}}};
  if (!is_schedule(node))
    node.fail(std::string("expected a number or a list of {k, ") + value_key + "} entries, got " + node.describe());
  return walk_schedule<double>(node, value_key, samples, [&](const ConfigNode& v) { return v.as_double_in(min, max); });
}

sim::Schedule<Vector> parse_vector_schedule(const ConfigNode& node, const char* value_key, int size,
                                            const std::string& what, long samples) {
  if (!is_schedule(node)) return sim::Schedule<Vector>{{{0L, node.as_vector(size, false, what)}}};
  return walk_schedule<Vector>(node, value_key, samples,
                               [&](const ConfigNode& v) { return v.as_vector(size, false, what); });
}

SimulationConfig parse_simulation(const ConfigNode& root) {
  root.expect_keys({"description", "sample_time", "samples", "seed", "plant", "model", "controllers", "limits", "alpha",
                    "failsafe", "setpoint", "disturbances", "noise", "u0", "cost_input_weight", "reference_preview",
                    "measured_disturbances"});
  SimulationConfig sc;
  sc.file = root.file();
  if (root.has("description")) sc.description = root["description"].as_string();
  sc.sample_time = root.required("sample_time").as_seconds();
  auto& s = sc.scenario;
  s.samples = root.required("samples").as_integer(1, 100000000);
  if (root.has("seed")) s.seed = static_cast<unsigned>(root["seed"].as_integer(0, 4294967295L));

  const ConfigNode plant = root.required("plant");
  plant.expect_keys({"transfer_function", "model_file"});
  if (plant.has("transfer_function") == plant.has("model_file"))
    plant.fail("give one of transfer_function and model_file (a model file's realization)");
  s.plant = plant.has("model_file") ? parse_realization_plant(plant["model_file"], sc.sample_time)
                                    : parse_transfer_matrix(plant["transfer_function"], sc.sample_time);
  for (int i = 0; i < s.plant.ny; ++i)
    for (int j = 0; j < s.plant.nu; ++j) {
      const Polynomial b = s.plant.channel(i, j).delayed_numerator();
      if (!b.empty() && b[0] != 0.0)
        plant[plant.has("model_file") ? "model_file" : "transfer_function"].fail(
            "channel (" + std::to_string(i + 1) + "," + std::to_string(j + 1) +
            ") has direct feedthrough; the closed loop needs a strictly proper plant "
            "(a sampled plant with its hold: add delay: 1 or a leading 0 in num)");
    }

  const ConfigNode model = root.required("model");
  sc.model = parse_model(model, sc.sample_time, &s.plant);
  s.loop.model = sc.model.model;
  const int ny = s.loop.model.ny(), nu = s.loop.model.nu();
  if (ny != s.plant.ny || nu != s.plant.nu)
    model.fail("the model is " + std::to_string(ny) + "x" + std::to_string(nu) + " (ny x nu) but the plant is " +
               std::to_string(s.plant.ny) + "x" + std::to_string(s.plant.nu));

  sc.controllers_source = parse_controllers_and_limits(root, s.loop).location();
  s.loop.solver.measure_time = true;  // the trace and the summary report every solve's time

  const std::string per_output = "ny = " + std::to_string(ny) + " entries (one per output)";
  const std::string per_input = "nu = " + std::to_string(nu) + " entries (one per input)";
  if (root.has("setpoint")) s.setpoint = parse_vector_schedule(root["setpoint"], "r", ny, per_output, s.samples);
  if (root.has("alpha")) {
    s.alpha = parse_scalar_schedule(root["alpha"], "value", 0.0, 1.0, s.samples);
    bool nonzero = false;
    for (const auto& p : s.alpha.points) nonzero = nonzero || p.second != 0.0;
    if (nonzero && s.loop.controllers.size() == 1)
      root["alpha"].fail("alpha blends two controllers; this simulation has one");
  }
  if (root.has("failsafe")) {
    if (s.loop.controllers.size() != 3)
      root["failsafe"].fail("failsafe needs three controllers (the third is the fail-safe)");
    s.failsafe = parse_scalar_schedule(root["failsafe"], "value", 0.0, 1.0, s.samples);
  }
  if (root.has("disturbances")) s.disturbances = parse_disturbances(root["disturbances"], ny, s.samples);
  if (root.has("noise")) s.noise = parse_noise(root["noise"], ny);
  if (root.has("measured_disturbances")) {
    parse_measured_disturbances(root["measured_disturbances"], model, sc);
  } else if (s.loop.model.nd() > 0) {
    model.fail("the model has " + std::to_string(s.loop.model.nd()) +
               " measured disturbance(s): give their paths and signal as measured_disturbances");
  }
  if (root.has("u0")) s.u0 = root["u0"].as_vector(nu, true, per_input);
  if (root.has("cost_input_weight")) {
    sc.cost_input_weight = root["cost_input_weight"].as_double();
    if (sc.cost_input_weight < 0.0) root["cost_input_weight"].fail("cost_input_weight (lambda of 6.35) must be >= 0");
  }
  if (s.u0.size())
    for (int i = 0; i < nu; ++i)
      if (s.u0(i) < s.loop.limits.u_min(i) || s.u0(i) > s.loop.limits.u_max(i))
        root["u0"].fail("u0 = " + format_number(s.u0(i)) + " for input " + std::to_string(i + 1) +
                        " lies outside [u_min, u_max]");
  if (auto e = s.validate()) root.fail(*e);
  return sc;
}

SimulationConfig load_simulation(const std::string& path) { return parse_simulation(ConfigNode::load_file(path)); }

sim::ClosedLoopTrace run_simulation(const SimulationConfig& sc) {
  return designed_at(sc.controllers_source, [&] { return sim::run_closed_loop(sc.scenario); });
}

}  // namespace armpc::config
