#include "core/model/transfer_function.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <unsupported/Eigen/MatrixFunctions>

namespace armpc {

namespace {
int degree(const Polynomial& p) {
  int d = static_cast<int>(p.size()) - 1;
  while (d > 0 && p[static_cast<std::size_t>(d)] == 0.0) --d;
  return std::max(d, 0);
}
bool same_polynomial(const Polynomial& a, const Polynomial& b) {
  const std::size_t n = std::max(a.size(), b.size());
  for (std::size_t i = 0; i < n; ++i) {
    const double x = i < a.size() ? a[i] : 0.0, y = i < b.size() ? b[i] : 0.0;
    if (x != y) return false;
  }
  return true;
}
}  // namespace

Polynomial poly_multiply(const Polynomial& a, const Polynomial& b) {
  if (a.empty() || b.empty()) return {};
  Polynomial c(a.size() + b.size() - 1, 0.0);
  for (std::size_t i = 0; i < a.size(); ++i)
    for (std::size_t j = 0; j < b.size(); ++j) c[i + j] += a[i] * b[j];
  return c;
}

Polynomial poly_series(const Polynomial& num, const Polynomial& den, int terms) {
  Polynomial g(static_cast<std::size_t>(std::max(terms, 0)), 0.0);
  for (int k = 0; k < terms; ++k) {
    double v = static_cast<std::size_t>(k) < num.size() ? num[static_cast<std::size_t>(k)] : 0.0;
    for (int j = 1; j <= k && static_cast<std::size_t>(j) < den.size(); ++j)
      v -= den[static_cast<std::size_t>(j)] * g[static_cast<std::size_t>(k - j)];
    g[static_cast<std::size_t>(k)] = v / den[0];
  }
  return g;
}

Validation DiscreteTransferFunction::validate() const {
  if (denominator.empty() || denominator[0] == 0.0)
    return std::string("denominator must start with a nonzero coefficient");
  if (numerator.empty()) return std::string("numerator is empty");
  if (delay < 0) return std::string("delay must be >= 0");
  for (double v : numerator)
    if (!std::isfinite(v)) return std::string("numerator has a non-finite coefficient");
  for (double v : denominator)
    if (!std::isfinite(v)) return std::string("denominator has a non-finite coefficient");
  return std::nullopt;
}

DiscreteTransferFunction DiscreteTransferFunction::normalized() const {
  DiscreteTransferFunction t = *this;
  const double d0 = denominator[0];
  for (double& v : t.numerator) v /= d0;
  for (double& v : t.denominator) v /= d0;
  return t;
}

Polynomial DiscreteTransferFunction::delayed_numerator() const {
  Polynomial p(static_cast<std::size_t>(delay), 0.0);
  p.insert(p.end(), numerator.begin(), numerator.end());
  return p;
}

std::vector<double> DiscreteTransferFunction::impulse_response(int length) const {
  return poly_series(delayed_numerator(), denominator, length);
}

Validation TransferMatrix::validate() const {
  if (ny < 1 || nu < 1) return std::string("transfer matrix must be at least 1x1");
  if (channels.size() != static_cast<std::size_t>(ny * nu))
    return "transfer matrix has " + std::to_string(channels.size()) + " channels, expected " + std::to_string(ny * nu);
  for (int i = 0; i < ny; ++i)
    for (int j = 0; j < nu; ++j)
      if (auto e = channel(i, j).validate())
        return "channel (" + std::to_string(i + 1) + "," + std::to_string(j + 1) + "): " + *e;
  return std::nullopt;
}

DiscreteTransferFunction c2d_zero_order_hold(const std::vector<double>& num_s, const std::vector<double>& den_s,
                                             double ts, int delay_samples) {
  if (den_s.empty() || den_s[0] == 0.0) throw DesignError("c2d: leading denominator coefficient is zero");
  if (!(ts > 0.0)) throw DesignError("c2d: sample time must be > 0");
  const int n = static_cast<int>(den_s.size()) - 1;
  if (static_cast<int>(num_s.size()) - 1 > n) throw DesignError("c2d: transfer function is improper");
  DiscreteTransferFunction out;
  out.delay = delay_samples;
  if (n == 0) {  // static gain
    out.numerator = {num_s.back() / den_s[0]};
    out.denominator = {1.0};
    return out;
  }
  // Controllable canonical realization of num/den (den monic).
  std::vector<double> a(den_s.begin(), den_s.end()), b(static_cast<std::size_t>(n + 1), 0.0);
  const double a0 = a[0];
  for (double& v : a) v /= a0;
  for (std::size_t i = 0; i < num_s.size(); ++i) b[static_cast<std::size_t>(n + 1) - num_s.size() + i] = num_s[i] / a0;
  Matrix A = Matrix::Zero(n, n);
  for (int i = 0; i + 1 < n; ++i) A(i, i + 1) = 1.0;
  for (int j = 0; j < n; ++j) A(n - 1, j) = -a[static_cast<std::size_t>(n - j)];
  Vector B = Vector::Zero(n);
  B(n - 1) = 1.0;
  Eigen::RowVectorXd C(n);
  const double d = b[0];
  for (int j = 0; j < n; ++j) C(j) = b[static_cast<std::size_t>(n - j)] - a[static_cast<std::size_t>(n - j)] * d;
  // ZOH: exp([[A, B], [0, 0]] ts) = [[Ad, Bd], [0, I]].
  Matrix aug = Matrix::Zero(n + 1, n + 1);
  aug.topLeftCorner(n, n) = A * ts;
  aug.topRightCorner(n, 1) = B * ts;
  const Matrix e = aug.exp();
  const Matrix Ad = e.topLeftCorner(n, n);
  const Vector Bd = e.topRightCorner(n, 1);
  // Denominator: characteristic polynomial of Ad, from its eigenvalues.
  const Eigen::VectorXcd lam = Ad.eigenvalues();
  std::vector<std::complex<double>> p{1.0};
  for (int i = 0; i < n; ++i) {
    std::vector<std::complex<double>> q(p.size() + 1, 0.0);
    for (std::size_t k = 0; k < p.size(); ++k) {
      q[k] += p[k];
      q[k + 1] -= lam(i) * p[k];
    }
    p = q;
  }
  out.denominator.resize(static_cast<std::size_t>(n + 1));
  for (int i = 0; i <= n; ++i) out.denominator[static_cast<std::size_t>(i)] = p[static_cast<std::size_t>(i)].real();
  // Numerator from the Markov parameters (2.11): b_i = sum_{j<=i} h_j a_{i-j}.
  std::vector<double> h(static_cast<std::size_t>(n + 1));
  h[0] = d;
  Vector apow_b = Bd;
  for (int j = 1; j <= n; ++j) {
    h[static_cast<std::size_t>(j)] = C * apow_b;
    apow_b = Ad * apow_b;
  }
  out.numerator.assign(static_cast<std::size_t>(n + 1), 0.0);
  for (int i = 0; i <= n; ++i)
    for (int j = 0; j <= i; ++j)
      out.numerator[static_cast<std::size_t>(i)] +=
          h[static_cast<std::size_t>(j)] * out.denominator[static_cast<std::size_t>(i - j)];
  return out;
}

RowForm common_denominator_row(const TransferMatrix& tm, int row) {
  // Distinct denominators of the row; each channel's numerator is multiplied by the others.
  std::vector<Polynomial> distinct;
  std::vector<std::size_t> which(static_cast<std::size_t>(tm.nu));
  for (int j = 0; j < tm.nu; ++j) {
    const DiscreteTransferFunction ch = tm.channel(row, j).normalized();
    std::size_t k = 0;
    while (k < distinct.size() && !same_polynomial(distinct[k], ch.denominator)) ++k;
    if (k == distinct.size()) distinct.push_back(ch.denominator);
    which[static_cast<std::size_t>(j)] = k;
  }
  RowForm form;
  form.denominator = {1.0};
  for (const auto& d : distinct) form.denominator = poly_multiply(form.denominator, d);
  for (int j = 0; j < tm.nu; ++j) {
    Polynomial b = tm.channel(row, j).normalized().delayed_numerator();
    for (std::size_t k = 0; k < distinct.size(); ++k)
      if (k != which[static_cast<std::size_t>(j)]) b = poly_multiply(b, distinct[k]);
    form.numerators.push_back(b);
  }
  return form;
}

int minimum_residual_order(const TransferMatrix& tm) {
  int n = 0;
  for (int i = 0; i < tm.ny; ++i) {
    const RowForm f = common_denominator_row(tm, i);
    n = std::max(n, degree(f.denominator));
    for (const auto& b : f.numerators) n = std::max(n, degree(b));
  }
  return n;
}

ArmarkovModel armarkov_from_transfer_matrix(const TransferMatrix& tm, int mu, int n) {
  if (auto e = tm.validate()) throw DesignError("transfer matrix: " + *e);
  if (mu < 1) throw DesignError("ARMarkov conversion: mu must be >= 1");
  if (n < 0) throw DesignError("ARMarkov conversion: n must be >= 0");
  ArmarkovModel m;
  m.markov_blocks.assign(static_cast<std::size_t>(mu), Matrix::Zero(tm.ny, tm.nu));
  m.ar_blocks.assign(static_cast<std::size_t>(n), Matrix::Zero(tm.ny, tm.ny));
  m.input_blocks.assign(static_cast<std::size_t>(n), Matrix::Zero(tm.ny, tm.nu));
  for (int i = 0; i < tm.ny; ++i) {
    const RowForm f = common_denominator_row(tm, i);
    // p = first mu terms of 1/a: p*a = 1 + (terms at lags >= mu), p*b starts with h_0..h_{mu-1}.
    const Polynomial p = poly_series({1.0}, f.denominator, mu);
    const Polynomial pa = poly_multiply(p, f.denominator);
    const int need = std::max(degree(f.denominator), [&] {
      int d = 0;
      for (const auto& b : f.numerators) d = std::max(d, degree(b));
      return d;
    }());
    if (need > n)
      throw DesignError("ARMarkov conversion: output " + std::to_string(i + 1) + " needs residual order n >= " +
                        std::to_string(need) + " for an exact form, got n = " + std::to_string(n));
    for (int j = 1; j <= n; ++j) {
      const std::size_t lag = static_cast<std::size_t>(mu + j - 1);
      m.ar_blocks[static_cast<std::size_t>(j - 1)](i, i) = lag < pa.size() ? pa[lag] : 0.0;
    }
    for (int c = 0; c < tm.nu; ++c) {
      const Polynomial pb = poly_multiply(p, f.numerators[static_cast<std::size_t>(c)]);
      for (int l = 0; l < mu; ++l)
        m.markov_blocks[static_cast<std::size_t>(l)](i, c) =
            static_cast<std::size_t>(l) < pb.size() ? pb[static_cast<std::size_t>(l)] : 0.0;
      for (int j = 1; j <= n; ++j) {
        const std::size_t lag = static_cast<std::size_t>(mu + j - 1);
        m.input_blocks[static_cast<std::size_t>(j - 1)](i, c) = lag < pb.size() ? pb[lag] : 0.0;
      }
    }
  }
  return m;
}

std::vector<Matrix> impulse_response(const TransferMatrix& tm, int length) {
  std::vector<Matrix> h(static_cast<std::size_t>(std::max(length, 0)), Matrix::Zero(tm.ny, tm.nu));
  for (int i = 0; i < tm.ny; ++i)
    for (int j = 0; j < tm.nu; ++j) {
      const auto g = tm.channel(i, j).normalized().impulse_response(length);
      for (int k = 0; k < length; ++k) h[static_cast<std::size_t>(k)](i, j) = g[static_cast<std::size_t>(k)];
    }
  return h;
}

}  // namespace armpc
