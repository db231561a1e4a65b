#include "core/ident/audi.hpp"

#include <cmath>
#include <limits>

#include "core/ident/data.hpp"

namespace armpc::ident {

namespace {
int markov_columns(const AudiOptions& o, int nu) { return (o.mu - (o.include_feedthrough ? 0 : 1)) * nu; }
}  // namespace

Validation AudiOptions::validate() const {
  if (mu < 1) return "audi: mu must be >= 1 (got " + std::to_string(mu) + ")";
  if (max_order < 1) return "audi: max_order must be >= 1 (got " + std::to_string(max_order) + ")";
  if (!(knee_fraction > 0.0 && knee_fraction < 1.0)) return std::string("audi: knee_fraction must lie in (0, 1)");
  if (!(rank_tolerance > 0.0 && rank_tolerance < 1.0)) return std::string("audi: rank_tolerance must lie in (0, 1)");
  return std::nullopt;
}

int AudiResult::parameters(int order) const { return markov_columns(options, nu) + order * (nu + ny); }

RegressorLayout AudiResult::layout(int order) const {
  RegressorOptions r;
  r.mu = options.mu;
  r.n = order;
  r.type_I = options.type_I;
  r.include_feedthrough = options.include_feedthrough;
  return RegressorLayout::of(r, ny, nu);
}

Matrix AudiResult::weights(int order) const {
  if (order < 0 || order > options.max_order)
    throw DesignError("audi: order " + std::to_string(order) + " outside 0.." + std::to_string(options.max_order));
  if (!losses[static_cast<std::size_t>(order)].full_rank)
    throw DesignError("audi: the regressor of order " + std::to_string(order) +
                      " is rank deficient (a column depends on the earlier ones); choose a lower order");
  const int pm = parameters(order), pmax = parameters(options.max_order);
  // Back-substitution on the leading block of the one factor (3.20)-(3.21).
  Matrix theta = Matrix::Zero(pm, ny);
  if (pm > 0) {
    const Matrix r = factor.topLeftCorner(pm, pm);
    theta = r.triangularView<Eigen::Upper>().solve(factor.block(0, pmax, pm, ny));
    theta = column_scale.head(pm).cwiseInverse().asDiagonal() * theta;
  }
  // Map the AUDI arrangement onto W = [-A_1 .. -A_n, H .., B ..] (2.21).
  const RegressorLayout l = layout(order);
  Matrix w = Matrix::Zero(ny, l.parameters());
  int c = 0;
  for (int lag = l.first_input_lag(); lag < options.mu; ++lag, c += nu)
    w.middleCols(l.input_block_column(lag), nu) = theta.middleRows(c, nu).transpose();
  for (int j = 1; j <= order; ++j) {
    w.middleCols(l.input_block_column(options.mu + j - 1), nu) = theta.middleRows(c, nu).transpose();
    c += nu;
    w.middleCols(l.output_block_column(j), ny) = theta.middleRows(c, ny).transpose();
    c += ny;
  }
  return w;
}

ArmarkovModel AudiResult::model(int order) const { return model_from_weights(weights(order), layout(order)); }

namespace {

// The augmented data matrix in the nested AUDI arrangement (3.14): row r the regressor of
// sample first + r (inputs at the Markov lags, then u and y per order), its targets y last.
Matrix augmented_data(const Matrix& ys, const Matrix& us, const RegressorLayout& lmax, int mu, int nmax, int pmax,
                      Eigen::Index first, Eigen::Index rows) {
  const int ny = static_cast<int>(ys.rows()), nu = static_cast<int>(us.rows());
  Matrix aug(rows, pmax + ny);
  for (Eigen::Index r = 0; r < rows; ++r) {
    const Eigen::Index k = first + r;
    int c = 0;
    for (int lag = lmax.first_input_lag(); lag < mu; ++lag, c += nu)
      aug.row(r).segment(c, nu) = us.col(k - lag).transpose();
    for (int j = 1; j <= nmax; ++j) {
      aug.row(r).segment(c, nu) = us.col(k - (mu + j - 1)).transpose();
      c += nu;
      aug.row(r).segment(c, ny) = ys.col(k - (mu + j - 1)).transpose();
      c += ny;
    }
    aug.row(r).segment(c, ny) = ys.col(k).transpose();
  }
  return aug;
}

// One order's losses from the factor alone: the targets' part orthogonal to that order's span.
AudiLossRow loss_row(const AudiResult& out, int order, int first_dependent, double n_rows) {
  const int ny = out.ny, pmax = out.parameters(out.options.max_order);
  AudiLossRow row;
  row.order = order;
  row.parameters = out.parameters(order);
  const int pm = row.parameters;
  const Matrix tail = out.factor.block(pm, pmax, pmax + ny - pm, ny);  // target part orthogonal to order-m span
  row.sse = tail.colwise().squaredNorm().transpose();
  row.loss = row.sse.sum() / n_rows;
  row.residual_covariance = tail.transpose() * tail / n_rows;
  const double ptot = static_cast<double>(pm) * ny;
  row.fpe = n_rows > ptot ? row.loss * (n_rows + ptot) / (n_rows - ptot) : std::numeric_limits<double>::infinity();
  const double det = row.residual_covariance.determinant();
  row.aic = det > 0.0 ? n_rows * std::log(det) + 2.0 * ptot : -std::numeric_limits<double>::infinity();
  row.full_rank = pm <= first_dependent;
  return row;
}

// The lowest full-rank order whose loss is within knee_fraction of the whole drop from order 0
// to the highest (the highest when none is).
int knee_order(const AudiResult& out) {
  const int nmax = out.options.max_order;
  const double j_last = out.losses.back().loss;
  const double whole_drop = out.losses.front().loss - j_last;
  for (int order = 0; order <= nmax; ++order) {
    const double jm = out.losses[static_cast<std::size_t>(order)].loss;
    if (out.losses[static_cast<std::size_t>(order)].full_rank && jm - j_last <= out.options.knee_fraction * whole_drop)
      return order;
  }
  return nmax;
}

}  // namespace

AudiResult audi_order_selection(const Matrix& outputs, const Matrix& inputs, const AudiOptions& options) {
  if (auto e = options.validate()) throw DesignError(*e);
  check_data(outputs, inputs);
  AudiResult out;
  out.options = options;
  out.ny = static_cast<int>(outputs.rows());
  out.nu = static_cast<int>(inputs.rows());
  const int ny = out.ny, mu = options.mu, nmax = options.max_order;
  const int pmax = out.parameters(nmax);
  const RegressorLayout lmax = out.layout(nmax);
  const Eigen::Index first = lmax.first_sample();
  const Eigen::Index rows = outputs.cols() - first;
  if (rows < pmax + 1)
    throw DesignError("audi: too few samples: " + std::to_string(outputs.cols()) +
                      " given; mu = " + std::to_string(mu) + ", n_max = " + std::to_string(nmax) +
                      " needs N >= " + std::to_string(first + pmax + 1));
  out.first_sample = first;
  out.samples = rows;
  const Matrix ys = options.type_I ? difference(outputs) : outputs;
  const Matrix us = options.type_I ? difference(inputs) : inputs;
  Matrix aug = augmented_data(ys, us, lmax, mu, nmax, pmax, first, rows);
  out.column_scale = Vector::Ones(pmax);
  for (int j = 0; j < pmax; ++j) {
    const double nj = aug.col(j).norm();
    if (nj > 0.0) {
      out.column_scale(j) = nj;
      aug.col(j) /= nj;
    }
  }
  Eigen::HouseholderQR<Matrix> qr(aug);  // the one factorization
  const Eigen::Index m = std::min<Eigen::Index>(rows, pmax + ny);
  out.factor = Matrix::Zero(pmax + ny, pmax + ny);
  out.factor.topRows(m) = qr.matrixQR().topRows(m).triangularView<Eigen::Upper>();
  // First dependent regressor column (|R_jj| of a unit column = its distance from the span of
  // the earlier ones).
  int first_dependent = pmax;
  for (int j = 0; j < pmax; ++j)
    if (std::abs(out.factor(j, j)) < options.rank_tolerance) {
      first_dependent = j;
      break;
    }
  const double n_rows = static_cast<double>(rows);
  for (int order = 0; order <= nmax; ++order) out.losses.push_back(loss_row(out, order, first_dependent, n_rows));
  out.suggested_order = knee_order(out);
  return out;
}

}  // namespace armpc::ident
