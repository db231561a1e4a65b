#include "core/qp/move_problem.hpp"

#include <cmath>
#include <string>
#include <utility>

namespace armpc::qp {

namespace {

std::string idx(const char* name, Eigen::Index i) { return std::string(name) + "[" + std::to_string(i) + "]"; }

}  // namespace

std::string MoveProblemDims::validate() const {
  if (nu < 1) return "nu must be at least 1";
  if (M < 1) return "M (control horizon) must be at least 1";
  if (n_soft_rows < 0) return "n_soft_rows must not be negative";
  if (soft_rows_per_step < 0) return "soft_rows_per_step must not be negative";
  if (soft_rows_per_step > 0 && n_soft_rows % soft_rows_per_step != 0)
    return "n_soft_rows must be a multiple of soft_rows_per_step";
  return {};
}

MoveLimits MoveLimits::unbounded(const MoveProblemDims& dims) {
  const double inf = std::numeric_limits<double>::infinity();
  MoveLimits l;
  l.du_min = Eigen::VectorXd::Constant(dims.nu, -inf);
  l.du_max = Eigen::VectorXd::Constant(dims.nu, inf);
  l.u_min = Eigen::VectorXd::Constant(dims.nu, -inf);
  l.u_max = Eigen::VectorXd::Constant(dims.nu, inf);
  l.y_min = Eigen::VectorXd::Constant(dims.n_soft_rows, -inf);
  l.y_max = Eigen::VectorXd::Constant(dims.n_soft_rows, inf);
  return l;
}

MoveLimits MoveLimits::unlimited(int nu) {
  const double inf = std::numeric_limits<double>::infinity();
  MoveLimits l;
  l.du_min = Eigen::VectorXd::Constant(nu, -inf);
  l.du_max = Eigen::VectorXd::Constant(nu, inf);
  l.u_min = Eigen::VectorXd::Constant(nu, -inf);
  l.u_max = Eigen::VectorXd::Constant(nu, inf);
  return l;
}

bool MoveLimits::any_finite() const {
  auto finite = [](const Eigen::VectorXd& v) { return v.size() && v.array().isFinite().any(); };
  return finite(du_min) || finite(du_max) || finite(u_min) || finite(u_max);
}

std::optional<std::string> MoveLimits::validate(int nu) const {
  const std::pair<const char*, const Eigen::VectorXd*> all[] = {
      {"du_min", &du_min}, {"du_max", &du_max}, {"u_min", &u_min}, {"u_max", &u_max}};
  for (const auto& [name, v] : all) {
    if (v->size() != nu) return std::string("limits: ") + name + " needs " + std::to_string(nu) + " entries";
    for (Eigen::Index i = 0; i < nu; ++i)
      if (std::isnan((*v)(i))) return std::string("limits: ") + name + " is NaN";
  }
  for (Eigen::Index i = 0; i < nu; ++i) {
    const std::string in = " for input " + std::to_string(i + 1);
    if (du_min(i) > 0.0 || du_max(i) < 0.0)
      return "limits: du_min <= 0 <= du_max must hold" + in + " (holding the input must be allowed)";
    if (u_min(i) > u_max(i)) return "limits: u_min > u_max" + in;
  }
  return std::nullopt;
}

std::string MoveLimits::validate(const MoveProblemDims& dims) const {
  if (du_min.size() != dims.nu || du_max.size() != dims.nu || u_min.size() != dims.nu || u_max.size() != dims.nu)
    return "du_min, du_max, u_min and u_max must each have nu = " + std::to_string(dims.nu) + " entries";
  if (y_min.size() != dims.n_soft_rows || y_max.size() != dims.n_soft_rows)
    return "y_min and y_max must each have n_soft_rows = " + std::to_string(dims.n_soft_rows) + " entries";
  for (Eigen::Index i = 0; i < dims.nu; ++i) {
    if (std::isnan(du_min[i]) || std::isnan(du_max[i]) || std::isnan(u_min[i]) || std::isnan(u_max[i]))
      return "input limits of input " + std::to_string(i) + " contain NaN";
    if (!(du_min[i] <= 0.0)) return idx("du_min", i) + " must be <= 0 (holding must be allowed)";
    if (!(du_max[i] >= 0.0)) return idx("du_max", i) + " must be >= 0 (holding must be allowed)";
    if (!(u_min[i] <= u_max[i])) return idx("u_min", i) + " must be <= " + idx("u_max", i);
    if (u_min[i] == std::numeric_limits<double>::infinity() || u_max[i] == -std::numeric_limits<double>::infinity())
      return "absolute limits of input " + std::to_string(i) + " leave no admissible input";
  }
  for (Eigen::Index r = 0; r < dims.n_soft_rows; ++r) {
    if (std::isnan(y_min[r]) || std::isnan(y_max[r]))
      return "soft output limits of row " + std::to_string(r) + " contain NaN";
    if (!(y_min[r] <= y_max[r])) return idx("y_min", r) + " must be <= " + idx("y_max", r);
  }
  return {};
}

std::string MoveSolverOptions::validate() const {
  if ((stages & ~kAllStages) != 0) return "stages has bits outside the five stages";
  if ((force_fail & ~kAllStages) != 0) return "force_fail has bits outside the five stages";
  if ((force_fail & stage_bit(Stage::clip)) != 0)
    return "force_fail cannot fail the clip stage (it is the last resort)";
  if (time_budget_ns < 0) return "time_budget_ns must not be negative (0 = no budget)";
  if (!(feasibility_tolerance > 0.0 && feasibility_tolerance < 1e-3))
    return "feasibility_tolerance must be in (0, 1e-3)";
  if (!(multiplier_tolerance > 0.0 && multiplier_tolerance < 1e-3)) return "multiplier_tolerance must be in (0, 1e-3)";
  if (active_set_max_iterations < 1 || active_set_max_iterations > 100000)
    return "active_set_max_iterations must be in [1, 100000]";
  if (!(soft_l1_weight > 0.0 && std::isfinite(soft_l1_weight))) return "soft_l1_weight must be positive and finite";
  if (!(soft_l2_weight > 0.0 && std::isfinite(soft_l2_weight)))
    return "soft_l2_weight must be positive and finite (it keeps the slack block convex)";
  if (!(ipopt_tolerance > 0.0 && ipopt_tolerance < 1e-2)) return "ipopt_tolerance must be in (0, 1e-2)";
  if (ipopt_max_iterations < 1) return "ipopt_max_iterations must be at least 1";
  if (!(nlopt_xtol_rel >= 0.0) || !(nlopt_ftol_rel >= 0.0))
    return "nlopt_xtol_rel and nlopt_ftol_rel must not be negative";
  if (nlopt_max_evaluations < 1) return "nlopt_max_evaluations must be at least 1";
  if (!(polish_activity_tolerance > 0.0 && polish_activity_tolerance < 1.0))
    return "polish_activity_tolerance must be in (0, 1)";
  if (!(accept_tolerance >= feasibility_tolerance && accept_tolerance < 1.0))
    return "accept_tolerance must be in [feasibility_tolerance, 1)";
  return {};
}

const char* to_string(Stage s) { return name_in(kStageNames, s, "unknown_stage"); }

const char* to_string(SolveStatus s) { return name_in(kSolveStatusNames, s, "unknown_status"); }

const char* to_string(MoveSolverError e) {
  switch (e) {
    case MoveSolverError::none: return "no error";
    case MoveSolverError::invalid_dimensions: return "invalid dimensions";
    case MoveSolverError::invalid_limits: return "invalid limits";
    case MoveSolverError::invalid_options: return "invalid options";
    case MoveSolverError::not_set_up: return "solver chain not set up";
    case MoveSolverError::size_mismatch: return "matrix or vector size does not match the dimensions";
    case MoveSolverError::non_finite: return "matrix contains NaN or Inf";
    case MoveSolverError::not_positive_definite: return "Hessian is not positive definite";
    case MoveSolverError::ipopt_setup_failed: return "Ipopt application could not be initialised";
    case MoveSolverError::nlopt_setup_failed: return "NLopt optimiser could not be created";
  }
  return "unknown error";
}

}  // namespace armpc::qp
