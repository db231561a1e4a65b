#include "core/analysis/minimum_variance.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "core/ident/least_squares.hpp"

namespace armpc::analysis {

namespace {

struct Estimate {
  double variance = 0.0, mv_variance = 0.0;
  double index() const { return mv_variance / variance; }
};

// AR(p) by least squares on the mean-removed series, then sigma_mv^2 from 1/A's first d terms.
Estimate estimate(const Eigen::Ref<const Vector>& e_raw, int delay, int p) {
  const Vector e = e_raw.array() - e_raw.mean();
  const Eigen::Index n = e.size();
  const double variance = e.squaredNorm() / static_cast<double>(n);
  if (!(variance > 0.0)) throw DesignError("minimum-variance index: the error series is constant");
  const Eigen::Index rows = n - p;
  Matrix phi(rows, p);
  for (int j = 0; j < p; ++j) phi.col(j) = e.segment(p - 1 - j, rows);
  const Vector target = e.tail(rows);
  const Vector a = phi.colPivHouseholderQr().solve(target);  // e(k) = sum_j a_j e(k-j) + a(k)
  const double innovation = (target - phi * a).squaredNorm() / static_cast<double>(rows - p);
  // psi: impulse response of 1 / (1 - sum a_j q^-j), psi_0 = 1.
  Vector psi = Vector::Zero(delay);
  psi(0) = 1.0;
  for (int i = 1; i < delay; ++i)
    for (int j = 1; j <= std::min(i, p); ++j) psi(i) += a(j - 1) * psi(i - j);
  return {variance, innovation * psi.squaredNorm()};
}

}  // namespace

Validation MinimumVarianceOptions::validate() const {
  if (ar_order < 1 || ar_order > 200) return "ar_order must be in [1, 200], got " + std::to_string(ar_order);
  if (batches < 2 || batches > 100) return "batches must be in [2, 100], got " + std::to_string(batches);
  return std::nullopt;
}

MinimumVarianceIndex minimum_variance_index(const Eigen::Ref<const Vector>& error, int delay,
                                            const MinimumVarianceOptions& options) {
  if (auto e = options.validate()) throw DesignError("minimum-variance index: " + *e);
  if (delay < 1) throw DesignError("minimum-variance index: the delay must be at least 1 sample, got " + std::to_string(delay));
  if (error.size() < options.min_samples())
    throw DesignError("minimum-variance index: " + std::to_string(error.size()) + " samples, at least " +
                      std::to_string(options.min_samples()) + " needed (10 p per batch)");
  if (!error.allFinite()) throw DesignError("minimum-variance index: the error series is not finite");
  const Estimate whole = estimate(error, delay, options.ar_order);
  const Eigen::Index batch = error.size() / options.batches;
  Vector per_batch(options.batches);
  for (int b = 0; b < options.batches; ++b)
    per_batch(b) = estimate(error.segment(b * batch, batch), delay, options.ar_order).index();
  const double mean = per_batch.mean();
  const double spread = std::sqrt((per_batch.array() - mean).square().sum() / (options.batches - 1));
  MinimumVarianceIndex r;
  r.index = whole.index();
  r.variance = whole.variance;
  r.mv_variance = whole.mv_variance;
  r.half_width = ident::student_t_quantile(0.975, options.batches - 1) * spread / std::sqrt(static_cast<double>(options.batches));
  return r;
}

std::vector<int> output_delays(const std::vector<Matrix>& markov_blocks, double zero_tolerance) {
  if (markov_blocks.empty()) return {};
  const Eigen::Index ny = markov_blocks.front().rows();
  std::vector<int> delays(static_cast<std::size_t>(ny), static_cast<int>(markov_blocks.size()));
  for (Eigen::Index i = 0; i < ny; ++i)
    for (std::size_t j = 0; j < markov_blocks.size(); ++j)
      if (markov_blocks[j].row(i).cwiseAbs().maxCoeff() > zero_tolerance) {
        delays[static_cast<std::size_t>(i)] = std::max(1, static_cast<int>(j));
        break;
      }
  return delays;
}

}  // namespace armpc::analysis
