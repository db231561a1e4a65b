// State-space realizations of an ARMarkov model.
#pragma once

#include "core/model/armarkov_model.hpp"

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

}  // namespace armpc
