// Eigensystem Realization Algorithm (thesis 9.2, Juang and Pappa): a classical state-space
// model (A, B, C, D) from Markov blocks h_0, h_1, .. (ny x nu each; h_0 = D).
//
//   H_{r,s,j} = [h_{j+a+b}]_{a=0..r, b=0..s}                 block Hankel matrix (9.5)
//   H_{r,s,1} = R Sigma S'                                     SVD (9.7)
//   A = Sigma_n^-1/2 R_n' H_{r,s,2} S_n Sigma_n^-1/2,  B = Sigma_n^1/2 S_n' E_m,
//   C = E_l' R_n Sigma_n^1/2,  D = h_0                        (9.9)
//
// The order n is the smallest whose share of the singular values reaches eta (9.10), unless
// fixed. H_{r,s,2} needs h_1 .. h_{r+s+2}: with L blocks, r + s <= L - 3; for a minimal
// realization of order n, r, s >= n - 1, so mu >= 2n + 1 Markov blocks (9.2.1).
#pragma once

#include "core/common.hpp"
#include "core/model/realization.hpp"

namespace armpc::ident {

struct EraOptions {
  int block_rows = 0;  ///< r + 1 block rows of the Hankel matrix; 0: as many as the data allow (balanced)
  int block_cols = 0;  ///< s + 1 block columns; 0: as many as the data allow
  int order = 0;       ///< state dimension; 0: chosen by the singular-value share
  double singular_value_share = 0.99;  ///< eta of (9.10) as a fraction in (0, 1]
  /// Singular values below this fraction of sigma_1 are numerically zero and never kept.
  double zero_tolerance = 1e-12;

  Validation validate() const;
};

struct StateSpaceRealization {
  Matrix A, B, C, D;
  Vector singular_values;  ///< of H_{r,s,1}, descending
  int order = 0;
  double share = 0.0;  ///< eta reached by the chosen order (fraction)
  int block_rows = 0, block_cols = 0;

  /// Markov blocks D, CB, CAB, .. (length blocks).
  std::vector<Matrix> markov_blocks(int length) const;
  /// The system alone (A, B, C, D), as the model and simulation code take it.
  Realization system() const { return {A, B, C, D}; }
};

/// Throws DesignError when the blocks are empty, of unequal sizes, non-finite, too few for the
/// requested Hankel size, all zero, or the fixed order exceeds the numerical rank.
StateSpaceRealization era_realization(const std::vector<Matrix>& markov_blocks, const EraOptions& options = {});

}  // namespace armpc::ident
