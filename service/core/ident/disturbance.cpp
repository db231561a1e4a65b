#include "core/ident/disturbance.hpp"

#include <cmath>
#include <complex>

#include "core/ident/data.hpp"

namespace armpc::ident {

Validation DisturbanceModelOptions::validate() const {
  if (auto e = least_squares.validate()) return e;
  if (c_order < 1) return "disturbance model: c_order must be >= 1 (got " + std::to_string(c_order) + ")";
  if (max_iterations < 1) return std::string("disturbance model: max_iterations must be >= 1");
  if (!(tolerance > 0.0)) return std::string("disturbance model: tolerance must be > 0");
  if (long_ar_order < 0) return std::string("disturbance model: long_ar_order must be >= 0 (0 = automatic)");
  if (long_ar_order > 0 && long_ar_order < c_order)
    return std::string("disturbance model: long_ar_order must be >= c_order");
  return std::nullopt;
}

Matrix filter_inverse(const Polynomial& c, const Matrix& x) {
  if (c.empty() || c[0] != 1.0) throw DesignError("filter_inverse: C must start with 1");
  Matrix f(x.rows(), x.cols());
  const Eigen::Index nc = static_cast<Eigen::Index>(c.size()) - 1;
  for (Eigen::Index k = 0; k < x.cols(); ++k) {
    f.col(k) = x.col(k);
    for (Eigen::Index j = 1; j <= nc && j <= k; ++j) f.col(k) -= c[static_cast<std::size_t>(j)] * f.col(k - j);
  }
  return f;
}

Polynomial minimum_phase(const Polynomial& c, double max_radius) {
  const int nc = static_cast<int>(c.size()) - 1;
  if (nc < 1) return c;
  Matrix comp = Matrix::Zero(nc, nc);  // companion of z^nc + c1 z^(nc-1) + .. + c_nc
  for (int j = 0; j < nc; ++j) comp(0, j) = -c[static_cast<std::size_t>(j + 1)];
  for (int i = 1; i < nc; ++i) comp(i, i - 1) = 1.0;
  const Eigen::VectorXcd roots = comp.eigenvalues();
  std::vector<std::complex<double>> p{1.0};
  for (int i = 0; i < nc; ++i) {
    std::complex<double> r = roots(i);
    if (std::abs(r) > 1.0) r = 1.0 / std::conj(r);
    if (std::abs(r) > max_radius) r *= max_radius / std::abs(r);
    std::vector<std::complex<double>> q(p.size() + 1, 0.0);
    for (std::size_t k = 0; k < p.size(); ++k) {
      q[k] += p[k];
      q[k + 1] -= r * p[k];
    }
    p = q;
  }
  Polynomial out(p.size());
  for (std::size_t k = 0; k < p.size(); ++k) out[k] = p[k].real();
  return out;
}

Polynomial estimate_moving_average(const Vector& w, int order, int long_ar_order) {
  if (order < 1) throw DesignError("moving average: order must be >= 1");
  const int L = long_ar_order > 0 ? long_ar_order : std::max(20, 5 * order);
  const Eigen::Index N = w.size();
  if (N < 2 * (L + order) + 10)
    throw DesignError("moving average: too few residual samples (" + std::to_string(N) + ") for a long AR of order " +
                      std::to_string(L) + " and an MA of order " + std::to_string(order));
  if (!w.allFinite()) throw DesignError("moving average: non-finite residual");
  // Long AR: w(k) = -sum a_j w(k-j) + e(k), by QR.
  const Eigen::Index rows = N - L;
  Matrix phi(rows, L);
  for (Eigen::Index r = 0; r < rows; ++r)
    for (int j = 1; j <= L; ++j) phi(r, j - 1) = w(L + r - j);
  const Vector target = w.tail(rows);
  const Vector a = phi.colPivHouseholderQr().solve(target);
  Vector e = Vector::Zero(N);
  e.tail(rows) = target - phi * a;  // innovations estimate, zero before L
  // Pseudo-linear regression: w(k) - e(k) = sum c_j e(k-j).
  const Eigen::Index first = L + order;
  const Eigen::Index rows2 = N - first;
  Matrix psi(rows2, order);
  for (Eigen::Index r = 0; r < rows2; ++r)
    for (int j = 1; j <= order; ++j) psi(r, j - 1) = e(first + r - j);
  const Vector t2 = w.tail(rows2) - e.tail(rows2);
  const Vector c = psi.colPivHouseholderQr().solve(t2);
  Polynomial poly(static_cast<std::size_t>(order + 1), 1.0);
  for (int j = 1; j <= order; ++j) poly[static_cast<std::size_t>(j)] = c(j - 1);
  return minimum_phase(poly);
}

DisturbanceModelResult estimate_disturbance_model(const Matrix& outputs, const Matrix& inputs,
                                                  const DisturbanceModelOptions& options) {
  if (auto e = options.validate()) throw DesignError(*e);
  check_data(outputs, inputs);
  const int ny = static_cast<int>(outputs.rows());
  const RegressorOptions& ropt = options.least_squares.regressor;
  // Step 1: white-noise LS on the original data.
  const Regression raw = build_regression(outputs, inputs, ropt);
  LeastSquaresResult first = solve_regression(raw, options.least_squares);
  DisturbanceModelResult out;
  out.weights = first.weights;
  out.loss_history.push_back(first.loss);
  out.c_polynomials.assign(static_cast<std::size_t>(ny),
                           Polynomial(static_cast<std::size_t>(options.c_order + 1), 0.0));
  for (auto& c : out.c_polynomials) c[0] = 1.0;
  out.output_fits.assign(static_cast<std::size_t>(ny), first);
  for (int it = 1; it <= options.max_iterations; ++it) {
    // Step 2: equation residual on the original data under the current W, then C_i.
    const Matrix w_res = raw.targets - regression_prediction(raw, out.weights);
    double c_change = 0.0;
    std::vector<Polynomial> c_new(static_cast<std::size_t>(ny));
    for (int i = 0; i < ny; ++i) {
      c_new[static_cast<std::size_t>(i)] =
          estimate_moving_average(w_res.col(i), options.c_order, options.long_ar_order);
      for (int j = 1; j <= options.c_order; ++j)
        c_change =
            std::max(c_change, std::abs(c_new[static_cast<std::size_t>(i)][static_cast<std::size_t>(j)] -
                                        out.c_polynomials[static_cast<std::size_t>(i)][static_cast<std::size_t>(j)]));
    }
    // Step 3: prefilter by 1/C_i and re-estimate row i.
    Matrix w_new(ny, out.weights.cols());
    double loss = 0.0;
    for (int i = 0; i < ny; ++i) {
      const Polynomial& c = c_new[static_cast<std::size_t>(i)];
      Regression filtered = build_regression(filter_inverse(c, outputs), filter_inverse(c, inputs), ropt);
      const Matrix target_i = filtered.targets.col(i);
      filtered.targets = target_i;
      out.output_fits[static_cast<std::size_t>(i)] = solve_regression(filtered, options.least_squares);
      w_new.row(i) = out.output_fits[static_cast<std::size_t>(i)].weights;
      loss += out.output_fits[static_cast<std::size_t>(i)].loss;
    }
    const double w_scale = std::max(1e-300, out.weights.cwiseAbs().maxCoeff());
    const double w_change = (w_new - out.weights).cwiseAbs().maxCoeff() / w_scale;
    out.weights = w_new;
    out.c_polynomials = c_new;
    out.loss_history.push_back(loss);
    out.iterations = it;
    // Step 4.
    if (c_change < options.tolerance && w_change < options.tolerance) {
      out.converged = true;
      break;
    }
  }
  out.model = model_from_weights(out.weights, raw.layout);
  out.innovation_variance.resize(ny);
  for (int i = 0; i < ny; ++i)
    out.innovation_variance(i) = out.output_fits[static_cast<std::size_t>(i)].residual_covariance(0, 0);
  return out;
}

}  // namespace armpc::ident
