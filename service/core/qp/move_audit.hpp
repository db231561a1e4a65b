// The audit of a solver chain's answers by Ipopt alone (`solver.mode: audit`): the chain
// answers every interval; off the sampling path the same problem (q, u(k-1), free response,
// Hessian, limits) is re-solved by Ipopt in a chain of its own and the two moves compared.
// Pure mathematics like the rest of core/qp: the caller decides when to audit and logs.
#pragma once

#include "core/qp/move_solver_chain.hpp"
#include "core/enum_names.hpp"

#include <string>

namespace armpc::qp {

/// How a loop's moves are found (loops file `solver.mode`).
enum class SolverMode : std::uint8_t {
  chain,  ///< the chain of move_solver_chain.hpp (default)
  ipopt,  ///< Ipopt answers every interval (then NLopt, then clip on failure)
  audit,  ///< the chain answers; Ipopt re-solves a share of intervals off the sampling path
};
inline constexpr std::array<EnumName<SolverMode>, 3> kSolverModeNames{
    {{SolverMode::chain, "chain"}, {SolverMode::ipopt, "ipopt"}, {SolverMode::audit, "audit"}}};
const char* to_string(SolverMode m);
/// Parses "chain" / "ipopt" / "audit"; false for anything else.
bool parse_solver_mode(const std::string& text, SolverMode& out);

/// The stages a mode enables (ipopt mode: Ipopt, NLopt behind it; clip is always last).
std::uint32_t stages_of(SolverMode m);

struct AuditOptions {
  /// Share of intervals re-solved, in (0, 1]: 0.1 audits every tenth interval.
  double share = 0.1;
  /// Disagreement: max |dU_chain - dU_ipopt| above tolerance * max(1, |dU_ipopt|_inf).
  double tolerance = 1e-6;
  std::string validate() const;
};

struct AuditResult {
  bool ran = false;        ///< Ipopt answered (solved or solved_inaccurate)
  bool disagrees = false;  ///< both answered and the moves differ beyond the tolerance
  double max_difference = 0.0;
  Stage chain_stage = Stage::clip;
  SolveStatus ipopt_status = SolveStatus::not_run;
};

class MoveAudit {
 public:
  /// An Ipopt-only chain with the audited chain's dims, limits and tolerances (raw Ipopt
  /// point, no polish: the polish would run the audited chain's own active-set code).
  MoveSolverError setup(const MoveSolverChain& audited, const AuditOptions& options);
  /// Re-solves the audited chain's last problem and compares it with its last answer. The
  /// Hessian is copied when it differs from the one held (a tuning changed it).
  const AuditResult& audit(const MoveSolverChain& audited);
  /// Counts intervals and says whether this one is due (share of intervals, evenly spread).
  bool due();
  const AuditOptions& options() const { return options_; }
  /// Ipopt's answer of the last audit.
  const MoveSolution& ipopt_solution() const { return ipopt_.last_solution(); }

 private:
  MoveSolverChain ipopt_;
  AuditOptions options_;
  AuditResult result_;
  double credit_ = 0.0;
};

}  // namespace armpc::qp
