// Internal to service/core/qp: the Ipopt and NLopt stages behind a small interface, so the
// chain (move_solver_chain.cpp) never includes a solver header and the public headers never
// mention Ipopt or NLopt (both are PRIVATE dependencies of armpc_core).
#pragma once

#include "core/qp/move_problem.hpp"

#include <Eigen/Core>

#include <memory>

namespace armpc::qp::detail {

/// The chain's QP in row form: minimize 1/2 x'Hx + c'x subject to lo <= A x <= hi (entries
/// may be +-infinity). Pointers into the chain's workspace, stable from setup on; the values
/// behind them change between solves, the structure does not.
struct DenseQp {
  const Eigen::MatrixXd* H = nullptr;  ///< nx x nx, block diagonal [P, w I]
  const Eigen::VectorXd* c = nullptr;  ///< nx
  const Eigen::MatrixXd* A = nullptr;  ///< m x nx
  const Eigen::VectorXd* lo = nullptr;
  const Eigen::VectorXd* hi = nullptr;
  /// var_row[v]: the row that is a simple bound on variable v (A.row == e_v), or -1.
  const Eigen::VectorXi* var_row = nullptr;
  /// Rows that are not simple bounds (the solvers' general linear constraints).
  const Eigen::VectorXi* general_rows = nullptr;
  /// Structural nonzeros of A(general_rows, :): (index into general_rows, column).
  const Eigen::VectorXi* jac_row = nullptr;
  const Eigen::VectorXi* jac_col = nullptr;
  /// Structural nonzeros of the lower triangle of H.
  const Eigen::VectorXi* hess_row = nullptr;
  const Eigen::VectorXi* hess_col = nullptr;
};

struct BackendResult {
  SolveStatus status = SolveStatus::not_run;
  int iterations = 0;
};

/// Ipopt settings that change its speed, not its answer (the chain polishes every Ipopt point
/// by an exact KKT solve and keeps only what verifies). Process-wide, read by
/// IpoptBackend::setup / apply_options; the defaults are the combination measured fastest on
/// the closed-loop sequences of tests/bench/bench_qp.cpp (docs/benchmarks.md). Only the
/// benchmark changes them, to measure each one's effect against Ipopt's own defaults.
struct IpoptSpeedSettings {
  /// mehrotra_algorithm yes (Mehrotra predictor-corrector; Ipopt recommends it for convex QPs).
  bool mehrotra = false;
  /// mu_strategy adaptive (mehrotra implies it).
  bool adaptive_mu = false;
  /// mumps_mem_percent: MUMPS workspace growth reserve in percent; Ipopt's default 1000.
  int mumps_mem_percent = 1000;
  /// mu_init when > 0 (Ipopt's default 0.1), for a cold start from the clipped point.
  double mu_init = 0.0;
  /// nlp_scaling_method none (the chain's rows and P are already of order one).
  bool no_nlp_scaling = false;
  /// With MoveSolverOptions::tune_heap, also mallopt(M_MMAP_THRESHOLD) so MUMPS's larger
  /// blocks come from the (kept) heap rather than a fresh mmap/munmap every solve.
  bool mmap_threshold = false;
  /// Solve every interval after the first with IpoptApplication::ReOptimizeTNLP: the
  /// algorithm objects (strategies, KKT solver, MUMPS instance) built by the first
  /// OptimizeTNLP are kept instead of rebuilt per solve. A fresh OptimizeTNLP is used after
  /// setup, after apply_options, after any failed solve, and whenever H or A changed (the
  /// backend keeps a copy of both and compares them: about n^2 + m n doubles).
  bool reoptimize = false;
  /// fast_step_computation yes: no residuals and no iterative refinement of the search
  /// direction, one MUMPS solve per direction instead of two or more.
  bool fast_step = false;
  /// constr_mult_init_max 0: start the constraint multipliers at zero instead of a least-
  /// squares estimate (which costs one more MUMPS factorization and solve per call).
  bool no_ls_mult_init = false;
};
const IpoptSpeedSettings& ipopt_speed_settings();
/// Benchmark hook: takes effect at the next IpoptBackend::setup / apply_options.
void set_ipopt_speed_settings(const IpoptSpeedSettings& s);
/// Makes this thread's Ipopt option registry now (about a millisecond, once a thread) rather
/// than at the first Ipopt solve on it.
void prepare_ipopt_for_this_thread();

/// One IpoptApplication for the life of the chain (made and initialised at its first solve, on
/// the solving thread's option registry; setup checks the options; OptimizeTNLP per solve).
class IpoptBackend {
 public:
  IpoptBackend();
  ~IpoptBackend();
  IpoptBackend(const IpoptBackend&) = delete;
  IpoptBackend& operator=(const IpoptBackend&) = delete;

  bool setup(const DenseQp& qp, const MoveSolverOptions& options);
  bool apply_options(const MoveSolverOptions& options);
  /// x0: starting point (nx). Writes the solution x (nx) and the row multipliers
  /// row_mult (m) in the chain's sign convention: >= 0 at an upper bound, <= 0 at a lower one.
  BackendResult solve(const Eigen::VectorXd& x0, double time_limit_s, Eigen::VectorXd& x, Eigen::VectorXd& row_mult);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// LD_SLSQP with the analytic objective gradient and the constraint Jacobian.
class NloptBackend {
 public:
  NloptBackend();
  ~NloptBackend();
  NloptBackend(const NloptBackend&) = delete;
  NloptBackend& operator=(const NloptBackend&) = delete;

  bool setup(const DenseQp& qp, const MoveSolverOptions& options);
  bool apply_options(const MoveSolverOptions& options);
  BackendResult solve(const Eigen::VectorXd& x0, double time_limit_s, Eigen::VectorXd& x);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace armpc::qp::detail
