#include "core/analysis/loop_assessment.hpp"

#include <cmath>
#include <string>

#include "core/control/certificate.hpp"

namespace armpc::analysis {

namespace {
double row_variance_sum(const Matrix& m) {
  const Eigen::Index n = m.cols();
  return ((m.colwise() - m.rowwise().mean()).rowwise().squaredNorm() / static_cast<double>(n)).sum();
}
bool beyond(double ratio, double limit) { return !(ratio <= limit && ratio >= 1.0 / limit); }
}  // namespace

Validation LoopAssessmentOptions::validate() const {
  if (auto e = minimum_variance.validate()) return e;
  if (!(mismatch_ratio > 1.0 && std::isfinite(mismatch_ratio)))
    return "mismatch_ratio must be a number above 1, got " + std::to_string(mismatch_ratio);
  return std::nullopt;
}

LoopAssessment assess_loop(const Matrix& error, const Matrix& du, const std::vector<int>& delays,
                           const DesignBenchmark& design, std::size_t low, std::size_t high, double alpha,
                           const LoopAssessmentOptions& options, const UnitaryInteractor* interactor) {
  if (auto e = options.validate()) throw DesignError("loop assessment: " + *e);
  if (static_cast<std::size_t>(error.rows()) != delays.size() || error.cols() != du.cols())
    throw DesignError("loop assessment: " + std::to_string(error.rows()) + " outputs, " +
                      std::to_string(delays.size()) + " delays; " + std::to_string(error.cols()) + " error and " +
                      std::to_string(du.cols()) + " du samples");
  if (low >= design.loops.size() || high >= design.loops.size())
    throw DesignError("loop assessment: controller pair beyond the design's " + std::to_string(design.loops.size()));
  if (!du.allFinite()) throw DesignError("loop assessment: du is not finite");
  LoopAssessment a;
  for (Eigen::Index i = 0; i < error.rows(); ++i)
    a.outputs.push_back(minimum_variance_index(error.row(i).transpose(), delays[static_cast<std::size_t>(i)],
                                               options.minimum_variance));
  // The vector AR model has ny^2 p coefficients: ny times the per-output window (else per-output only).
  if (interactor && error.cols() >= options.minimum_variance.min_samples() * error.rows())
    a.multivariable = multivariable_minimum_variance_index(error, *interactor, options.minimum_variance);
  a.measured.weight = alpha;
  a.measured.var_y = row_variance_sum(error);
  a.measured.var_du = row_variance_sum(du);
  a.distance = distance_to_curve(design.curve, a.measured.var_du, a.measured.var_y);
  const LoopMatrices blend = blended_loop(design.loops[low], design.loops[high], alpha);  // (11.3)
  if (spectral_radius(blend.a_cl) < 1.0) {
    a.predicted = closed_loop_variances(blend, design.noise);
    a.ratio_y = a.measured.var_y / a.predicted->sum_y();
    a.ratio_du = a.measured.var_du / a.predicted->sum_du();
    a.mismatch = beyond(a.ratio_y, options.mismatch_ratio) || beyond(a.ratio_du, options.mismatch_ratio);
  }
  return a;
}

}  // namespace armpc::analysis
