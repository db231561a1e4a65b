#include "config/model_config.hpp"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "config/limits.hpp"

namespace armpc::config {

const char* to_string(ModelForm f) {
  switch (f) {
    case ModelForm::markov: return "markov";
    case ModelForm::transfer_function: return "transfer_function";
    case ModelForm::model_file: return "model_file";
  }
  return "unknown";
}

namespace {

std::string dims(int r, int c) { return std::to_string(r) + "x" + std::to_string(c); }

DiscreteTransferFunction parse_channel(const ConfigNode& ch, double sample_time) {
  ch.expect_keys({"num", "den", "delay", "num_s", "den_s", "dead_time"});
  const bool discrete = ch.has("num") || ch.has("den");
  const bool continuous = ch.has("num_s") || ch.has("den_s");
  if (discrete && continuous)
    ch.fail(
        "a channel is either discrete (num, den, delay) or continuous (num_s, den_s, delay or dead_time), not both");
  if (!discrete && !continuous)
    ch.fail(
        "a channel needs num (discrete, in powers of z^-1) or num_s and den_s (continuous, in descending powers of s)");
  int delay = 0;
  if (ch.has("delay")) delay = ch["delay"].as_int(0, max_delay_samples);
  if (discrete) {
    if (ch.has("dead_time"))
      ch["dead_time"].fail("dead_time applies to continuous channels (num_s/den_s); use delay (samples)");
    DiscreteTransferFunction tf;
    tf.numerator = ch.required("num").as_polynomial();
    if (ch.has("den")) {
      tf.denominator = ch["den"].as_polynomial();
      if (tf.denominator[0] == 0.0) ch["den"].fail("the first denominator coefficient must be nonzero");
    }
    tf.delay = delay;
    if (auto e = tf.validate()) ch.fail(*e);
    return tf.normalized();
  }
  const Polynomial num_s = ch.required("num_s").as_polynomial();
  const ConfigNode den_node = ch.required("den_s");
  const Polynomial den_s = den_node.as_polynomial();
  if (den_s[0] == 0.0) den_node.fail("the leading denominator coefficient must be nonzero");
  if (num_s.size() > den_s.size())
    ch["num_s"].fail("the transfer function is improper (numerator degree " + std::to_string(num_s.size() - 1) +
                     " > denominator degree " + std::to_string(den_s.size() - 1) + ")");
  if (ch.has("dead_time")) {
    const ConfigNode dt = ch["dead_time"];
    if (ch.has("delay")) dt.fail("give either dead_time (time units) or delay (samples), not both");
    const double t = dt.as_double_in(0.0, 1e12);
    const double samples = t / sample_time;
    const double whole = std::round(samples);
    if (std::abs(samples - whole) > 1e-9 * std::max(1.0, samples)) {
      std::ostringstream m;
      m << "dead_time " << t << " is not a whole number of samples (sample_time = " << sample_time
        << "); armpc models dead time in whole samples";
      dt.fail(m.str());
    }
    if (whole > max_delay_samples)
      dt.fail("dead_time is " + format_number(whole) + " samples, more than the limit of " +
              std::to_string(max_delay_samples));
    delay = static_cast<int>(whole);
  }
  try {
    return c2d_zero_order_hold(num_s, den_s, sample_time, delay);
  } catch (const DesignError& e) {
    ch.fail(e.what());
  }
}

/// A list of `count`-less blocks, each rows x cols (what names the shape).
std::vector<Matrix> parse_blocks(const ConfigNode& list, int rows, int cols, const std::string& what, bool may_be_empty,
                                 std::size_t max_blocks) {
  if (!list.is_sequence()) list.fail("expected a list of " + what + " matrices, got " + list.describe());
  if (!may_be_empty && list.size() == 0) list.fail("expected at least one " + what + " matrix");
  if (list.size() > max_blocks)
    list.fail("expected at most " + std::to_string(max_blocks) + " " + what + " matrices (the limit), got " +
              std::to_string(list.size()));
  std::vector<Matrix> blocks;
  for (std::size_t j = 0; j < list.size(); ++j) blocks.push_back(list.at(j).as_matrix(rows, cols, what));
  return blocks;
}

/// ny * (mu + n) within max_model_memory: the observer's state and the certificate's closed
/// loop grow with it (their cost with its cube).
void check_memory(const ConfigNode& node, int ny, int mu, int n) {
  if (ny * (mu + n) > max_model_memory)
    node.fail("ny * (mu + n) = " + std::to_string(ny) + " * (" + std::to_string(mu) + " + " + std::to_string(n) +
              ") exceeds the limit of " + std::to_string(max_model_memory) + " (the output history the model carries)");
}

/// noise_model: one polynomial [1, c_1 .. c_nc] per output (7.1), its roots inside the unit
/// circle (1/C filters the data and the predictor: an unstable 1/C would blow up).
std::vector<Polynomial> parse_noise_model(const ConfigNode& node, int ny) {
  if (!node.is_sequence() || static_cast<int>(node.size()) != ny)
    node.fail("expected one polynomial [1, c_1 .. c_nc] per output (ny = " + std::to_string(ny) + "), got " +
              node.describe());
  std::vector<Polynomial> out;
  for (std::size_t i = 0; i < node.size(); ++i) {
    const ConfigNode c = node.at(i);
    Polynomial p = c.as_polynomial();
    if (p[0] != 1.0) c.fail("C_" + std::to_string(i + 1) + " must start with 1 (monic, thesis 7.1)");
    for (double v : p)
      if (!std::isfinite(v)) c.fail("C_" + std::to_string(i + 1) + " has a non-finite coefficient");
    if (p.size() > 1 && largest_root_modulus(p) >= 1.0)
      c.fail("C_" + std::to_string(i + 1) + " has a root on or outside the unit circle (1/C would be unstable)");
    out.push_back(std::move(p));
  }
  return out;
}

/// realization: {order, a, b, c, d}, sizes order x order, order x nu, ny x order, ny x nu.
Realization parse_realization(const ConfigNode& node, int ny, int nu) {
  node.expect_keys({"order", "a", "b", "c", "d"});
  const int order = node.required("order").as_int(1, max_model_memory);
  const std::string n = std::to_string(order);
  Realization r;
  r.a = node.required("a").as_matrix(order, order, "order x order (" + n + "x" + n + ")");
  r.b = node.required("b").as_matrix(order, nu, "order x nu (" + n + "x" + std::to_string(nu) + ")");
  r.c = node.required("c").as_matrix(ny, order, "ny x order (" + std::to_string(ny) + "x" + n + ")");
  r.d = node.required("d").as_matrix(ny, nu, "ny x nu (" + dims(ny, nu) + ")");
  for (const char* k : {"a", "b", "c", "d"})
    if (!node[k].as_matrix().allFinite()) node[k].fail("every entry must be finite");
  if (r.d.cwiseAbs().maxCoeff() != 0.0)
    node["d"].fail("d must be zero: a sampled plant with its hold has no direct feedthrough");
  return r;
}

/// The measured-disturbance blocks disturbance_markov (Hd_0 .. Hd_{mu-1}) and disturbance_input
/// (Bd_1 .. Bd_n) of form (a) / the model file into m (whose H, A, B are parsed): nd given
/// (-1: infer from Hd_0, 0: none allowed).
void parse_disturbance_blocks(const ConfigNode& node, int nd, ArmarkovModel& m) {
  const ConfigNode dm = node["disturbance_markov"], di = node["disturbance_input"];
  if (!dm.defined()) {
    if (di.defined()) di.fail("disturbance_input (Bd_1 .. Bd_n) needs disturbance_markov (Hd_0 .. Hd_{mu-1})");
    if (nd > 0) node.required("disturbance_markov");
    return;
  }
  if (nd == 0) dm.fail("nd is 0 but measured-disturbance blocks are given; set nd to their number (columns)");
  if (!dm.is_sequence() || dm.size() == 0)
    dm.fail("expected a list of the measured-disturbance Markov blocks Hd_0 .. Hd_{mu-1} (each ny x nd), got " +
            dm.describe());
  const int ny = m.ny();
  if (nd < 0) {
    nd = static_cast<int>(dm.at(0).as_matrix().cols());
    if (nd < 1 || nd > max_signals)
      dm.at(0).fail("Hd_0 has " + std::to_string(nd) + " columns; a model has 1 to " + std::to_string(max_signals) +
                    " measured disturbances (the limit)");
  }
  const std::string yd = "ny x nd = " + dims(ny, nd);
  m.disturbance_markov_blocks = parse_blocks(dm, ny, nd, yd, false, max_markov_blocks);
  if (m.disturbance_markov_blocks.size() != m.markov_blocks.size())
    dm.fail("disturbance_markov has " + std::to_string(m.disturbance_markov_blocks.size()) + " blocks but markov has " +
            std::to_string(m.markov_blocks.size()) + " (both must number mu)");
  if (m.n() > 0 && !di.defined()) node.required("disturbance_input");
  if (di.defined()) {
    m.disturbance_input_blocks = parse_blocks(di, ny, nd, yd, true, max_residual_order);
    if (m.disturbance_input_blocks.size() != m.input_blocks.size())
      di.fail("disturbance_input has " + std::to_string(m.disturbance_input_blocks.size()) + " blocks but input has " +
              std::to_string(m.input_blocks.size()) + " (both must number n)");
  }
}

/// Blocks of form (a) / the model file, given ny and nu (-1: infer from H_0) and nd (-1: infer
/// from Hd_0 when given).
ArmarkovModel parse_armarkov_blocks(const ConfigNode& node, int ny, int nu, int nd = -1) {
  const ConfigNode markov = node.required("markov");
  if (!markov.is_sequence() || markov.size() == 0)
    markov.fail("expected a list of the Markov blocks H_0 .. H_{mu-1} (each ny x nu), got " + markov.describe());
  if (ny < 0) {
    const Matrix h0 = markov.at(0).as_matrix();
    ny = static_cast<int>(h0.rows());
    nu = static_cast<int>(h0.cols());
    if (ny > max_signals || nu > max_signals)
      markov.at(0).fail("H_0 is " + dims(ny, nu) + "; a model has at most " + std::to_string(max_signals) +
                        " outputs and inputs (the limit)");
  }
  const std::string yu = "ny x nu = " + dims(ny, nu);
  ArmarkovModel m;
  m.markov_blocks = parse_blocks(markov, ny, nu, yu, false, max_markov_blocks);
  const ConfigNode ar = node["ar"], input = node["input"];
  if (ar.defined() != input.defined()) {
    const ConfigNode& present = ar.defined() ? ar : input;
    present.fail(std::string("the residual needs both ar (A_1 .. A_n) and input (B_1 .. B_n); ") +
                 (ar.defined() ? "input" : "ar") + " is missing");
  }
  if (ar.defined()) {
    m.ar_blocks = parse_blocks(ar, ny, ny, "ny x ny = " + dims(ny, ny), true, max_residual_order);
    m.input_blocks = parse_blocks(input, ny, nu, yu, true, max_residual_order);
    if (m.ar_blocks.size() != m.input_blocks.size())
      input.fail("input has " + std::to_string(m.input_blocks.size()) + " blocks but ar has " +
                 std::to_string(m.ar_blocks.size()) + " (both must number n)");
  }
  if (node.has("mu") && node["mu"].as_int(1) != m.mu())
    node["mu"].fail("mu = " + std::to_string(node["mu"].as_int(1)) + " but markov has " + std::to_string(m.mu()) +
                    " blocks");
  if (node.has("n") && node["n"].as_int(0) != m.n())
    node["n"].fail("n = " + std::to_string(node["n"].as_int(0)) + " but ar and input have " + std::to_string(m.n()) +
                   " blocks");
  parse_disturbance_blocks(node, nd, m);
  if (auto e = m.validate()) node.fail(*e);
  check_memory(markov, m.ny(), m.mu(), m.n());
  if (auto e = inert_signal(m)) markov.fail(*e);
  return m;
}

std::vector<std::string> parse_names(const ConfigNode& node, int count, const std::string& what) {
  if (!node.defined()) return {};
  auto names = node.as_string_list();
  if (static_cast<int>(names.size()) != count)
    node.fail("expected " + std::to_string(count) + " names (" + what + "), got " + std::to_string(names.size()));
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (names[i].empty()) node.at(i).fail("a name must not be empty");
    for (std::size_t j = 0; j < i; ++j)
      if (names[j] == names[i]) node.at(i).fail("the name \"" + names[i] + "\" is used twice");
  }
  return names;
}

}  // namespace

TransferMatrix parse_transfer_matrix(const ConfigNode& node, double sample_time) {
  TransferMatrix tm;
  if (node.is_map()) {
    tm.ny = tm.nu = 1;
    tm.channels.push_back(parse_channel(node, sample_time));
    return tm;
  }
  if (!node.is_sequence() || node.size() == 0)
    node.fail("expected a channel mapping, a list of channels (one row) or a list of rows of channels, got " +
              node.describe());
  const bool rows = node.at(0).is_sequence();
  tm.ny = rows ? static_cast<int>(node.size()) : 1;
  tm.nu = rows ? static_cast<int>(node.at(0).size()) : static_cast<int>(node.size());
  if (tm.nu == 0) node.at(0).fail("a row of channels must not be empty");
  for (int i = 0; i < tm.ny; ++i) {
    const ConfigNode row = rows ? node.at(static_cast<std::size_t>(i)) : node;
    if (!row.is_sequence()) row.fail("expected a row (a list of channels), got " + row.describe());
    if (static_cast<int>(row.size()) != tm.nu)
      row.fail("row " + std::to_string(i + 1) + " has " + std::to_string(row.size()) + " channels but row 1 has " +
               std::to_string(tm.nu) + " (every row needs one channel per input)");
    for (int j = 0; j < tm.nu; ++j)
      tm.channels.push_back(parse_channel(row.at(static_cast<std::size_t>(j)), sample_time));
  }
  return tm;
}

namespace {
// The model file a `model_file:` node names (relative to the node's file), read and checked
// against the configuration's sample time.
ModelFile load_model_file(const ConfigNode& f, double sample_time, std::string& resolved) {
  std::filesystem::path p(f.as_string());
  if (p.is_relative()) p = f.base_dir() / p;
  resolved = p.lexically_normal().string();
  if (!std::filesystem::exists(p)) f.fail("model file " + resolved + " does not exist");
  if (!std::filesystem::is_regular_file(p)) f.fail("model file " + resolved + " is not a regular file");
  ModelFile file = read_model_file(resolved);
  if (std::abs(file.metadata.sample_time - sample_time) > 1e-12 * std::max(1.0, sample_time)) {
    std::ostringstream m;
    m << "the model file has sample_time " << file.metadata.sample_time << " but this configuration runs at "
      << sample_time;
    f.fail(m.str());
  }
  return file;
}

const Realization& realization_of(const ConfigNode& f, const ModelFile& file, const std::string& resolved) {
  if (!file.metadata.realization)
    f.fail("model file " + resolved + " has no realization (armpc identify writes one from the Markov blocks, ERA)");
  return *file.metadata.realization;
}

// n: an integer >= n_min, or auto (n_min).
int parse_residual_order(const ConfigNode& n_node, int n_min) {
  if (n_node.is_scalar() && n_node.yaml().Scalar() == "auto") return n_min;
  if (!n_node.is_scalar() || n_node.yaml().Tag() == "!" ||
      n_node.yaml().Scalar().find_first_not_of("+0123456789") != std::string::npos)
    n_node.fail("expected an integer >= 0 or auto, got " + n_node.describe());
  const int n = n_node.as_int(0, max_residual_order);
  if (n < n_min)
    n_node.fail("n = " + std::to_string(n) +
                " is too small for the exact conversion of this transfer function: it needs n >= " +
                std::to_string(n_min) + " (or write n: auto)");
  return n;
}

// The transfer matrix of y from [u; d]: the inputs' channels, then the measured disturbances'.
TransferMatrix joint_transfer_matrix(const TransferMatrix& inputs, const TransferMatrix& disturbances) {
  TransferMatrix joint{inputs.ny, inputs.nu + disturbances.nu, {}};
  for (int i = 0; i < inputs.ny; ++i) {
    for (int j = 0; j < inputs.nu; ++j) joint.channels.push_back(inputs.channel(i, j));
    for (int j = 0; j < disturbances.nu; ++j) joint.channels.push_back(disturbances.channel(i, j));
  }
  return joint;
}

// The exact ARMarkov form of mc.transfer_function with the node's mu and n, into mc.model. With
// measured disturbances (the node's disturbance_transfer_function, ny x nd paths, into
// mc.disturbance_transfer_function): of y from [u; d] (one common denominator per row), split.
// `what` is the key a model with an inert signal is refused at.
void set_exact_armarkov(const ConfigNode& node, double sample_time, const ConfigNode& what, ModelConfig& mc) {
  const TransferMatrix& inputs = mc.transfer_function;
  const bool measured = node.has("disturbance_transfer_function");
  if (measured)
    mc.disturbance_transfer_function =
        parse_disturbance_paths(node["disturbance_transfer_function"], sample_time, inputs.ny);
  const TransferMatrix tm = measured ? joint_transfer_matrix(inputs, mc.disturbance_transfer_function) : inputs;
  const int mu = node.required("mu").as_int(1, max_markov_blocks);
  const int n = parse_residual_order(node.required("n"), minimum_residual_order(tm));
  check_memory(node["mu"], tm.ny, mu, n);
  if (n > max_residual_order)
    node["n"].fail("the exact conversion of this transfer function needs n = " + std::to_string(n) +
                   ", more than the limit of " + std::to_string(max_residual_order));
  try {
    mc.model = armarkov_from_transfer_matrix(tm, mu, n);
    if (measured) mc.model = split_measured_disturbances(mc.model, inputs.nu);
  } catch (const DesignError& e) {
    node.fail(e.what());
  }
  if (auto e = inert_signal(mc.model)) what.fail(*e);
}
}  // namespace

TransferMatrix parse_disturbance_paths(const ConfigNode& node, double sample_time, int ny) {
  // One output: a channel per disturbance is a row; the general form is a row per output.
  TransferMatrix tm = parse_transfer_matrix(node, sample_time);
  if (tm.ny != ny)
    node.fail("expected one row of channels per output (ny = " + std::to_string(ny) +
              "), one channel per measured "
              "disturbance; got " +
              dims(tm.ny, tm.nu));
  if (tm.nu > max_signals)
    node.fail(std::to_string(tm.nu) + " measured disturbances; a model has at most " + std::to_string(max_signals) +
              " (the limit)");
  return tm;
}

TransferMatrix parse_realization_plant(const ConfigNode& f, double sample_time) {
  std::string resolved;
  const ModelFile file = load_model_file(f, sample_time, resolved);
  return transfer_matrix(realization_of(f, file, resolved));
}

ModelConfig parse_model(const ConfigNode& node, double sample_time, const TransferMatrix* same_as_plant) {
  node.expect_keys({"markov", "ar", "input", "ny", "nu", "transfer_function", "mu", "n", "model_file", "use",
                    "disturbance_markov", "disturbance_input", "disturbance_transfer_function"});
  const int forms = int(node.has("markov")) + int(node.has("transfer_function")) + int(node.has("model_file"));
  if (forms != 1)
    node.fail(std::string(forms ? "give only one of" : "give one of") +
              " markov (ARMarkov blocks), transfer_function (with mu and n) or model_file");
  ModelConfig mc;
  if (node.has("use") && !node.has("model_file")) node["use"].fail("use belongs to the model_file form");
  if (node.has("model_file")) {
    mc.from_realization = node.has("use") && node["use"].as_enum({"armarkov", "realization"}) == "realization";
    for (const char* k : {"ar", "input", "ny", "nu", "mu", "n", "disturbance_markov", "disturbance_input"})
      if (node.has(k) && !(mc.from_realization && (std::string(k) == "mu" || std::string(k) == "n")))
        node[k].fail(mc.from_realization
                         ? "use: realization takes mu and n only; remove this key"
                         : "the model file fixes the model; remove this key (or use: realization with mu and n)");
    mc.form = ModelForm::model_file;
    const ConfigNode f = node["model_file"];
    ModelFile file = load_model_file(f, sample_time, mc.model_file);
    if (node.has("disturbance_transfer_function") && !mc.from_realization)
      node["disturbance_transfer_function"].fail(
          "the model file fixes the model (its disturbance blocks too); this key goes with use: realization or "
          "transfer_function");
    if (mc.from_realization && file.model.nd() > 0 && !node.has("disturbance_transfer_function"))
      f.fail("model file " + mc.model_file +
             " has measured disturbances, which its realization does not carry: give their "
             "paths as disturbance_transfer_function, or use the ARMarkov blocks (use: armarkov)");
    if (mc.from_realization) {
      mc.transfer_function = transfer_matrix(realization_of(f, file, mc.model_file));
      set_exact_armarkov(node, sample_time, f, mc);
    } else {
      mc.model = std::move(file.model);
    }
    mc.metadata = std::move(file.metadata);
    return mc;
  }
  if (node.has("markov")) {
    if (node.has("disturbance_transfer_function"))
      node["disturbance_transfer_function"].fail(
          "this key belongs to the transfer_function form; the markov form gives disturbance_markov and "
          "disturbance_input");
    if (node.has("ny") != node.has("nu")) node.fail("give both ny and nu (or neither: then H_0's shape decides)");
    const int ny = node.has("ny") ? node["ny"].as_int(1, max_signals) : -1;
    const int nu = node.has("nu") ? node["nu"].as_int(1, max_signals) : -1;
    mc.form = ModelForm::markov;
    mc.model = parse_armarkov_blocks(node, ny, nu);
    return mc;
  }
  for (const char* k : {"ar", "input", "ny", "nu", "disturbance_markov", "disturbance_input"})
    if (node.has(k))
      node[k].fail(
          "this key belongs to the markov form; a transfer_function model has mu and n (and "
          "disturbance_transfer_function for measured disturbances) only");
  mc.form = ModelForm::transfer_function;
  const ConfigNode tf = node["transfer_function"];
  if (tf.is_scalar() && tf.as_string() == "same_as_plant") {
    if (!same_as_plant) tf.fail("same_as_plant is only meaningful in a simulation file (there is no plant here)");
    mc.transfer_function = *same_as_plant;
  } else {
    mc.transfer_function = parse_transfer_matrix(tf, sample_time);
  }
  if (mc.transfer_function.ny > max_signals || mc.transfer_function.nu > max_signals)
    tf.fail("the transfer matrix is " + dims(mc.transfer_function.ny, mc.transfer_function.nu) +
            "; a model has at most " + std::to_string(max_signals) + " outputs and inputs (the limit)");
  set_exact_armarkov(node, sample_time, tf, mc);
  return mc;
}

ModelFile parse_model_file(const ConfigNode& root) {
  root.expect_keys({"format", "description", "sample_time", "ny", "nu", "mu", "n", "input_names", "output_names",
                    "markov", "ar", "input", "noise_model", "realization", "nd", "disturbance_names",
                    "disturbance_markov", "disturbance_input"});
  if (root.has("format") && root["format"].as_string() != kModelFileFormat)
    root["format"].fail(std::string("unknown model file format; this armpc reads ") + kModelFileFormat);
  ModelFile f;
  f.metadata.sample_time = root.required("sample_time").as_double_in(1e-300, 1e300);
  const int ny = root.required("ny").as_int(1, max_signals), nu = root.required("nu").as_int(1, max_signals);
  const ConfigNode mu = root.required("mu");
  const ConfigNode n = root.required("n");
  mu.as_int(1, max_markov_blocks);
  if (n.as_int(0, max_residual_order) > 0 && !root.has("ar")) root.required("ar");
  const int nd = root.has("nd") ? root["nd"].as_int(0, max_signals) : (root.has("disturbance_markov") ? -1 : 0);
  f.model = parse_armarkov_blocks(root, ny, nu, nd);
  if (root.has("disturbance_names") && f.model.nd() == 0)
    root["disturbance_names"].fail("the model has no measured disturbances (nd 0, no disturbance_markov)");
  f.metadata.disturbance_names = parse_names(root["disturbance_names"], f.model.nd(), "one per measured disturbance");
  f.metadata.input_names = parse_names(root["input_names"], nu, "one per input");
  f.metadata.output_names = parse_names(root["output_names"], ny, "one per output");
  if (root.has("description")) f.metadata.description = root["description"].as_string();
  if (root.has("noise_model")) f.metadata.noise_model = parse_noise_model(root["noise_model"], ny);
  if (root.has("realization")) f.metadata.realization = parse_realization(root["realization"], ny, nu);
  return f;
}

std::optional<std::string> inert_signal(const ArmarkovModel& m) {
  // Column j of every H and B block is u_j's whole effect on the outputs; row i is y_i's
  // whole response (A only shapes a response that the H and B blocks start).
  Matrix effect = Matrix::Zero(m.ny(), m.nu());
  for (const Matrix& h : m.markov_blocks) effect += h.cwiseAbs();
  for (const Matrix& b : m.input_blocks) effect += b.cwiseAbs();
  for (int j = 0; j < m.nu(); ++j)
    if (effect.col(j).maxCoeff() == 0.0)
      return "input " + std::to_string(j + 1) +
             " moves no output (every Markov and input block entry of its column is 0): "
             "a zero-gain model, the controller would never move it";
  for (int i = 0; i < m.ny(); ++i)
    if (effect.row(i).maxCoeff() == 0.0)
      return "output " + std::to_string(i + 1) +
             " responds to no input (every Markov and input block entry of its row is 0): "
             "a zero-gain model, the controller could never steer it";
  return std::nullopt;
}

ModelFile read_model_file(const std::string& path) { return parse_model_file(ConfigNode::load_file(path)); }

std::string format_number(double v) {
  if (std::isnan(v)) return ".nan";
  if (std::isinf(v)) return v > 0 ? ".inf" : "-.inf";
  char buf[40];
  for (int precision = 15; precision <= 17; ++precision) {
    std::snprintf(buf, sizeof buf, "%.*g", precision, v);
    if (std::strtod(buf, nullptr) == v) break;
  }
  return buf;
}

namespace {
std::string yaml_quoted(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    if (c == '\n') {
      out += "\\n";
      continue;
    }
    out += c;
  }
  return out + "\"";
}

void write_matrix(std::ostream& os, const Matrix& m) {
  os << "[";
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    os << (i ? ", [" : "[");
    for (Eigen::Index j = 0; j < m.cols(); ++j) os << (j ? ", " : "") << format_number(m(i, j));
    os << "]";
  }
  os << "]";
}

void write_blocks(std::ostream& os, const char* key, const char* comment, const std::vector<Matrix>& blocks) {
  os << key << ":  # " << comment << "\n";
  if (blocks.empty()) {
    os << "  []\n";
    return;
  }
  for (const Matrix& b : blocks) {
    os << "  - ";
    write_matrix(os, b);
    os << "\n";
  }
}

void write_noise_model(std::ostream& os, const std::vector<Polynomial>& c) {
  if (c.empty()) return;
  os << "noise_model:  # C_i(z^-1) = [1, c_1 .. c_nc] per output: y_i carries C_i / D e_i (thesis 7.1)\n";
  for (const Polynomial& p : c) {
    os << "  - [";
    for (std::size_t j = 0; j < p.size(); ++j) os << (j ? ", " : "") << format_number(p[j]);
    os << "]\n";
  }
}

void write_realization(std::ostream& os, const Realization& r) {
  os << "realization:  # minimal state-space model x(k+1) = A x + B u, y = C x + D u (ERA, thesis 9.9)\n"
     << "  order: " << r.a.rows() << "\n";
  const std::pair<const char*, const Matrix*> parts[] = {{"a", &r.a}, {"b", &r.b}, {"c", &r.c}, {"d", &r.d}};
  for (const auto& [key, m] : parts) {
    os << "  " << key << ": ";
    write_matrix(os, *m);
    os << "\n";
  }
}

void write_names(std::ostream& os, const char* key, const std::vector<std::string>& names, const char* prefix,
                 int count) {
  os << key << ": [";
  for (int i = 0; i < count; ++i) {
    const std::string name = names.empty() ? prefix + std::to_string(i + 1) : names[static_cast<std::size_t>(i)];
    os << (i ? ", " : "") << yaml_quoted(name);
  }
  os << "]\n";
}
}  // namespace

std::string format_model_file(const ArmarkovModel& model, const ModelMetadata& md) {
  if (auto e = model.validate()) throw DesignError("write_model_file: " + *e);
  if (!(md.sample_time > 0.0) || !std::isfinite(md.sample_time))
    throw DesignError("write_model_file: sample_time must be > 0");
  if (!md.input_names.empty() && static_cast<int>(md.input_names.size()) != model.nu())
    throw DesignError("write_model_file: input_names needs nu = " + std::to_string(model.nu()) + " names");
  if (!md.output_names.empty() && static_cast<int>(md.output_names.size()) != model.ny())
    throw DesignError("write_model_file: output_names needs ny = " + std::to_string(model.ny()) + " names");
  if (!md.disturbance_names.empty() && static_cast<int>(md.disturbance_names.size()) != model.nd())
    throw DesignError("write_model_file: disturbance_names needs nd = " + std::to_string(model.nd()) + " names");
  if (!md.noise_model.empty() && static_cast<int>(md.noise_model.size()) != model.ny())
    throw DesignError(
        "write_model_file: noise_model needs one C polynomial per output (ny = " + std::to_string(model.ny()) + ")");
  if (md.realization && (md.realization->c.rows() != model.ny() || md.realization->b.cols() != model.nu()))
    throw DesignError("write_model_file: the realization's C must have ny rows and B nu columns");
  std::ostringstream os;
  os << "# armpc ARMarkov model (docs/configuration.md: model file)\n"
     << "# y(k) = - sum_{j=1..n} A_j y(k-mu-j+1) + sum_{j=0..mu-1} H_j u(k-j) + sum_{j=1..n} B_j u(k-mu-j+1)\n"
     << "# Each block is a list of rows.\n"
     << "format: " << kModelFileFormat << "\n";
  if (!md.description.empty()) os << "description: " << yaml_quoted(md.description) << "\n";
  os << "sample_time: " << format_number(md.sample_time) << "\n"
     << "ny: " << model.ny() << "\n"
     << "nu: " << model.nu() << "\n"
     << "mu: " << model.mu() << "\n"
     << "n: " << model.n() << "\n";
  write_names(os, "input_names", md.input_names, "u", model.nu());
  write_names(os, "output_names", md.output_names, "y", model.ny());
  write_blocks(os, "markov", "H_0 .. H_{mu-1}, each ny x nu", model.markov_blocks);
  write_blocks(os, "ar", "A_1 .. A_n, each ny x ny", model.ar_blocks);
  write_blocks(os, "input", "B_1 .. B_n, each ny x nu", model.input_blocks);
  if (model.nd() > 0) {
    os << "# measured disturbances (feed-forward): + sum_{j=0..mu-1} Hd_j d(k-j) + sum_{j=1..n} Bd_j d(k-mu-j+1)\n"
       << "nd: " << model.nd() << "\n";
    write_names(os, "disturbance_names", md.disturbance_names, "d", model.nd());
    write_blocks(os, "disturbance_markov", "Hd_0 .. Hd_{mu-1}, each ny x nd", model.disturbance_markov_blocks);
    write_blocks(os, "disturbance_input", "Bd_1 .. Bd_n, each ny x nd", model.disturbance_input_blocks);
  }
  write_noise_model(os, md.noise_model);
  if (md.realization) write_realization(os, *md.realization);
  return os.str();
}

void write_model_file(const std::string& path, const ArmarkovModel& model, const ModelMetadata& metadata) {
  const std::string text = format_model_file(model, metadata);
  std::ofstream out(path, std::ios::trunc);
  if (!out) throw std::runtime_error("cannot open " + path + " for writing");
  out << text;
  out.close();
  if (!out) throw std::runtime_error("writing " + path + " failed");
}

}  // namespace armpc::config
