#include "core/analysis/lqg_benchmark.hpp"

#include <algorithm>
#include <cmath>

namespace armpc::analysis {

DualModelStateSpace incremental_model(const Realization& m) {
  const Eigen::Index n = m.a.rows(), ny = m.c.rows(), nu = m.b.cols();
  DualModelStateSpace s;
  s.ny = static_cast<int>(ny);
  s.nu = static_cast<int>(nu);
  s.blocks = 0;
  s.phi = Matrix::Zero(n + ny, n + ny);
  s.phi.topLeftCorner(n, n) = m.a;
  s.phi.bottomLeftCorner(ny, n) = m.c * m.a;
  s.phi.bottomRightCorner(ny, ny).setIdentity();
  s.theta.resize(n + ny, nu);
  s.theta << m.b, m.c * m.b;
  s.h = Matrix::Zero(ny, n + ny);
  s.h.rightCols(ny).setIdentity();
  return s;
}

double control_riccati_residual(const Matrix& phi, const Matrix& theta, const Matrix& q, const Matrix& r,
                                const Matrix& p) {
  const Matrix tp = theta.transpose() * p;
  const Matrix s = tp * theta + r;
  const Matrix res = phi.transpose() * p * phi - (tp * phi).transpose() * s.ldlt().solve(tp * phi) + q - p;
  return res.cwiseAbs().maxCoeff();
}

LqgDesign lqg_design(const Realization& model, const Vector& q, double lambda, const NoiseModel& noise) {
  if (auto v = noise.validate()) throw DesignError(*v);
  if (!(lambda > 0.0)) throw DesignError("LQG: the input weight lambda must be > 0");
  if (!(noise.measurement_variance > 0.0)) throw DesignError("LQG: the Kalman filter needs measurement_variance > 0");
  LqgDesign d;
  d.weight = lambda;
  d.model = incremental_model(model);
  const DualModelStateSpace& s = d.model;
  const Eigen::Index nx = s.phi.rows();
  const Matrix qx = s.h.transpose() * q.asDiagonal() * s.h;
  const Matrix r = lambda * Matrix::Identity(s.nu, s.nu);
  // Control Riccati equation by duality with the filter form (10.19).
  d.control = solve_filter_riccati(s.phi.transpose(), s.theta.transpose(), qx, r);
  if (!d.control.converged) throw DesignError("LQG: the control Riccati iteration did not converge");
  const Matrix& pc = d.control.p;
  d.k_control = (s.theta.transpose() * pc * s.theta + r).ldlt().solve(s.theta.transpose() * pc * s.phi);
  d.control_residual = control_riccati_residual(s.phi, s.theta, qx, r, pc);
  // Filter Riccati equation: process noise [0; I] w, measurement noise v.
  Matrix g = Matrix::Zero(nx, s.ny);
  g.bottomRows(s.ny).setIdentity();
  const Matrix r1 = noise.disturbance_variance * g * g.transpose();
  const Matrix r2 = noise.measurement_variance * Matrix::Identity(s.ny, s.ny);
  d.filter = solve_filter_riccati(s.phi, s.h, r1, r2);
  if (!d.filter.converged) throw DesignError("LQG: the filter Riccati iteration did not converge");
  const Matrix& pf = d.filter.p;
  d.k_filter = (s.h * pf * s.h.transpose() + r2).ldlt().solve(s.h * pf).transpose();  // P H' (H P H' + R2)^-1
  return d;
}

LqgCurve lqg_tradeoff_curve(const Realization& model, const Realization& plant, const Vector& q,
                            const NoiseModel& noise, const LqgCurveOptions& o) {
  LqgCurve c;
  const int n = std::max(2, o.points);
  for (int i = 0; i < n; ++i) {
    const double lambda = o.lambda_min * std::pow(o.lambda_max / o.lambda_min, double(i) / double(n - 1));
    const LqgDesign d = lqg_design(model, q, lambda, noise);
    const LoopVariances v = closed_loop_variances(plant, d.model, d.k_filter, d.k_control, noise);
    c.points.push_back({lambda, v.sum_y(), v.sum_du()});
  }
  return c;
}

CurveDistance distance_to_curve(const LqgCurve& curve, double var_du, double var_y) {
  CurveDistance r;
  const double px = std::log10(var_du), py = std::log10(var_y);
  r.log_distance = INFINITY;
  r.variance_ratio = NAN;
  const auto& pts = curve.points;
  for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
    const double ax = std::log10(pts[i].var_du), ay = std::log10(pts[i].var_y);
    const double bx = std::log10(pts[i + 1].var_du), by = std::log10(pts[i + 1].var_y);
    const double dx = bx - ax, dy = by - ay, len2 = dx * dx + dy * dy;
    const double t = len2 > 0.0 ? std::clamp(((px - ax) * dx + (py - ay) * dy) / len2, 0.0, 1.0) : 0.0;
    r.log_distance = std::min(r.log_distance, std::hypot(px - ax - t * dx, py - ay - t * dy));
    // Output variance of the curve at this var du (segment brackets px).
    if ((ax - px) * (bx - px) <= 0.0 && dx != 0.0) r.variance_ratio = var_y / std::pow(10.0, ay + (px - ax) / dx * dy);
  }
  if (pts.size() == 1) r.log_distance = std::hypot(px - std::log10(pts[0].var_du), py - std::log10(pts[0].var_y));
  return r;
}

}  // namespace armpc::analysis
