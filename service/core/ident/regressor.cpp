#include "core/ident/regressor.hpp"

#include "core/ident/data.hpp"

namespace armpc::ident {

Validation RegressorOptions::validate() const {
  if (mu < 1) return "regressor: mu must be >= 1 (got " + std::to_string(mu) + ")";
  if (n < 0) return "regressor: residual order n must be >= 0 (got " + std::to_string(n) + ")";
  if (!include_feedthrough && mu == 1 && n == 0)
    return std::string("regressor: mu = 1, n = 0 with H_0 forced to zero leaves no parameter to estimate");
  return std::nullopt;
}

RegressorLayout RegressorLayout::of(const RegressorOptions& options, int ny, int nu) {
  RegressorLayout l;
  l.ny = ny;
  l.nu = nu;
  l.mu = options.mu;
  l.n = options.n;
  l.include_feedthrough = options.include_feedthrough;
  l.type_I = options.type_I;
  return l;
}

int RegressorLayout::parameters() const { return n * ny + (memory() - first_input_lag() + 1) * nu; }

Matrix difference(const Matrix& signals) {
  Matrix d = Matrix::Zero(signals.rows(), signals.cols());
  if (signals.cols() > 1)
    d.rightCols(signals.cols() - 1) = signals.rightCols(signals.cols() - 1) - signals.leftCols(signals.cols() - 1);
  return d;
}

void fill_regressor(const Eigen::Ref<const Matrix>& outputs, const Eigen::Ref<const Matrix>& inputs, Eigen::Index k,
                    const RegressorLayout& layout, Eigen::Ref<Vector> phi) {
  // (2.30): y(k-mu) .. y(k-mu-n+1), then u(k - lag) for lag = first_input_lag .. memory.
  for (int j = 1; j <= layout.n; ++j)
    phi.segment(layout.output_block_column(j), layout.ny) = outputs.col(k - (layout.mu + j - 1));
  for (int lag = layout.first_input_lag(); lag <= layout.memory(); ++lag)
    phi.segment(layout.input_block_column(lag), layout.nu) = inputs.col(k - lag);
}

Regression build_regression(const Matrix& outputs, const Matrix& inputs, const RegressorOptions& options) {
  if (auto e = options.validate()) throw DesignError(*e);
  check_data(outputs, inputs);
  const int ny = static_cast<int>(outputs.rows()), nu = static_cast<int>(inputs.rows());
  Regression r;
  r.layout = RegressorLayout::of(options, ny, nu);
  const int p = r.layout.parameters();
  const Eigen::Index first = r.layout.first_sample();
  const Eigen::Index rows = outputs.cols() - first;
  if (rows < p + 1)
    throw DesignError("regressor: too few samples: " + std::to_string(outputs.cols()) +
                      " given; mu = " + std::to_string(options.mu) + ", n = " + std::to_string(options.n) + " needs " +
                      std::to_string(first) + " start-up samples plus at least " + std::to_string(p + 1) +
                      " regression rows (" + std::to_string(p) +
                      " parameters per output), i.e. N >= " + std::to_string(first + p + 1));
  r.first_sample = first;
  r.regressors.resize(rows, p);
  r.targets.resize(rows, ny);
  const Matrix ys = options.type_I ? difference(outputs) : outputs;
  const Matrix us = options.type_I ? difference(inputs) : inputs;
  Vector phi(p);
  for (Eigen::Index row = 0; row < rows; ++row) {
    fill_regressor(ys, us, first + row, r.layout, phi);
    r.regressors.row(row) = phi.transpose();
    r.targets.row(row) = ys.col(first + row).transpose();
  }
  return r;
}

ArmarkovModel model_from_weights(const Matrix& weights, const RegressorLayout& l) {
  if (weights.rows() != l.ny || weights.cols() != l.parameters())
    throw DesignError("model_from_weights: W must be " + std::to_string(l.ny) + "x" + std::to_string(l.parameters()));
  ArmarkovModel m;
  m.markov_blocks.assign(static_cast<std::size_t>(l.mu), Matrix::Zero(l.ny, l.nu));
  m.ar_blocks.assign(static_cast<std::size_t>(l.n), Matrix::Zero(l.ny, l.ny));
  m.input_blocks.assign(static_cast<std::size_t>(l.n), Matrix::Zero(l.ny, l.nu));
  for (int j = 1; j <= l.n; ++j)
    m.ar_blocks[static_cast<std::size_t>(j - 1)] = -weights.middleCols(l.output_block_column(j), l.ny);  // (2.21): -A_j
  for (int lag = l.first_input_lag(); lag <= l.memory(); ++lag) {
    const Matrix block = weights.middleCols(l.input_block_column(lag), l.nu);
    if (lag < l.mu) m.markov_blocks[static_cast<std::size_t>(lag)] = block;
    else m.input_blocks[static_cast<std::size_t>(lag - l.mu)] = block;
  }
  return m;
}

Matrix weights_from_model(const ArmarkovModel& m, const RegressorLayout& l) {
  if (auto e = m.validate()) throw DesignError(*e);
  if (m.ny() != l.ny || m.nu() != l.nu || m.mu() != l.mu || m.n() != l.n)
    throw DesignError("weights_from_model: model dimensions (ny, nu, mu, n) differ from the regressor layout");
  if (!l.include_feedthrough && m.has_feedthrough())
    throw DesignError("weights_from_model: the model has H_0 != 0 but the regressor forces H_0 = 0");
  Matrix w(l.ny, l.parameters());
  for (int j = 1; j <= l.n; ++j)
    w.middleCols(l.output_block_column(j), l.ny) = -m.ar_blocks[static_cast<std::size_t>(j - 1)];
  for (int lag = l.first_input_lag(); lag <= l.memory(); ++lag)
    w.middleCols(l.input_block_column(lag), l.nu) = lag < l.mu ? m.markov_blocks[static_cast<std::size_t>(lag)]
                                                               : m.input_blocks[static_cast<std::size_t>(lag - l.mu)];
  return w;
}

std::string regressor_column_name(const RegressorLayout& l, int c) {
  const std::string d = l.type_I ? "Delta " : "";
  auto lagged = [](const std::string& s, int lag) {
    return lag == 0 ? s + "(k)" : s + "(k-" + std::to_string(lag) + ")";
  };
  if (c < l.n * l.ny) {
    const int j = c / l.ny + 1, i = c % l.ny;
    return d + lagged("y" + std::to_string(i + 1), l.mu + j - 1);
  }
  const int rel = c - l.n * l.ny;
  const int lag = rel / l.nu + l.first_input_lag(), i = rel % l.nu;
  return d + lagged("u" + std::to_string(i + 1), lag);
}

}  // namespace armpc::ident
