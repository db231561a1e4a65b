// Closed-loop analysis of an unconstrained state-space ARM-MPC loop (thesis chapter 10):
// the closed-loop system matrix with its observer (10.43) and its eigenvalues, the robustness
// bound of the matrix perturbation method (10.41) and the structured bounds with the known
// factor k_c moved out of the perturbation (10.45-10.52, Table 10.2), and the exact stationary
// variances of y and du under a type-I disturbance and measurement noise (discrete Lyapunov
// equation), which place a controller against the LQG benchmark (10.5).
//
// Coordinates. The thesis writes A_cl on [X^(k); X~err] with the ARMarkov form as the plant. That
// form carries mu - 1 cancelling extra poles, some outside the unit circle, which are
// uncontrollable from du, so its Phi - theta K keeps them: here the plant is the minimal
// realization (A_p, B_p, C_p) with absolute input u, and the closed-loop state is that of
// closed_loop_matrix(): s = [x_p(k); X~(k); u(k-1)] (np + nx + nu). Under nominal conditions the
// eigenvalues are the same as in the thesis' form minus the cancelled ones.
//
// Model-plant mismatch enters only the plant's row block: a plant (A_p + dA, B_p + dB) gives
//   dA_cl = E [dA  dB] F,   E = [I_np; 0; 0],   F = [I_np 0 0; L_u],          (cf. 10.44)
// with L_u = the last row block of A_cl (u(k) as a function of s). E and F are known (not
// affected by the mismatch) and are moved out of the perturbation as k_c is in (10.45-10.47).
// The bound on ||Delta|| for dA_cl = Left Delta Right is then (10.48-10.52)
//   rho = min_w 1 / sigma_max(Right M(w) Left),   M(w) = (A_cl - e^{jw} I)^-1.
// Table 10.2 in these coordinates:
//   unstructured (10.41):    Left = Right = I                 bound on ||dA_cl||
//   general (10.52, k_c):    Left = E,     Right = I          bound on ||E' dA_cl|| = ||dA_cl||
//   slow dynamics (dPhi):    Left = E,     Right = [I 0 0]    bound on ||dA_p||
//   fast dynamics (dtheta):  Left = E,     Right = L_u        bound on ||dB_p||
//   gain (dk, B_p(1 + dk)):  Left = E B_p, Right = L_u        bound on |dk|
// Every bound is a sufficient condition (small gain theorem, 10.35-10.40).
//
// The thesis' own coordinates (10.43), for comparison with its figures: the controller model's
// dual-model state space (8.30) is the process (nominal, 8.44) and the state is
// [X(k); X_e(k)], X the trajectory state and X_e = X - X* the observer's estimation error (8.40):
//   A_cl = [Phi - theta K, theta K; 0, (I - K_obs H) Phi].
// It keeps the model's cancelled extra poles and the integrator of Phi (moved by K), and the
// coupling theta K weighs in sigma_min, so its rho_rb differs from the plant-coordinates one.
// armpc's trajectory runs to mu + n points where the thesis appends n - 1 auxiliary states for
// n <= 3 (8.33-8.37); the first mu + 1 states are the same.
#pragma once

#include <complex>
#include <string>

#include "core/control/certificate.hpp"
#include "core/model/transfer_function.hpp"

namespace armpc::analysis {

/// Minimal realization of a (true) plant given as a transfer matrix: the exact ARX form (mu = 1)
/// of the plant reduced by minimal_realization().
Realization plant_realization(const TransferMatrix& plant);

/// One unconstrained loop: plant, the controller model's dual state space (8.30), the observer
/// gain and the first-move state feedback du(k) = -k_first X*(k) (8.43); a_cl = its closed loop.
struct LoopMatrices {
  Realization plant;
  DualModelStateSpace ss;
  Matrix k_obs;
  Matrix k_first;
  Matrix a_cl;         ///< closed_loop_matrix(plant, ss, k_obs, k_first), state [x_p; X~; u(k-1)]
  Matrix a_cl_thesis;  ///< thesis_closed_loop_matrix(ss, k_obs, k_first), state [X; X_e] (10.43)
  int np() const { return static_cast<int>(plant.a.rows()); }
};
/// Deadbeat observer (8.3.1): the observer of the input-output ARM-MPC the service runs.
LoopMatrices loop_matrices(const Realization& plant, const ArmarkovModel& model, const ControllerDesign& design);
LoopMatrices loop_matrices(const Realization& plant, const DualModelStateSpace& ss, const Matrix& k_obs,
                           const Matrix& k_first);
/// The blended loop of alpha (11.1, 11.3): k_first = (1 - alpha) k0 + alpha k1.
LoopMatrices blended_loop(const LoopMatrices& c0, const LoopMatrices& c1, double alpha);

/// The closed loop in the thesis' coordinates (10.43), the model as the process (see the header
/// comment): [Phi - theta K, theta K; 0, (I - K_obs H) Phi], K = k_first.
Matrix thesis_closed_loop_matrix(const DualModelStateSpace& ss, const Matrix& k_obs, const Matrix& k_first);

/// Eigenvalues of a closed-loop matrix, largest modulus first.
std::vector<std::complex<double>> closed_loop_eigenvalues(const Matrix& a_cl);

/// Which model-plant mismatch a bound assumes (Table 10.2; see the header comment).
enum class Mismatch { unstructured, general, slow_dynamics, fast_dynamics, gain };
const char* to_string(Mismatch m);
constexpr Mismatch kAllMismatches[] = {Mismatch::unstructured, Mismatch::general, Mismatch::slow_dynamics,
                                       Mismatch::fast_dynamics, Mismatch::gain};

/// dA_cl = left Delta right.
struct MismatchStructure {
  Matrix left, right;
};
MismatchStructure mismatch_structure(const LoopMatrices& loop, Mismatch m);

struct FrequencyGridOptions {
  int grid_points = 256;       ///< w_i on [0, pi] (A_cl real: the bound is symmetric in w)
  int refine_iterations = 60;  ///< golden-section steps around the grid minimum
};

struct RobustnessBound {
  double rho = 0.0;        ///< min over w
  double frequency = 0.0;  ///< w at the minimum, rad/sample
};

/// 1 / sigma_max(right M(w) left); for the unstructured case sigma_min(A_cl - e^{jw} I) (10.38).
double robustness_margin_at(const Matrix& a_cl, const MismatchStructure& s, double w);
/// sigma_min(A_cl - e^{jw} I).
double unstructured_margin_at(const Matrix& a_cl, double w);
/// rho_rb (10.41): min_w sigma_min(A_cl - e^{jw} I), grid then golden section.
RobustnessBound robustness_bound(const Matrix& a_cl, const FrequencyGridOptions& options = {});
/// Structured rho (10.52) for the structure s.
RobustnessBound robustness_bound(const Matrix& a_cl, const MismatchStructure& s,
                                 const FrequencyGridOptions& options = {});
/// The bound for mismatch m of a loop (unstructured: 10.41).
RobustnessBound robustness_bound(const LoopMatrices& loop, Mismatch m, const FrequencyGridOptions& options = {});

/// Solution X of the discrete Lyapunov equation X = A X A' + W (A stable), by Smith doubling.
/// Throws DesignError when A is not stable.
Matrix discrete_lyapunov(const Matrix& a, const Matrix& w);

/// Noise acting on the loop: a type-I disturbance d(k+1) = d(k) + w(k) on every output (the
/// C = 1 disturbance model the controllers are designed for, 6.3) plus white measurement noise.
struct NoiseModel {
  double disturbance_variance = 1.0;  ///< var w (per output)
  double measurement_variance = 0.1;  ///< var of the measurement noise (per output)
  Validation validate() const;
};

/// Stationary variances per output / input. u itself follows the random-walk disturbance and is
/// not stationary: the input side is du, the quantity the LQG objective (10.16) weighs.
struct LoopVariances {
  Vector var_y;  ///< of the true output C_p x_p + d (without the measurement noise)
  Vector var_du;
  double sum_y() const { return var_y.sum(); }
  double sum_du() const { return var_du.sum(); }
};

/// Exact variances of the closed loop (plant, observer-form controller ss / k_obs / k_first)
/// under the noise, from the Lyapunov equation of the loop relative to its steady state for the
/// current disturbance (needs integral action; DesignError otherwise or when unstable).
LoopVariances closed_loop_variances(const Realization& plant, const DualModelStateSpace& ss, const Matrix& k_obs,
                                    const Matrix& k_first, const NoiseModel& noise);
inline LoopVariances closed_loop_variances(const LoopMatrices& loop, const NoiseModel& noise) {
  return closed_loop_variances(loop.plant, loop.ss, loop.k_obs, loop.k_first, noise);
}

}  // namespace armpc::analysis
