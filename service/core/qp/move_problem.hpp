// The constrained move problem of one controller for one sampling interval (docs/design.md
// section 4, "The constrained move problem"), and the plain structs that describe it:
// dimensions, limits, solver options, status enums and the solution record.
//
//   minimize   1/2 dU' P dU + q' dU
//   subject to du_min <= du(k+j) <= du_max                          j = 0..M-1
//              u_min  <= u_prev + sum_{l<=j} du(k+l) <= u_max        j = 0..M-1
//              optional soft output rows  y_min - s <= f + Gy dU <= y_max + s,  s >= 0
//
// dU = [du(k); du(k+1); ...; du(k+M-1)], each block nu long. u_prev is the input the plant
// reports it applied (u(k-1)), not the one the service last sent. The soft rows are
// penalised with rho * sum(s) + (w/2) * s's (see MoveSolverOptions::soft_l1_weight).
//
// Everything here is a plain value type; the solver lives in move_solver_chain.hpp.
#pragma once

#include "core/enum_names.hpp"
#include "core/qp/solve_outcome.hpp"

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>

namespace armpc::qp {

/// Problem sizes; fixed for the life of a MoveSolverChain setup (all workspaces come from them).
struct MoveProblemDims {
  Eigen::Index nu = 0;           ///< inputs
  Eigen::Index M = 0;            ///< control horizon (number of move blocks)
  Eigen::Index n_soft_rows = 0;  ///< soft output rows (N2 * ny of the predictor); 0 = none
  /// Rows of the soft block that belong to one prediction step (ny). Used only to shift the
  /// previous interval's active soft rows one step in time; 0 = do not shift soft rows.
  Eigen::Index soft_rows_per_step = 0;

  Eigen::Index n_moves() const { return nu * M; }
  /// Empty when valid, otherwise a sentence that says what is wrong.
  std::string validate() const;
};

/// The one move-limits type, of a loop (armpc::MoveLimits: its inputs' limits, no soft rows;
/// its soft output limits are OutputLimits, per output) and of a move problem (the chain's:
/// the loop's input limits plus one soft limit per soft row, LoopController::chain_limits).
/// Input limits: length nu each, +-infinity allowed; soft output limits: length n_soft_rows,
/// +-infinity allowed, empty (ignored) when there are no soft rows.
/// Rate limits must bracket zero (du_min <= 0 <= du_max): a rate range that excludes holding
/// the input makes the hard problem infeasible over any long horizon, so it is rejected.
struct MoveLimits {
  Eigen::VectorXd du_min, du_max;  ///< rate limits per input
  Eigen::VectorXd u_min, u_max;    ///< absolute limits per input
  Eigen::VectorXd y_min, y_max;    ///< soft output limits per soft row

  /// Limits with no bounds at all for the given dims (every entry +-infinity).
  static MoveLimits unbounded(const MoveProblemDims& dims);
  std::string validate(const MoveProblemDims& dims) const;

  /// A loop's limits without any bound: nu inputs at +-infinity, no soft rows.
  static MoveLimits unlimited(int nu);
  /// Whether any input limit (du or u) is finite.
  bool any_finite() const;
  /// A loop's input limits for nu inputs (the soft rows are not looked at); nullopt when valid,
  /// else what is wrong ("limits: ..." naming the key and the input).
  std::optional<std::string> validate(int nu) const;
};

/// API misuse and setup failures (returned by setup / update_*; never by solve).
enum class MoveSolverError : std::uint8_t {
  none,
  invalid_dimensions,
  invalid_limits,
  invalid_options,
  not_set_up,
  size_mismatch,
  non_finite,
  not_positive_definite,
  ipopt_setup_failed,
  nlopt_setup_failed,
};
const char* to_string(MoveSolverError e);

/// Solver options: plain values with their defaults here, checked by validate().
struct MoveSolverOptions {
  /// Stages allowed to run (bitmask of stage_bit). The clip stage always remains the last
  /// resort: a move is returned on every call, so clip cannot be switched off.
  std::uint32_t stages = kAllStages;
  /// Fault injection for tests: stages in this mask report numerical_error without running.
  std::uint32_t force_fail = 0;
  /// Wall-clock budget per solve in ns (0 = none). Checked before each stage; when it is
  /// exhausted the chain stops descending and clips. Ipopt and NLopt get the remainder as
  /// their own time limit.
  std::int64_t time_budget_ns = 0;
  /// Read the clock for MoveSolution::time_ns and every StageReport::time_ns. Off by default:
  /// one steady_clock read costs about 0.1 us on the target VM (kvm-clock), as much as a whole
  /// 5-variable solve, and the chain would read it once per stage boundary. Off, both stay 0
  /// and the clock is read only for a time budget (time_budget_ns > 0).
  bool measure_time = false;

  /// Primal tolerance: a row is satisfied when it is within tol * max(1, |bound|).
  double feasibility_tolerance = 1e-9;
  /// Multiplier sign tolerance, scaled by max(1, ||q||_inf).
  double multiplier_tolerance = 1e-9;
  /// Iterations the dual active-set stage may spend: its first solve on the starting working
  /// set plus one per working-set change (1 = certify the starting set only). The method
  /// terminates by itself (see move_solver_chain.cpp); the cap is the net for numerical
  /// trouble, far above what the recorded sequences need.
  int active_set_max_iterations = 500;
  /// Start the dual active-set stage from the previous interval's working set (after
  /// dropping rows whose multiplier has the wrong sign); false = from the empty set.
  bool warm_start_active_set = true;
  /// Shift the previous interval's active set one block in time before using it.
  bool shift_active_set = true;

  /// Exact-penalty weight rho on the soft-row slacks (L1). Must exceed the multipliers the
  /// soft rows would have as hard rows for the penalty to be exact (slacks zero whenever the
  /// soft limits can be met).
  double soft_l1_weight = 1e5;
  /// Small quadratic slack weight w. It does not change the answer when the soft limits can be
  /// met (the gradient of w s^2/2 vanishes at s = 0); it makes the problem in (dU, s) strictly
  /// convex, so every KKT system on an independent working set is nonsingular.
  double soft_l2_weight = 1e-2;

  // Ipopt stage.
  double ipopt_tolerance = 1e-9;
  int ipopt_max_iterations = 200;
  /// warm_start_init_point from the previous interval's primal and dual point. Off by
  /// default: docs/design.md (section 3) records it helping a SISO sequence and hurting a 2x2 one.
  bool ipopt_warm_start = false;

  // NLopt stage (LD_SLSQP).
  double nlopt_xtol_rel = 1e-12;
  double nlopt_ftol_rel = 1e-15;
  int nlopt_max_evaluations = 1000;

  /// Polish Ipopt / NLopt answers by an exact KKT solve on the active set they found.
  bool polish = true;
  /// A row counts as active for the polish when it is within this (times max(1,|bound|)).
  double polish_activity_tolerance = 1e-6;
  /// A raw Ipopt/NLopt point whose polish fails is still accepted (solved_inaccurate) when it
  /// violates no row by more than this (times max(1,|bound|)); it is then clipped into the
  /// input limits.
  double accept_tolerance = 1e-6;

  /// Call mallopt(M_TOP_PAD, M_TRIM_THRESHOLD) at setup so glibc keeps heap Ipopt grows
  /// instead of trimming and regrowing it every solve (process-wide setting; docs/design.md section 3).
  bool tune_heap = true;

  std::string validate() const;
};

/// What one stage did in one solve.
struct StageReport {
  bool ran = false;             ///< the stage was entered
  bool accepted = false;        ///< its answer is the one returned
  bool forced_failure = false;  ///< failed by MoveSolverOptions::force_fail
  SolveStatus status = SolveStatus::not_run;
  int iterations = 0;  ///< KKT solves / Ipopt iterations / NLopt evaluations
  std::int64_t time_ns = 0;
  /// max of stationarity, primal violation, multiplier-sign violation and complementarity
  /// of the stage's final point (after polish); +infinity when the stage has no multipliers.
  double kkt_residual = std::numeric_limits<double>::infinity();
};

/// The answer of MoveSolverChain::solve. Its vectors are sized at setup and reused.
struct MoveSolution {
  Eigen::VectorXd dU;     ///< M*nu moves, stacked by block; dU.head(nu) is the move to apply
  Eigen::VectorXd slack;  ///< n_soft_rows slacks s of the returned point
  /// Overall status: the accepted stage's status, except `infeasible` while recovering and
  /// `invalid_input` for bad data (then the move is the clipped hold move).
  SolveStatus status = SolveStatus::not_run;
  Stage stage = Stage::clip;  ///< the stage whose answer is returned
  /// u_prev was outside the box by more than one rate step for at least one input: the hard
  /// problem is infeasible; the move drives those inputs toward [u_min, u_max] at their rate
  /// limit until the box is reached and optimises everything else (see solve()).
  bool recovering = false;
  double objective = 0.0;                         ///< 1/2 dU'P dU + q'dU (+ slack penalty) at the answer
  std::int64_t time_ns = 0;                       ///< whole solve
  std::array<StageReport, kStageCount> stages{};  ///< indexed by Stage
  std::array<Stage, kStageCount> path{};          ///< stages entered, in order
  int path_length = 0;

  const StageReport& report(Stage s) const { return stages[static_cast<int>(s)]; }
  Eigen::VectorXd::ConstSegmentReturnType first_move(Eigen::Index nu) const { return dU.head(nu); }
};

/// State of one constraint row in an active (working) set.
enum ConstraintSide : int { kInactive = 0, kAtLower = -1, kAtUpper = +1 };

/// The active set over the chain's constraint rows, laid out as
///   [rate(0..M-1, i) | absolute(0..M-1, i) | soft upper(r) | soft lower(r) | slack(r)]
/// with block-major order inside each group (index j*nu + i). The absolute row of block 0 is
/// the same linear function as the rate row of block 0 (u_prev + du(k)), so the chain merges
/// the two into the rate row: absolute(0, i) is always inactive.
struct ActiveSet {
  Eigen::VectorXi side;  ///< one ConstraintSide per row
  Eigen::Index nu = 0, M = 0, n_soft = 0;

  Eigen::Index rate(Eigen::Index j, Eigen::Index i) const { return j * nu + i; }
  Eigen::Index absolute(Eigen::Index j, Eigen::Index i) const { return nu * M + j * nu + i; }
  Eigen::Index soft_upper(Eigen::Index r) const { return 2 * nu * M + r; }
  Eigen::Index soft_lower(Eigen::Index r) const { return 2 * nu * M + n_soft + r; }
  Eigen::Index slack(Eigen::Index r) const { return 2 * nu * M + 2 * n_soft + r; }
  Eigen::Index rows() const { return 2 * nu * M + 3 * n_soft; }
  Eigen::Index count_active() const { return (side.array() != 0).count(); }
};

}  // namespace armpc::qp
