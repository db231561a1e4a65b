// Alpha blending of constrained moves (docs/design.md section 4 "Alpha"; thesis 11.1, 11.8).
//
// Why a blend of two constrained optima is feasible. Each controller solves its own move
// problem with the SAME limits (du_min, du_max, u_min, u_max) and the same u_prev. Pad the
// shorter horizon with zero moves to the longer M: a padded block keeps u constant at the
// last value the shorter plan reached, which lies in [u_min, u_max], and du = 0 lies in
// [du_min, du_max] (MoveLimits requires du_min <= 0 <= du_max). So both padded plans are
// points of one convex set, the polytope of the longer horizon
//   { dU : du_min <= du(j) <= du_max, u_min <= u_prev + sum_{l<=j} du(l) <= u_max, j < M_max },
// whose rows are linear in dU. A convex combination (1 - a) dU0 + a dU1, a in [0, 1], of two
// of its points satisfies every row, because each row value is the same combination of the
// two row values. Soft output rows are not limits of this set: the blend of two soft-feasible
// plans is soft-feasible only when the controllers share the soft rows (same Gy, f, limits).
// The same holds for the first block alone, which is what the service applies.
// Not true when the controllers have different limits, or when one of them is recovering
// (its plan is outside the box on purpose); the caller must not blend then.
#pragma once

#include <Eigen/Core>

namespace armpc::qp {

/// out = (1 - alpha) pad(dU0) + alpha pad(dU1), thesis (11.1), with the shorter plan padded
/// by zero moves to the longer one. dU0, dU1 are stacked by block, nu per block.
/// `out` must already have max(dU0.size(), dU1.size()) entries (no allocation).
/// Returns false (and leaves out untouched) when a size is not a multiple of nu, out has the
/// wrong size, nu < 1, or alpha is not in [0, 1] / not finite.
bool blend_moves(const Eigen::Ref<const Eigen::VectorXd>& dU0, const Eigen::Ref<const Eigen::VectorXd>& dU1,
                 double alpha, Eigen::Index nu, Eigen::Ref<Eigen::VectorXd> out);

/// Allocating convenience form; returns an empty vector on the errors above.
Eigen::VectorXd blend_moves(const Eigen::Ref<const Eigen::VectorXd>& dU0, const Eigen::Ref<const Eigen::VectorXd>& dU1,
                            double alpha, Eigen::Index nu);

/// Three-controller tuning surface (thesis 11.8): first the "normal" blend
///   dU_a1 = (1 - alpha1) dU_c1 + alpha1 dU_c3      (alpha1 between C1 and C3),
/// then the fail-safe blend with C2
///   out   = (1 - alpha) dU_c2 + alpha dU_a1,
/// so alpha = 0 is the fail-safe (most conservative) controller C2 and alpha = 1 the normal
/// blend, matching docs/design.md's "alpha = 0 conservative". All padded to the longest horizon;
/// feasible for the same reason as blend_moves (a convex combination of three points of the
/// same convex set). `out` must have the longest size. Same error rules as blend_moves.
bool blend_surface(const Eigen::Ref<const Eigen::VectorXd>& dU_c1, const Eigen::Ref<const Eigen::VectorXd>& dU_c2,
                   const Eigen::Ref<const Eigen::VectorXd>& dU_c3, double alpha1, double alpha, Eigen::Index nu,
                   Eigen::Ref<Eigen::VectorXd> out);

}  // namespace armpc::qp
