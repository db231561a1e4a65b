// Shared pieces of the analysis tests: the thesis example (8.78) and its controllers.
#pragma once

#include "core/analysis/closed_loop_analysis.hpp"
#include "core/control/tuning.hpp"

namespace armpc::analysis::testing {

/// Plant (8.78): ZOH of 1/((s+1)(3s+1)(5s+1)), Ts = 1.
inline TransferMatrix thesis_plant() { return {1, 1, {c2d_zero_order_hold({1.0}, {15.0, 23.0, 9.0, 1.0}, 1.0)}}; }
/// Its exact ARMarkov form, mu = 10, n = 3 (Example 8.1).
inline ArmarkovModel thesis_model() { return armarkov_from_transfer_matrix(thesis_plant(), 10, 3); }

inline ControllerTuning thesis_tuning(int m, double gamma_inf = 0.0, double lambda = 0.0, int n2 = 10) {
  ControllerTuning t;
  t.id = "C_M" + std::to_string(m);
  t.prediction_horizon = n2;
  t.control_horizon = m;
  t.steady_state_weight = gamma_inf;
  t.move_weight = Vector::Constant(1, lambda);
  return t;
}

inline LoopMatrices thesis_loop(const ControllerTuning& t) {
  const ArmarkovModel model = thesis_model();
  return loop_matrices(minimal_realization(model), model, ControllerDesign(model, t));
}

}  // namespace armpc::analysis::testing
