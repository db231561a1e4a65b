// Plants more than one test or benchmark drives, written once.
#pragma once

#include "core/model/transfer_function.hpp"

namespace armpc::test {

// The thesis plant (8.78), 1/((s+1)(3s+1)(5s+1)) = 1/(15s^3 + 23s^2 + 9s + 1), ZOH at Ts = 1:
// the SISO plant of the examples (Example 8.1), the tests and the benchmarks.
inline TransferMatrix thesis_plant() { return {1, 1, {c2d_zero_order_hold({1.0}, {15.0, 23.0, 9.0, 1.0}, 1.0)}}; }

// The Wood-Berry distillation column (2x2, ZOH at Ts = 1; DC gains 12.8, -18.9 / 6.6, -19.4,
// delays 1, 3 / 7, 3 samples): the MIMO plant of the examples, the tests and the benchmarks.
inline TransferMatrix wood_berry() {
  TransferMatrix p{2, 2, {}};
  p.channels = {c2d_zero_order_hold({12.8}, {16.7, 1.0}, 1.0, 1), c2d_zero_order_hold({-18.9}, {21.0, 1.0}, 1.0, 3),
                c2d_zero_order_hold({6.6}, {10.9, 1.0}, 1.0, 7), c2d_zero_order_hold({-19.4}, {14.4, 1.0}, 1.0, 3)};
  return p;
}

// A 4x4 plant with a different first-order time constant (and gain) on every channel, delays
// 1-3 samples, Ts 1: row-wise common denominators give each output a fourth-order
// denominator a_i (the solver benchmarks' and the limit-cycle tests' MIMO plant).
inline TransferMatrix plant_4x4() {
  TransferMatrix p{4, 4, {}};
  const double gain[4][4] = {
      {1.0, 0.4, -0.3, 0.2}, {0.3, 1.2, 0.25, -0.2}, {-0.2, 0.3, 0.9, 0.35}, {0.25, -0.15, 0.3, 1.1}};
  const double tau[4][4] = {{5.0, 8.0, 12.0, 6.5}, {9.0, 4.0, 7.0, 11.0}, {10.0, 6.0, 3.5, 8.5}, {7.5, 13.0, 5.5, 4.5}};
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j)
      p.channels.push_back(c2d_zero_order_hold({gain[i][j]}, {tau[i][j], 1.0}, 1.0, 1 + (i + j) % 3));
  return p;
}

}  // namespace armpc::test
