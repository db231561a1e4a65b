// The solver chain's stages and the outcome of a solve, with their one name table each; light
// enough for the wire mirrors (wire/messages.hpp), which spell a solver path and a solver
// status from these tables.
#pragma once

#include <array>
#include <cstdint>

#include "core/enum_names.hpp"

namespace armpc::qp {

/// The stages of the chain, in the order they are tried. Their names are the ones the wire's
/// SolverPath, the monitor's metrics and --inject-solver-failure use (one spelling each).
enum class Stage : std::uint8_t { shortcut = 0, active_set = 1, ipopt = 2, nlopt = 3, clip = 4 };
inline constexpr int kStageCount = 5;
constexpr std::uint32_t stage_bit(Stage s) { return 1u << static_cast<unsigned>(s); }
inline constexpr std::uint32_t kAllStages = 0x1Fu;
inline constexpr std::array<EnumName<Stage>, kStageCount> kStageNames{{{Stage::shortcut, "shortcut"},
                                                                       {Stage::active_set, "active-set"},
                                                                       {Stage::ipopt, "ipopt"},
                                                                       {Stage::nlopt, "nlopt"},
                                                                       {Stage::clip, "clip"}}};
const char* to_string(Stage s);

/// Outcome of one stage, or of the whole solve. Separate from MoveSolverError (errors are
/// misuse of the API; a status is what happened to a well-posed call).
enum class SolveStatus : std::uint8_t {
  solved,             ///< optimum, certified (exact stages) or to the solver's tolerance
  solved_inaccurate,  ///< a point accepted without an exact KKT certificate (Ipopt acceptable
                      ///< level, or a raw Ipopt/NLopt point whose polish did not verify)
  infeasible,         ///< the hard problem has no solution (u_prev outside the reachable box)
  iteration_limit,
  time_limit,
  numerical_error,  ///< singular KKT system, solver failure, or a forced failure
  invalid_input,    ///< NaN/Inf in P, q, u_prev or f, or a solve before a Hessian was set
  fallback,         ///< the clip stage answered: limits obeyed, optimality not claimed
  declined,         ///< shortcut / active set ran and its candidate failed the certificate
  not_run,          ///< stage skipped (disabled, budget exhausted, or an earlier stage answered)
};
inline constexpr std::array<EnumName<SolveStatus>, 10> kSolveStatusNames{{
    {SolveStatus::solved, "solved"},
    {SolveStatus::solved_inaccurate, "solved-inaccurate"},
    {SolveStatus::infeasible, "infeasible"},
    {SolveStatus::iteration_limit, "iteration-limit"},
    {SolveStatus::time_limit, "time-limit"},
    {SolveStatus::numerical_error, "numerical-error"},
    {SolveStatus::invalid_input, "invalid-input"},
    {SolveStatus::fallback, "fallback"},
    {SolveStatus::declined, "declined"},
    {SolveStatus::not_run, "not-run"},
}};
const char* to_string(SolveStatus s);

}  // namespace armpc::qp
