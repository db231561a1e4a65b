#include "core/ident/least_squares.hpp"

#include <cmath>
#include <limits>

#include "core/ident/data.hpp"

namespace armpc::ident {

namespace {

// Regularized incomplete beta I_x(a, b) by its continued fraction (modified Lentz), valid and
// fast for x < (a + 1) / (a + b + 2); beta_inc() uses the symmetry I_x(a, b) = 1 - I_{1-x}(b, a).
double incomplete_beta_cf(double a, double b, double x) {
  const double front =
      std::exp(std::lgamma(a + b) - std::lgamma(a) - std::lgamma(b) + a * std::log(x) + b * std::log1p(-x));
  const double tiny = 1e-300;
  double c = 1.0, d = 1.0 - (a + b) * x / (a + 1.0);
  if (std::abs(d) < tiny) d = tiny;
  d = 1.0 / d;
  double f = d;
  for (int m = 1; m <= 500; ++m) {
    const double m2 = 2.0 * m;
    double num = m * (b - m) * x / ((a + m2 - 1.0) * (a + m2));
    d = 1.0 + num * d;
    if (std::abs(d) < tiny) d = tiny;
    c = 1.0 + num / c;
    if (std::abs(c) < tiny) c = tiny;
    d = 1.0 / d;
    f *= d * c;
    num = -(a + m) * (a + b + m) * x / ((a + m2) * (a + m2 + 1.0));
    d = 1.0 + num * d;
    if (std::abs(d) < tiny) d = tiny;
    c = 1.0 + num / c;
    if (std::abs(c) < tiny) c = tiny;
    d = 1.0 / d;
    const double delta = d * c;
    f *= delta;
    if (std::abs(delta - 1.0) < 1e-15) break;
  }
  return front * f / a;
}

double beta_inc(double a, double b, double x) {
  if (x <= 0.0) return 0.0;
  if (x >= 1.0) return 1.0;
  if (x > (a + 1.0) / (a + b + 2.0)) return 1.0 - incomplete_beta_cf(b, a, 1.0 - x);
  return incomplete_beta_cf(a, b, x);
}

int column_rank(const Matrix& columns, double tol) {
  if (columns.cols() == 0) return 0;
  Matrix scaled = columns;
  for (Eigen::Index j = 0; j < scaled.cols(); ++j) {
    const double nj = scaled.col(j).norm();
    if (nj > 0.0) scaled.col(j) /= nj;
  }
  Eigen::ColPivHouseholderQR<Matrix> qr(scaled);
  qr.setThreshold(tol);
  return static_cast<int>(qr.rank());
}

[[noreturn]] void throw_rank_deficient(const Regression& reg, int rank, double tol) {
  const RegressorLayout& l = reg.layout;
  const std::string form = l.type_I ? "differenced " : "";
  // An input whose own lagged copies are dependent cannot be the fault of the model order.
  for (int i = 0; i < l.nu; ++i) {
    Matrix cols(reg.regressors.rows(), l.memory() - l.first_input_lag() + 1);
    for (int lag = l.first_input_lag(); lag <= l.memory(); ++lag)
      cols.col(lag - l.first_input_lag()) = reg.regressors.col(l.input_block_column(lag) + i);
    const int r = column_rank(cols, tol);
    if (r < cols.cols())
      throw DesignError("least squares: input u" + std::to_string(i + 1) + " is not exciting: its " +
                        std::to_string(cols.cols()) + " " + form + "lagged copies in the regressor have rank " +
                        std::to_string(r) + " (constant, zero or too slowly varying over the " +
                        std::to_string(reg.regressors.rows()) + " samples); it needs persistent excitation of order " +
                        std::to_string(cols.cols()));
  }
  for (int i = 0; i < l.ny; ++i) {
    if (l.n == 0) break;
    Matrix cols(reg.regressors.rows(), l.n);
    for (int j = 1; j <= l.n; ++j) cols.col(j - 1) = reg.regressors.col(l.output_block_column(j) + i);
    const int r = column_rank(cols, tol);
    if (r < cols.cols())
      throw DesignError("least squares: output y" + std::to_string(i + 1) + " does not vary enough: its " +
                        std::to_string(cols.cols()) + " " + form + "lagged copies in the regressor have rank " +
                        std::to_string(r) + " (is it constant or not driven by any input?)");
  }
  throw DesignError("least squares: the information matrix is singular: regressor rank " + std::to_string(rank) +
                    " < " + std::to_string(reg.regressors.cols()) + " parameters (" +
                    std::to_string(reg.regressors.rows()) + " samples x " + std::to_string(reg.regressors.cols()) +
                    " columns, mu = " + std::to_string(l.mu) + ", n = " + std::to_string(l.n) +
                    "). Inputs and outputs are linearly related at this order: for noise-free data the "
                    "residual order n may exceed the plant's, or the data come from a feedback loop; lower n "
                    "or add excitation");
}

}  // namespace

Validation LeastSquaresOptions::validate() const {
  if (auto e = regressor.validate()) return e;
  if (!(confidence_level > 0.0 && confidence_level < 1.0))
    return std::string("least squares: confidence_level must lie in (0, 1)");
  if (!(rank_tolerance > 0.0 && rank_tolerance < 1.0))
    return std::string("least squares: rank_tolerance must lie in (0, 1)");
  return std::nullopt;
}

double student_t_cdf(double t, double dof) {
  if (!(dof > 0.0)) throw DesignError("student_t_cdf: degrees of freedom must be > 0");
  if (std::isinf(t)) return t > 0 ? 1.0 : 0.0;
  const double x = dof / (dof + t * t);
  const double tail = 0.5 * beta_inc(0.5 * dof, 0.5, x);  // P(T > |t|)
  return t >= 0.0 ? 1.0 - tail : tail;
}

double student_t_quantile(double p, double dof) {
  if (!(p > 0.0 && p < 1.0)) throw DesignError("student_t_quantile: p must lie in (0, 1)");
  if (!(dof > 0.0)) throw DesignError("student_t_quantile: degrees of freedom must be > 0");
  if (p < 0.5) return -student_t_quantile(1.0 - p, dof);
  double lo = 0.0, hi = 1.0;
  while (student_t_cdf(hi, dof) < p && hi < 1e12) hi *= 2.0;
  for (int it = 0; it < 200 && hi - lo > 1e-14 * std::max(1.0, hi); ++it) {
    const double mid = 0.5 * (lo + hi);
    (student_t_cdf(mid, dof) < p ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

Matrix LeastSquaresResult::parameter_covariance(int output) const {
  if (output < 0 || output >= residual_covariance.rows())
    throw DesignError("parameter_covariance: output index out of range");
  return residual_covariance(output, output) * information_inverse;
}

Matrix regression_prediction(const Regression& regression, const Matrix& weights) {
  return regression.regressors * weights.transpose();
}

LeastSquaresResult solve_regression(const Regression& reg, const LeastSquaresOptions& options) {
  if (auto e = options.validate()) throw DesignError(*e);
  const Eigen::Index rows = reg.regressors.rows();
  const int p = static_cast<int>(reg.regressors.cols());
  const int ny = static_cast<int>(reg.targets.cols());
  if (rows < p + 1)
    throw DesignError("least squares: too few samples: " + std::to_string(rows) + " regression rows for " +
                      std::to_string(p) + " parameters (need at least p + 1)");
  check_finite(reg.regressors.transpose(), "regressor column");
  // Column equilibration (D), so that the rank decision does not depend on signal units.
  Vector col_norm(p);
  for (int j = 0; j < p; ++j) {
    col_norm(j) = reg.regressors.col(j).norm();
    if (col_norm(j) == 0.0) throw_rank_deficient(reg, 0, options.rank_tolerance);
  }
  const Matrix phi_scaled = reg.regressors * col_norm.cwiseInverse().asDiagonal();
  // Tall regressors (rows >> p): a blocked Householder QR first, Phi_s = Q1 R1, then the
  // column-pivoting QR (the rank decision) on the p x p factor only, R1 = Q2 R P'. Then
  // Phi_s = (Q1 Q2) R P': the same R, P and rank as pivoting on Phi_s itself, without the
  // unblocked pivoting sweep over every row (most of the time before: docs/performance-notes.md).
  Eigen::HouseholderQR<Matrix> tall(phi_scaled);
  const Matrix r1 = tall.matrixQR().topRows(p).triangularView<Eigen::Upper>();
  Matrix q1t_targets = reg.targets;
  q1t_targets.applyOnTheLeft(tall.householderQ().adjoint());
  Eigen::ColPivHouseholderQR<Matrix> qr(r1);
  qr.setThreshold(options.rank_tolerance);
  const int rank = static_cast<int>(qr.rank());
  if (rank < p) throw_rank_deficient(reg, rank, options.rank_tolerance);

  LeastSquaresResult out;
  out.layout = reg.layout;
  out.samples = rows;
  out.first_sample = reg.first_sample;
  out.parameters = p;
  out.confidence_level = options.confidence_level;
  // theta = D^-1 argmin ||Phi_s theta_s - T||  (2.32 without forming Phi'Phi).
  const Matrix theta = col_norm.cwiseInverse().asDiagonal() * qr.solve(q1t_targets.topRows(p));
  out.weights = theta.transpose();
  out.model = model_from_weights(out.weights, reg.layout);
  out.residuals = reg.targets - reg.regressors * theta;
  out.sse = out.residuals.colwise().squaredNorm().transpose();
  out.loss = out.sse.sum() / static_cast<double>(rows);
  const double dof = static_cast<double>(rows - p);
  out.residual_covariance = out.residuals.transpose() * out.residuals / dof;  // (4.30), (4.37)
  // (Phi'Phi)^-1 = D^-1 P R^-1 R^-T P' D^-1 from the triangular factor.
  const Matrix r_upper = qr.matrixR().topLeftCorner(p, p).triangularView<Eigen::Upper>();
  const Matrix r_inv = r_upper.triangularView<Eigen::Upper>().solve(Matrix::Identity(p, p));
  const Matrix perm_rinv = qr.colsPermutation() * r_inv;
  const Matrix c_scaled = perm_rinv * perm_rinv.transpose();
  out.information_inverse = col_norm.cwiseInverse().asDiagonal() * c_scaled * col_norm.cwiseInverse().asDiagonal();
  out.standard_errors.resize(ny, p);
  for (int i = 0; i < ny; ++i)
    for (int j = 0; j < p; ++j)
      out.standard_errors(i, j) =
          std::sqrt(std::max(0.0, out.residual_covariance(i, i) * out.information_inverse(j, j)));
  out.t_quantile = student_t_quantile(1.0 - 0.5 * (1.0 - options.confidence_level), dof);  // (4.44)
  const RegressorLayout& l = reg.layout;
  for (int lag = 0; lag < l.mu; ++lag) {
    Matrix se = Matrix::Zero(l.ny, l.nu);
    if (lag >= l.first_input_lag()) se = out.standard_errors.middleCols(l.input_block_column(lag), l.nu);
    const Matrix& h = out.model.markov_blocks[static_cast<std::size_t>(lag)];
    out.markov_standard_errors.push_back(se);
    out.markov_lower.push_back(h - out.t_quantile * se);
    out.markov_upper.push_back(h + out.t_quantile * se);
  }
  return out;
}

LeastSquaresResult estimate_armarkov(const Matrix& outputs, const Matrix& inputs, const LeastSquaresOptions& options) {
  if (auto e = options.validate()) throw DesignError(*e);
  return solve_regression(build_regression(outputs, inputs, options.regressor), options);
}

}  // namespace armpc::ident
