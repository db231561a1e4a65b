// armpc analyze on thesis Example 11.2 as a user runs it: the model of (11.31) the example ships
// is the one `armpc identify` finds in the shipped data, and the gamma_inf sweep prints rho_rb
// (10.41) in both coordinates, the thesis-coordinates column (10.43) increasing with gamma_inf.
#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "config/model_config.hpp"
#include "config/simulation_config.hpp"
#include "core/analysis/loop_analysis.hpp"
#include "integration/runtime/runtime_test_support.hpp"
#include "support/csv.hpp"
#include "unit/tools/tool_test_support.hpp"

using namespace armpc;
namespace fs = std::filesystem;

namespace {
const std::string kExamples = std::string(ARMPC_SOURCE_DIR) + "/deploy/examples/";

std::vector<std::string> words(const std::string& line) {
  std::stringstream s(line);
  std::vector<std::string> w;
  for (std::string x; s >> x;) w.push_back(x);
  return w;
}

// The data rows of the first table after the line that starts with `title`.
std::vector<std::vector<std::string>> table_after(const std::string& output, const std::string& title) {
  std::stringstream s(output.substr(std::min(output.size(), output.find(title))));
  std::string line;
  std::getline(s, line);  // title
  std::getline(s, line);  // column names
  std::getline(s, line);  // rule
  std::vector<std::vector<std::string>> rows;
  while (std::getline(s, line) && !line.empty() && line[0] == ' ') rows.push_back(words(line));
  return rows;
}
}  // namespace

TEST(ThesisExample11_2, ShippedModelIsIdentifiedFromTheShippedDataOf1131) {
  const fs::path dir = fs::temp_directory_path() / ("armpc-analyze-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const auto id = armpc::testing::run_armpc_tool("identify " + kExamples +
                                                 "thesis-11-31-prbs.csv --inputs u1 --outputs y1 "
                                                 "--mu 10 --n 3 --out " +
                                                 (dir / "model.yaml").string());
  ASSERT_EQ(id.status, 0) << id.output;
  const config::ModelFile fresh = config::read_model_file((dir / "model.yaml").string());
  const config::ModelFile shipped = config::read_model_file(kExamples + "thesis-11-31-model.yaml");
  fs::remove_all(dir);
  ASSERT_EQ(shipped.model.mu(), 10);
  ASSERT_EQ(shipped.model.n(), 3);
  auto same = [](const std::vector<Matrix>& a, const std::vector<Matrix>& b) {
    if (a.size() != b.size()) return false;
    for (std::size_t i = 0; i < a.size(); ++i)
      if (!((a[i] - b[i]).cwiseAbs().maxCoeff() <= 1e-12 * (1.0 + b[i].cwiseAbs().maxCoeff()))) return false;
    return true;
  };
  EXPECT_TRUE(same(fresh.model.markov_blocks, shipped.model.markov_blocks));
  EXPECT_TRUE(same(fresh.model.ar_blocks, shipped.model.ar_blocks));
  EXPECT_TRUE(same(fresh.model.input_blocks, shipped.model.input_blocks));

  // The data are (11.31)'s: y minus (11.31) run on u from rest is the stated noise,
  // white N(0, 1e-4) through 1 / (1 - 0.5 z^-1): variance 1e-4 / 0.75.
  const auto data = armpc::testing::read_csv_columns(kExamples + "thesis-11-31-prbs.csv", {"u1", "y1"});
  const std::vector<double>& u = data.at("u1");
  const std::vector<double>& y = data.at("y1");
  ASSERT_EQ(y.size(), 3000u);
  const double b[6] = {0, 0, 0, 0.0077, 0.0212, 0.0036}, a[4] = {1, -1.9031, 1.1514, -0.2158};
  std::vector<double> det(y.size(), 0.0);
  double sum_sq = 0.0;
  for (std::size_t k = 0; k < y.size(); ++k) {
    double v = 0.0;
    for (std::size_t j = 1; j < 6; ++j) v += k >= j ? b[j] * u[k - j] : 0.0;
    for (std::size_t j = 1; j < 4; ++j) v -= k >= j ? a[j] * det[k - j] : 0.0;
    det[k] = v;
    sum_sq += (y[k] - v) * (y[k] - v);
  }
  const double variance = sum_sq / double(y.size());
  EXPECT_NEAR(variance, 1e-4 / 0.75, 0.15 * 1e-4 / 0.75);
}

TEST(ThesisExample11_2, AnalyzePrintsRhoRbInBothCoordinatesOverGammaInf) {
  const std::string file = kExamples + "thesis-gamma.yaml";
  const auto r = armpc::testing::run_armpc_tool("analyze " + file + " --steady-state-weights 0,0.2,0.5,1");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("rho_rb plant"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("rho_rb thesis"), std::string::npos) << r.output;
  const auto rows = table_after(r.output, "Steady-state weighting sweep");
  ASSERT_EQ(rows.size(), 4u) << r.output;
  // The same sweep computed here, through the library (the printed figures have 4 digits).
  const config::SimulationConfig sc = config::load_simulation(file);
  const std::vector<double> gammas{0.0, 0.2, 0.5, 1.0};
  const auto sweep = analysis::steady_state_weight_sweep(sc.scenario, gammas, {0, {}, 0.0, false});
  for (std::size_t i = 0; i < rows.size(); ++i) {
    ASSERT_GE(rows[i].size(), 6u) << r.output;
    EXPECT_DOUBLE_EQ(std::stod(rows[i][0]), gammas[i]);
    const double plant = std::stod(rows[i][2]), thesis = std::stod(rows[i][4]);
    EXPECT_NEAR(plant, sweep[i].rho_rb.rho, 1e-3 * sweep[i].rho_rb.rho) << r.output;
    EXPECT_NEAR(thesis, sweep[i].rho_rb_thesis.rho, 1e-3 * sweep[i].rho_rb_thesis.rho) << r.output;
    if (i > 0) {
      EXPECT_GT(sweep[i].rho_rb_thesis.rho, sweep[i - 1].rho_rb_thesis.rho) << "gamma_inf " << gammas[i];
      EXPECT_GT(thesis, std::stod(rows[i - 1][4])) << r.output;
    }
  }
}

// The plots' scripts name their files relative to the output directory and take the title as
// a gnuplot argument: a description with quotes and backquotes (gnuplot's command
// substitution) is drawn as text and never runs, and a directory name with a quote works.
TEST(AnalyzePlots, AHostileDescriptionAndOutputPathNeverBecomeGnuplotCommands) {
  const fs::path dir = fs::temp_directory_path() / ("armpc-analyze-plots-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  const fs::path out = dir / "it's out";
  const fs::path marker = dir / "PWNED";
  fs::create_directories(dir);
  std::ifstream in(kExamples + "thesis-alpha.yaml");
  std::stringstream text;
  text << in.rdbuf();
  std::string scenario = text.str();
  const std::string hostile = "description: \"x\\\" `touch " + marker.string() + "` ' \\\"\"\n";
  scenario = hostile + scenario.substr(0, scenario.find("description:")) +
             scenario.substr(scenario.find('\n', scenario.find("description:")) + 1);
  const fs::path file = dir / "scenario.yaml";
  std::ofstream(file) << scenario;
  const auto r = armpc::testing::run_armpc_tool("analyze '" + file.string() + "' --out \"" + out.string() + "\"");
  ASSERT_EQ(r.status, 0) << r.output;
  for (const char* png : {"lqg.png", "robustness.png", "alpha.png"}) {
    ASSERT_TRUE(fs::exists(out / png)) << png << "\n" << r.output;
    EXPECT_GT(fs::file_size(out / png), 1000u) << png;
  }
  EXPECT_FALSE(fs::exists(marker)) << "a backquote in the description ran as a command";
  for (const char* gp : {"lqg.gp", "robustness.gp", "alpha.gp"}) {
    std::ifstream g(out / gp);
    std::stringstream body;
    body << g.rdbuf();
    EXPECT_EQ(body.str().find(out.string()), std::string::npos) << gp << " names the output path";
    EXPECT_EQ(body.str().find("touch"), std::string::npos) << gp << " carries the description";
  }
  fs::remove_all(dir);
}

TEST(ThesisExample11_1, TheDesignBenchmarkIsWhatAnalyzePrints) {
  // The loop's own model as the plant (thesis-alpha.yaml: model same_as_plant, exact with
  // mu 10, n 3): design_benchmark, which armpc-service computes at configuration time, gives
  // each controller the var(y), var(du) and LQG distance `armpc analyze` prints.
  const std::string file = kExamples + "thesis-alpha.yaml";
  const auto r =
      armpc::testing::run_armpc_tool("analyze " + file + " --lqg-points 17 --lambda-min 1e-5 --lambda-max 1e3");
  ASSERT_EQ(r.status, 0) << r.output;
  const auto rows = table_after(r.output, "LQG benchmark (10.5)");
  const config::SimulationConfig sc = config::load_simulation(file);
  const auto& loop = sc.scenario.loop;
  const analysis::DesignBenchmark d = analysis::design_benchmark(loop.model, loop.controllers, {}, {1e-5, 1e3, 17});
  // The controllers' rows come first (the curve's own table follows, indented like them).
  ASSERT_GE(rows.size(), loop.controllers.size()) << r.output;
  ASSERT_EQ(d.controllers.size(), loop.controllers.size());
  for (std::size_t i = 0; i < loop.controllers.size(); ++i) {
    ASSERT_GE(rows[i].size(), 5u) << r.output;
    EXPECT_EQ(rows[i][0], loop.controllers[i].id);
    const auto& b = d.controllers[i];
    ASSERT_TRUE(b.variances && b.distance) << loop.controllers[i].id;
    // Printed with 4 significant digits (var) and 3 (distance).
    EXPECT_NEAR(std::stod(rows[i][1]), b.variances->sum_y(), 5e-4 * b.variances->sum_y()) << r.output;
    EXPECT_NEAR(std::stod(rows[i][2]), b.variances->sum_du(), 5e-4 * b.variances->sum_du()) << r.output;
    EXPECT_NEAR(std::stod(rows[i][4]), b.distance->log_distance, 5e-3 * std::max(1e-3, b.distance->log_distance))
        << r.output;
  }
}
