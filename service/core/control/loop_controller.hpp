// One loop's controllers working together every interval: shared history, each controller's
// free response and move, and the alpha blend (11.1; the tuning surface of 11.8 with three).
#pragma once

#include <algorithm>
#include <array>
#include <memory>

#include "core/control/controller.hpp"
#include "core/control/predictor.hpp"
#include "core/qp/move_solver_chain.hpp"

namespace armpc {

/// Move limits of a loop (per input); +-infinity where absent. All four empty means unlimited.
/// The move problem's type (qp::MoveLimits) with no soft rows: one type from the loops file to
/// the solver chain.
using MoveLimits = qp::MoveLimits;

/// Soft output limits of a loop (per output; 6.13's predicted outputs y(k+1..k+N2|k) of every
/// controller): kept inside [y_min, y_max] whenever the input limits allow it, otherwise violated
/// by the least weighted amount. Exact L1 penalty: a weight is the cost of one unit of violation
/// at one predicted sample, so it must exceed the multiplier the limit would have as a hard row
/// (the default, kDefaultOutputLimitWeight, does for outputs of order one). Empty vectors: none.
struct OutputLimits {
  Vector y_min, y_max;                ///< ny each; +-infinity where absent
  Vector y_min_weight, y_max_weight;  ///< ny each; > 0 and finite
  static OutputLimits none(int ny);
  bool any_finite() const;
  Validation validate(int ny) const;
};
inline constexpr double kDefaultOutputLimitWeight = 1e5;

struct LoopDesign {
  ArmarkovModel model;
  /// Two controllers: alpha blends controllers[0] (alpha = 0) and controllers[1] (alpha = 1).
  /// Three: controllers[2] is the fail-safe; `failsafe` weight blends toward it (11.8).
  std::vector<ControllerTuning> controllers;
  MoveLimits limits;
  /// Options of every controller's constrained solver chain (used when any limit is finite).
  qp::MoveSolverOptions solver;
  /// Soft output limits (empty vectors: none). They make the loop constrained (a solver chain
  /// per controller, with one soft row per limited output and predicted sample).
  OutputLimits output_limits{};
  /// Setpoint preview: step() takes the reference trajectory r(k+1..k+N) over the longest
  /// horizon N (reference_steps()), not one constant r.
  bool reference_preview = false;
  Validation validate() const;
};

/// The loop's design with some outputs out of service (bit i: output i + 1) in every
/// controller: their rows deleted from the objective (ControllerTuning::outputs_out_of_service).
LoopDesign without_outputs(LoopDesign design, std::uint32_t outputs_out_of_service);

/// How one controller's move was found this interval.
struct ControllerSolveReport {
  bool constrained = false;  ///< false: unconstrained gain (no finite limit)
  qp::Stage stage = qp::Stage::shortcut;
  qp::SolveStatus status = qp::SolveStatus::solved;
  int iterations = 0;
  std::int64_t time_ns = 0;
  bool recovering = false;  ///< u(k-1) outside the limits: moving back at the rate limit
};
const char* solver_path_name(const ControllerSolveReport& r);

/// What one interval produced.
struct LoopMove {
  Vector du;  ///< applied move du(k) (nu)
  Vector u;   ///< u(k) = u(k-1) + du(k)
  double alpha = 0.0;
  double failsafe = 0.0;
  std::vector<Vector> controller_moves;        ///< each controller's full dU (M_c nu)
  std::vector<ControllerSolveReport> reports;  ///< one per controller
  Vector prediction_error;                     ///< y(k) - y(k|k-1) of controller 0: model residual for supervision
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
  /// Measured disturbances of the model (feed-forward; 0: none).
  int nd() const { return design_.model.nd(); }

  /// Start (or re-anchor after a gap) from a steady operating point: bumpless. The measured
  /// disturbances (nd entries) steady at d; zero when not given.
  void reset(const Vector& y, const Vector& u_applied);
  void reset(const Vector& y, const Vector& u_applied, const Vector& measured_disturbance);
  /// One interval: y(k) measured, u(k-1) applied (as the plant reports), setpoint r: ny entries
  /// (a constant reference) or, with reference_preview, reference_steps() ny entries stacked
  /// [r(k+1); ..; r(k+N)] (each controller reads its own N2 of them; r(k+N2) is its steady-state
  /// reference); alpha in [0,1], failsafe weight in [0,1] (three controllers). No heap allocation.
  /// The measured disturbances are held at their last value (a loop with none: nothing to hold).
  const LoopMove& step(const Vector& y, const Vector& u_applied_prev, const Vector& setpoint, double alpha,
                       double failsafe = 0.0);
  /// The same with the measured disturbances d(k) (nd entries, measured with y(k)): the
  /// feed-forward, d held at d(k) over the horizon in every controller's free response.
  const LoopMove& step(const Vector& y, const Vector& u_applied_prev, const Vector& measured_disturbance,
                       const Vector& setpoint, double alpha, double failsafe = 0.0);
  const LoopMove& last() const { return move_; }
  /// Adds the lines the next step() reads first: the look-ahead's plan (core/prefetch.hpp).
  void plan_prefetch(PrefetchPlan& plan) const;
  /// Takes over `other`'s history, filter states and last move (a design of the same model and
  /// observers, e.g. the same loop with an output out of service): switching between the two
  /// at an interval boundary is bumpless. No heap allocation. False (nothing changed) when
  /// their states differ in shape.
  bool continue_from(const LoopController& other);
  /// Between two intervals (an operator's change): new input limits and soft output limit values
  /// (the weights stay the configured ones). The next step's move obeys them, its rate limit
  /// counted from the input the plant reports (bumpless; outside a narrowed box the inputs
  /// recover at their rate limit). Nothing changes and the reason is returned when they are
  /// invalid, when the loop has no move problem (configured without any limit) or when an
  /// output limit was not configured (its soft rows do not exist).
  Validation update_limits(const MoveLimits& limits, const Vector& y_min, const Vector& y_max);
  /// Reference samples step() reads: the longest prediction horizon with a preview, else 1.
  int reference_steps() const { return reference_steps_; }
  /// Soft output rows of controller i's move problem (0 without output limits).
  Eigen::Index soft_rows(std::size_t i) const { return i < soft_rows_.size() ? soft_rows_[i] : 0; }
  /// Controller i's solver chain; nullptr when the loop is unconstrained (no chain).
  const qp::MoveSolverChain* chain(std::size_t i) const { return i < chains_.size() ? &chains_[i] : nullptr; }

 private:
  void fold_filter_update();
  const LoopMove& advance(const Vector& y, const Vector& u_applied_prev, const Vector* measured_disturbance,
                          const Vector& setpoint, double alpha, double failsafe);
  /// Controller i's soft output rows: one per limited output (two when its limits weigh
  /// differently) and predicted sample, each row scaled by weight / soft_l1_weight so that the
  /// chain's one L1 weight becomes the limit's own (a row scaled by c has slack c |violation|).
  struct SoftRow {
    Eigen::Index output = 0;
    double scale = 1.0;
    bool lower = false, upper = false;  // which of the output's limits the row carries
  };
  std::vector<SoftRow> soft_rows_per_step() const;
  /// The chain's limits of controller i from the loop's (soft rows scaled as SoftRow says).
  qp::MoveLimits chain_limits(std::size_t i, const MoveLimits& in, const Vector& y_min, const Vector& y_max) const;
  std::vector<SoftRow> soft_;

  LoopDesign design_;
  std::vector<std::unique_ptr<ControllerDesign>> designs_;
  // Setup and reset only: they build the maps and the steady start. Per interval the loop's
  // history lives in state_ alone (its lags and filter states are shifted there in place).
  LoopHistory history_;
  std::vector<FreeResponsePredictor> predictors_;
  // The interval as one linear map (PredictionMap folded into each controller's gain or QP
  // linear term at setup): step_out_ = step_map_ state_ with
  //   state_    = [r; vec(y lags); vec(u lags); vec(d lags); vec(x^f of controller 0); vec(x^f of 1); ..]
  //   step_out_ = [dU*_0 or q_0; dU*_1 or q_1; ..; x^f(k) of each controller whose C has lags;
  //                f(k+1|k) of controller 0],
  // state_ taken after the lags are shifted, with the residual and the filter (7.9) folded in
  // (fold_filter_update). Row-major: a few outputs of a long state, each a contiguous dot product.
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> step_map_;
  Vector state_, step_out_;
  Eigen::Index y_at_ = 0, u_at_ = 0, d_at_ = 0;  // d lags: measured disturbances (empty without)
  // Per controller (at most three) offsets and sizes, inline in the object: every interval reads
  // them, and at 10,000 loops each separate heap block is a cache miss of its own
  // (docs/performance-notes.md, "Scale, fourth pass").
  struct PerController {
    std::array<Eigen::Index, 3> at{};
    std::size_t n = 0;
    void push_back(Eigen::Index v) { at[n++] = v; }
    std::size_t size() const { return n; }
    Eigen::Index operator[](std::size_t i) const { return at[i]; }
    bool operator!=(const PerController& o) const {
      return n != o.n || !std::equal(at.begin(), at.begin() + static_cast<std::ptrdiff_t>(n), o.at.begin());
    }
  };
  PerController xf_at_, out_at_;
  int reference_steps_ = 1;
  // Per controller: the first row of step_out_ that holds its soft rows' scaled free response
  // (scale times f of (6.15) at the limited outputs), and how many there are.
  PerController soft_at_, soft_rows_;
  // Per controller: the first row of step_out_ that holds x^f(k) (-1 when C = 1: no filter
  // state is carried) and the size of its filter state in state_ (see fold_filter_update).
  PerController xf_row_, xf_size_;
  std::vector<Vector> linear_;
  std::vector<qp::MoveSolverChain> chains_;  // empty when every limit is infinite
  Vector next_prediction_;
  LoopMove move_;
};

}  // namespace armpc
