// The exact frozen-alpha test of a blended loop A(alpha) = A0 + alpha (A1 - A0), alpha in [0, 1].
// The eigenvalues move continuously with alpha, so the spectral radius can reach 1 only where an
// eigenvalue lies on the unit circle: at 1 (det(A(alpha) - I) = 0), at -1 (det(A(alpha) + I) = 0)
// or as a complex pair e^(+-j theta), whose product is 1, so det(A(alpha) (.) A(alpha) - I) = 0
// with (.) the bialternate product (the second compound: eigenvalues lambda_i lambda_j, i < j).
// The first two are generalized eigenproblems, the third a quadratic one (A(alpha) (.) A(alpha)
// is quadratic in alpha), linearized to a generalized eigenproblem of twice its size. Their real
// roots in [0, 1], checked against the eigenvalues of A(alpha) there, are every crossing: no
// grid, and the answer is necessary and sufficient for every constant alpha.
// Two controllers of one loop share the plant and the predictor, so D = A1 - A0 = G E has rank
// r <= nu. Then the same roots come from a pencil of size 2 (v r + r(r-1)/2) instead of v(v-1)
// (v moved states): det(A(alpha) (.) A(alpha) - I) = det(M0) det(I + alpha P1 + alpha^2 P2),
// with P1, P2 the restriction of M0^-1 = (A0 (.) A0 - I)^-1 to the range of the rank-r terms
// (Sylvester's determinant identity, M0 applied by Stein equations A0 X A0' - X = C), and
// det(A(alpha) -+ I) = det(A0 -+ I) det(I_r + alpha E (A0 -+ I)^-1 G).
#pragma once

#include <array>

#include "core/common.hpp"

namespace armpc {

/// Which pencil finds the complex-pair crossings (automatic: the smaller one).
enum class SegmentMethod { automatic, bialternate, low_rank };
const char* to_string(SegmentMethod method);

struct SegmentStability {
  /// Every constant alpha in [0, 1] gives a spectral radius below 1.
  bool stable = false;
  /// When not stable: the smallest alpha in [0, 1] with an eigenvalue on or outside the circle.
  double unstable_from = 0.0;
  /// Every alpha in [0, 1] where an eigenvalue of A(alpha) is on the unit circle, ascending.
  std::vector<double> crossings;
  SegmentMethod method = SegmentMethod::automatic;  ///< the pencil used (never automatic once run)
  Eigen::Index varying_states = 0;                  ///< v: states the blend moves (blend_reduction)
  Eigen::Index change_rank = 0;                     ///< r: numerical rank of A1 - A0 on those states
  Eigen::Index pencil_size = 0;                     ///< size of the complex-pair pencil solved
};

/// Largest complex-pair pencil solved at start-up (the bialternate one of 32 moved states).
constexpr Eigen::Index kMaxSegmentPencil = 992;

SegmentStability frozen_segment_test(const Matrix& a0, const Matrix& a1,
                                     SegmentMethod method = SegmentMethod::automatic);

/// Bialternate product F (.) G on the antisymmetric basis e_p ^ e_q (p > q), size n(n-1)/2;
/// A (.) A has the eigenvalues lambda_i lambda_j (i < j) of A.
Matrix bialternate_product(const Matrix& f, const Matrix& g);

/// The triangle conv{A0, A1, A2} of a three-controller tuning surface (11.8): the exact segment
/// test on its three edges, then the spectral radius on a barycentric grid of step 1/grid_step
/// inside (a check, not a proof, for the interior).
struct TriangleStability {
  bool edges_stable = false, interior_stable = false;
  std::array<SegmentStability, 3> edges;  ///< (A0, A1), (A0, A2), (A1, A2)
  int interior_points = 0;
  double max_interior_radius = 0.0;
  bool stable() const { return edges_stable && interior_stable; }
};
TriangleStability frozen_triangle_test(const Matrix& a0, const Matrix& a1, const Matrix& a2, int grid_step = 40);

}  // namespace armpc
