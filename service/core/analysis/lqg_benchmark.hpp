// The LQG benchmark of section 10.5: for a range of input weights lambda, the steady-state LQG
// controller (10.17-10.19) and Kalman filter (10.20-10.21) of a state-space model of the plant
// with the integrated (type-I) disturbance, and the resulting var(y) and var(du) of the closed
// loop with the plant under the same noise model as the MPC points: the trade-off curve of
// Figure 10.5. Each MPC controller's (or alpha's) point is placed against it.
//
// Formulation (incremental, so the objective is that of (10.16) and the integrated disturbance
// is a state the control can reject): with the model's minimal realization (A, B, C),
//   xi(k) = [dx(k); y(k)],  xi(k+1) = [A 0; C A I] xi(k) + [B; C B] du(k) + [0; I] w(k),
//   y_m(k) = [0 I] xi(k) + v(k),
// J = E{ y' Q y + du' R du }, R = lambda I. The Kalman filter is the current (filtered) estimator
// xi*(k) = xi~(k) + K_f (y_m - H xi~), xi~(k+1) = Phi xi* + theta du, du = -K_lq xi*(k): the same
// observer form as the state-space ARM-MPC (8.39, 8.43), so closed_loop_matrix() gives its loop.
// Both Riccati equations are solved by solve_filter_riccati(), the control one by duality
// (A -> Phi', C -> theta', Q -> H'QH, R -> R).
//
// Why the MPC gain tends to the LQG gain (Bitmead et al. 1990, cited in 10.5): the MPC objective
// (6.35 with gamma_inf = 0) is the finite-horizon truncation of this J; with the deadbeat observer
// and an exact model the MPC state X*(k) (the free-response trajectory) equals O xi*(k) with
// O = [H; H Phi; ...], so its law du = -K_mpc X* is -K_mpc O xi*, and K_mpc O -> K_lq as
// M = N2 -> infinity for lambda > 0.
#pragma once

#include "core/analysis/closed_loop_analysis.hpp"

namespace armpc::analysis {

/// The incremental model xi = [dx; y] of a realization, in the observer form closed_loop_matrix()
/// and kalman gains take (phi, theta, h, ny, nu; no steady_row).
DualModelStateSpace incremental_model(const Realization& model);

struct LqgDesign {
  double weight = 0.0;        ///< lambda: R = lambda I
  DualModelStateSpace model;  ///< incremental model (xi)
  Matrix k_control;           ///< K_lq (nu x n_xi): du = -K_lq xi*
  Matrix k_filter;            ///< K_f (n_xi x ny) of the filtered estimate (10.20)
  RiccatiSolution control, filter;
  double control_residual = 0.0;  ///< of the control Riccati equation written out (10.19 dual)
};

/// Steady-state LQG of the model for output weight q (ny) and input weight lambda (R = lambda I).
/// Throws DesignError when a Riccati iteration does not converge (e.g. no measurement noise).
LqgDesign lqg_design(const Realization& model, const Vector& q, double lambda, const NoiseModel& noise);

/// Residual (max-abs) of the control Riccati equation
///   P = Phi' P Phi - Phi' P theta (theta' P theta + R)^-1 theta' P Phi + Q.
double control_riccati_residual(const Matrix& phi, const Matrix& theta, const Matrix& q, const Matrix& r,
                                const Matrix& p);

struct TradeoffPoint {
  double weight = 0.0;  ///< lambda (LQG) or alpha (sweeps)
  double var_y = 0.0;   ///< sum over outputs
  double var_du = 0.0;  ///< sum over inputs
};

struct LqgCurve {
  std::vector<TradeoffPoint> points;  ///< ordered by lambda (var_du falling, var_y rising)
};

struct LqgCurveOptions {
  double lambda_min = 1e-3, lambda_max = 1e3;
  int points = 25;  ///< log-spaced
};

/// The trade-off curve: LQG designed on `model`, evaluated in closed loop with `plant`.
LqgCurve lqg_tradeoff_curve(const Realization& model, const Realization& plant, const Vector& q,
                            const NoiseModel& noise, const LqgCurveOptions& options = {});

/// Where a controller's point stands against the curve.
struct CurveDistance {
  /// Euclidean distance in the (log10 var du, log10 var y) plane to the curve's polyline:
  /// a scale-free "distance to the LQG curve" (0 on it).
  double log_distance = 0.0;
  /// var y of the point over the LQG var y at the same var du (log-log interpolation): how much
  /// more output variance than the best achievable for that input effort (1 on the curve);
  /// empty (NaN) when var du lies outside the curve's range.
  double variance_ratio = 0.0;
};
CurveDistance distance_to_curve(const LqgCurve& curve, double var_du, double var_y);

}  // namespace armpc::analysis
