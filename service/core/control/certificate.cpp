#include "core/control/certificate.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>

namespace armpc {

Matrix closed_loop_matrix(const Realization& p, const DualModelStateSpace& ss, const Matrix& k_obs,
                          const Matrix& k_first) {
  // y = Cp xp; X* = (I - K H) X~ + K Cp xp; du = -Kc X*; u = u_prev + du;
  // xp+ = Ap xp + Bp u; X~+ = Phi X* + theta du = (Phi - theta Kc) X*.
  const Eigen::Index np = p.a.rows(), nx = ss.phi.rows(), nu = ss.nu;
  const Matrix mx = k_obs * p.c;                                          // X* from xp
  const Matrix mt = Matrix::Identity(nx, nx) - k_obs * ss.h;              // X* from X~
  const Matrix closed = ss.phi - ss.theta * k_first;
  Matrix a = Matrix::Zero(np + nx + nu, np + nx + nu);
  a.block(0, 0, np, np) = p.a - p.b * k_first * mx;
  a.block(0, np, np, nx) = -p.b * k_first * mt;
  a.block(0, np + nx, np, nu) = p.b;
  a.block(np, 0, nx, np) = closed * mx;
  a.block(np, np, nx, nx) = closed * mt;
  a.block(np + nx, 0, nu, np) = -k_first * mx;
  a.block(np + nx, np, nu, nx) = -k_first * mt;
  a.block(np + nx, np + nx, nu, nu).setIdentity();
  return a;
}

NormSet induced_norms(const Matrix& a) {
  NormSet n;
  n.one = a.cwiseAbs().colwise().sum().maxCoeff();
  n.inf = a.cwiseAbs().rowwise().sum().maxCoeff();
  n.two = Eigen::JacobiSVD<Matrix>(a).singularValues()(0);
  return n;
}

double spectral_radius(const Matrix& a) { return a.eigenvalues().cwiseAbs().maxCoeff(); }

namespace {
// Solve A' P A - P = -W by fixed-point doubling (A stable): P = sum (A')^k W A^k.
Matrix discrete_lyapunov(const Matrix& a, const Matrix& w) {
  Matrix p = w, ak = a;
  for (int i = 0; i < 60; ++i) {
    const Matrix next = p + ak.transpose() * p * ak;
    ak = ak * ak;
    const double change = (next - p).cwiseAbs().maxCoeff();
    p = next;
    if (change < 1e-14 * p.cwiseAbs().maxCoeff() || !p.allFinite()) break;
  }
  return p;
}
double weighted_two_norm(const Matrix& a, const Eigen::LLT<Matrix>& p_llt) {
  // ||L' A L^-T||_2 with P = L L'.
  const Matrix l = p_llt.matrixL();
  const Matrix lt_a = l.transpose() * a;
  const Matrix m = l.transpose().triangularView<Eigen::Upper>().solve<Eigen::OnTheRight>(lt_a);
  return Eigen::JacobiSVD<Matrix>(m).singularValues()(0);
}
}  // namespace

AlphaCertificate certify_alpha_pair(const Matrix& a0, const Matrix& a1, int grid_points) {
  AlphaCertificate c;
  c.norms0 = induced_norms(a0);
  c.norms1 = induced_norms(a1);
  c.radius0 = spectral_radius(a0);
  c.radius1 = spectral_radius(a1);
  const std::pair<const char*, std::pair<double, double>> plain[] = {
      {"1", {c.norms0.one, c.norms1.one}}, {"2", {c.norms0.two, c.norms1.two}}, {"inf", {c.norms0.inf, c.norms1.inf}}};
  for (const auto& [name, v] : plain)
    if (v.first < 1.0 && v.second < 1.0) {
      c.certified_plain = true;
      c.plain_norm = name;
      break;
    }
  if (c.radius0 < 1.0 && c.radius1 < 1.0) {
    // Candidate weights: Lyapunov matrices of each vertex, of the midpoint, and their sum.
    const Eigen::Index n = a0.rows();
    const Matrix eye = Matrix::Identity(n, n);
    std::vector<Matrix> candidates;
    const Matrix p0 = discrete_lyapunov(a0, eye), p1 = discrete_lyapunov(a1, eye);
    candidates.push_back(p0 + p1);
    candidates.push_back(discrete_lyapunov(0.5 * (a0 + a1), eye));
    candidates.push_back(p0);
    candidates.push_back(p1);
    double best = INFINITY;
    for (const Matrix& p : candidates) {
      if (!p.allFinite()) continue;
      const Eigen::LLT<Matrix> llt(0.5 * (p + p.transpose()));
      if (llt.info() != Eigen::Success) continue;
      const double w0 = weighted_two_norm(a0, llt), w1 = weighted_two_norm(a1, llt);
      if (std::max(w0, w1) < best) {
        best = std::max(w0, w1);
        c.weighted_norm0 = w0;
        c.weighted_norm1 = w1;
      }
    }
    c.certified_weighted = best < 1.0;
  }
  for (int i = 0; i < grid_points; ++i) {
    const double alpha = grid_points > 1 ? double(i) / double(grid_points - 1) : 0.0;
    c.alpha_grid.push_back(alpha);
    c.radius_grid.push_back(spectral_radius((1.0 - alpha) * a0 + alpha * a1));
  }
  return c;
}

AlphaCertificate certify_alpha_pair(const ArmarkovModel& model, const ControllerDesign& c0,
                                    const ControllerDesign& c1, int grid_points) {
  const DualModelStateSpace ss = dual_model_state_space(model);
  const Matrix k_obs = deadbeat_observer_gain(model, ss);
  const Realization p = minimal_realization(model);
  const Matrix k0 = state_feedback(c0, ss).k_state.topRows(ss.nu);
  const Matrix k1 = state_feedback(c1, ss).k_state.topRows(ss.nu);
  return certify_alpha_pair(closed_loop_matrix(p, ss, k_obs, k0), closed_loop_matrix(p, ss, k_obs, k1), grid_points);
}

}  // namespace armpc
