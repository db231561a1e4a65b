// Controller tunings by the numbers a control engineer names first, written once.
#pragma once

#include <string>

#include "core/control/tuning.hpp"

namespace armpc::test {

// Controller `id` with prediction horizon N2, control horizon M and the move weight lambda on
// each of its `nu` inputs; the rest as ControllerTuning has it (Q = I, no steady-state weight,
// C = 1 on every output).
inline ControllerTuning controller_tuning(const std::string& id, int n2, int m, int nu, double lambda) {
  ControllerTuning t;
  t.id = id;
  t.prediction_horizon = n2;
  t.control_horizon = m;
  t.move_weight = Vector::Constant(nu, lambda);
  return t;
}

}  // namespace armpc::test
