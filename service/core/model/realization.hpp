// State-space realizations of an ARMarkov model.
#pragma once

#include "core/model/armarkov_model.hpp"
#include "core/model/transfer_function.hpp"

namespace armpc {

/// A minimal (controllable and observable) realization x+ = A x + B u, y = C x + D u of the model,
/// with absolute inputs. The exact ARMarkov form of a plant carries mu - 1 extra poles that
/// cancel against zeros (some outside the unit circle); they are uncontrollable in the
/// observer form and removed here, so the closed loop shows only the true dynamics.
struct Realization {
  Matrix a, b, c, d;  ///< d = H_0 (direct feedthrough; zero for a sampled plant)
};
Realization minimal_realization(const ArmarkovModel& model, double tol = 1e-9);

/// Output of a realization over an input sequence (columns are samples), zero initial state:
/// numerically safe for any length, unlike the free run of the non-minimal ARMarkov recursion.
Matrix simulate(const Realization& r, const Matrix& inputs);

/// Markov blocks D, CB, CAB, .. (length blocks).
std::vector<Matrix> markov_blocks(const Realization& r, int length);

/// det(I - A z^-1) = 1 + a_1 z^-1 + .. + a_n z^-n, from the eigenvalues of A.
Polynomial characteristic_polynomial(const Matrix& a);

/// Largest |z| over the roots of p[0] z^n + p[1] z^(n-1) + .. + p[n] (p in z^-1, p[0] != 0): the
/// poles of 1/p; 0 for a constant.
double largest_root_modulus(const Polynomial& p);

/// The realization's transfer matrix G(z) = C (zI - A)^-1 B + D, every channel over the common
/// denominator det(I - A z^-1): its numerator is the first n + 1 terms of det(I - A z^-1) times
/// the impulse response D, CB, CAB, .. (the higher terms vanish by Cayley-Hamilton). So a
/// state-space model (an ERA realization, thesis 9.9) runs as a transfer-function plant and
/// converts exactly to ARMarkov form (2.11-2.18).
TransferMatrix transfer_matrix(const Realization& r);

}  // namespace armpc
