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

#include "config/csv_table.hpp"
#include "config/model_config.hpp"
#include "core/control/predictor.hpp"
#include "core/ident/fit.hpp"
#include "core/model/realization.hpp"
#include "core/sim/plant.hpp"
#include "unit/ident/ident_test_support.hpp"
#include "unit/tools/tool_test_support.hpp"
#include "support/plant_fixtures.hpp"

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
    sim::TransferFunctionPlant plant(armpc::test::thesis_plant(), {}, {{0, 1e-6, {1.0}, {1.0, -0.5}}}, 4);
    plant.reset(Vector::Constant(1, 0.0));
    std::mt19937 rng(17);
    std::bernoulli_distribution flip(0.15);
    double u = 1.0;
    std::ofstream out(path);
    out << "time,u1,y1\n";
    for (int k = 0; k < samples; ++k) {
      const double y = plant.measure()(0);
      if (flip(rng)) u = -u;
      out << k << "," << u + 2.0 << "," << ((with_nan && k == 123) ? std::string("nan") : std::to_string(y + 5.0))
          << "\n";
      plant.apply(Vector::Constant(1, u));
    }
  }
  fs::path dir_;
};
}  // namespace

TEST_F(Identify, IdentifiedModelControlsThePlantAsWellAsTheExactModel) {
  const fs::path data = dir_ / "plant.csv", model = dir_ / "model.yaml";
  write_data(data, 3000);
  const ToolRun id =
      run("identify " + data.string() + " --inputs u1 --outputs y1 --mu 10 --n auto --out " + model.string());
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
  const ToolRun nan =
      run("identify " + data.string() + " --inputs u1 --outputs y1 --mu 5 --n 2 --out " + (dir_ / "m.yaml").string());
  EXPECT_EQ(nan.status, 2);
  EXPECT_NE(nan.output.find("bad.csv:125: y1: sample 123 is NaN"), std::string::npos) << nan.output;
  const ToolRun missing =
      run("identify " + data.string() + " --inputs u9 --outputs y1 --mu 5 --out " + (dir_ / "m.yaml").string());
  EXPECT_EQ(missing.status, 2);
  EXPECT_NE(missing.output.find("u9: no such column; the file has: time, u1, y1"), std::string::npos) << missing.output;
  write_data(data, 12);
  const ToolRun few =
      run("identify " + data.string() + " --inputs u1 --outputs y1 --mu 10 --n 3 --out " + (dir_ / "m.yaml").string());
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
  const ToolRun stuck =
      run("identify " + data.string() + " --inputs u1 --outputs y1 --mu 5 --n 2 --out " + model.string());
  EXPECT_EQ(stuck.status, 2) << stuck.output;
  EXPECT_NE(stuck.output.find("output y1 is constant (5.25) over all"), std::string::npos) << stuck.output;
  EXPECT_FALSE(fs::exists(model));
  {
    std::ofstream out(data);
    out << "time,u1,y1\n";
    for (int k = 0; k < 400; ++k) out << k << ",2," << std::sin(0.3 * k) << "\n";
  }
  const ToolRun idle =
      run("identify " + data.string() + " --inputs u1 --outputs y1 --mu 5 --n 2 --out " + model.string());
  EXPECT_EQ(idle.status, 2) << idle.output;
  EXPECT_NE(idle.output.find("input u1 is constant (2)"), std::string::npos) << idle.output;
  EXPECT_FALSE(fs::exists(model));
}

// Every option is checked before the data is read (the file here does not even exist): exit 2
// naming the option. --sample-time 0 was once noticed only after the whole fit.
TEST(ArmpcOptions, IdentifyChecksItsOptionsFirst) {
  const std::string base = "identify /nonexistent/plant.csv --inputs u1 --outputs y1 --out /nonexistent/m.yaml ";
  for (const std::string bad :
       {"--mu 5 --sample-time 0", "--mu 5 --sample-time -1", "--mu 0", "--mu 1000", "--mu 5 --n 50",
        "--mu 5 --n-max 100", "--mu 5 --confidence 1", "--mu 5 --validation 0.95"}) {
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

namespace {
// Open-loop PRBS data of a transfer-matrix plant with white measurement noise (the core
// simulator, not the ARMarkov recursion), written as a CSV with a text column.
// noise_num / noise_den: the filter of the noise e on each output (white by default).
void write_plant_data(const fs::path& path, const TransferMatrix& tm, long samples, double sigma, unsigned seed,
                      const Polynomial& noise_num = {1.0}, const Polynomial& noise_den = {1.0}) {
  std::vector<sim::NoiseSpec> noise;
  for (int i = 0; i < tm.ny; ++i) noise.push_back({i, sigma * sigma, noise_num, noise_den});
  sim::TransferFunctionPlant plant(tm, {}, noise, seed);
  plant.reset(Vector::Zero(tm.nu));
  std::mt19937 rng(seed + 1);
  std::bernoulli_distribution coin(0.5);
  std::ofstream out(path);
  out << "k,note";
  for (int j = 0; j < tm.nu; ++j) out << ",u" << j + 1;
  for (int i = 0; i < tm.ny; ++i) out << ",y" << i + 1;
  out << "\n";
  out.precision(17);
  for (long k = 0; k < samples; ++k) {
    const Vector y = plant.measure();
    Vector u(tm.nu);
    for (int j = 0; j < tm.nu; ++j) u(j) = coin(rng) ? 1.0 : -1.0;
    out << k << ",open loop";
    for (int j = 0; j < tm.nu; ++j) out << "," << u(j);
    for (int i = 0; i < tm.ny; ++i) out << "," << y(i);
    out << "\n";
    plant.apply(u);
  }
}

double max_abs_difference(const std::vector<Matrix>& a, const std::vector<Matrix>& b) {
  double d = 0.0;
  for (std::size_t k = 0; k < std::min(a.size(), b.size()); ++k) d = std::max(d, (a[k] - b[k]).cwiseAbs().maxCoeff());
  return d;
}
}  // namespace

// The issue that started the one CSV reader: simulate's trace has text columns (solver path,
// status); identify reads it as written.
TEST_F(Identify, ReadsTheCsvThatSimulateWrites) {
  const fs::path csv = dir_ / "out.csv", model = dir_ / "m.yaml";
  const ToolRun sim = run("simulate " + std::string(ARMPC_SOURCE_DIR) + "/deploy/examples/thesis-siso.yaml --csv " +
                          csv.string() + " --quiet");
  ASSERT_EQ(sim.status, 0) << sim.output;
  const ToolRun id =
      run("identify " + csv.string() + " --inputs u1 --outputs y1 --mu 10 --n 3 --out " + model.string());
  ASSERT_EQ(id.status, 0) << id.output;
  EXPECT_TRUE(fs::exists(model));
  // A selected text column is named with its line and column.
  const ToolRun text = run("identify " + csv.string() + " --inputs path_armpc --outputs y1 --mu 10 --n 3 --out " +
                           (dir_ / "x.yaml").string());
  EXPECT_EQ(text.status, 2) << text.output;
  EXPECT_NE(text.output.find("out.csv:2: path_armpc (column 7): expected a number, got \"unconstrained\""),
            std::string::npos)
      << text.output;
}

// Each method recovers the thesis plant (2.38) from its noisy data: the model file's Markov
// blocks and its realization's impulse response against the plant's own, and for ERA the
// realization's order. (Beyond the mu blocks an ARMarkov model from noisy data extends its
// response through extra poles that no longer cancel exactly: not compared.)
TEST_F(Identify, EachMethodRecoversAKnownPlant) {
  const TransferMatrix tm{1, 1, {ident_test::thesis_plant_2_38()}};
  const fs::path data = dir_ / "siso.csv";
  write_plant_data(data, tm, 3000, 0.002, 21);
  const auto h_true = impulse_response(tm, 30);
  double h_max = 0.0;
  for (const auto& h : h_true) h_max = std::max(h_max, h.cwiseAbs().maxCoeff());
  for (const std::string method : {"ls", "rls", "era"}) {
    const fs::path model = dir_ / ("m-" + method + ".yaml");
    const ToolRun id =
        run("identify " + data.string() + " --inputs u1 --outputs y1 --mu 10 --n 3 --detrend none --method " + method +
            (method == "era" ? " --era-order 3" : "") + " --out " + model.string());
    ASSERT_EQ(id.status, 0) << method << "\n" << id.output;
    const config::ModelFile f = config::read_model_file(model.string());
    const double err = max_abs_difference(f.model.markov_blocks, h_true);
    ASSERT_TRUE(f.metadata.realization.has_value()) << method;
    const double err_r = max_abs_difference(markov_blocks(*f.metadata.realization, 30), h_true);
    std::printf("[ %s ] max |h_j - h_j true|: Markov blocks %.3g, realization over 30 blocks %.3g (max |h| %.3g)\n",
                method.c_str(), err, err_r, h_max);
    EXPECT_LT(err, 0.02 * h_max) << method;
    EXPECT_LT(err_r, 0.02 * h_max) << method << ": the realization";
    if (method == "era") {
      EXPECT_EQ(f.metadata.realization->a.rows(), 3);
    }
  }
}

// --noise-model: C of the disturbance model (7.1) is estimated, written into the model file and
// read back. The data follow A y = B u + C e with C = 1 + 0.7 z^-1 (noise through C / A); with
// mu = 1 the ARMarkov equation error is C e itself (for mu > 1 it is C e times the first mu
// terms of 1 / A, of higher order than C).
TEST_F(Identify, NoiseModelIsWrittenAndReadBack) {
  const TransferMatrix tm{1, 1, {ident_test::thesis_plant_2_38()}};
  const fs::path data = dir_ / "coloured.csv", model = dir_ / "m.yaml";
  write_plant_data(data, tm, 5000, 0.05, 31, {1.0, 0.7}, tm.channels[0].denominator);
  const ToolRun id =
      run("identify " + data.string() + " --inputs u1 --outputs y1 --mu 1 --n 3 --noise-model 1 --detrend none --out " +
          model.string());
  ASSERT_EQ(id.status, 0) << id.output;
  EXPECT_NE(id.output.find("Noise model C_i(z^-1) (7.1)"), std::string::npos) << id.output;
  const config::ModelFile f = config::read_model_file(model.string());
  ASSERT_EQ(f.metadata.noise_model.size(), 1u);
  ASSERT_EQ(f.metadata.noise_model[0].size(), 2u);
  std::printf("C(z^-1) = 1 + %.4f z^-1 (true 1 + 0.7 z^-1)\n", f.metadata.noise_model[0][1]);
  EXPECT_NEAR(f.metadata.noise_model[0][1], 0.7, 0.08);
  // And --method rls has no noise model to offer.
  const ToolRun rls =
      run("identify " + data.string() + " --inputs u1 --outputs y1 --mu 6 --n 3 --noise-model 1 --method rls --out " +
          model.string());
  EXPECT_EQ(rls.status, 2);
  EXPECT_NE(rls.output.find("--noise-model"), std::string::npos) << rls.output;
}

namespace {
// The thesis 2x2 plant (2.40) as a simulation file's plant: row 1's channels over a common
// denominator of order 4, row 2's of order 5.
const char* kThesis2x2Plant =
    "plant:\n  transfer_function:\n"
    "    - - {num: [0, 0.1091, 0.07], den: [1, -1.0844, 0.2636]}\n"
    "      - {num: [0, 0.0406, -0.0113, 0.0009], den: [1, -0.6495, 0.0482]}\n"
    "    - - {num: [0, 0.0406, -0.0299, -0.0047], den: [1, -0.7849, 0.7902]}\n"
    "      - {num: [0, 0, 0.0077, 0.0212, 0.0036], den: [1, -1.9031, 1.1514, -0.2158]}\n";

std::string closed_loop_file(const std::string& plant, const std::string& model) {
  return "sample_time: 1.0\nsamples: 150\n" + plant + model +
         "controllers:\n  - {id: c, prediction_horizon: 15, control_horizon: 3, move_weight: 0.5}\n"
         "limits: {du_min: -0.5, du_max: 0.5}\n"
         "setpoint:\n  - {k: 5, r: [1.0, 0.0]}\n  - {k: 75, r: [1.0, -0.5]}\n";
}
}  // namespace

// A usable simulation model: on noisy data of the 2x2 plant (2.40), the ERA realization of the
// identified Markov blocks (order from the singular values) validates in free run as well as
// the ARMarkov predictor does with measured outputs; it then serves `armpc simulate` as the
// plant and as the model, and `armpc analyze`. Figures computed here from the model file.
TEST_F(Identify, RealizationFreeRunMatchesThePredictorOnA2x2Plant) {
  const fs::path data = dir_ / "plant2x2.csv", model = dir_ / "m.yaml";
  write_plant_data(data, ident_test::thesis_plant_2_40(), 3000, 0.05, 41);
  const ToolRun id = run("identify " + data.string() +
                         " --inputs u1,u2 --outputs y1,y2 --mu 20 --n auto --detrend none "
                         "--validation 0.3 --out " +
                         model.string() + " --plots " + (dir_ / "plots").string());
  ASSERT_EQ(id.status, 0) << id.output;
  const config::ModelFile f = config::read_model_file(model.string());
  ASSERT_TRUE(f.metadata.realization.has_value());
  const Realization& r = *f.metadata.realization;
  const double radius = r.a.eigenvalues().cwiseAbs().maxCoeff();
  EXPECT_LT(radius, 1.0);

  // The validation record: the last 30 % of the samples, as identify splits it.
  const config::CsvTable t = config::read_csv_table(data.string());
  const Matrix y = t.signals({"y1", "y2"}), u = t.signals({"u1", "u2"});
  const Eigen::Index split = 2100, nv = y.cols() - split;
  const Matrix yv = y.rightCols(nv), uv = u.rightCols(nv);
  const ident::FitReport armarkov = ident::evaluate_fit(f.model, yv, uv);
  const Matrix free_run = simulate(r, uv);  // from rest at the record's start, inputs only
  const Vector era = ident::nrmse_percent(yv, free_run, armarkov.first_sample);
  for (int i = 0; i < 2; ++i) {
    std::printf(
        "y%d: NRMSE %%, validation: predictor %.2f, ARMarkov free run %.2f, realization (order %ld) free run %.2f\n",
        i + 1, armarkov.prediction_nrmse_percent(i), armarkov.simulation_nrmse_percent(i),
        static_cast<long>(r.a.rows()), era(i));
    EXPECT_LT(era(i), armarkov.prediction_nrmse_percent(i) + 1.0) << "y" << i + 1;
  }
  EXPECT_TRUE(fs::exists(dir_ / "plots" / "fit.dat"));
  EXPECT_TRUE(fs::exists(dir_ / "plots" / "steps.dat"));

  // The realization as the plant and as the model: the closed loop on it costs what the true
  // plant's does (same controller, same realization model).
  const std::string use_realization = "model: {model_file: m.yaml, use: realization, mu: 15, n: auto}\n";
  std::ofstream(dir_ / "true-plant.yaml") << closed_loop_file(kThesis2x2Plant, use_realization);
  std::ofstream(dir_ / "realization-plant.yaml") << closed_loop_file("plant: {model_file: m.yaml}\n", use_realization);
  const ToolRun on_true = run("simulate " + (dir_ / "true-plant.yaml").string());
  const ToolRun on_real = run("simulate " + (dir_ / "realization-plant.yaml").string());
  ASSERT_EQ(on_true.status, 0) << on_true.output;
  ASSERT_EQ(on_real.status, 0) << on_real.output;
  const double j_true = cost_of(on_true.output), j_real = cost_of(on_real.output);
  std::printf("cost J: true plant %.5g, realization as the plant %.5g\n", j_true, j_real);
  ASSERT_GT(j_true, 0.0);
  EXPECT_LT(std::abs(j_real - j_true), 0.1 * j_true);
  const ToolRun analyze =
      run("analyze " + (dir_ / "realization-plant.yaml").string() + " --out " + (dir_ / "an").string());
  EXPECT_EQ(analyze.status, 0) << analyze.output;
  // A model file without a realization cannot be a plant; the message says why.
  const fs::path short_mu = dir_ / "short.yaml";
  ASSERT_EQ(run("identify " + data.string() + " --inputs u1,u2 --outputs y1,y2 --mu 2 --n 4 --out " + short_mu.string())
                .status,
            0);
  std::ofstream(dir_ / "no-realization.yaml") << closed_loop_file("plant: {model_file: short.yaml}\n", use_realization);
  const ToolRun none = run("simulate " + (dir_ / "no-realization.yaml").string());
  EXPECT_EQ(none.status, 2);
  EXPECT_NE(none.output.find("has no realization"), std::string::npos) << none.output;
}

// armpc excite writes what armpc-plant --open-loop reads (u1..u_nu by the one CSV reader): the
// PRBS holds each bit for the switching time, around the offset; bad options are exit 2 naming
// the option, before anything is written.
TEST(ArmpcExcite, WritesAHeldPrbsAndRefusesBadOptions) {
  const fs::path dir = fs::temp_directory_path() / ("armpc-excite-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const fs::path out = dir / "test.csv";
  const ToolRun ok =
      run("excite --inputs 2 --amplitude 0.5,2 --offset 1 --switching-time 4 --sample-time 2 --samples 90 --out " +
          out.string());
  ASSERT_EQ(ok.status, 0) << ok.output;
  const config::CsvTable t = config::read_csv_table(out.string());
  const Matrix u = t.signals({"u1", "u2"});
  ASSERT_EQ(u.cols(), 90);
  EXPECT_EQ(t.numbers("t")[3], 6.0);
  for (Eigen::Index k = 0; k < u.cols(); ++k) {
    EXPECT_EQ(std::abs(u(0, k) - 1.0), 0.5);
    EXPECT_EQ(std::abs(u(1, k) - 1.0), 2.0);
    if (k % 2) {
      EXPECT_EQ(u.col(k), u.col(k - 1)) << "a bit is two samples (4 s at Ts 2 s)";
    }
  }
  for (const std::string bad : {"--switching-time 3 --sample-time 2", "--amplitude 1,2,3 --inputs 2", "--amplitude 0",
                                "--offset x", "--signal chirp", "--samples 0"}) {
    const ToolRun r = run("excite " + bad + " --out " + (dir / "bad.csv").string());
    EXPECT_EQ(r.status, 2) << bad << "\n" << r.output;
    const std::string option = bad.substr(0, bad.find(' '));
    EXPECT_NE(r.output.find(option), std::string::npos) << bad << "\n" << r.output;
    EXPECT_FALSE(fs::exists(dir / "bad.csv")) << bad;
  }
  fs::remove_all(dir);
}

// --disturbances: a measured disturbance is an extra exogenous input of the regression. From
// noise-free open-loop data of a plant driven by u and d (the core simulator, independent PRBS
// on both), the model file's input and disturbance Markov blocks are the plant's impulse
// responses from u and from d, and the model (its disturbance blocks included) reproduces the
// data; without --disturbances the same data leave a residual that the disturbance explains.
TEST_F(Identify, DisturbancesRecoverTheDisturbanceBlocksOfAKnownPlant) {
  const TransferMatrix inputs = armpc::test::thesis_plant();
  const TransferMatrix paths{1, 1, {c2d_zero_order_hold({0.8}, {8.0, 6.0, 1.0}, 1.0, 1)}};
  const TransferMatrix joint{1, 2, {inputs.channel(0, 0), paths.channel(0, 0)}};
  const int mu = 8, n = minimum_residual_order(joint);
  sim::TransferFunctionPlant plant(inputs);
  plant.set_disturbance_paths(paths);
  plant.reset(Vector::Zero(1));
  std::mt19937 rng(29);
  std::bernoulli_distribution coin(0.5);
  const fs::path data = dir_ / "ff.csv", model = dir_ / "ff.yaml";
  const int samples = 1500;
  Matrix u(1, samples), d(1, samples), y(1, samples);
  {
    std::ofstream out(data);
    out.precision(17);
    out << "k,u1,feed,y1\n";
    for (int k = 0; k < samples; ++k) {
      d(0, k) = coin(rng) ? 0.5 : -0.5;
      plant.set_measured_disturbance(d.col(k));
      y(0, k) = plant.measure()(0);
      u(0, k) = coin(rng) ? 1.0 : -1.0;
      out << k << "," << u(0, k) << "," << d(0, k) << "," << y(0, k) << "\n";
      plant.apply(u.col(k));
    }
  }
  const ToolRun id = run("identify " + data.string() + " --inputs u1 --outputs y1 --disturbances feed --mu " +
                         std::to_string(mu) + " --n " + std::to_string(n) + " --detrend none --out " + model.string());
  ASSERT_EQ(id.status, 0) << id.output;
  const config::ModelFile f = config::read_model_file(model.string());
  ASSERT_EQ(f.model.nd(), 1);
  ASSERT_EQ(f.model.nu(), 1);
  EXPECT_EQ(f.metadata.disturbance_names, std::vector<std::string>{"feed"});
  EXPECT_EQ(f.metadata.input_names, std::vector<std::string>{"u1"});
  const auto h_u = impulse_response(inputs, mu), h_d = impulse_response(paths, mu);
  double h_max = 0.0;
  for (const auto& h : h_d) h_max = std::max(h_max, h.cwiseAbs().maxCoeff());
  EXPECT_LT(max_abs_difference(f.model.markov_blocks, h_u), 1e-7);
  EXPECT_LT(max_abs_difference(f.model.disturbance_markov_blocks, h_d), 1e-7 * std::max(1.0, h_max));
  EXPECT_GT(h_max, 0.05) << "the disturbance must act, or its blocks say nothing";
  // The model with its disturbance blocks predicts the data one step ahead (its residual x(k)
  // of 7.9; a long free run of an ARMarkov model amplifies rounding through its extra poles).
  // One-step residual of `m` over the record, after its memory.
  auto residual = [&](const ArmarkovModel& m) {
    LoopHistory h(m, 0);
    h.reset(Vector::Zero(1), Vector::Zero(1), Vector::Zero(m.nd()));
    double worst = 0.0;
    for (int k = 0; k < samples; ++k) {
      if (m.nd()) h.push(y.col(k), k ? Vector(u.col(k - 1)) : Vector::Zero(1), d.col(k));
      else h.push(y.col(k), k ? Vector(u.col(k - 1)) : Vector::Zero(1));
      if (k > 2 * m.memory()) worst = std::max(worst, h.residual().cwiseAbs().maxCoeff());
    }
    return worst;
  };
  EXPECT_LT(residual(f.model), 1e-7);
  // The same data identified without the disturbance column fit far worse.
  const ToolRun plain = run("identify " + data.string() + " --inputs u1 --outputs y1 --mu " + std::to_string(mu) +
                            " --n " + std::to_string(n) + " --detrend none --out " + (dir_ / "plain.yaml").string());
  ASSERT_EQ(plain.status, 0) << plain.output;
  const config::ModelFile g = config::read_model_file((dir_ / "plain.yaml").string());
  EXPECT_EQ(g.model.nd(), 0);
  const double plain_misfit = residual(g.model);
  EXPECT_FALSE(plain_misfit < 0.05) << "without d the model cannot predict its effect: " << plain_misfit;
  // A column that is both an input and a disturbance is refused, naming the option.
  const ToolRun twice =
      run("identify " + data.string() + " --inputs u1 --outputs y1 --disturbances u1 --mu 4 --n 1 --out " +
          (dir_ / "x.yaml").string());
  EXPECT_EQ(twice.status, 2) << twice.output;
  EXPECT_NE(twice.output.find("--disturbances"), std::string::npos) << twice.output;
}
