#include "core/ident/era.hpp"

#include <cmath>

namespace armpc::ident {

Validation EraOptions::validate() const {
  if (block_rows < 0 || block_cols < 0)
    return std::string("era: block_rows and block_cols must be >= 0 (0 = automatic)");
  if (order < 0) return std::string("era: order must be >= 0 (0 = by singular-value share)");
  if (!(singular_value_share > 0.0 && singular_value_share <= 1.0))
    return std::string("era: singular_value_share (eta) must lie in (0, 1]");
  if (!(zero_tolerance > 0.0 && zero_tolerance < 1.0)) return std::string("era: zero_tolerance must lie in (0, 1)");
  return std::nullopt;
}

std::vector<Matrix> StateSpaceRealization::markov_blocks(int length) const {
  return armpc::markov_blocks(system(), length);
}

StateSpaceRealization era_realization(const std::vector<Matrix>& blocks, const EraOptions& options) {
  if (auto e = options.validate()) throw DesignError(*e);
  if (blocks.empty()) throw DesignError("era: no Markov blocks given");
  const Eigen::Index ny = blocks[0].rows(), nu = blocks[0].cols();
  if (ny < 1 || nu < 1) throw DesignError("era: Markov blocks must be at least 1x1");
  for (std::size_t j = 0; j < blocks.size(); ++j) {
    if (blocks[j].rows() != ny || blocks[j].cols() != nu)
      throw DesignError("era: Markov block h_" + std::to_string(j) + " is not " + std::to_string(ny) + "x" +
                        std::to_string(nu));
    if (!blocks[j].allFinite())
      throw DesignError("era: Markov block h_" + std::to_string(j) + " has a non-finite entry");
  }
  const int L = static_cast<int>(blocks.size());
  if (L < 3) throw DesignError("era: at least 3 Markov blocks (h_0, h_1, h_2) are needed, got " + std::to_string(L));
  // r + s <= L - 3 (H_{r,s,2} uses h_{r+s+2}).
  const int budget = L - 3;
  int r = options.block_rows > 0 ? options.block_rows - 1 : -1;
  int s = options.block_cols > 0 ? options.block_cols - 1 : -1;
  if (r < 0 && s < 0) {
    r = budget / 2;
    s = budget - r;
  } else if (r < 0) {
    r = budget - s;
  } else if (s < 0) {
    s = budget - r;
  }
  if (r < 0 || s < 0 || r + s > budget)
    throw DesignError("era: " + std::to_string(L) + " Markov blocks support block_rows + block_cols <= " +
                      std::to_string(L - 1) + " (h_1 .. h_{r+s+2} are needed)");
  const Eigen::Index hr = (r + 1) * ny, hc = (s + 1) * nu;
  Matrix h1(hr, hc), h2(hr, hc);
  for (int a = 0; a <= r; ++a)
    for (int b = 0; b <= s; ++b) {
      h1.block(a * ny, b * nu, ny, nu) = blocks[static_cast<std::size_t>(1 + a + b)];  // (9.5), j = 1
      h2.block(a * ny, b * nu, ny, nu) = blocks[static_cast<std::size_t>(2 + a + b)];  // j = 2
    }
  Eigen::JacobiSVD<Matrix> svd(h1, Eigen::ComputeThinU | Eigen::ComputeThinV);
  StateSpaceRealization out;
  out.singular_values = svd.singularValues();
  out.block_rows = r + 1;
  out.block_cols = s + 1;
  const Vector& sv = out.singular_values;
  if (sv.size() == 0 || !(sv(0) > 0.0))
    throw DesignError("era: the Hankel matrix is zero (all Markov blocks h_1.. vanish)");
  int numerical_rank = 0;
  for (Eigen::Index i = 0; i < sv.size(); ++i)
    if (sv(i) > options.zero_tolerance * sv(0)) ++numerical_rank;
  const double total = sv.sum();
  int order = options.order;
  if (order == 0) {
    // (9.10): the smallest n with (sigma_1 + .. + sigma_n) / sum sigma >= eta.
    double acc = 0.0;
    order = static_cast<int>(sv.size());
    for (Eigen::Index i = 0; i < sv.size(); ++i) {
      acc += sv(i);
      if (acc >= options.singular_value_share * total * (1.0 - 1e-14)) {
        order = static_cast<int>(i + 1);
        break;
      }
    }
    order = std::min(order, numerical_rank);
  } else if (order > numerical_rank) {
    throw DesignError("era: order " + std::to_string(order) + " exceeds the numerical rank " +
                      std::to_string(numerical_rank) + " of the " + std::to_string(hr) + "x" + std::to_string(hc) +
                      " Hankel matrix (more Markov blocks or a lower order are needed)");
  }
  out.order = order;
  out.share = sv.head(order).sum() / total;
  const Matrix rn = svd.matrixU().leftCols(order);
  const Matrix sn = svd.matrixV().leftCols(order);
  const Vector sq = sv.head(order).cwiseSqrt();
  const Vector isq = sq.cwiseInverse();
  out.A = isq.asDiagonal() * (rn.transpose() * h2 * sn) * isq.asDiagonal();  // (9.9)
  const Matrix b_all = sq.asDiagonal() * sn.transpose();
  out.B = b_all.leftCols(nu);
  const Matrix c_all = rn * sq.asDiagonal();
  out.C = c_all.topRows(ny);
  out.D = blocks[0];
  return out;
}

}  // namespace armpc::ident
