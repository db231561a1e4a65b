// Common quadratic Lyapunov function of a set of closed-loop matrices by semidefinite
// programming (DSDP): P > 0 with A_i' P A_i < rho^2 P for every vertex A_i, rho minimised by
// bisection over feasibility SDPs. Such a P makes ||x||_P an induced norm in which every A_i,
// and so every convex combination of them, is a contraction by rho: the hypothesis of
// Lemma 11.1, and stability under any time-varying blend alpha(k).
#pragma once

#include "core/common.hpp"

namespace armpc {

struct CommonLyapunovOptions {
  /// Bisection stops when the bracket [infeasible, verified] on rho is narrower than this.
  double rho_tolerance = 1e-3;
  /// Only rho below this is searched (1: a contraction at all).
  double rho_max = 1.0;
  int max_sdp_iterations = 200;  ///< DSDP iteration limit per feasibility problem
  Validation validate() const;
};

/// What DSDP said about one feasibility problem.
enum class SdpOutcome { feasible, infeasible, solver_failed };

struct CommonLyapunovResult {
  bool found = false;  ///< a P verified in double precision with rho < rho_max
  double rho = 1.0;    ///< verified contraction: A_i' P A_i < rho^2 P for every i
  Matrix p;            ///< the Lyapunov matrix in the vertices' own coordinates
  /// Independent double-precision check of P (SelfAdjointEigenSolver):
  double p_min_eigenvalue = 0.0, p_max_eigenvalue = 0.0;
  /// min over vertices of lambda_min(rho^2 P - A_i' P A_i) / lambda_max(P) (> 0 when verified).
  double relative_slack = 0.0;
  double rho_lower = 0.0;  ///< the largest vertex spectral radius (no P can do better)
  int sdp_solves = 0;
  SdpOutcome last_outcome = SdpOutcome::infeasible;
};

/// Searches rho in [max spectral radius, rho_max) by bisection. Throws DesignError on empty or
/// mismatched or non-finite vertices.
CommonLyapunovResult common_quadratic_lyapunov(const std::vector<Matrix>& vertices,
                                               const CommonLyapunovOptions& options = {});

/// The independent check: P symmetric positive definite (relative to rounding) and
/// rho^2 P - A_i' P A_i positive definite for every vertex, by eigenvalues in double
/// precision. Fills the eigenvalue fields of `into`; true when every inequality holds.
bool verify_common_lyapunov(const std::vector<Matrix>& vertices, const Matrix& p, double rho,
                            CommonLyapunovResult& into);

/// P = sum_k (A')^k W A^k, the solution of A' P A - P = -W (A stable), by doubling.
Matrix lyapunov_sum(const Matrix& a, const Matrix& w);

/// Diagonal similarity D (powers of 2) that balances sum_i |A_i| (Osborne): D^-1 A_i D has
/// comparable row and column norms, which conditions the SDP without changing its answer.
Vector balancing_scale(const std::vector<Matrix>& vertices);

}  // namespace armpc
