// Shared helpers of the identification tests: plants simulated through their transfer
// functions (never through the ARMarkov recursion, see model tests), PRBS inputs, noise filters.
#pragma once

#include <random>
#include <vector>

#include "core/common.hpp"
#include "core/model/transfer_function.hpp"

namespace ident_test {

using armpc::Matrix;
using armpc::Polynomial;
using armpc::Vector;

/// y = num(z^-1) / den(z^-1) x, zero initial conditions (den[0] = 1).
inline Vector filter(const Polynomial& num, const Polynomial& den, const Vector& x) {
  Vector y = Vector::Zero(x.size());
  for (Eigen::Index k = 0; k < x.size(); ++k) {
    double v = 0.0;
    for (std::size_t j = 0; j < num.size() && static_cast<Eigen::Index>(j) <= k; ++j)
      v += num[j] * x(k - static_cast<Eigen::Index>(j));
    for (std::size_t j = 1; j < den.size() && static_cast<Eigen::Index>(j) <= k; ++j)
      v -= den[j] * y(k - static_cast<Eigen::Index>(j));
    y(k) = v / den[0];
  }
  return y;
}

/// Outputs of a transfer matrix driven by U (nu x N), channel by channel.
inline Matrix simulate(const armpc::TransferMatrix& tm, const Matrix& u) {
  Matrix y = Matrix::Zero(tm.ny, u.cols());
  for (int i = 0; i < tm.ny; ++i)
    for (int j = 0; j < tm.nu; ++j) {
      const auto& g = tm.channel(i, j);
      y.row(i) += filter(g.delayed_numerator(), g.denominator, u.row(j).transpose()).transpose();
    }
  return y;
}

/// Random binary +-amplitude sequence (white PRBS), rows independent.
inline Matrix prbs(int rows, Eigen::Index n, unsigned seed, double amplitude = 1.0) {
  std::mt19937 gen(seed);
  std::bernoulli_distribution coin(0.5);
  Matrix u(rows, n);
  for (Eigen::Index k = 0; k < n; ++k)
    for (int i = 0; i < rows; ++i) u(i, k) = coin(gen) ? amplitude : -amplitude;
  return u;
}

// A 2x2 plant whose rows have the same order (2) and different denominators (McMillan degree
// 4), so the shared MIMO regressor at n = 2 has full rank for noise-free data.
inline armpc::TransferMatrix full_rank_2x2() {
  armpc::TransferMatrix tm{2, 2, {}};
  tm.channels = {{{0.0, 0.5, 0.2}, {1.0, -1.1, 0.24}, 0},
                 {{0.0, -0.3, 0.1}, {1.0, -1.1, 0.24}, 0},
                 {{0.0, 0.2, 0.1}, {1.0, -1.2, 0.4}, 0},
                 {{0.0, 0.6, -0.2}, {1.0, -1.2, 0.4}, 0}};
  return tm;
}

inline Matrix white_noise(int rows, Eigen::Index n, unsigned seed, double sigma) {
  std::mt19937 gen(seed);
  std::normal_distribution<double> nd(0.0, sigma);
  Matrix e(rows, n);
  for (Eigen::Index k = 0; k < n; ++k)
    for (int i = 0; i < rows; ++i) e(i, k) = nd(gen);
  return e;
}

/// The thesis plant (2.38) as printed.
inline armpc::DiscreteTransferFunction thesis_plant_2_38() {
  return {{0.0, 0.0077, 0.0212, 0.0036}, {1.0, -1.9031, 1.1514, -0.2158}, 0};
}

/// The thesis 2x2 plant (2.40).
inline armpc::TransferMatrix thesis_plant_2_40() {
  armpc::TransferMatrix tm{2, 2, {}};
  tm.channels = {{{0.0, 0.1091, 0.07}, {1.0, -1.0844, 0.2636}, 0},
                 {{0.0, 0.0406, -0.0113, 0.0009}, {1.0, -0.6495, 0.0482}, 0},
                 {{0.0, 0.0406, -0.0299, -0.0047}, {1.0, -0.7849, 0.7902}, 0},
                 {{0.0, 0.0, 0.0077, 0.0212, 0.0036}, {1.0, -1.9031, 1.1514, -0.2158}, 0}};
  return tm;
}

}  // namespace ident_test
