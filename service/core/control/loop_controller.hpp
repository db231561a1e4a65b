// One loop's controllers working together every interval: shared history, each controller's
// free response and move, and the alpha blend (11.1; the tuning surface of 11.8 with three).
#pragma once

#include <memory>

#include "core/control/controller.hpp"
#include "core/control/predictor.hpp"
#include "core/qp/move_solver_chain.hpp"

namespace armpc {

/// Move limits of a loop (per input); +-infinity where absent. All four empty means unlimited.
struct MoveLimits {
  Vector du_min, du_max, u_min, u_max;
  static MoveLimits unlimited(int nu);
  bool any_finite() const;
  Validation validate(int nu) const;
};

struct LoopDesign {
  ArmarkovModel model;
  /// Two controllers: alpha blends controllers[0] (alpha = 0) and controllers[1] (alpha = 1).
  /// Three: controllers[2] is the fail-safe; `failsafe` weight blends toward it (11.8).
  std::vector<ControllerTuning> controllers;
  MoveLimits limits;
  /// Options of every controller's constrained solver chain (used when any limit is finite).
  qp::MoveSolverOptions solver;
  Validation validate() const;
};

/// How one controller's move was found this interval.
struct ControllerSolveReport {
  bool constrained = false;  ///< false: unconstrained gain (no finite limit)
  qp::Stage stage = qp::Stage::shortcut;
  qp::SolveStatus status = qp::SolveStatus::solved;
  int iterations = 0;
  std::int64_t time_ns = 0;
  bool recovering = false;   ///< u(k-1) outside the limits: moving back at the rate limit
};
const char* solver_path_name(const ControllerSolveReport& r);

/// What one interval produced.
struct LoopMove {
  Vector du;        ///< applied move du(k) (nu)
  Vector u;         ///< u(k) = u(k-1) + du(k)
  double alpha = 0.0;
  double failsafe = 0.0;
  std::vector<Vector> controller_moves;  ///< each controller's full dU (M_c nu)
  std::vector<ControllerSolveReport> reports;  ///< one per controller
  Vector prediction_error;  ///< y(k) - y(k|k-1) of controller 0: model residual for supervision
};

class LoopController {
 public:
  /// Setup: validates and designs every controller. Throws DesignError.
  explicit LoopController(LoopDesign design);

  const LoopDesign& design() const { return design_; }
  const ControllerDesign& controller(std::size_t i) const { return *designs_[i]; }
  std::size_t controllers() const { return designs_.size(); }
  int ny() const { return design_.model.ny(); }
  int nu() const { return design_.model.nu(); }

  /// Start (or re-anchor after a gap) from a steady operating point: bumpless.
  void reset(const Vector& y, const Vector& u_applied);
  /// One interval: y(k) measured, u(k-1) applied (as the plant reports), setpoint r (ny),
  /// alpha in [0,1], failsafe weight in [0,1] (three controllers). No heap allocation.
  const LoopMove& step(const Vector& y, const Vector& u_applied_prev, const Vector& setpoint, double alpha,
                       double failsafe = 0.0);
  const LoopMove& last() const { return move_; }
  /// Controller i's solver chain; nullptr when the loop is unconstrained (no chain).
  const qp::MoveSolverChain* chain(std::size_t i) const { return i < chains_.size() ? &chains_[i] : nullptr; }

 private:
  void fold_filter_update();

  LoopDesign design_;
  std::vector<std::unique_ptr<ControllerDesign>> designs_;
  // Setup and reset only: they build the maps and the steady start. Per interval the loop's
  // history lives in state_ alone (its lags and filter states are shifted there in place).
  LoopHistory history_;
  std::vector<FreeResponsePredictor> predictors_;
  // The interval as one linear map (PredictionMap folded into each controller's gain or QP
  // linear term at setup): step_out_ = step_map_ state_ with
  //   state_    = [r; vec(y lags); vec(u lags); vec(x^f of controller 0); vec(x^f of 1); ..]
  //   step_out_ = [dU*_0 or q_0; dU*_1 or q_1; ..; x^f(k) of each controller whose C has lags;
  //                f(k+1|k) of controller 0],
  // state_ taken after the lags are shifted, with the residual and the filter (7.9) folded in
  // (fold_filter_update). Row-major: a few outputs of a long state, each a contiguous dot product.
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> step_map_;
  Vector state_, step_out_;
  Eigen::Index y_at_ = 0, u_at_ = 0;
  std::vector<Eigen::Index> xf_at_, out_at_;
  // Per controller: the first row of step_out_ that holds x^f(k) (-1 when C = 1: no filter
  // state is carried) and the size of its filter state in state_ (see fold_filter_update).
  std::vector<Eigen::Index> xf_row_, xf_size_;
  std::vector<Vector> linear_;
  std::vector<qp::MoveSolverChain> chains_;  // empty when every limit is infinite
  Vector next_prediction_;
  LoopMove move_;
};

}  // namespace armpc
