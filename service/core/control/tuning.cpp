#include "core/control/tuning.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>

namespace armpc {

const char* to_string(DisturbanceBeyondHorizon b) { return name_in(kDisturbanceBeyondHorizonNames, b, "unknown"); }

Vector ControllerTuning::q(int ny) const {
  Vector w = output_weight.size() ? output_weight : Vector::Ones(ny);
  for (int i = 0; i < ny; ++i)
    if (!output_in_service(i)) w(i) = 0.0;
  return w;
}

Validation ControllerTuning::validate(int ny, int nu) const {
  const std::string who = "controller '" + id + "': ";
  if (ny < 32 && (outputs_out_of_service >> ny) != 0u)
    return who + "outputs_out_of_service names an output beyond ny = " + std::to_string(ny);
  if (ny < 32 && outputs_out_of_service == (1u << ny) - 1u)
    return who + "every output is out of service: no objective is left";
  if (prediction_horizon < 1) return who + "prediction_horizon (N2) must be >= 1";
  if (control_horizon < 1) return who + "control_horizon (M) must be >= 1";
  if (control_horizon > prediction_horizon) return who + "control_horizon (M) must not exceed prediction_horizon (N2)";
  if (output_weight.size() && output_weight.size() != ny)
    return who + "output_weight has " + std::to_string(output_weight.size()) +
           " entries, expected ny = " + std::to_string(ny);
  if (move_weight.size() && move_weight.size() != nu)
    return who + "move_weight has " + std::to_string(move_weight.size()) +
           " entries, expected nu = " + std::to_string(nu);
  if (output_weight.size() && (!output_weight.allFinite() || output_weight.minCoeff() < 0.0))
    return who + "output_weight must be finite and >= 0";
  if (move_weight.size() && (!move_weight.allFinite() || move_weight.minCoeff() < 0.0))
    return who + "move_weight must be finite and >= 0";
  if (!std::isfinite(steady_state_weight) || steady_state_weight < 0.0)
    return who + "steady_state_weight (gamma_inf) must be finite and >= 0";
  if (steady_state_weight_2 >= 0.0 && steady_state_weight_2 > steady_state_weight)
    return who + "steady_state_weight_2 (gamma_inf2) must not exceed steady_state_weight (gamma_inf)";
  if (!observer_polynomial.empty()) {
    if (observer_polynomial.size() != static_cast<std::size_t>(ny))
      return who + "observer_polynomial needs one polynomial per output (" + std::to_string(ny) + ")";
    for (std::size_t i = 0; i < observer_polynomial.size(); ++i) {
      const auto& c = observer_polynomial[i];
      if (c.empty() || c[0] != 1.0)
        return who + "observer_polynomial for output " + std::to_string(i + 1) + " must start with 1";
      for (double v : c)
        if (!std::isfinite(v)) return who + "observer_polynomial has a non-finite coefficient";
      // x^f = x / C is a filter: C must be stable (every root inside the unit circle).
      const int deg = static_cast<int>(c.size()) - 1;
      if (deg > 0) {
        Matrix companion = Matrix::Zero(deg, deg);
        for (int j = 0; j < deg; ++j) companion(0, j) = -c[static_cast<std::size_t>(j + 1)];
        for (int j = 1; j < deg; ++j) companion(j, j - 1) = 1.0;
        const double r = companion.eigenvalues().cwiseAbs().maxCoeff();
        if (!(r < 1.0))
          return who + "observer_polynomial for output " + std::to_string(i + 1) +
                 " has a root on or outside the unit circle (|z| = " + std::to_string(r) + "); C must be stable";
      }
    }
  }
  if (disturbance_horizon < 0 || disturbance_horizon > prediction_horizon)
    return who + "disturbance_horizon (Nd) must be in [0, N2] (0 means N2)";
  return std::nullopt;
}

}  // namespace armpc
