// Dual-model state-space ARM-MPC (chapter 8, 8.30-8.44) for any mu and n, its observers
// (deadbeat 8.3.1 and steady-state Kalman), and the closed-loop matrices of Lemma 11.1.
//
// State: the free-response trajectory X(k) = [y(k|k); y(k+1|k); ...; y(k+mu+n-1|k)] (8.26),
// blocks of ny: predicted outputs, physically meaningful. The thesis adds n - 1 auxiliary states
// for n <= 3; here the trajectory is simply extended to mu + n points, which carries the residual
// dynamics for any n:
//   X(k+1) = Phi X(k) + theta du(k),  y(k) = H X(k)       (8.30)
// Phi shifts the trajectory and appends y(k+mu+n|k) from the incremental model; theta stacks the
// step-response blocks S_1 .. S_{mu+n}.
#pragma once

#include "core/control/controller.hpp"

namespace armpc {

struct DualModelStateSpace {
  Matrix phi, theta, h;  ///< Phi_arm, theta_arm, H_arm
  int ny = 0, nu = 0, blocks = 0;
  /// Steady state y(k+inf|k) = steady_row X (the tail of the free response with du = 0); for an
  /// integrating model (no steady state) the last trajectory point.
  Matrix steady_row;
  /// N2 ny x state: free response [y(k+1|k); ...] = free_map X (8.8-8.9).
  Matrix free_map(int n2) const;
};

DualModelStateSpace dual_model_state_space(const ArmarkovModel& model);

/// Deadbeat observer gain (8.3.1): K_i = sum_{l<=i} Gamma_l, Gamma the impulse response of
/// A(z^-1)^-1. With it the state-space predictor reproduces the input-output predictor exactly.
Matrix deadbeat_observer_gain(const ArmarkovModel& model, const DualModelStateSpace& ss);

/// Solution of the discrete algebraic Riccati equation
///   P = A P A' - A P C' (C P C' + R)^-1 C P A' + Q   (filter form of 8.39)
/// by the structured doubling algorithm; residual() checks it.
struct RiccatiSolution {
  Matrix p;
  int iterations = 0;
  bool converged = false;
  double residual = 0.0;  ///< max-abs of the equation's residual
};
RiccatiSolution solve_filter_riccati(const Matrix& a, const Matrix& c, const Matrix& q, const Matrix& r,
                                     int max_iterations = 200, double tol = 1e-13);
/// Residual of the filter Riccati equation at p.
double filter_riccati_residual(const Matrix& a, const Matrix& c, const Matrix& q, const Matrix& r, const Matrix& p);

/// Steady-state Kalman filter gain of the two-stage observer (8.39): X* = X~ + K (y - H X~),
/// K = P H' (H P H' + R2)^-1 with P the a priori covariance. Throws DesignError when the Riccati
/// iteration does not converge.
Matrix kalman_observer_gain(const DualModelStateSpace& ss, const Matrix& r1, const Matrix& r2);

/// State feedback form of an unconstrained controller (8.18, 8.43):
/// dU = -K_state X* + K_ref r, with r the constant setpoint; row block 0 is du(k).
struct StateFeedback {
  Matrix k_state;  ///< M nu x state
  Matrix k_ref;    ///< M nu x ny
};
StateFeedback state_feedback(const ControllerDesign& design, const DualModelStateSpace& ss);

/// State-space ARM-MPC stepping with an observer: the counterpart of LoopController for one
/// controller, for equivalence tests and analysis.
class StateSpaceController {
 public:
  StateSpaceController(const ControllerDesign& design, const DualModelStateSpace& ss, Matrix observer_gain);
  /// Start from a steady output y0 (trajectory flat at y0).
  void reset(const Vector& y0);
  /// du(k) from y(k) and setpoint r; also updates the estimate with the applied move.
  const Vector& step(const Vector& y, const Vector& r);
  const Vector& estimate() const { return x_post_; }

 private:
  const DualModelStateSpace* ss_;
  StateFeedback fb_;
  Matrix k_obs_;
  Vector x_prior_, x_post_, moves_, du_, innovation_;
};

}  // namespace armpc
