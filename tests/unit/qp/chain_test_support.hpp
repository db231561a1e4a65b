// Small helpers the move-problem tests share for driving MoveSolverChain (the independent
// reference lives apart, in qp_reference.hpp, and includes nothing of service/core/qp).
#pragma once

#include "core/qp/move_solver_chain.hpp"
#include "unit/qp/qp_reference.hpp"

namespace qp_test {

// The chain's limits for a reference Limits (no soft rows).
inline armpc::qp::MoveLimits to_limits(const Limits& l) {
  armpc::qp::MoveLimits m;
  m.du_min = l.du_min;
  m.du_max = l.du_max;
  m.u_min = l.u_min;
  m.u_max = l.u_max;
  m.y_min.resize(0);
  m.y_max.resize(0);
  return m;
}

// The chain's limits for a problem of `dims` (its soft rows unbounded) with the hard limits of `l`.
inline armpc::qp::MoveLimits to_limits(const armpc::qp::MoveProblemDims& dims, const Limits& l) {
  armpc::qp::MoveLimits m = armpc::qp::MoveLimits::unbounded(dims);
  m.du_min = l.du_min;
  m.du_max = l.du_max;
  m.u_min = l.u_min;
  m.u_max = l.u_max;
  return m;
}

// Default options with only the given stages enabled.
inline armpc::qp::MoveSolverOptions only(std::uint32_t stages) {
  armpc::qp::MoveSolverOptions o;
  o.stages = stages;
  return o;
}

}  // namespace qp_test
