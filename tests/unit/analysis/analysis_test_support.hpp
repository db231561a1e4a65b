// Shared pieces of the analysis tests: the thesis example (8.78) and its controllers.
#pragma once

#include "core/analysis/closed_loop_analysis.hpp"
#include "core/control/tuning.hpp"
#include "support/plant_fixtures.hpp"
#include "support/tunings.hpp"

namespace armpc::analysis::testing {

/// Plant (8.78): ZOH of 1/((s+1)(3s+1)(5s+1)), Ts = 1.
using armpc::test::thesis_plant;
/// Its exact ARMarkov form, mu = 10, n = 3 (Example 8.1).
inline ArmarkovModel thesis_model() { return armarkov_from_transfer_matrix(thesis_plant(), 10, 3); }

inline ControllerTuning thesis_tuning(int m, double gamma_inf = 0.0, double lambda = 0.0, int n2 = 10) {
  ControllerTuning t = armpc::test::controller_tuning("C_M" + std::to_string(m), n2, m, 1, lambda);
  t.steady_state_weight = gamma_inf;
  return t;
}

inline LoopMatrices thesis_loop(const ControllerTuning& t) {
  const ArmarkovModel model = thesis_model();
  return loop_matrices(minimal_realization(model), model, ControllerDesign(model, t));
}

}  // namespace armpc::analysis::testing
