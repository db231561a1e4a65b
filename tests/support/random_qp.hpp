// Random hard-constrained move problems (rate and absolute limits, no soft rows) for the
// move-problem tests: one builder, with the shape of each family as data, so that every test
// draws its problems the same way from a seeded generator. Includes nothing of service/core.
#pragma once

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

namespace armpc::test {

// The hard limits of the move problem, per input.
struct HardLimits {
  Eigen::VectorXd du_min, du_max, u_min, u_max;
};

struct RandomHardQp {
  int nu = 1, M = 1;
  Eigen::MatrixXd P;
  Eigen::VectorXd q, u_prev;
  HardLimits lim;
  int n() const { return nu * M; }
};

// B B' + 0.2 I with B standard normal: well away from singular.
inline Eigen::MatrixXd random_spd(std::mt19937& rng, int n) {
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::MatrixXd B(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) B(i, j) = g(rng);
  Eigen::MatrixXd P = B * B.transpose() + 0.2 * Eigen::MatrixXd::Identity(n, n);
  return 0.5 * (P + P.transpose());
}

// An MPC-like Hessian: G'G + lambda I with G the lower block-triangular matrix of a random
// stable step response (nu inputs feeding nu outputs), plus random coupling.
inline Eigen::MatrixXd mpc_hessian(std::mt19937& rng, int nu, int M) {
  std::normal_distribution<double> N(0.0, 1.0);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  const int n = nu * M, rows = nu * (M + 5);
  Eigen::MatrixXd gains(nu, nu);
  for (int a = 0; a < nu; ++a)
    for (int b = 0; b < nu; ++b) gains(a, b) = (a == b ? 1.0 : 0.4) * N(rng);
  const double pole = 0.5 + 0.45 * U(rng);
  Eigen::MatrixXd G = Eigen::MatrixXd::Zero(rows, n);
  for (int t = 0; t < M + 5; ++t)
    for (int j = 0; j <= std::min(t, M - 1); ++j)
      G.block(t * nu, j * nu, nu, nu) = (1.0 - std::pow(pole, t - j + 1)) * gains;
  return G.transpose() * G + (0.05 + U(rng)) * Eigen::MatrixXd::Identity(n, n);
}

// How a family of problems is drawn. A share of zero draws nothing for that choice, so a
// family's random stream is exactly its own.
struct RandomHardQpShape {
  bool mix_mpc_hessian = false;      // one draw: random_spd or mpc_hessian, half each
  double small_optimum_share = 0.0;  // one draw: the unconstrained optimum scaled small_scale
  double small_scale = 0.05;
  double optimum_scale = 1.0;               // unconstrained optimum x* = optimum_scale N(0, I)
  double rate_unbounded_share = 0.0;        // each rate limit: +-inf with this probability, else
  double rate_base = 0.2, rate_span = 1.0;  // |du limit| = base + span U(0, 1)
  double box_unbounded_share = 0.0;         // each absolute limit: +-inf, else u_prev -+ distance,
  double box_base = 0.3, box_span = 2.0;    // distance = base + span U(0, 1)
};

// q = -P x* (x* the unconstrained optimum), u_prev uniform in [-1, 1], the limits as shaped.
inline RandomHardQp random_hard_qp(std::mt19937& rng, int nu, int M, const RandomHardQpShape& shape) {
  std::uniform_real_distribution<double> U(0.0, 1.0);
  std::normal_distribution<double> N(0.0, 1.0);
  RandomHardQp p;
  p.nu = nu;
  p.M = M;
  const int n = p.n();
  const bool spd = !shape.mix_mpc_hessian || U(rng) < 0.5;
  p.P = spd ? random_spd(rng, n) : mpc_hessian(rng, nu, M);
  const bool small = shape.small_optimum_share > 0.0 && U(rng) < shape.small_optimum_share;
  const double scale = small ? shape.small_scale : shape.optimum_scale;
  Eigen::VectorXd x_star(n);
  for (int t = 0; t < n; ++t) x_star[t] = scale * N(rng);
  p.q = -p.P * x_star;
  const auto distance = [&](double unbounded_share, double base, double span) {
    if (unbounded_share > 0.0 && U(rng) < unbounded_share) return std::numeric_limits<double>::infinity();
    return base + span * U(rng);
  };
  p.u_prev.resize(nu);
  p.lim.du_min.resize(nu);
  p.lim.du_max.resize(nu);
  p.lim.u_min.resize(nu);
  p.lim.u_max.resize(nu);
  for (int i = 0; i < nu; ++i) {
    p.u_prev[i] = 2.0 * U(rng) - 1.0;
    p.lim.du_min[i] = -distance(shape.rate_unbounded_share, shape.rate_base, shape.rate_span);
    p.lim.du_max[i] = distance(shape.rate_unbounded_share, shape.rate_base, shape.rate_span);
    p.lim.u_min[i] = p.u_prev[i] - distance(shape.box_unbounded_share, shape.box_base, shape.box_span);
    p.lim.u_max[i] = p.u_prev[i] + distance(shape.box_unbounded_share, shape.box_base, shape.box_span);
  }
  return p;
}

}  // namespace armpc::test
