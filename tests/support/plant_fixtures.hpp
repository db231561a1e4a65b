// Plants more than one test or benchmark drives, written once.
#pragma once

#include "core/model/transfer_function.hpp"

namespace armpc::test {

// A 4x4 plant with a different first-order time constant (and gain) on every channel, delays
// 1-3 samples, Ts 1: row-wise common denominators give each output a fourth-order
// denominator a_i (the solver benchmarks' and the limit-cycle tests' MIMO plant).
inline TransferMatrix plant_4x4() {
  TransferMatrix p{4, 4, {}};
  const double gain[4][4] = {{1.0, 0.4, -0.3, 0.2}, {0.3, 1.2, 0.25, -0.2},
                             {-0.2, 0.3, 0.9, 0.35}, {0.25, -0.15, 0.3, 1.1}};
  const double tau[4][4] = {{5.0, 8.0, 12.0, 6.5}, {9.0, 4.0, 7.0, 11.0},
                            {10.0, 6.0, 3.5, 8.5}, {7.5, 13.0, 5.5, 4.5}};
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j)
      p.channels.push_back(c2d_zero_order_hold({gain[i][j]}, {tau[i][j], 1.0}, 1.0, 1 + (i + j) % 3));
  return p;
}

}  // namespace armpc::test
