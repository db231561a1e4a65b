// Shared vocabulary of the core: Eigen aliases and the error type for bad setup input.
#pragma once

#include <Eigen/Dense>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace armpc {

using Matrix = Eigen::MatrixXd;
using Vector = Eigen::VectorXd;

/// Thrown at setup (design, conversion, configuration) when the input cannot be used.
/// The message names the offending quantity. Per-interval steps never throw.
class DesignError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// Result of an options struct's validate(): empty when valid, else what is wrong.
using Validation = std::optional<std::string>;

inline bool all_finite(const Matrix& m) { return m.allFinite(); }

}  // namespace armpc
