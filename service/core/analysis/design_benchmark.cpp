#include "core/analysis/design_benchmark.hpp"

#include "core/control/certificate.hpp"
#include "core/model/realization.hpp"

namespace armpc::analysis {

std::vector<ControllerBenchmark> controller_benchmarks(const std::vector<LoopMatrices>& loops, const LqgCurve& curve,
                                                       const NoiseModel& noise) {
  std::vector<ControllerBenchmark> out;
  for (const LoopMatrices& loop : loops) {
    ControllerBenchmark b;
    if (spectral_radius(loop.a_cl) < 1.0) {
      b.variances = closed_loop_variances(loop, noise);
      b.distance = distance_to_curve(curve, b.variances->sum_du(), b.variances->sum_y());
    }
    out.push_back(std::move(b));
  }
  return out;
}

DesignBenchmark design_benchmark(const ArmarkovModel& model, const std::vector<ControllerTuning>& tunings,
                                 const NoiseModel& noise, const LqgCurveOptions& options) {
  if (tunings.empty()) throw DesignError("design benchmark: no controller");
  const Realization plant = minimal_realization(model);
  std::vector<LoopMatrices> loops;
  for (const ControllerTuning& t : tunings) loops.push_back(loop_matrices(plant, model, ControllerDesign(model, t)));
  DesignBenchmark d;
  d.curve = lqg_tradeoff_curve(plant, plant, tunings.front().q(model.ny()), noise, options);
  d.controllers = controller_benchmarks(loops, d.curve, noise);
  d.loops = std::move(loops);
  d.noise = noise;
  return d;
}

}  // namespace armpc::analysis
