// armpc identify as a user runs it: logged data in, model file out; the identified model then
// controls its plant in `armpc simulate` as well as the exact model (cost J within 5 %).
#include <gtest/gtest.h>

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
