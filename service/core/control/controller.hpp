// One ARM-MPC controller design: dynamic matrix, weighted objective, unconstrained gain
// (6.21-6.24, 8.64-8.77). Designed once (allocates); moves() is the per-interval step.
#pragma once

#include "core/common.hpp"
#include "core/control/tuning.hpp"
#include "core/model/armarkov_model.hpp"

namespace armpc {

/// Block-Toeplitz dynamic matrix G (N2 ny x M nu) of step-response blocks S_1.. (6.22).
Matrix dynamic_matrix(const std::vector<Matrix>& step_blocks, int n2, int m);

/// True when `longer` differs from `base` only in a longer control horizon M: the same N2,
/// weights, steady-state weights and outputs in service (the id, and what only the free
/// response reads, the observer and disturbance horizon, may differ). Lemma 8.1 then derives
/// its design from base's.
bool extends_horizon_of(const ControllerTuning& longer, const ControllerTuning& base, int ny, int nu);

class ControllerDesign {
 public:
  ControllerDesign() = default;
  /// Throws DesignError (naming the controller and the field) when the tuning is invalid for
  /// the model, the model has direct feedthrough, or the Hessian is not positive definite.
  ControllerDesign(const ArmarkovModel& model, const ControllerTuning& tuning);
  /// The design of `tuning`, which differs from base's only in a longer control horizon M
  /// (extends_horizon_of), with its unconstrained gains derived from base's by the horizon
  /// extension (Lemma 8.1; 11.20-11.28) instead of solved anew. Equal to the direct design
  /// (pinned in test_equivalences); the Hessian and its factor are the direct design's (the
  /// move problem and the positive-definiteness check need them). Throws DesignError.
  ControllerDesign(const ControllerDesign& base, const ArmarkovModel& model, const ControllerTuning& tuning);

  const ControllerTuning& tuning() const { return tuning_; }
  int ny() const { return ny_; }
  int nu() const { return nu_; }
  int n2() const { return tuning_.prediction_horizon; }
  int m() const { return tuning_.control_horizon; }
  int moves_size() const { return m() * nu_; }

  const Matrix& dynamic() const { return g_; }                ///< G
  const Matrix& steady_state_gain() const { return s_inf_; }  ///< S_inf (8.61)
  /// Hessian P = G'QG + Lambda + gamma_inf x_inf' x_inf of 1/2 dU'P dU + q'dU (8.67, 8.73).
  const Matrix& hessian() const { return hessian_; }
  const Eigen::LLT<Matrix>& hessian_factor() const { return llt_; }
  /// Unconstrained gains: dU = K_e (r - f) + K_inf (r_inf - y_inf) (8.65, 8.74).
  const Matrix& gain_error() const { return k_error_; }
  const Matrix& gain_steady_state() const { return k_inf_; }
  const Vector& q_stacked() const { return q_; }  ///< diagonal of Q, N2 ny

  /// Linear term of the QP: q = -(G'Q E + gamma_inf2 x_inf' e_inf), E = R - f, e_inf = r_inf - y_inf.
  void linear_term(const Vector& error, const Vector& steady_error, Eigen::Ref<Vector> q) const;
  /// Unconstrained optimum dU* = K_e E + K_inf e_inf (no allocation).
  void unconstrained_moves(const Vector& error, const Vector& steady_error, Eigen::Ref<Vector> moves) const;
  /// Objective value 1/2 dU'P dU + q'dU.
  double objective(const Vector& moves, const Vector& q) const;
  /// True when the gains were derived from another design by the horizon extension.
  bool derived_by_extension() const { return derived_; }

 private:
  /// Everything but the gains: G, S_inf, Q, x_inf, G'Q, the Hessian and its factor.
  void design_objective(const ArmarkovModel& model);
  ControllerTuning tuning_;
  bool derived_ = false;
  int ny_ = 0, nu_ = 0;
  Matrix g_, s_inf_, hessian_, k_error_, k_inf_, gq_t_, xinf_, xinf_weighted_t_;
  Vector q_;
  Eigen::LLT<Matrix> llt_;
};

}  // namespace armpc
