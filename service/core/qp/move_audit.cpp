#include "core/qp/move_audit.hpp"

#include <algorithm>
#include <cmath>

namespace armpc::qp {

const char* to_string(SolverMode m) { return name_in(kSolverModeNames, m, "unknown_mode"); }

bool parse_solver_mode(const std::string& text, SolverMode& out) {
  const std::optional<SolverMode> m = parse_name(kSolverModeNames, text);
  if (m) out = *m;
  return m.has_value();
}

std::uint32_t stages_of(SolverMode m) {
  if (m == SolverMode::ipopt) return stage_bit(Stage::ipopt) | stage_bit(Stage::nlopt) | stage_bit(Stage::clip);
  return kAllStages;
}

std::string AuditOptions::validate() const {
  if (!(share > 0.0 && share <= 1.0)) return "audit share must be in (0, 1]";
  if (!(tolerance > 0.0 && tolerance < 1.0)) return "audit tolerance must be in (0, 1)";
  return {};
}

MoveSolverError MoveAudit::setup(const MoveSolverChain& audited, const AuditOptions& options) {
  if (!options.validate().empty()) return MoveSolverError::invalid_options;
  if (!audited.is_set_up()) return MoveSolverError::not_set_up;
  options_ = options;
  MoveSolverOptions o = audited.options();
  o.stages = stage_bit(Stage::ipopt);
  o.force_fail = 0;
  o.time_budget_ns = 0;  // off the sampling path: Ipopt's own iteration limit bounds it
  o.polish = false;
  credit_ = 0.0;
  return ipopt_.setup(audited.dims(), audited.limits(), o);
}

bool MoveAudit::due() {
  credit_ += options_.share;
  if (credit_ < 1.0) return false;
  credit_ -= 1.0;
  return true;
}

const AuditResult& MoveAudit::audit(const MoveSolverChain& audited) {
  result_ = AuditResult{};
  const MoveSolution& answer = audited.last_solution();
  result_.chain_stage = answer.stage;
  if (!ipopt_.is_set_up() || !audited.has_hessian() || answer.status == SolveStatus::invalid_input) return result_;
  const auto P = audited.hessian();
  if (!ipopt_.has_hessian() || !(ipopt_.hessian().array() == P.array()).all()) {
    if (ipopt_.update_hessian(P) != MoveSolverError::none) return result_;
  }
  if (ipopt_.update_limits(audited.limits()) != MoveSolverError::none) return result_;
  if (audited.dims().n_soft_rows > 0 &&
      !(ipopt_.soft_output_matrix().array() == audited.soft_output_matrix().array()).all() &&
      ipopt_.set_soft_output_matrix(audited.soft_output_matrix()) != MoveSolverError::none)
    return result_;
  const MoveSolution& ref =
      ipopt_.solve(audited.last_linear_term(), audited.last_u_prev(), audited.last_free_response());
  result_.ipopt_status = ref.report(Stage::ipopt).status;
  result_.ran = ref.stage == Stage::ipopt;
  if (!result_.ran) return result_;
  result_.max_difference = (answer.dU - ref.dU).lpNorm<Eigen::Infinity>();
  result_.disagrees = !(result_.max_difference <= options_.tolerance * std::max(1.0, ref.dU.lpNorm<Eigen::Infinity>()));
  return result_;
}

}  // namespace armpc::qp
