// Output prediction for ARM-MPC: the free response f of Y = G dU + f (6.13-6.22) with the
// separated disturbance predictor of chapter 7 (7.8-7.13) and the predicted steady state (8.55).
#pragma once

#include "core/common.hpp"
#include "core/control/tuning.hpp"
#include "core/model/armarkov_model.hpp"

namespace armpc {

/// Past measured outputs, applied inputs, measured disturbances and model residuals x(k) of one
/// loop (shared by its controllers). Lag-indexed: column l holds the value at k - l. Sized once;
/// push() only shifts columns.
class LoopHistory {
 public:
  LoopHistory() = default;
  LoopHistory(const ArmarkovModel& model, int extra_lags);

  /// Fill with a steady operating point (y0 measured with u0 applied for ever): bumpless start.
  void reset(const Vector& y0, const Vector& u0);
  /// The same with the measured disturbances steady at d0 (nd entries).
  void reset(const Vector& y0, const Vector& u0, const Vector& d0);
  /// New sample: y(k) measured and u(k-1) the input the plant reports it applied.
  /// Also computes the model residual x(k) = y(k) - y_m(k) of (7.2)/(7.9).
  void push(const Vector& y, const Vector& u_applied_prev);
  /// The same with the measured disturbances d(k) (nd entries, measured with y(k)).
  void push(const Vector& y, const Vector& u_applied_prev, const Vector& d);

  const Vector& residual() const { return residual_; }  ///< x(k)
  /// y(k - lag), lag >= 0.
  auto y(int lag) const { return y_.col(lag); }
  /// u(k - lag), lag >= 1 (u(k) is being decided).
  auto u(int lag) const { return u_.col(lag - 1); }
  /// d(k - lag), lag >= 0 (nd entries; d(k) is measured with y(k)).
  auto d(int lag) const { return d_.col(lag); }
  int lags() const { return static_cast<int>(y_.cols()); }
  const ArmarkovModel& model() const { return *model_; }
  /// The stored lags: column l of outputs_by_lag() is y(k - l), of inputs_by_lag() u(k - 1 - l),
  /// of disturbances_by_lag() d(k - l).
  const Matrix& outputs_by_lag() const { return y_; }
  const Matrix& inputs_by_lag() const { return u_; }
  const Matrix& disturbances_by_lag() const { return d_; }
  /// Overwrites the stored lags (same sizes as above); the residual is left as it is. For
  /// building linear maps of the history at setup (FreeResponsePredictor::prediction_map).
  void set_lags(const Matrix& outputs_by_lag, const Matrix& inputs_by_lag);
  void set_lags(const Matrix& outputs_by_lag, const Matrix& inputs_by_lag, const Matrix& disturbances_by_lag);
  /// The residual x(k) of push() as one map of [vec(outputs_by_lag()); vec(inputs_by_lag());
  /// vec(disturbances_by_lag())] after the shift (setup: allocates).
  Matrix residual_map() const;

 private:
  void push_shifted(const Vector& y, const Vector& u_applied_prev);  // d lags already shifted
  const ArmarkovModel* model_ = nullptr;
  Matrix y_;  // ny x L: y(k - l)
  Matrix u_;  // nu x L: u(k - 1 - l)
  Matrix d_;  // nd x L: d(k - l)
  Vector residual_;
  Vector scratch_;
  // y_m(k) = these times vec(y_), vec(u_) (7.9); row-major: ny dot products over the lags.
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> model_of_outputs_, model_of_inputs_,
      model_of_disturbances_;
};

/// The free response and steady state as one linear map of a loop's state: with
/// z = [vec(y lags); vec(u lags); vec(d lags); vec(x^f lags)] (column-major vec of
/// outputs_by_lag(), inputs_by_lag(), disturbances_by_lag(), filter_state()),
/// [f; y(k+inf|k)] = [outputs inputs disturbances filter] z. Exact: the prediction is linear and
/// homogeneous in that state (6.15, 7.10, 8.55).
struct PredictionMap {
  Matrix outputs;       ///< (N2 + 1) ny x ny L
  Matrix inputs;        ///< (N2 + 1) ny x nu L
  Matrix disturbances;  ///< (N2 + 1) ny x nd L (measured disturbances, held from d(k) on)
  Matrix filter;        ///< (N2 + 1) ny x ny (nc + 1)
};

/// Free response and steady-state prediction of one controller. Holds the controller's own
/// disturbance-filter state x^f (it depends on C). All workspaces sized at construction.
class FreeResponsePredictor {
 public:
  FreeResponsePredictor() = default;
  FreeResponsePredictor(const ArmarkovModel& model, const ControllerTuning& tuning);

  /// Advance the filtered residual x^f(k) = x(k) / C (7.9) after history.push().
  void update(const LoopHistory& history);
  /// Re-initialise the filter state from the current residual (after reset or a gap).
  void reset(const LoopHistory& history);
  /// Free response over the prediction horizon, stacked [y(k+1|k); ...; y(k+N2|k)] (N2 ny),
  /// and the predicted steady state y(k+inf|k) with future moves zero and the measured
  /// disturbances held at d(k) (feed-forward: their future is unknown, so the last measurement
  /// is the prediction).
  void predict(const LoopHistory& history, Eigen::Ref<Vector> free_response, Eigen::Ref<Vector> steady_state);

  /// The linear map of predict() for histories shaped like `shape` (setup: allocates; built by
  /// running predict() on unit states, so it is the same computation, folded).
  PredictionMap prediction_map(const LoopHistory& shape) const;
  /// x^f(k - l) in column l (ny x (nc + 1)).
  const Matrix& filter_state() const { return xf_; }
  /// The filter 1/C of update() as ny x (nc + 1) coefficients, row i = [1 c_1 .. c_nc] of
  /// output i's C, zero-padded to the longest (setup: allocates).
  Matrix filter_coefficients() const;

  int horizon() const { return n2_; }
  /// Disturbance prediction d(k+i) of the last predict() (i = 1..N2), for diagnostics.
  auto disturbance_prediction(int i) const { return disturbance_.col(i); }

 private:
  const ArmarkovModel* model_ = nullptr;
  int ny_ = 0, nu_ = 0, n2_ = 0, nd_ = 0, extended_ = 0, past_ = 0;
  DisturbanceBeyondHorizon beyond_ = DisturbanceBeyondHorizon::hold;
  std::vector<Polynomial> c_;             // per output, c_[i][0] = 1
  int nc_ = 0;                            // max degree of C
  Matrix xf_;                             // ny x (nc+1): x^f(k - l)
  Matrix traj_;                           // ny x (past + extended + 1): y(k + t), column past + t
  Matrix disturbance_;                    // ny x (extended + 1): d(k + t)
  Eigen::PartialPivLU<Matrix> a_at_one_;  // I + sum A_j, for the steady-state tail
  bool integrating_ = false;              // I + sum A_j singular: no steady state
  Vector tail_, tail_sum_;
};

}  // namespace armpc
