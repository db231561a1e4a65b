#include "core/ident/data.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace armpc::ident {

std::string signal_name(const std::vector<std::string>& names, const std::string& prefix, Eigen::Index index) {
  if (index >= 0 && static_cast<std::size_t>(index) < names.size() && !names[static_cast<std::size_t>(index)].empty())
    return names[static_cast<std::size_t>(index)];
  return prefix + std::to_string(index + 1);
}

void check_finite(const Matrix& signals, const std::string& what, const std::vector<std::string>& names) {
  // Column-major walk: the earliest bad sample is reported first.
  for (Eigen::Index k = 0; k < signals.cols(); ++k)
    for (Eigen::Index i = 0; i < signals.rows(); ++i) {
      const double v = signals(i, k);
      if (!std::isfinite(v)) {
        std::ostringstream os;
        os << what << " " << signal_name(names, what == "input" ? "u" : (what == "output" ? "y" : "s"), i) << " is "
           << (std::isnan(v) ? "NaN" : (v > 0 ? "+Inf" : "-Inf")) << " at sample " << k << " (0-based column index)";
        throw DesignError(os.str());
      }
    }
}

void check_data(const Matrix& outputs, const Matrix& inputs, Eigen::Index min_samples,
                const std::vector<std::string>& output_names, const std::vector<std::string>& input_names) {
  if (outputs.rows() < 1) throw DesignError("identification data: no output signals (Y has 0 rows)");
  if (inputs.rows() < 1) throw DesignError("identification data: no input signals (U has 0 rows)");
  if (outputs.cols() != inputs.cols())
    throw DesignError("identification data: outputs have " + std::to_string(outputs.cols()) +
                      " samples but inputs have " + std::to_string(inputs.cols()) +
                      " (Y and U must have one column per sample, same length)");
  if (!output_names.empty() && static_cast<Eigen::Index>(output_names.size()) != outputs.rows())
    throw DesignError("identification data: " + std::to_string(output_names.size()) + " output names for " +
                      std::to_string(outputs.rows()) + " outputs");
  if (!input_names.empty() && static_cast<Eigen::Index>(input_names.size()) != inputs.rows())
    throw DesignError("identification data: " + std::to_string(input_names.size()) + " input names for " +
                      std::to_string(inputs.rows()) + " inputs");
  check_finite(outputs, "output", output_names);
  check_finite(inputs, "input", input_names);
  if (outputs.cols() < min_samples)
    throw DesignError("identification data: too few samples: " + std::to_string(outputs.cols()) + " given, " +
                      std::to_string(min_samples) + " needed");
}

void check_excitation(const Matrix& outputs, const Matrix& inputs, const std::vector<std::string>& output_names,
                      const std::vector<std::string>& input_names) {
  auto check = [](const Matrix& signals, const char* what, const char* prefix, const std::vector<std::string>& names,
                  const char* why) {
    for (Eigen::Index i = 0; i < signals.rows(); ++i) {
      const double lo = signals.row(i).minCoeff(), hi = signals.row(i).maxCoeff();
      if (hi - lo <= 1e-12 * std::max({1.0, std::abs(lo), std::abs(hi)})) {
        std::ostringstream os;
        os << "identification data: " << what << " " << signal_name(names, prefix, i) << " is constant (" << lo
           << ") over all " << signals.cols() << " samples: " << why;
        throw DesignError(os.str());
      }
    }
  };
  if (outputs.cols() < 2 || inputs.cols() < 2) return;  // check_data reports too few samples
  check(outputs, "output", "y", output_names, "a stuck sensor or a disconnected signal; there is nothing to identify");
  check(inputs, "input", "u", input_names, "it excites nothing; step or perturb it while logging");
}

Matrix Trend::values(Eigen::Index first, Eigen::Index count) const {
  const Eigen::Index rows = offset.size();
  Matrix t(rows, count);
  for (Eigen::Index k = 0; k < count; ++k) t.col(k) = offset + slope * static_cast<double>(first + k);
  return t;
}

Matrix Trend::remove(const Matrix& signals, Eigen::Index first) const {
  if (kind == DetrendKind::kNone && offset.size() == 0) return signals;
  if (signals.rows() != offset.size()) throw DesignError("trend: signal count differs from the fitted trend");
  return signals - values(first, signals.cols());
}

Matrix Trend::restore(const Matrix& signals, Eigen::Index first) const {
  if (kind == DetrendKind::kNone && offset.size() == 0) return signals;
  if (signals.rows() != offset.size()) throw DesignError("trend: signal count differs from the fitted trend");
  return signals + values(first, signals.cols());
}

Detrended detrend(const Matrix& signals, DetrendKind kind) {
  check_finite(signals, "signal");
  const Eigen::Index rows = signals.rows(), n = signals.cols();
  Detrended d;
  d.trend.kind = kind;
  d.trend.offset = Vector::Zero(rows);
  d.trend.slope = Vector::Zero(rows);
  if (kind == DetrendKind::kNone) {
    d.signals = signals;
    return d;
  }
  if (n < 1) throw DesignError("detrend: no samples");
  if (kind == DetrendKind::kMean) {
    d.trend.offset = signals.rowwise().mean();
  } else {
    if (n < 2) throw DesignError("detrend: a linear trend needs at least 2 samples");
    // Least-squares line offset + slope * k per row, with k centred for conditioning.
    const double kbar = 0.5 * static_cast<double>(n - 1);
    double skk = 0.0;
    for (Eigen::Index k = 0; k < n; ++k) skk += (static_cast<double>(k) - kbar) * (static_cast<double>(k) - kbar);
    const Vector mean = signals.rowwise().mean();
    for (Eigen::Index i = 0; i < rows; ++i) {
      double sky = 0.0;
      for (Eigen::Index k = 0; k < n; ++k) sky += (static_cast<double>(k) - kbar) * (signals(i, k) - mean(i));
      d.trend.slope(i) = sky / skk;
      d.trend.offset(i) = mean(i) - d.trend.slope(i) * kbar;
    }
  }
  d.signals = d.trend.remove(signals, 0);
  return d;
}

Matrix Scaling::apply(const Matrix& signals) const {
  if (signals.rows() != scale.size()) throw DesignError("scaling: signal count differs from the scale vector");
  return scale.cwiseInverse().asDiagonal() * signals;
}

Matrix Scaling::restore(const Matrix& scaled) const {
  if (scaled.rows() != scale.size()) throw DesignError("scaling: signal count differs from the scale vector");
  return scale.asDiagonal() * scaled;
}

Scaling unit_variance_scaling(const Matrix& signals) {
  check_finite(signals, "signal");
  Scaling s;
  s.scale = Vector::Ones(signals.rows());
  if (signals.cols() < 2) return s;
  for (Eigen::Index i = 0; i < signals.rows(); ++i) {
    const double m = signals.row(i).mean();
    const double sd = std::sqrt((signals.row(i).array() - m).square().sum() / static_cast<double>(signals.cols() - 1));
    if (sd > 0.0) s.scale(i) = sd;
  }
  return s;
}

DataSplit split_train_validation(const Matrix& outputs, const Matrix& inputs, double train_fraction) {
  if (outputs.cols() != inputs.cols())
    throw DesignError("split: outputs have " + std::to_string(outputs.cols()) + " samples but inputs have " +
                      std::to_string(inputs.cols()));
  if (!(train_fraction > 0.0 && train_fraction < 1.0)) throw DesignError("split: train_fraction must lie in (0, 1)");
  const Eigen::Index n = outputs.cols();
  const auto split = static_cast<Eigen::Index>(std::llround(train_fraction * static_cast<double>(n)));
  if (split < 1 || split >= n)
    throw DesignError("split: " + std::to_string(n) + " samples cannot be split with fraction " +
                      std::to_string(train_fraction) + " into two non-empty parts");
  DataSplit d;
  d.split = split;
  d.train_outputs = outputs.leftCols(split);
  d.train_inputs = inputs.leftCols(split);
  d.validation_outputs = outputs.rightCols(n - split);
  d.validation_inputs = inputs.rightCols(n - split);
  return d;
}

}  // namespace armpc::ident
