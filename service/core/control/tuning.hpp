// Tuning of one ARM-MPC controller (chapters 6-8). Two (or three) controllers of a loop share the
// model and the measurement and differ only in these numbers.
#pragma once

#include <cstdint>

#include "core/common.hpp"
#include "core/enum_names.hpp"
#include "core/model/transfer_function.hpp"

namespace armpc {

/// What the separated disturbance prediction does beyond the disturbance horizon Nd (7.3.1).
enum class DisturbanceBeyondHorizon { hold, fade };
inline constexpr std::array<EnumName<DisturbanceBeyondHorizon>, 2> kDisturbanceBeyondHorizonNames{
    {{DisturbanceBeyondHorizon::hold, "hold"}, {DisturbanceBeyondHorizon::fade, "fade"}}};
const char* to_string(DisturbanceBeyondHorizon b);

struct ControllerTuning {
  std::string id = "C0";
  int prediction_horizon = 10;  ///< N2
  int control_horizon = 1;      ///< M (moves beyond M are zero)
  /// Per-output weight q_i: Q = I_{N2} (x) diag(q). Empty means ones.
  Vector output_weight;
  /// Per-input move suppression lambda_i: Lambda = I_M (x) diag(lambda). Empty means zeros.
  Vector move_weight;
  /// Steady-state error weight gamma_inf (8.64) and the part gamma_inf2 that acts on the
  /// predicted steady-state error (8.72-8.74); the rest gamma_inf1 = gamma_inf - gamma_inf2
  /// acts as extra move suppression on the first move (8.75-8.77). gamma_inf2 < 0 means
  /// gamma_inf2 = gamma_inf (full steady-state weighting).
  double steady_state_weight = 0.0;
  double steady_state_weight_2 = -1.0;
  /// Observer (disturbance) polynomial C(z^-1) per output, C = c_0 + c_1 z^-1 + ... with c_0 = 1
  /// (7.1). Empty means C = 1 on every output: type-I disturbances (6.3).
  std::vector<Polynomial> observer_polynomial;
  /// Disturbance horizon Nd (7.3.1); 0 means N2.
  int disturbance_horizon = 0;
  DisturbanceBeyondHorizon beyond_disturbance_horizon = DisturbanceBeyondHorizon::hold;
  /// Outputs out of service (bit i: output i + 1): their rows leave the objective, both the
  /// predicted errors of (6.23) and the steady-state row of (8.64), as if deleted from G, Q and
  /// S_inf. Set by the runtime for its reduced designs (a bad sensor); 0 in a configuration.
  std::uint32_t outputs_out_of_service = 0;

  double gamma_inf2() const { return steady_state_weight_2 < 0.0 ? steady_state_weight : steady_state_weight_2; }
  int nd() const { return disturbance_horizon > 0 ? disturbance_horizon : prediction_horizon; }
  /// diag(q) with the outputs out of service weighted zero.
  Vector q(int ny) const;
  bool output_in_service(int output) const { return ((outputs_out_of_service >> output) & 1u) == 0; }
  Vector lambda(int nu) const { return move_weight.size() ? move_weight : Vector::Zero(nu); }
  const Polynomial* c_poly(int output) const {
    return observer_polynomial.empty() ? nullptr : &observer_polynomial[static_cast<std::size_t>(output)];
  }

  /// Empty when usable with ny outputs and nu inputs; else what is wrong (field named).
  Validation validate(int ny, int nu) const;
};

}  // namespace armpc
