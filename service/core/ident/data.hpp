// Identification data: checks on logged input-output records, detrending, scaling and the
// train / validation split (docs/design.md section 4 "Identification"; thesis 2.7: the CSTH data
// were detrended and split 1500 / 1500). Data are matrices with one row per signal and one
// column per sample: outputs Y (ny x N), inputs U (nu x N). Everything that is removed is
// returned so that it can be undone (and recorded with the identified model).
#pragma once

#include "core/common.hpp"
#include "core/enum_names.hpp"

namespace armpc::ident {

/// Throws DesignError when the record cannot be used: no signals, lengths that differ, NaN/Inf
/// (the message names the signal, e.g. "input u2", and the 0-based sample index), or fewer than
/// `min_samples` samples. Signal names default to y1.., u1.. (1-based).
void check_data(const Matrix& outputs, const Matrix& inputs, Eigen::Index min_samples = 1,
                const std::vector<std::string>& output_names = {}, const std::vector<std::string>& input_names = {});

/// Throws DesignError when a signal does not vary over the record (max - min at most 1e-12 of
/// its magnitude): a constant output (a stuck sensor) carries nothing to identify, a constant
/// input excites nothing. Least squares would return an all-zero model that fits exactly.
void check_excitation(const Matrix& outputs, const Matrix& inputs, const std::vector<std::string>& output_names = {},
                      const std::vector<std::string>& input_names = {});

/// Throws DesignError naming `what` + 1-based row and the 0-based sample of the first
/// non-finite entry of `signals` (rows are signals, columns samples).
void check_finite(const Matrix& signals, const std::string& what, const std::vector<std::string>& names = {});

enum class DetrendKind { kNone, kMean, kLinear };
inline constexpr std::array<EnumName<DetrendKind>, 3> kDetrendNames{
    {{DetrendKind::kNone, "none"}, {DetrendKind::kMean, "mean"}, {DetrendKind::kLinear, "linear"}}};

/// What detrend() removed from each signal (row): offset + slope * k, k the 0-based sample.
struct Trend {
  DetrendKind kind = DetrendKind::kNone;
  Vector offset;  ///< per signal
  Vector slope;   ///< per signal, per sample (zero for kMean)

  /// The trend values over samples first .. first + count - 1 (rows x count).
  Matrix values(Eigen::Index first, Eigen::Index count) const;
  /// signals - trend (samples counted from `first`).
  Matrix remove(const Matrix& signals, Eigen::Index first = 0) const;
  /// signals + trend: undoes remove().
  Matrix restore(const Matrix& signals, Eigen::Index first = 0) const;
};

/// Fits and removes a mean or a straight line (least squares) from every row.
struct Detrended {
  Matrix signals;
  Trend trend;
};
Detrended detrend(const Matrix& signals, DetrendKind kind);

/// Per-signal scale factors: scaled = signals / scale (row-wise). A signal with zero spread
/// keeps scale 1 (so that check_excitation later names it instead of a division by zero).
struct Scaling {
  Vector scale;

  Matrix apply(const Matrix& signals) const;   ///< signals ./ scale
  Matrix restore(const Matrix& scaled) const;  ///< scaled .* scale
};
/// Scale each row to unit standard deviation (about its mean).
Scaling unit_variance_scaling(const Matrix& signals);

/// The train / validation split of one record (thesis 2.7: first part identifies, the rest
/// validates). Columns [0, split) train, [split, N) validate.
struct DataSplit {
  Matrix train_outputs, train_inputs;
  Matrix validation_outputs, validation_inputs;
  Eigen::Index split = 0;
};
/// Split at round(train_fraction * N); throws DesignError when either part would be empty or
/// the lengths differ.
DataSplit split_train_validation(const Matrix& outputs, const Matrix& inputs, double train_fraction);

/// Name of signal `index` (0-based) of a group: names[index] when given, else prefix + (index+1).
std::string signal_name(const std::vector<std::string>& names, const std::string& prefix, Eigen::Index index);

}  // namespace armpc::ident
