// Closed-loop matrices of an unconstrained ARM-MPC loop and the stability certificate of its
// blends. The closed loop is affine in the gain (11.3-11.6), so a blend of controllers is a
// convex combination of their closed-loop matrices. Levels, strongest first:
//   switching: one induced norm in which every vertex is a contraction (Lemma 11.1); found as a
//              common quadratic Lyapunov function by SDP (or a plain / weighted norm): every
//              alpha(k) in [0, 1], even varying at every sample, is stable;
//   frozen:    the exact segment test: every constant alpha is stable; alpha must then vary
//              slowly (alpha_rate_limit, from the slowly-varying-systems argument);
//   none:      some blend is unstable, or nothing could be proved.
#pragma once

#include <limits>

#include "core/control/certificate_level.hpp"
#include "core/control/lyapunov_sdp.hpp"
#include "core/control/segment_stability.hpp"
#include "core/control/state_space.hpp"
#include "core/model/realization.hpp"

namespace armpc {

/// Closed-loop matrix of plant (realization p), deadbeat-or-Kalman observer gain k_obs and the
/// first-move state feedback k_first (nu x state), state [x_plant; X~(k); u(k-1)].
Matrix closed_loop_matrix(const Realization& p, const DualModelStateSpace& ss, const Matrix& k_obs,
                          const Matrix& k_first);

struct NormSet {
  double one = 0, two = 0, inf = 0;
  double min() const { return std::min({one, two, inf}); }
};
NormSet induced_norms(const Matrix& a);
double spectral_radius(const Matrix& a);

/// The verdict on the blends of two (a pair) or three (the tuning surface) closed loops.
struct BlendStability {
  CertificateLevel level = CertificateLevel::none;
  std::string method;  ///< what proved the level (or what was tried)
  /// switching: the verified contraction of the common norm, max_i ||A_i||_P; frozen: the
  /// largest spectral radius over the blends (sweep); none: NaN.
  double rho = std::numeric_limits<double>::quiet_NaN();
  double margin() const { return 1.0 - rho; }
  /// Largest |alpha(k+1) - alpha(k)| per sample the proof allows: 1 (any) for switching, the
  /// slowly-varying bound for frozen, 0 for none.
  double alpha_rate_limit = 0.0;
  std::string detail;  ///< e.g. "unstable from alpha = 0.4321", why no common P
  CommonLyapunovResult lyapunov;
};

struct AlphaCertificate {
  NormSet norms0, norms1;  ///< induced norms of the limiting closed loops (alpha = 0, 1)
  double radius0 = 0, radius1 = 0;
  /// Certified by a plain induced norm (1, 2 or inf) below 1 for both (Lemma 11.1).
  bool certified_plain = false;
  std::string plain_norm;  ///< which norm certified ("1", "2", "inf") or empty
  /// Certified by a weighted 2-norm ||P^1/2 A P^-1/2|| < 1 for both, P from a Lyapunov
  /// equation (also an induced norm, so Lemma 11.1 applies); weighted_norm0/1 are its values.
  bool certified_weighted = false;
  double weighted_norm0 = 0, weighted_norm1 = 0;
  BlendStability stability;  ///< the level: switching, frozen or none
  SegmentStability segment;  ///< the exact frozen-alpha test of the pair
  bool certified() const { return stability.level != CertificateLevel::none; }
  std::vector<double> alpha_grid, radius_grid;  ///< spectral radius of the blended loop
};

/// Options of the certificate search (SDP bisection, sweeps behind the reported figures).
struct CertificateOptions {
  CommonLyapunovOptions lyapunov;
  /// The SDP has n(n+1)/2 unknowns for n closed-loop states (17 states: about 1-3 s); above
  /// this n it is not tried (start-up time) and switching can only come from a plain or
  /// weighted norm.
  int sdp_max_states = 40;
  int sweep_points = 101;       ///< alphas of the frozen radius sweep and of the rate bound
  int triangle_grid_step = 40;  ///< interior grid of the tuning surface (1/step barycentric)
  Validation validate() const;
};

/// One line for people: "switching, rho 0.9012, margin 0.0988: <method>" (frozen: with the
/// alpha rate limit per sample, and per second when sample_time > 0; none: why).
std::string summary(const BlendStability& b, double sample_time = 0.0);

/// The level of blends of `vertices` (2: a pair on a segment, 3: a tuning-surface triangle).
BlendStability certify_blend(const std::vector<Matrix>& vertices, const CertificateOptions& options = {});

/// Slowly varying blends (the frozen-time Lyapunov argument of slowly varying systems, with
/// the constants checked numerically): with P(w) solving A(w)' P A(w) - r^2 P = -r^2 I for each
/// frozen blend w (r halfway between the largest frozen spectral radius and 1), V = x' P(w(k)) x decreases at every
/// sample while each blend coordinate moves by at most weights_j delta per sample: lambda_max(P(w)^-1 A(w)' P(w') A(w))
/// < 1, checked on a grid of `points` blends per edge (and w' at the ends and middles of the allowed moves), in
/// balanced coordinates. Returns half the largest such delta found by bisection (the margin
/// covers what the grid does not check), 1 when any move decreases V, 0 when a frozen blend is
/// unstable. `weights` bounds |dw_j| / |d alpha| (pair: {1}; surface (alpha1, alpha): {2, 1}).
double frozen_alpha_rate_limit(const std::vector<Matrix>& vertices, const std::vector<double>& weights, int points);

/// Certificate for two controller designs of the same model, with the deadbeat observer.
AlphaCertificate certify_alpha_pair(const ArmarkovModel& model, const ControllerDesign& c0, const ControllerDesign& c1,
                                    int grid_points = 21);
/// The closed-loop matrix of one design (deadbeat observer, minimal plant realization).
Matrix design_closed_loop(const ArmarkovModel& model, const ControllerDesign& design);
/// The same from the two limiting closed-loop matrices (affine in alpha).
AlphaCertificate certify_alpha_pair(const Matrix& a0, const Matrix& a1, int grid_points = 21,
                                    const CertificateOptions& options = {});

}  // namespace armpc
