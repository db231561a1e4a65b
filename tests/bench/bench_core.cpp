// bench_core (Google Benchmark): the unconstrained controller step against its floor, and the
// identification figures of docs/benchmarks.md.
//
// Step: LoopController::step with one controller and no limits (history push, free response,
// steady-state prediction, error vectors, gain, blend) for
//   siso  thesis plant 1/((s+1)(3s+1)(5s+1)), Ts 1, exact ARMarkov mu 10, n 3; N2 10, M 2
//   2x2   Wood-Berry column identified by batch LS with mu 26, n 2 (the size); N2 30, M 5
// Floor: the bare Eigen product K_e E of the same dynamic size as the gain the step applies
// (M nu x N2 ny: 2 x 10 and 10 x 60). The gain product is the one operation no unconstrained
// step can avoid (every move is a linear function of the N2 ny predicted errors), so the
// ratio says what the rest of the step costs on top of it.
// The parts are timed too, to say where the time goes: the explicit per-interval path the step
// used before it was folded into one map (push, free response by the model recursion, errors,
// gain), the recursion alone and the gain alone.
//
// Identification: batch LS (estimate_armarkov, QR with the chapter-4 statistics) on 3000
// samples of the 2x2 plant, mu 26, n 2 (p = 58 parameters per output), and one RLS update of
// the same size.
//
// Every benchmark runs `repetitions` times; the table reports the median and the p99 over the
// repetitions of the CPU time per iteration (wall time on a shared machine mostly measures
// waiting for a core), and each `RESULT` line is read by deploy/bench.sh.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "core/control/loop_controller.hpp"
#include "core/ident/least_squares.hpp"
#include "core/ident/recursive_least_squares.hpp"
#include "core/ident/regressor.hpp"
#include "core/model/transfer_function.hpp"
#include "core/sim/plant.hpp"
#include "../support/plant_fixtures.hpp"
#include "../support/tunings.hpp"

using namespace armpc;

namespace {

using armpc::test::thesis_plant;

using armpc::test::wood_berry;

// Identification record: the 2x2 plant driven by a random binary input held 3 samples, with
// output noise.
struct Record {
  Matrix y, u;
};
const Record& record_2x2() {
  static const Record r = [] {
    const Eigen::Index n = 3000;
    sim::TransferFunctionPlant plant(wood_berry(), {}, {{0, 1e-4}, {1, 1e-4}}, 11);
    plant.reset(Vector::Zero(2));
    Record rec{Matrix(2, n), Matrix(2, n)};
    unsigned state = 12345u;
    Vector u = Vector::Zero(2);
    for (Eigen::Index k = 0; k < n; ++k) {
      if (k % 3 == 0)
        for (int j = 0; j < 2; ++j) {
          state = state * 1103515245u + 12345u;
          u(j) = ((state >> 16) & 1u) ? 1.0 : -1.0;
        }
      rec.y.col(k) = plant.measure();
      plant.apply(u);
      rec.u.col(k) = u;
    }
    return rec;
  }();
  return r;
}

ident::LeastSquaresOptions ls_options_2x2() {
  ident::LeastSquaresOptions o;
  o.regressor.mu = 26;
  o.regressor.n = 2;
  return o;
}

struct StepCase {
  const char* name;
  ArmarkovModel model;
  ControllerTuning tuning;
};

const StepCase& step_case(int which) {
  static const StepCase siso = [] {
    return StepCase{"siso", armarkov_from_transfer_matrix(thesis_plant(), 10, 3),
                    armpc::test::controller_tuning("siso", 10, 2, 1, 0.1)};
  }();
  static const StepCase mimo = [] {
    const ControllerTuning t = armpc::test::controller_tuning("2x2", 30, 5, 2, 1.0);
    const ident::LeastSquaresResult ls = ident::estimate_armarkov(record_2x2().y, record_2x2().u, ls_options_2x2());
    return StepCase{"2x2", ls.model, t};
  }();
  return which == 0 ? siso : mimo;
}

// A slow output ripple, tabulated so that no sin() is timed.
std::vector<double> output_ripple() {
  std::vector<double> v(1024);
  for (std::size_t k = 0; k < v.size(); ++k) v[k] = 0.5 + 0.1 * std::sin(0.01 * static_cast<double>(k));
  return v;
}

// Closed-loop-like inputs: a slow output ripple around the setpoint and the last move applied.
void BM_StepUnconstrained(benchmark::State& state) {
  const StepCase& c = step_case(static_cast<int>(state.range(0)));
  LoopController loop(LoopDesign{c.model, {c.tuning}, {}, {}});
  const int ny = loop.ny(), nu = loop.nu();
  Vector y = Vector::Zero(ny), u = Vector::Zero(nu), r = Vector::Constant(ny, 1.0);
  loop.reset(y, u);
  const std::vector<double> ripple = output_ripple();
  std::size_t k = 0;
  for (auto _ : state) {
    y(0) = ripple[k++ % ripple.size()];
    const LoopMove& mv = loop.step(y, u, r, 0.0);
    u = mv.u;
    benchmark::DoNotOptimize(u.data());
  }
  state.SetLabel(c.name);
}

// The same interval computed explicitly (what LoopController::step did before its StepMap):
// history push, filter update, free response and steady state by the model recursion, the
// error vectors, then the gain. Says what folding saved and where the time went.
void BM_StepExplicit(benchmark::State& state) {
  const StepCase& c = step_case(static_cast<int>(state.range(0)));
  const int ny = c.model.ny(), nu = c.model.nu(), n2 = c.tuning.prediction_horizon;
  const ControllerDesign design(c.model, c.tuning);
  LoopHistory history(c.model, 0);
  FreeResponsePredictor predictor(c.model, c.tuning);
  Vector y = Vector::Zero(ny), u = Vector::Zero(nu), r = Vector::Constant(ny, 1.0);
  Vector f = Vector::Zero(n2 * ny), ss = Vector::Zero(ny), e = f, einf = ss, moves = Vector::Zero(design.moves_size());
  history.reset(y, u);
  predictor.reset(history);
  const std::vector<double> ripple = output_ripple();
  std::size_t k = 0;
  for (auto _ : state) {
    y(0) = ripple[k++ % ripple.size()];
    history.push(y, u);
    predictor.update(history);
    predictor.predict(history, f, ss);
    for (int t = 0; t < n2; ++t) e.segment(t * ny, ny) = r - f.segment(t * ny, ny);
    einf = r - ss;
    design.unconstrained_moves(e, einf, moves);
    u(0) = 0.01 * moves(0);
    benchmark::DoNotOptimize(moves.data());
  }
  state.SetLabel(c.name);
}

// The free response alone (model recursion), part of the explicit path.
void BM_FreeResponse(benchmark::State& state) {
  const StepCase& c = step_case(static_cast<int>(state.range(0)));
  const int ny = c.model.ny(), nu = c.model.nu(), n2 = c.tuning.prediction_horizon;
  LoopHistory history(c.model, 0);
  FreeResponsePredictor predictor(c.model, c.tuning);
  Vector y = Vector::Zero(ny), u = Vector::Zero(nu), f = Vector::Zero(n2 * ny), ss = Vector::Zero(ny);
  history.reset(y, u);
  predictor.reset(history);
  for (auto _ : state) {
    predictor.predict(history, f, ss);
    benchmark::DoNotOptimize(f.data());
    benchmark::DoNotOptimize(ss.data());
  }
  state.SetLabel(c.name);
}

void BM_Gain(benchmark::State& state) {
  const StepCase& c = step_case(static_cast<int>(state.range(0)));
  const ControllerDesign design(c.model, c.tuning);
  Vector e = Vector::Constant(design.n2() * design.ny(), 0.3), einf = Vector::Constant(design.ny(), 0.2);
  Vector moves = Vector::Zero(design.moves_size());
  for (auto _ : state) {
    design.unconstrained_moves(e, einf, moves);
    benchmark::DoNotOptimize(moves.data());
    benchmark::ClobberMemory();
  }
  state.SetLabel(c.name);
}

// The floor: K_e E with the gain's own size and storage (dynamic Eigen matrix and vector).
void BM_FloorMatVec(benchmark::State& state) {
  const StepCase& c = step_case(static_cast<int>(state.range(0)));
  const ControllerDesign design(c.model, c.tuning);
  const Matrix& k = design.gain_error();
  Vector e = Vector::Constant(k.cols(), 0.3), moves = Vector::Zero(k.rows());
  for (auto _ : state) {
    moves.noalias() = k * e;
    benchmark::DoNotOptimize(moves.data());
    benchmark::ClobberMemory();
  }
  state.SetLabel(std::string(c.name) + " " + std::to_string(k.rows()) + "x" + std::to_string(k.cols()));
}

void BM_BatchLeastSquares2x2(benchmark::State& state) {
  const Record& rec = record_2x2();
  const ident::LeastSquaresOptions o = ls_options_2x2();
  for (auto _ : state) {
    ident::LeastSquaresResult r = ident::estimate_armarkov(rec.y, rec.u, o);
    benchmark::DoNotOptimize(r.weights.data());
  }
  state.SetLabel("2x2 mu 26 n 2, 3000 samples");
}

void BM_RlsUpdate2x2(benchmark::State& state) {
  const Record& rec = record_2x2();
  const ident::LeastSquaresOptions o = ls_options_2x2();
  const ident::Regression reg = ident::build_regression(rec.y.leftCols(1000), rec.u.leftCols(1000), o.regressor);
  const ident::Regression all = ident::build_regression(rec.y, rec.u, o.regressor);
  ident::RecursiveLeastSquares rls = ident::RecursiveLeastSquares::from_batch(ident::solve_regression(reg, o), {0.999});
  Eigen::Index row = reg.regressors.rows();
  for (auto _ : state) {
    if (row >= all.regressors.rows()) row = reg.regressors.rows();
    const bool ok = rls.update(all.targets.row(row).transpose(), all.regressors.row(row).transpose());
    benchmark::DoNotOptimize(ok);
    ++row;
  }
  state.SetLabel("2x2 mu 26 n 2, p " + std::to_string(rls.parameters()));
}

double percentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  const std::size_t i =
      std::min(v.size() - 1, static_cast<std::size_t>(std::ceil(p * static_cast<double>(v.size()))) - 1);
  return v[i];
}

std::string load_average() {
  std::FILE* f = std::fopen("/proc/loadavg", "r");
  char buf[64] = "?";
  if (f) {
    if (!std::fgets(buf, sizeof buf, f)) buf[0] = 0;
    std::fclose(f);
  }
  std::string s(buf);
  // The first three fields.
  std::size_t cut = 0;
  for (int i = 0; i < 3 && cut != std::string::npos; ++i) cut = s.find(' ', cut + (i ? 1 : 0));
  return cut == std::string::npos ? s : s.substr(0, cut);
}

double p99_of(const std::vector<double>& v) { return percentile(v, 0.99); }

// Console output as usual, plus the median and p99 aggregates of every benchmark for the
// table. CPU time per iteration: on a shared, oversubscribed machine wall time mostly measures
// waiting for a core (the console shows both).
class TableReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    for (const Run& r : runs) {
      if (r.run_type != Run::RT_Aggregate) continue;
      const std::string key = r.run_name.function_name + (r.run_name.args.empty() ? "" : "/" + r.run_name.args);
      if (r.aggregate_name == "median") median_[key] = r.GetAdjustedCPUTime();
      if (r.aggregate_name == "p99") p99_[key] = r.GetAdjustedCPUTime();
    }
    ConsoleReporter::ReportRuns(runs);
  }
  double median(const std::string& name) const { return median_.at(name); }
  double p99(const std::string& name) const { return p99_.count(name) ? p99_.at(name) : NAN; }
  bool has(const std::string& name) const { return median_.count(name) != 0; }

 private:
  std::map<std::string, double> median_, p99_;
};

}  // namespace

BENCHMARK(BM_StepUnconstrained)
    ->Arg(0)
    ->Arg(1)
    ->Repetitions(30)
    ->ComputeStatistics("p99", p99_of)
    ->ReportAggregatesOnly(true);
BENCHMARK(BM_StepExplicit)
    ->Arg(0)
    ->Arg(1)
    ->Repetitions(30)
    ->ComputeStatistics("p99", p99_of)
    ->ReportAggregatesOnly(true);
BENCHMARK(BM_FreeResponse)
    ->Arg(0)
    ->Arg(1)
    ->Repetitions(30)
    ->ComputeStatistics("p99", p99_of)
    ->ReportAggregatesOnly(true);
BENCHMARK(BM_Gain)->Arg(0)->Arg(1)->Repetitions(30)->ComputeStatistics("p99", p99_of)->ReportAggregatesOnly(true);
BENCHMARK(BM_FloorMatVec)
    ->Arg(0)
    ->Arg(1)
    ->Repetitions(30)
    ->ComputeStatistics("p99", p99_of)
    ->ReportAggregatesOnly(true);
BENCHMARK(BM_BatchLeastSquares2x2)
    ->Unit(benchmark::kMillisecond)
    ->Repetitions(15)
    ->ComputeStatistics("p99", p99_of)
    ->ReportAggregatesOnly(true);
BENCHMARK(BM_RlsUpdate2x2)->Repetitions(30)->ComputeStatistics("p99", p99_of)->ReportAggregatesOnly(true);

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  TableReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  benchmark::Shutdown();

  // One markdown row per figure, and a RESULT line for deploy/bench.sh:
  //   RESULT <figure> median=<m> p99=<p> unit=<u> [ratio=<median / floor median>] [target=<t> met|missed]
  // The target applies to the ratio when a floor is named, else to the median.
  std::printf("\nCPU time per call (median and p99 over the repetitions' means); load average %s\n",
              load_average().c_str());
  std::printf(
      "\n| figure | median | p99 (over repetitions) | ratio to floor | target | result |\n|---|---|---|---|---|---|\n");
  auto line = [&](const std::string& figure, const std::string& bench, double scale, const char* unit,
                  const std::string& floor_bench, double target, const char* target_text) {
    if (!reporter.has(bench)) return;
    const double med = reporter.median(bench) * scale, p99 = reporter.p99(bench) * scale;
    const bool with_ratio = !floor_bench.empty() && reporter.has(floor_bench);
    const double ratio = with_ratio ? reporter.median(bench) / reporter.median(floor_bench) : NAN;
    const double judged = with_ratio ? ratio : med;
    const char* verdict = target > 0.0 ? (judged <= target ? "met" : "missed") : "";
    std::printf("RESULT %s median=%.4g p99=%.4g unit=%s", figure.c_str(), med, p99, unit);
    if (with_ratio) std::printf(" ratio=%.2f", ratio);
    if (target > 0.0) std::printf(" target=%.4g %s", target, verdict);
    std::printf("\n");
    char ratio_text[32] = "-";
    if (with_ratio) std::snprintf(ratio_text, sizeof ratio_text, "%.1fx", ratio);
    std::printf("| %s | %.4g %s | %.4g %s | %s | %s | %s |\n", figure.c_str(), med, unit, p99, unit, ratio_text,
                target_text, verdict);
  };
  const char* sizes[] = {"siso", "2x2"};
  for (int i = 0; i < 2; ++i) {
    auto name = [&](const char* b) { return std::string(b) + "/" + std::to_string(i); };
    const std::string fig = std::string("step_unconstrained_") + sizes[i];
    line(fig, name("BM_StepUnconstrained"), 1e-3, "us", name("BM_FloorMatVec"), 5.0, "<= 5x floor");
    line(std::string("step_explicit_path_") + sizes[i], name("BM_StepExplicit"), 1e-3, "us", name("BM_FloorMatVec"),
         0.0, "- (the path before folding)");
    line(std::string("free_response_recursion_") + sizes[i], name("BM_FreeResponse"), 1e-3, "us", "", 0.0, "-");
    line(std::string("gain_") + sizes[i], name("BM_Gain"), 1e-3, "us", "", 0.0, "-");
    line(std::string("floor_matvec_") + sizes[i], name("BM_FloorMatVec"), 1e-3, "us", "", 0.0, "-");
  }
  line("batch_ls_2x2_3000", "BM_BatchLeastSquares2x2", 1.0, "ms", "", 10.0, "<= 10 ms");
  line("rls_update_2x2", "BM_RlsUpdate2x2", 1e-3, "us", "", 10000.0, "<= 10 ms");
  return 0;
}
