// armpc identify as a user runs it: logged data in, model file out; the identified model then
// controls its plant in `armpc simulate` as well as the exact model (cost J within 5 %).
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <regex>

#include "core/sim/plant.hpp"
#include "unit/tools/tool_test_support.hpp"

using namespace armpc;
namespace fs = std::filesystem;

namespace {
using armpc::testing::ToolRun;
ToolRun run(const std::string& args) { return armpc::testing::run_armpc_tool(args); }
double cost_of(const std::string& output) {
  std::smatch m;
  const std::regex re("Cost J \\(6\\.35\\).*u\\(i\\)'u\\(i\\) = ([-0-9.eE+]+)");
  return std::regex_search(output, m, re) ? std::stod(m[1]) : -1.0;
}

class Identify : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("armpc-identify-" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  // Open-loop data from the thesis plant (8.78): PRBS input, small coloured noise, a mean offset.
  void write_data(const fs::path& path, int samples, bool with_nan = false) {
    sim::TransferFunctionPlant plant({1, 1, {c2d_zero_order_hold({1.0}, {15.0, 23.0, 9.0, 1.0}, 1.0)}}, {},
                                     {{0, 1e-6, {1.0}, {1.0, -0.5}}}, 4);
    plant.reset(Vector::Constant(1, 0.0));
    std::mt19937 rng(17);
    std::bernoulli_distribution flip(0.15);
    double u = 1.0;
    std::ofstream out(path);
    out << "time,u1,y1\n";
    for (int k = 0; k < samples; ++k) {
      const double y = plant.measure()(0);
      if (flip(rng)) u = -u;
      out << k << "," << u + 2.0 << "," << ((with_nan && k == 123) ? std::string("nan") : std::to_string(y + 5.0)) << "\n";
      plant.apply(Vector::Constant(1, u));
    }
  }
  fs::path dir_;
};
}  // namespace

TEST_F(Identify, IdentifiedModelControlsThePlantAsWellAsTheExactModel) {
  const fs::path data = dir_ / "plant.csv", model = dir_ / "model.yaml";
  write_data(data, 3000);
  const ToolRun id = run("identify " + data.string() + " --inputs u1 --outputs y1 --mu 10 --n auto --out " + model.string());
  ASSERT_EQ(id.status, 0) << id.output;
  EXPECT_NE(id.output.find("AUDI loss per residual order"), std::string::npos) << id.output;
  EXPECT_NE(id.output.find("confidence bounds"), std::string::npos);
  EXPECT_NE(id.output.find("valid pred"), std::string::npos);
  ASSERT_TRUE(fs::exists(model));

  auto scenario = [&](const std::string& model_section) {
    return "sample_time: 1.0\nsamples: 200\nplant:\n  transfer_function:\n    num_s: [1]\n    den_s: [15, 23, 9, 1]\n" +
           model_section +
           "controllers:\n  - {id: c, prediction_horizon: 10, control_horizon: 1}\n"
           "setpoint:\n  - {k: 10, r: 1.0}\n  - {k: 50, r: 0.5}\n"
           "disturbances:\n  - {shape: step, output: 1, start: 100, amplitude: 1.0}\n";
  };
  std::ofstream(dir_ / "exact.yaml") << scenario("model:\n  transfer_function: same_as_plant\n  mu: 10\n  n: 3\n");
  std::ofstream(dir_ / "identified.yaml") << scenario("model:\n  model_file: model.yaml\n");
  const ToolRun exact = run("simulate " + (dir_ / "exact.yaml").string());
  const ToolRun ident = run("simulate " + (dir_ / "identified.yaml").string());
  ASSERT_EQ(exact.status, 0) << exact.output;
  ASSERT_EQ(ident.status, 0) << ident.output;
  const double j_exact = cost_of(exact.output), j_ident = cost_of(ident.output);
  ASSERT_GT(j_exact, 0.0);
  std::printf("cost J: exact model %.6g, identified model %.6g (%.2f %%)\n", j_exact, j_ident,
              100.0 * (j_ident - j_exact) / j_exact);
  EXPECT_LT(std::abs(j_ident - j_exact), 0.05 * j_exact);
}

TEST_F(Identify, BadDataNamesTheColumnAndLine) {
  const fs::path data = dir_ / "bad.csv";
  write_data(data, 400, true);
  const ToolRun nan = run("identify " + data.string() + " --inputs u1 --outputs y1 --mu 5 --n 2 --out " + (dir_ / "m.yaml").string());
  EXPECT_EQ(nan.status, 2);
  EXPECT_NE(nan.output.find("bad.csv:125: y1: sample 123 is NaN"), std::string::npos) << nan.output;
  const ToolRun missing = run("identify " + data.string() + " --inputs u9 --outputs y1 --mu 5 --out " + (dir_ / "m.yaml").string());
  EXPECT_EQ(missing.status, 2);
  EXPECT_NE(missing.output.find("u9: no such column; the file has: time, u1, y1"), std::string::npos) << missing.output;
  write_data(data, 12);
  const ToolRun few = run("identify " + data.string() + " --inputs u1 --outputs y1 --mu 10 --n 3 --out " + (dir_ / "m.yaml").string());
  EXPECT_EQ(few.status, 2) << few.output;
  EXPECT_FALSE(fs::exists(dir_ / "m.yaml"));
}

// A stuck sensor under an exciting input: least squares fits it exactly with an all-zero
// model (NRMSE 0 %), which the service would accept and the controller never move. And an
// input that never moves excites nothing.
TEST_F(Identify, ConstantOutputOrInputIsRefused) {
  const fs::path data = dir_ / "stuck.csv", model = dir_ / "m.yaml";
  {
    std::ofstream out(data);
    out << "time,u1,y1\n";
    for (int k = 0; k < 400; ++k) out << k << "," << ((k / 7) % 2 ? 1.0 : -1.0) << ",5.25\n";
  }
  const ToolRun stuck = run("identify " + data.string() + " --inputs u1 --outputs y1 --mu 5 --n 2 --out " + model.string());
  EXPECT_EQ(stuck.status, 2) << stuck.output;
  EXPECT_NE(stuck.output.find("output y1 is constant (5.25) over all"), std::string::npos) << stuck.output;
  EXPECT_FALSE(fs::exists(model));
  {
    std::ofstream out(data);
    out << "time,u1,y1\n";
    for (int k = 0; k < 400; ++k) out << k << ",2," << std::sin(0.3 * k) << "\n";
  }
  const ToolRun idle = run("identify " + data.string() + " --inputs u1 --outputs y1 --mu 5 --n 2 --out " + model.string());
  EXPECT_EQ(idle.status, 2) << idle.output;
  EXPECT_NE(idle.output.find("input u1 is constant (2)"), std::string::npos) << idle.output;
  EXPECT_FALSE(fs::exists(model));
}

// Every option is checked before the data is read (the file here does not even exist): exit 2
// naming the option. --sample-time 0 was once noticed only after the whole fit.
TEST(ArmpcOptions, IdentifyChecksItsOptionsFirst) {
  const std::string base = "identify /nonexistent/plant.csv --inputs u1 --outputs y1 --out /nonexistent/m.yaml ";
  for (const std::string bad : {"--mu 5 --sample-time 0", "--mu 5 --sample-time -1", "--mu 0", "--mu 1000",
                                 "--mu 5 --n 50", "--mu 5 --n-max 100", "--mu 5 --confidence 1", "--mu 5 --validation 0.95"}) {
    const ToolRun r = run(base + bad);
    EXPECT_EQ(r.status, 2) << bad << "\n" << r.output;
    const std::string option = bad.substr(bad.rfind("--"), bad.find(' ', bad.rfind("--")) - bad.rfind("--"));
    EXPECT_NE(r.output.find(option), std::string::npos) << bad << "\n" << r.output;
    EXPECT_EQ(r.output.find("/nonexistent/plant.csv"), std::string::npos) << "the data was read first: " << r.output;
  }
}

// A weight's search range starts at 0: --min -1 once evaluated negative move weights and
// exited 0. Checked before the simulation file is read.
TEST(ArmpcOptions, TuneRefusesANegativeWeightBound) {
  const std::string config = std::string(ARMPC_SOURCE_DIR) + "/deploy/examples/thesis-alpha.yaml";
  for (const char* parameter : {"lambda", "gamma_inf"}) {
    const ToolRun r = run("tune " + config + " --target min-cost --parameter " + parameter + " --min -1 --max 2");
    EXPECT_EQ(r.status, 2) << r.output;
    EXPECT_NE(r.output.find(std::string(parameter) + " is a weight and must be >= 0"), std::string::npos) << r.output;
  }
  const ToolRun alpha = run("tune /nonexistent.yaml --target min-cost --min -0.5");
  EXPECT_EQ(alpha.status, 2) << alpha.output;
  EXPECT_NE(alpha.output.find("alpha bounds must lie in [0, 1]"), std::string::npos) << alpha.output;
}
