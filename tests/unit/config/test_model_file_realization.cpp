// The model file's noise model (7.1) and realization (9.9): written, read back exactly, and
// refused with file:line: key when wrong; a realization as a simulation's plant and model.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "config/config_error.hpp"
#include "config/model_config.hpp"
#include "config/simulation_config.hpp"

using namespace armpc;
using namespace armpc::config;

namespace {
ArmarkovModel first_order() {
  ArmarkovModel m;
  m.markov_blocks = {Matrix::Zero(1, 1), Matrix::Constant(1, 1, 0.5)};
  m.ar_blocks = {Matrix::Constant(1, 1, -0.8)};
  m.input_blocks = {Matrix::Constant(1, 1, 0.4)};
  return m;
}
std::string error_of(const std::string& yaml) {
  try {
    parse_model_file(ConfigNode::load_string(yaml, "m.yaml"));
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "no error";
}
const char* kHead = "sample_time: 1\nny: 1\nnu: 1\nmu: 1\nn: 0\nmarkov: [[[0.5]]]\n";
}  // namespace

TEST(ModelFileRealization, NoiseModelAndRealizationRoundTripExactly) {
  ModelMetadata md;
  md.sample_time = 0.5;
  md.noise_model = {{1.0, -0.3, 0.1 / 3.0}};
  Realization r;
  r.a = (Matrix(2, 2) << 0.9, 0.1, -0.2, 0.7).finished();
  r.b = (Matrix(2, 1) << 1.0 / 7.0, 0.25).finished();
  r.c = (Matrix(1, 2) << 0.3, -1e-17).finished();
  r.d = Matrix::Zero(1, 1);
  md.realization = r;
  const ModelFile f = parse_model_file(ConfigNode::load_string(format_model_file(first_order(), md), "m.yaml"));
  EXPECT_EQ(f.metadata.noise_model, md.noise_model);
  ASSERT_TRUE(f.metadata.realization);
  EXPECT_EQ(f.metadata.realization->a, r.a);
  EXPECT_EQ(f.metadata.realization->b, r.b);
  EXPECT_EQ(f.metadata.realization->c, r.c);
  EXPECT_EQ(f.metadata.realization->d, r.d);
  // Without them the file has neither key.
  ModelMetadata plain_metadata;  // Ts alone: no noise model, no realization
  plain_metadata.sample_time = 0.5;
  const std::string plain = format_model_file(first_order(), plain_metadata);
  EXPECT_EQ(plain.find("noise_model"), std::string::npos);
  EXPECT_EQ(plain.find("realization"), std::string::npos);
}

TEST(ModelFileRealization, BadEntriesNameTheLineAndKey) {
  const std::string head = kHead;
  EXPECT_EQ(error_of(head + "noise_model:\n  - [1, -1.5]\n"),
            "m.yaml:8: noise_model[0]: C_1 has a root on or outside the unit circle (1/C would be unstable)");
  EXPECT_EQ(error_of(head + "noise_model:\n  - [2, 0.5]\n"),
            "m.yaml:8: noise_model[0]: C_1 must start with 1 (monic, thesis 7.1)");
  EXPECT_NE(error_of(head + "noise_model: [[1, 0.5], [1, 0.2]]\n")
                .find("one polynomial [1, c_1 .. c_nc] per output (ny = 1)"),
            std::string::npos);
  EXPECT_NE(
      error_of(head + "realization: {order: 2, a: [[0.5]], b: [[1]], c: [[1]], d: [[0]]}\n").find("realization.a"),
      std::string::npos);
  EXPECT_NE(
      error_of(head + "realization: {order: 1, a: [[0.5]], b: [[1]], c: [[1]], d: [[0.1]]}\n").find("d must be zero"),
      std::string::npos);
  EXPECT_NE(
      error_of(head + "realization: {order: 1, a: [[.nan]], b: [[1]], c: [[1]], d: [[0]]}\n").find("realization.a"),
      std::string::npos);
}

// plant: {model_file} runs the realization as the plant; use: realization makes the model its
// exact ARMarkov form (here the first-order realization x+ = 0.8 x + u, y = 0.5 x: h_k = 0.5 0.8^(k-1)).
TEST(ModelFileRealization, SimulationTakesTheRealizationAsPlantAndModel) {
  ModelMetadata md;
  md.sample_time = 1.0;
  Realization r{Matrix::Constant(1, 1, 0.8), Matrix::Constant(1, 1, 1.0), Matrix::Constant(1, 1, 0.5),
                Matrix::Zero(1, 1)};
  md.realization = r;
  const std::string dir = ::testing::TempDir();
  write_model_file(dir + "/real.yaml", first_order(), md);
  const std::string sim =
      "sample_time: 1\nsamples: 20\nplant: {model_file: real.yaml}\n"
      "model: {model_file: real.yaml, use: realization, mu: 3, n: auto}\n"
      "controllers: [{id: c, prediction_horizon: 5, control_horizon: 1}]\n";
  const std::string path = dir + "/sim.yaml";
  std::ofstream(path) << sim;
  const SimulationConfig sc = load_simulation(path);
  const auto h_plant = impulse_response(sc.scenario.plant, 10);
  const auto h_model = impulse_response(sc.scenario.loop.model, 10);
  for (int k = 1; k < 10; ++k) {
    EXPECT_NEAR(h_plant[static_cast<std::size_t>(k)](0, 0), 0.5 * std::pow(0.8, k - 1), 1e-14) << k;
    EXPECT_NEAR(h_model[static_cast<std::size_t>(k)](0, 0), 0.5 * std::pow(0.8, k - 1), 1e-14) << k;
  }
  EXPECT_TRUE(sc.model.from_realization);
  std::ofstream(path) << "sample_time: 1\nsamples: 20\nplant: {model_file: real.yaml}\n"
                         "model: {model_file: real.yaml, use: realization, mu: 3, n: 1, ar: [[[0]]]}\n"
                         "controllers: [{id: c, prediction_horizon: 5, control_horizon: 1}]\n";
  try {
    load_simulation(path);
    ADD_FAILURE() << "accepted ar with use: realization";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("model.ar: use: realization takes mu and n only"), std::string::npos)
        << e.what();
  }
}
