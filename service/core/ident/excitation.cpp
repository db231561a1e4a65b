#include "core/ident/excitation.hpp"

#include <array>
#include <cmath>

namespace armpc::ident {

namespace {
// Feedback taps of maximal-length Fibonacci LFSRs, degree 3..24 (Xilinx XAPP052, table 3).
const std::array<std::vector<int>, 25> kTaps{{{},
                                              {},
                                              {},
                                              {3, 2},
                                              {4, 3},
                                              {5, 3},
                                              {6, 5},
                                              {7, 6},
                                              {8, 6, 5, 4},
                                              {9, 5},
                                              {10, 7},
                                              {11, 9},
                                              {12, 6, 4, 1},
                                              {13, 4, 3, 1},
                                              {14, 5, 3, 1},
                                              {15, 14},
                                              {16, 15, 13, 4},
                                              {17, 14},
                                              {18, 11},
                                              {19, 6, 2, 1},
                                              {20, 17},
                                              {21, 19},
                                              {22, 21},
                                              {23, 18},
                                              {24, 23, 22, 17}}};
}  // namespace

Validation ExcitationOptions::validate() const {
  if (inputs < 1 || inputs > 64) return std::string("excitation: inputs must be in 1..64");
  if (samples < 1 || samples > 100000000) return std::string("excitation: samples must be in 1..1e8");
  if (switching_samples < 1) return std::string("excitation: the switching time must be at least one sample");
  if (amplitude.size() != 0 && amplitude.size() != inputs)
    return "excitation: amplitude needs one value per input (" + std::to_string(inputs) + ")";
  if (offset.size() != 0 && offset.size() != inputs)
    return "excitation: offset needs one value per input (" + std::to_string(inputs) + ")";
  if (amplitude.size() && (!amplitude.allFinite() || (amplitude.array() <= 0.0).any()))
    return std::string("excitation: every amplitude must be finite and > 0");
  if (offset.size() && !offset.allFinite()) return std::string("excitation: every offset must be finite");
  return std::nullopt;
}

std::vector<int> maximal_length_sequence(int degree, std::uint32_t seed) {
  if (degree < 3 || degree > 24) throw DesignError("maximal_length_sequence: degree must be in 3..24");
  const std::uint32_t mask = (1u << degree) - 1u;
  std::uint32_t state = seed & mask;
  if (state == 0) state = 1;  // the all-zero state is the LFSR's fixed point
  const long period = (1L << degree) - 1;
  std::vector<int> bits(static_cast<std::size_t>(period));
  for (long i = 0; i < period; ++i) {
    bits[static_cast<std::size_t>(i)] = static_cast<int>(state & 1u);
    std::uint32_t feedback = 0;
    for (int tap : kTaps[static_cast<std::size_t>(degree)]) feedback ^= (state >> (degree - tap)) & 1u;
    state = (state >> 1) | (feedback << (degree - 1));
  }
  return bits;
}

int prbs_degree(long bits) {
  int m = 3;
  while (m < 24 && (1L << m) - 1 < bits) ++m;
  return m;
}

Matrix excitation_signal(const ExcitationOptions& o) {
  if (auto e = o.validate()) throw DesignError(*e);
  const Vector amplitude = o.amplitude.size() ? o.amplitude : Vector::Ones(o.inputs);
  const Vector offset = o.offset.size() ? o.offset : Vector::Zero(o.inputs);
  Matrix u(o.inputs, o.samples);
  const long hold = o.switching_samples;
  if (o.shape == ExcitationShape::prbs) {
    const long bits_needed = (o.samples + hold - 1) / hold;
    const std::vector<int> seq = maximal_length_sequence(prbs_degree(bits_needed), o.seed);
    const long period = static_cast<long>(seq.size());
    for (int j = 0; j < o.inputs; ++j)
      for (long k = 0; k < o.samples; ++k) {
        const long bit = (k / hold + j * period / o.inputs) % period;
        u(j, k) = offset(j) + (seq[static_cast<std::size_t>(bit)] ? amplitude(j) : -amplitude(j));
      }
    return u;
  }
  // steps: a turn is 4 holds: +a, -a, then two at rest, one input per turn.
  for (long k = 0; k < o.samples; ++k) {
    const long slot = k / hold, turn = slot / 4, phase = slot % 4;
    const int active = static_cast<int>(turn % o.inputs);
    for (int j = 0; j < o.inputs; ++j)
      u(j, k) = offset(j) + (j != active ? 0.0 : phase == 0 ? amplitude(j) : phase == 1 ? -amplitude(j) : 0.0);
  }
  return u;
}

}  // namespace armpc::ident
