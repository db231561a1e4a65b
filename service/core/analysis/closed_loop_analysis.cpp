#include "core/analysis/closed_loop_analysis.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

namespace armpc::analysis {

namespace {
using CMatrix = Eigen::MatrixXcd;
constexpr double kPi = 3.14159265358979323846;

CMatrix shifted(const Matrix& a, double w) {
  CMatrix m = a.cast<std::complex<double>>();
  m.diagonal().array() -= std::polar(1.0, w);
  return m;
}

// Minimum of f over [0, pi]: grid, then golden section on the bracket around the grid minimum.
template <typename F>
RobustnessBound minimize_over_frequency(F f, const FrequencyGridOptions& o) {
  const int n = std::max(3, o.grid_points);
  int best = 0;
  double best_value = INFINITY;
  std::vector<double> values(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    const double v = f(kPi * i / (n - 1));
    values[static_cast<std::size_t>(i)] = v;
    if (v < best_value) {
      best_value = v;
      best = i;
    }
  }
  RobustnessBound r{best_value, kPi * best / (n - 1)};
  double lo = kPi * std::max(0, best - 1) / (n - 1), hi = kPi * std::min(n - 1, best + 1) / (n - 1);
  const double g = 0.5 * (std::sqrt(5.0) - 1.0);
  double x1 = hi - g * (hi - lo), x2 = lo + g * (hi - lo);
  double f1 = f(x1), f2 = f(x2);
  for (int it = 0; it < o.refine_iterations; ++it) {
    if (f1 < f2) {
      hi = x2;
      x2 = x1;
      f2 = f1;
      x1 = hi - g * (hi - lo);
      f1 = f(x1);
    } else {
      lo = x1;
      x1 = x2;
      f1 = f2;
      x2 = lo + g * (hi - lo);
      f2 = f(x2);
    }
  }
  for (const auto& [x, v] : {std::pair{x1, f1}, std::pair{x2, f2}})
    if (v < r.rho) r = {v, x};
  return r;
}
}  // namespace

Realization plant_realization(const TransferMatrix& plant) {
  return minimal_realization(armarkov_from_transfer_matrix(plant, 1, std::max(1, minimum_residual_order(plant))));
}

LoopMatrices loop_matrices(const Realization& plant, const DualModelStateSpace& ss, const Matrix& k_obs,
                           const Matrix& k_first) {
  LoopMatrices l{plant, ss, k_obs, k_first, Matrix(), Matrix()};
  l.a_cl = closed_loop_matrix(plant, ss, k_obs, k_first);
  l.a_cl_thesis = thesis_closed_loop_matrix(ss, k_obs, k_first);
  return l;
}

Matrix thesis_closed_loop_matrix(const DualModelStateSpace& ss, const Matrix& k_obs, const Matrix& k_first) {
  // X(k+1) = Phi X + theta du, du = -K X* = -K X + K X_e; X_e(k+1) = (I - K_obs H) Phi X_e (8.40).
  const Eigen::Index n = ss.phi.rows();
  const Matrix theta_k = ss.theta * k_first;
  Matrix a = Matrix::Zero(2 * n, 2 * n);
  a.topLeftCorner(n, n) = ss.phi - theta_k;
  a.topRightCorner(n, n) = theta_k;
  a.bottomRightCorner(n, n) = (Matrix::Identity(n, n) - k_obs * ss.h) * ss.phi;
  return a;
}

LoopMatrices loop_matrices(const Realization& plant, const ArmarkovModel& model, const ControllerDesign& design) {
  const DualModelStateSpace ss = dual_model_state_space(model);
  const Matrix k_obs = deadbeat_observer_gain(model, ss);
  return loop_matrices(plant, ss, k_obs, state_feedback(design, ss).k_state.topRows(ss.nu));
}

LoopMatrices blended_loop(const LoopMatrices& c0, const LoopMatrices& c1, double alpha) {
  // K_a = K_0 + alpha (K_1 - K_0) (11.3); both share the model, observer and plant.
  return loop_matrices(c0.plant, c0.ss, c0.k_obs, c0.k_first + alpha * (c1.k_first - c0.k_first));
}

std::vector<std::complex<double>> closed_loop_eigenvalues(const Matrix& a_cl) {
  const Eigen::VectorXcd ev = Eigen::EigenSolver<Matrix>(a_cl, false).eigenvalues();
  std::vector<std::complex<double>> v(ev.data(), ev.data() + ev.size());
  std::stable_sort(v.begin(), v.end(), [](auto a, auto b) {
    if (std::abs(a) != std::abs(b)) return std::abs(a) > std::abs(b);
    return a.imag() > b.imag();
  });
  return v;
}

const char* to_string(Mismatch m) {
  switch (m) {
    case Mismatch::unstructured: return "unstructured";
    case Mismatch::general: return "general";
    case Mismatch::slow_dynamics: return "slow dynamics";
    case Mismatch::fast_dynamics: return "fast dynamics";
    case Mismatch::gain: return "gain";
  }
  return "?";
}

MismatchStructure mismatch_structure(const LoopMatrices& loop, Mismatch m) {
  const Eigen::Index n = loop.a_cl.rows(), np = loop.plant.a.rows(), nu = loop.plant.b.cols();
  const Matrix e = Matrix::Identity(n, np);     // E = [I; 0; 0]
  const Matrix l_u = loop.a_cl.bottomRows(nu);  // u(k) = L_u s(k)
  switch (m) {
    case Mismatch::unstructured: return {Matrix::Identity(n, n), Matrix::Identity(n, n)};
    case Mismatch::general: return {e, Matrix::Identity(n, n)};
    case Mismatch::slow_dynamics: return {e, e.transpose()};
    case Mismatch::fast_dynamics: return {e, l_u};
    case Mismatch::gain: return {e * loop.plant.b, l_u};
  }
  return {};
}

double unstructured_margin_at(const Matrix& a_cl, double w) {
  const Eigen::JacobiSVD<CMatrix> svd(shifted(a_cl, w));
  return svd.singularValues().minCoeff();
}

double robustness_margin_at(const Matrix& a_cl, const MismatchStructure& s, double w) {
  // 1 / sigma_max(Right (A_cl - e^{jw} I)^-1 Left)  (10.50-10.52).
  const Eigen::PartialPivLU<CMatrix> lu(shifted(a_cl, w));
  const CMatrix ml = lu.solve(s.left.cast<std::complex<double>>());
  const CMatrix rml = s.right.cast<std::complex<double>>() * ml;
  const double smax = Eigen::JacobiSVD<CMatrix>(rml).singularValues()(0);
  return smax > 0.0 ? 1.0 / smax : INFINITY;
}

RobustnessBound robustness_bound(const Matrix& a_cl, const FrequencyGridOptions& options) {
  return minimize_over_frequency([&](double w) { return unstructured_margin_at(a_cl, w); }, options);
}

RobustnessBound robustness_bound(const Matrix& a_cl, const MismatchStructure& s, const FrequencyGridOptions& options) {
  return minimize_over_frequency([&](double w) { return robustness_margin_at(a_cl, s, w); }, options);
}

RobustnessBound robustness_bound(const LoopMatrices& loop, Mismatch m, const FrequencyGridOptions& options) {
  if (m == Mismatch::unstructured) return robustness_bound(loop.a_cl, options);
  return robustness_bound(loop.a_cl, mismatch_structure(loop, m), options);
}

Matrix discrete_lyapunov(const Matrix& a, const Matrix& w) {
  if (!(spectral_radius(a) < 1.0))
    throw DesignError("discrete Lyapunov equation: the closed loop is not stable (spectral radius " +
                      std::to_string(spectral_radius(a)) + ")");
  // Smith doubling: X = sum_k A^k W A'^k, X_{j+1} = X_j + A_j X_j A_j', A_{j+1} = A_j^2.
  Matrix x = w, ak = a;
  for (int i = 0; i < 80; ++i) {
    const Matrix next = x + ak * x * ak.transpose();
    ak = ak * ak;
    const double change = (next - x).cwiseAbs().maxCoeff();
    x = 0.5 * (next + next.transpose());
    if (change <= 1e-16 * std::max(1.0, x.cwiseAbs().maxCoeff())) break;
  }
  return x;
}

Validation NoiseModel::validate() const {
  if (!(disturbance_variance >= 0.0) || !std::isfinite(disturbance_variance))
    return "noise: disturbance_variance must be finite and >= 0";
  if (!(measurement_variance >= 0.0) || !std::isfinite(measurement_variance))
    return "noise: measurement_variance must be finite and >= 0";
  return std::nullopt;
}

LoopVariances closed_loop_variances(const Realization& plant, const DualModelStateSpace& ss, const Matrix& k_obs,
                                    const Matrix& k_first, const NoiseModel& noise) {
  if (auto v = noise.validate()) throw DesignError(*v);
  // The plant with the disturbance as a state: [x_p; d], d(k+1) = d(k) + w(k), y = C_p x_p + d.
  const Eigen::Index np = plant.a.rows(), ny = plant.c.rows(), nu = plant.b.cols();
  Realization pd;
  pd.a = Matrix::Identity(np + ny, np + ny);
  pd.a.topLeftCorner(np, np) = plant.a;
  pd.b = Matrix::Zero(np + ny, nu);
  pd.b.topRows(np) = plant.b;
  pd.c.resize(ny, np + ny);
  pd.c << plant.c, Matrix::Identity(ny, ny);
  const Matrix full = closed_loop_matrix(pd, ss, k_obs, k_first);  // [x_p; d; X~; u(k-1)]
  const Eigen::Index n = full.rows() - ny;
  std::vector<Eigen::Index> keep;
  for (Eigen::Index i = 0; i < full.rows(); ++i)
    if (i < np || i >= np + ny) keep.push_back(i);
  Matrix a(n, n), b_d(n, ny);  // s(k+1) = A s(k) + b_d (d(k) + v(k)) (the measurement carries d + v)
  for (Eigen::Index r = 0; r < n; ++r) {
    for (Eigen::Index c = 0; c < n; ++c)
      a(r, c) = full(keep[static_cast<std::size_t>(r)], keep[static_cast<std::size_t>(c)]);
    b_d.row(r) = full.block(keep[static_cast<std::size_t>(r)], np, 1, ny);
  }
  // Relative to the steady state g d of a constant d, e = s - g d with (I - A) g = b_d:
  // e(k+1) = A e(k) - g w(k) + b_d v(k).
  if (!(spectral_radius(a) < 1.0))
    throw DesignError("closed-loop variances: the closed loop is not stable (spectral radius " +
                      std::to_string(spectral_radius(a)) + ")");
  const Matrix g = (Matrix::Identity(n, n) - a).partialPivLu().solve(b_d);
  Matrix c_y = Matrix::Zero(ny, n);
  c_y.leftCols(np) = plant.c;
  Matrix c_du = a.bottomRows(nu);  // du(k) = u(k) - u(k-1)
  c_du.rightCols(nu) -= Matrix::Identity(nu, nu);
  const Matrix d_du = b_d.bottomRows(nu);
  // Integral action: y and du return to zero for a constant d (else var y is unbounded).
  const double offset =
      std::max((c_y * g + Matrix::Identity(ny, ny)).cwiseAbs().maxCoeff(), (c_du * g + d_du).cwiseAbs().maxCoeff());
  if (offset > 1e-6)
    throw DesignError("closed-loop variances: the loop leaves an offset under a constant disturbance (" +
                      std::to_string(offset) + "): the variance under a type-I disturbance is unbounded");
  const Matrix w = noise.disturbance_variance * g * g.transpose() + noise.measurement_variance * b_d * b_d.transpose();
  const Matrix sigma = discrete_lyapunov(a, w);
  LoopVariances v;
  v.var_y = (c_y * sigma * c_y.transpose()).diagonal();
  v.var_du = (c_du * sigma * c_du.transpose() + noise.measurement_variance * d_du * d_du.transpose()).diagonal();
  return v;
}

}  // namespace armpc::analysis
