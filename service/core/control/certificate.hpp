// Closed-loop matrices of an unconstrained ARM-MPC loop and the alpha-stability certificate of
// Lemma 11.1: if some induced norm of both limiting closed-loop matrices is below 1, every
// blend alpha in [0, 1] is stable (the closed loop is affine in the gain, 11.3-11.6).
#pragma once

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

struct AlphaCertificate {
  NormSet norms0, norms1;       ///< induced norms of the limiting closed loops (alpha = 0, 1)
  double radius0 = 0, radius1 = 0;
  /// Certified by a plain induced norm (1, 2 or inf) below 1 for both (Lemma 11.1).
  bool certified_plain = false;
  std::string plain_norm;       ///< which norm certified ("1", "2", "inf") or empty
  /// Certified by a weighted 2-norm ||P^1/2 A P^-1/2|| < 1 for both, P from a Lyapunov
  /// equation (also an induced norm, so Lemma 11.1 applies); weighted_norm0/1 are its values.
  bool certified_weighted = false;
  double weighted_norm0 = 0, weighted_norm1 = 0;
  bool certified() const { return certified_plain || certified_weighted; }
  std::vector<double> alpha_grid, radius_grid;  ///< spectral radius of the blended loop
};

/// Certificate for two controller designs of the same model, with the deadbeat observer.
AlphaCertificate certify_alpha_pair(const ArmarkovModel& model, const ControllerDesign& c0,
                                    const ControllerDesign& c1, int grid_points = 21);
/// The same from the two limiting closed-loop matrices (affine in alpha).
AlphaCertificate certify_alpha_pair(const Matrix& a0, const Matrix& a1, int grid_points = 21);

}  // namespace armpc
