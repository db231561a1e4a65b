// The part of a family of closed loops that the blend actually moves. The vertices differ by
// D_i = A_i - A_0 = G (K_i - K_0) H, of rank at most nu: the modes that D cannot reach (not in
// the controllable subspace of (A_0, range D)) or cannot see (unobservable through the row space
// of D) are the same for every blend. In the orthogonal basis T = [fixed top | varying | fixed
// bottom] every A_i is block upper triangular,
//   T' A_i T = [[A_top, *, *], [0, V_i, *], [0, 0, A_bottom]],
// so a blend's eigenvalues are those of the fixed blocks and of the blended V_i. The ARM-MPC
// loops' deadbeat observer errors and shift registers are such fixed modes (the SISO thesis loop
// keeps about half its states, the 2x2 Wood-Berry loop a small part of them).
#pragma once

#include "core/common.hpp"

namespace armpc {

struct BlendReduction {
  Matrix basis;  ///< T, orthogonal
  Eigen::Index top = 0, varying_size = 0, bottom = 0;
  std::vector<Matrix> varying;  ///< V_i, one per vertex
  Matrix fixed_top, fixed_bottom;
};

BlendReduction reduce_blend(const std::vector<Matrix>& vertices);

}  // namespace armpc
