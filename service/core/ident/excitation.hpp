// Open-loop test signals for identification (thesis 4.1: the input must excite the plant
// persistently, of an order above the model's parameters per input):
// - PRBS: a maximal-length binary sequence (Fibonacci LFSR of degree m, period 2^m - 1) held
//   for `switching_samples` samples per bit, levels offset +- amplitude. Its spectrum is flat up
//   to about 1 / (switching_samples Ts); input j runs the same sequence shifted by j P / nu bits,
//   so two inputs are uncorrelated to 1 / P (the m-sequence's off-peak autocorrelation).
// - steps: one input at a time, a doublet +amplitude for `switching_samples`, -amplitude for as
//   long, then rest at the offset until the next input's turn; repeated to the length.
#pragma once

#include <cstdint>

#include "core/common.hpp"
#include "core/enum_names.hpp"

namespace armpc::ident {

enum class ExcitationShape { prbs, steps };
inline constexpr std::array<EnumName<ExcitationShape>, 2> kExcitationShapeNames{
    {{ExcitationShape::prbs, "prbs"}, {ExcitationShape::steps, "steps"}}};

struct ExcitationOptions {
  ExcitationShape shape = ExcitationShape::prbs;
  int inputs = 1;
  long samples = 1000;
  int switching_samples = 1;  ///< PRBS bit length / step hold, in samples
  Vector amplitude;           ///< per input; empty: 1
  Vector offset;              ///< per input; empty: 0
  std::uint32_t seed = 1;     ///< PRBS register start (any value; 0 is mapped to 1)

  Validation validate() const;
};

/// The test signal, inputs x samples. Throws DesignError when the options do not validate.
Matrix excitation_signal(const ExcitationOptions& options);

/// One period of the maximal-length sequence of degree m (3..24) from `seed` as 0/1 bits.
std::vector<int> maximal_length_sequence(int degree, std::uint32_t seed);

/// Smallest LFSR degree (>= 3) whose period covers `bits` bits, at most 24.
int prbs_degree(long bits);

}  // namespace armpc::ident
