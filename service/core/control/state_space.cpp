#include "core/control/state_space.hpp"

#include <cmath>

namespace armpc {

DualModelStateSpace dual_model_state_space(const ArmarkovModel& model) {
  DualModelStateSpace ss;
  ss.ny = model.ny();
  ss.nu = model.nu();
  const int ny = ss.ny, nu = ss.nu, d = model.mu() + model.n();
  ss.blocks = d;
  ss.phi = Matrix::Zero(d * ny, d * ny);
  for (int i = 0; i + 1 < d; ++i) ss.phi.block(i * ny, (i + 1) * ny, ny, ny).setIdentity();
  // Last row: y(k+d|k) = y(k+d-1|k) - sum_j A_j (y(k+d-lag_j|k) - y(k+d-lag_j-1|k)); the input
  // terms of the increment are all future (zero) at this index.
  auto last = [&](int col) { return ss.phi.block((d - 1) * ny, col * ny, ny, ny); };
  last(d - 1) += Matrix::Identity(ny, ny);
  for (int j = 1; j <= model.n(); ++j) {
    const int idx = d - model.output_lag(j);  // 1..n
    last(idx) -= model.ar_blocks[static_cast<std::size_t>(j - 1)];
    last(idx - 1) += model.ar_blocks[static_cast<std::size_t>(j - 1)];
  }
  const auto s = step_response(model, d + 1);
  ss.theta = Matrix::Zero(d * ny, nu);
  for (int i = 0; i < d; ++i) ss.theta.block(i * ny, 0, ny, nu) = s[static_cast<std::size_t>(i + 1)];
  ss.h = Matrix::Zero(ny, d * ny);
  ss.h.leftCols(ny).setIdentity();
  // Steady state from the tail of the trajectory (same closed form as the input-output predictor):
  // y(inf) = X_{d-1} + (I + sum A)^-1 (-sum_j A_j (X_{d-1} - X_{d-1-lag_j})).
  Matrix a1 = Matrix::Identity(ny, ny);
  for (const auto& a : model.ar_blocks) a1 += a;
  Matrix tail = Matrix::Zero(ny, d * ny);
  for (int j = 1; j <= model.n(); ++j) {
    const Matrix& a = model.ar_blocks[static_cast<std::size_t>(j - 1)];
    tail.block(0, (d - 1) * ny, ny, ny) -= a;
    tail.block(0, (d - 1 - model.output_lag(j)) * ny, ny, ny) += a;
  }
  ss.steady_row = Matrix::Zero(ny, d * ny);
  ss.steady_row.block(0, (d - 1) * ny, ny, ny).setIdentity();
  if (model.n() > 0 && !has_singular_steady_state(model)) ss.steady_row += a1.partialPivLu().solve(tail);
  return ss;
}

Matrix DualModelStateSpace::free_map(int n2) const {
  Matrix map(n2 * ny, phi.cols());
  Matrix p = phi;
  for (int i = 0; i < n2; ++i) {
    map.block(i * ny, 0, ny, phi.cols()) = h * p;
    p = phi * p;
  }
  return map;
}

Matrix deadbeat_observer_gain(const ArmarkovModel& model, const DualModelStateSpace& ss) {
  const int ny = ss.ny, d = ss.blocks;
  // Gamma: impulse response of A(z^-1)^-1, A = I + sum A_j z^-lag_j.
  std::vector<Matrix> gamma(static_cast<std::size_t>(d), Matrix::Zero(ny, ny));
  gamma[0].setIdentity();
  for (int t = 1; t < d; ++t)
    for (int j = 1; j <= model.n(); ++j) {
      const int lag = model.output_lag(j);
      if (t - lag >= 0)
        gamma[static_cast<std::size_t>(t)] -=
            model.ar_blocks[static_cast<std::size_t>(j - 1)] * gamma[static_cast<std::size_t>(t - lag)];
    }
  Matrix k = Matrix::Zero(d * ny, ny);
  Matrix sum = Matrix::Zero(ny, ny);
  for (int i = 0; i < d; ++i) {
    sum += gamma[static_cast<std::size_t>(i)];
    k.block(i * ny, 0, ny, ny) = sum;
  }
  return k;
}

double filter_riccati_residual(const Matrix& a, const Matrix& c, const Matrix& q, const Matrix& r, const Matrix& p) {
  const Matrix s = c * p * c.transpose() + r;
  const Matrix apc = a * p * c.transpose();
  const Matrix res = a * p * a.transpose() - apc * s.ldlt().solve(apc.transpose()) + q - p;
  return res.cwiseAbs().maxCoeff();
}

RiccatiSolution solve_filter_riccati(const Matrix& a, const Matrix& c, const Matrix& q, const Matrix& r,
                                     int max_iterations, double tol) {
  // Structured doubling (SDA) on the dual (control) Riccati equation with A' and C':
  // A_{k+1} = A_k (I + G_k H_k)^-1 A_k, G_{k+1} = G_k + A_k (I + G_k H_k)^-1 G_k A_k',
  // H_{k+1} = H_k + A_k' H_k (I + G_k H_k)^-1 A_k, with A_0 = A', G_0 = C' R^-1 C, H_0 = Q;
  // H_k converges to P.
  const Eigen::Index n = a.rows();
  Matrix ak = a.transpose();
  Matrix gk = c.transpose() * r.ldlt().solve(c);
  Matrix hk = q;
  RiccatiSolution sol;
  const Matrix eye = Matrix::Identity(n, n);
  for (int it = 1; it <= max_iterations; ++it) {
    const Eigen::PartialPivLU<Matrix> w(eye + gk * hk);
    const Matrix w_a = w.solve(ak);
    const Matrix w_g = w.solve(gk);
    const Matrix h_next = hk + ak.transpose() * hk * w_a;
    const Matrix g_next = gk + ak * w_g * ak.transpose();
    const Matrix a_next = ak * w_a;
    const double change = (h_next - hk).cwiseAbs().maxCoeff() / std::max(1.0, h_next.cwiseAbs().maxCoeff());
    hk = 0.5 * (h_next + h_next.transpose());
    gk = 0.5 * (g_next + g_next.transpose());
    ak = a_next;
    sol.iterations = it;
    if (!hk.allFinite()) break;
    if (change < tol) {
      sol.converged = true;
      break;
    }
  }
  sol.p = hk;
  sol.residual = hk.allFinite() ? filter_riccati_residual(a, c, q, r, hk) : INFINITY;
  return sol;
}

Matrix kalman_observer_gain(const DualModelStateSpace& ss, const Matrix& r1, const Matrix& r2) {
  const RiccatiSolution sol = solve_filter_riccati(ss.phi, ss.h, r1, r2);
  if (!sol.converged || !(sol.residual < 1e-6))
    throw DesignError("Kalman observer: Riccati iteration did not converge (residual " + std::to_string(sol.residual) +
                      "); check that the disturbance covariance R1 excites the integrating mode");
  const Matrix s = ss.h * sol.p * ss.h.transpose() + r2;
  return s.ldlt().solve(ss.h * sol.p).transpose();  // P H' S^-1 (S symmetric)
}

StateFeedback state_feedback(const ControllerDesign& design, const DualModelStateSpace& ss) {
  // dU = K_e (R - F X) + K_inf (r - L X), R = [r; r; ...].
  StateFeedback fb;
  const Matrix f = ss.free_map(design.n2());
  fb.k_state = design.gain_error() * f + design.gain_steady_state() * ss.steady_row;
  Matrix stack = Matrix::Zero(design.n2() * ss.ny, ss.ny);
  for (int i = 0; i < design.n2(); ++i) stack.block(i * ss.ny, 0, ss.ny, ss.ny).setIdentity();
  fb.k_ref = design.gain_error() * stack + design.gain_steady_state();
  return fb;
}

StateSpaceController::StateSpaceController(const ControllerDesign& design, const DualModelStateSpace& ss,
                                           Matrix observer_gain)
    : ss_(&ss), fb_(state_feedback(design, ss)), k_obs_(std::move(observer_gain)) {
  x_prior_ = Vector::Zero(ss.phi.rows());
  x_post_ = x_prior_;
  moves_ = Vector::Zero(design.moves_size());
  du_ = Vector::Zero(ss.nu);
  innovation_ = Vector::Zero(ss.ny);
}

void StateSpaceController::reset(const Vector& y0) {
  x_prior_ = y0.replicate(ss_->blocks, 1);
  x_post_ = x_prior_;
}

const Vector& StateSpaceController::step(const Vector& y, const Vector& r) {
  // Measurement update (8.39), control (8.43), time update with the applied move (8.30).
  x_post_ = x_prior_;
  innovation_ = y;
  innovation_.noalias() -= ss_->h * x_prior_;
  x_post_.noalias() += k_obs_ * innovation_;
  moves_.noalias() = fb_.k_ref * r;
  moves_.noalias() -= fb_.k_state * x_post_;
  du_ = moves_.head(ss_->nu);
  x_prior_.noalias() = ss_->phi * x_post_;
  x_prior_.noalias() += ss_->theta * du_;
  return du_;
}

}  // namespace armpc
