// MoveSolverChain: the per-controller solver of the constrained move problem
// (docs/design.md section 4), reused every sampling interval.
//
// Usage from the controller (one chain per controller):
//
//   armpc::qp::MoveSolverChain chain;
//   chain.setup(dims, limits, options);      // allocates every workspace; NLopt created, Ipopt's options checked
//   chain.update_hessian(P);                 // P = G'QG + Lambda (+ gamma_inf terms), SPD
//   chain.set_soft_output_matrix(Gy);        // only with soft rows: the dynamic matrix rows
//   ...every interval:
//   const auto& sol = chain.solve(q, u_applied, free_response_of_soft_rows);
//   apply sol.dU.head(nu);                   // sol.status / sol.stage / sol.stages for the wire
//
// The chain tries, in order, the stages enabled in MoveSolverOptions::stages:
//   shortcut   -P^{-1} q as one product with the columns of H^{-1} A' that belong to the
//              simple-bound rows (computed in update_hessian by triangular solves with the
//              Cholesky factor of P), refined with the factor when the stationarity residual
//              asks; accepted only when it satisfies every row within tolerance and the KKT
//              certificate: then it is the constrained optimum (the problem is strictly convex).
//   active_set the dual active-set method (Goldfarb-Idnani): from the previous interval's
//              working set shifted one block in time (block j+1 -> j, the last block
//              keeps its own), rows whose multiplier has the wrong sign dropped, it adds the most
//              violated row with a step-length test that drops any row whose multiplier
//              would change sign first. It terminates (no cycling) on every strictly convex
//              problem; the working set's Cholesky factor is updated by one row per change.
//              Accepted only with the exact KKT certificate; declines on numerical trouble or
//              at active_set_max_iterations.
//   ipopt      TNLP with constant derivatives, one IpoptApplication per chain (made at the
//              chain's first Ipopt solve, on the solving thread's option registry: see
//              prepare_solvers_for_this_thread); the answer is polished by an exact KKT solve on
//              the active set Ipopt found.
//   nlopt      LD_SLSQP with analytic gradients; polished the same way.
//   clip       the unconstrained move clipped block by block to the rate and absolute limits
//              (cumulatively), status fallback. Always available; never NaN.
//
// Heap: setup/update_* allocate; solve() does not allocate when the shortcut or active-set
// stage answers (tests/unit/qp/test_qp_allocations.cpp checks it). Ipopt and NLopt allocate
// internally.
//
// Clock: solve() reads steady_clock only with MoveSolverOptions::measure_time (then time_ns
// of the solution and of each stage are filled) or a time budget; otherwise not at all.
//
// Not thread-safe: one chain belongs to one controller and is used by one thread (the one whose
// first Ipopt solve made its Ipopt application: Ipopt's reference counts are not atomic, and the
// thread's applications share its option registry).
#pragma once

#include "core/prefetch.hpp"
#include "core/qp/move_problem.hpp"

#include <Eigen/Core>

#include <memory>

namespace armpc::qp {

class MoveSolverChain {
 public:
  MoveSolverChain();
  ~MoveSolverChain();
  MoveSolverChain(MoveSolverChain&&) noexcept;
  MoveSolverChain& operator=(MoveSolverChain&&) noexcept;
  MoveSolverChain(const MoveSolverChain&) = delete;
  MoveSolverChain& operator=(const MoveSolverChain&) = delete;

  /// Adds the lines the next solve reads first: the look-ahead's plan (core/prefetch.hpp).
  void plan_prefetch(PrefetchPlan& plan) const;

  /// Validates and stores dims, limits and options, allocates every workspace, creates and
  /// initialises the IpoptApplication and the NLopt optimiser. Discards any previous Hessian,
  /// soft matrix and active set. Soft rows start with Gy = 0 until set_soft_output_matrix.
  MoveSolverError setup(const MoveProblemDims& dims, const MoveLimits& limits,
                        const MoveSolverOptions& options = MoveSolverOptions{});

  /// New Hessian P ((M nu) x (M nu), symmetric positive definite; only the lower triangle is
  /// read). Refactors (Cholesky) and rebuilds the projected constraint products. On error the
  /// chain keeps no Hessian and solve() returns invalid_input with the clipped hold move.
  MoveSolverError update_hessian(const Eigen::Ref<const Eigen::MatrixXd>& P);

  /// Soft output rows' matrix Gy ((n_soft_rows) x (M nu)), i.e. the dynamic matrix rows of the
  /// outputs that carry soft limits. Needs a Hessian first (it rebuilds the same products).
  MoveSolverError set_soft_output_matrix(const Eigen::Ref<const Eigen::MatrixXd>& Gy);

  /// New limits of the same dims (operator changed a limit). Does not allocate.
  MoveSolverError update_limits(const MoveLimits& limits);

  /// New options (stage mask, budget, tolerances, fault injection). Ipopt options are
  /// re-applied to the existing application.
  MoveSolverError update_options(const MoveSolverOptions& options);

  /// Solves one interval. q has M nu entries, u_prev nu, free_response n_soft_rows (the free
  /// response f of the soft rows; may be empty when there are none).
  /// NaN/Inf in q, u_prev or f, or no valid Hessian: status invalid_input and the clip of a
  /// zero (hold) move (with a non-finite u_prev the move is exactly zero).
  /// If u_prev lies so far outside [u_min, u_max] that one rate-limited move cannot reach the
  /// box, the hard problem is infeasible: the affected inputs move toward the box at their
  /// rate limit (fixed moves) until the block in which it becomes reachable, all other moves
  /// are optimised by the chain as usual, `recovering` is set and `status` is `infeasible`;
  /// the stage reports then describe the recovery problem. The rate limits always hold.
  /// The returned reference stays valid until the next solve / setup.
  const MoveSolution& solve(const Eigen::Ref<const Eigen::VectorXd>& q, const Eigen::Ref<const Eigen::VectorXd>& u_prev,
                            const Eigen::Ref<const Eigen::VectorXd>& free_response = Eigen::VectorXd());

  /// The active set of the last answer (the guess the next solve shifts and tries).
  const ActiveSet& active_set() const;
  /// Replace the guess for the next solve; it is used as given (not shifted).
  MoveSolverError seed_active_set(const ActiveSet& guess);
  /// Forget the guess (next solve starts the active-set stage from the empty set).
  void reset_active_set();

  /// Empty ActiveSet with this chain's layout (all rows inactive).
  ActiveSet make_active_set() const;

  /// The Hessian P held (after update_hessian), the soft rows' Gy, and the last solve's
  /// q, u_prev and free response: the problem an audit re-solves.
  Eigen::Ref<const Eigen::MatrixXd> hessian() const;
  Eigen::Ref<const Eigen::MatrixXd> soft_output_matrix() const;
  Eigen::Ref<const Eigen::VectorXd> last_linear_term() const;
  Eigen::Ref<const Eigen::VectorXd> last_u_prev() const;
  Eigen::Ref<const Eigen::VectorXd> last_free_response() const;

  bool is_set_up() const;
  bool has_hessian() const;
  const MoveProblemDims& dims() const;
  const MoveLimits& limits() const;
  const MoveSolverOptions& options() const;
  const MoveSolution& last_solution() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Prepares this thread for solving: Ipopt's option registry, which each thread makes once
/// (about a millisecond) and every chain's Ipopt application solved on the thread shares. Without
/// it the first Ipopt solve on a thread pays that. A service worker calls it when it starts.
void prepare_solvers_for_this_thread();

}  // namespace armpc::qp
