#include "core/control/predictor.hpp"

#include <algorithm>

namespace armpc {

LoopHistory::LoopHistory(const ArmarkovModel& model, int extra_lags) : model_(&model) {
  const int lags = model.memory() + 2 + std::max(extra_lags, 0);
  y_ = Matrix::Zero(model.ny(), lags);
  u_ = Matrix::Zero(model.nu(), lags);
  d_ = Matrix::Zero(model.nd(), lags);
  residual_ = Vector::Zero(model.ny());
  scratch_ = Vector::Zero(model.ny());
  // The model output y_m(k) of (7.9) as one map of the stored lags (after push): H_l u(k-l),
  // -A_j y(k-lag_j), B_j u(k-lag_j); u(k-l) is column l-1 of u_, y(k-l) column l of y_.
  // Measured disturbances: Hd_l d(k-l) for l = 0..mu-1 (d(k) is measured with y(k)), Bd_j d(k-lag_j).
  const int ny = model.ny(), nu = model.nu(), nd = model.nd();
  model_of_outputs_.setZero(ny, ny * lags);
  model_of_inputs_.setZero(ny, nu * lags);
  model_of_disturbances_.setZero(ny, nd * lags);
  for (int l = 1; l < model.mu(); ++l)
    model_of_inputs_.middleCols((l - 1) * nu, nu) += model.markov_blocks[static_cast<std::size_t>(l)];
  for (int l = 0; l < model.mu() && nd; ++l)
    model_of_disturbances_.middleCols(l * nd, nd) += model.disturbance_markov_blocks[static_cast<std::size_t>(l)];
  for (int j = 1; j <= model.n(); ++j) {
    const int lag = model.output_lag(j);
    model_of_outputs_.middleCols(lag * ny, ny) -= model.ar_blocks[static_cast<std::size_t>(j - 1)];
    model_of_inputs_.middleCols((lag - 1) * nu, nu) += model.input_blocks[static_cast<std::size_t>(j - 1)];
    if (nd)
      model_of_disturbances_.middleCols(lag * nd, nd) +=
          model.disturbance_input_blocks[static_cast<std::size_t>(j - 1)];
  }
}

void LoopHistory::reset(const Vector& y0, const Vector& u0) { reset(y0, u0, Vector::Zero(d_.rows())); }

void LoopHistory::reset(const Vector& y0, const Vector& u0, const Vector& d0) {
  if (d0.size() != d_.rows())
    throw DesignError("LoopHistory::reset: the measured disturbances need " + std::to_string(d_.rows()) + " entries");
  y_.colwise() = y0;
  u_.colwise() = u0;
  d_.colwise() = d0;
  // Residual of a steady operating point: x = (I + sum A) y0 - (sum H + sum B) u0.
  const ArmarkovModel& m = *model_;
  residual_ = y0;
  for (int j = 1; j <= m.n(); ++j) {
    residual_.noalias() += m.ar_blocks[static_cast<std::size_t>(j - 1)] * y0;
    residual_.noalias() -= m.input_blocks[static_cast<std::size_t>(j - 1)] * u0;
  }
  for (const auto& h : m.markov_blocks) residual_.noalias() -= h * u0;
  for (const auto& h : m.disturbance_markov_blocks) residual_.noalias() -= h * d0;
  for (const auto& b : m.disturbance_input_blocks) residual_.noalias() -= b * d0;
}

void LoopHistory::set_lags(const Matrix& outputs_by_lag, const Matrix& inputs_by_lag) {
  set_lags(outputs_by_lag, inputs_by_lag, d_);
}

void LoopHistory::set_lags(const Matrix& outputs_by_lag, const Matrix& inputs_by_lag,
                           const Matrix& disturbances_by_lag) {
  if (outputs_by_lag.rows() != y_.rows() || outputs_by_lag.cols() != y_.cols() || inputs_by_lag.rows() != u_.rows() ||
      inputs_by_lag.cols() != u_.cols() || disturbances_by_lag.rows() != d_.rows() ||
      disturbances_by_lag.cols() != d_.cols())
    throw DesignError("LoopHistory::set_lags: sizes differ from the history's");
  y_ = outputs_by_lag;
  u_ = inputs_by_lag;
  if (&disturbances_by_lag != &d_) d_ = disturbances_by_lag;
}

void LoopHistory::push(const Vector& y, const Vector& u_applied_prev) {
  // Without a new measurement the disturbances are held at their last value.
  std::copy_backward(d_.data(), d_.data() + d_.size() - d_.rows(), d_.data() + d_.size());
  push_shifted(y, u_applied_prev);
}

void LoopHistory::push(const Vector& y, const Vector& u_applied_prev, const Vector& d) {
  std::copy_backward(d_.data(), d_.data() + d_.size() - d_.rows(), d_.data() + d_.size());
  d_.col(0) = d;
  push_shifted(y, u_applied_prev);
}

void LoopHistory::push_shifted(const Vector& y, const Vector& u_applied_prev) {
  // Shift every lag by one column (column-major storage: one block move each).
  std::copy_backward(y_.data(), y_.data() + y_.size() - y_.rows(), y_.data() + y_.size());
  std::copy_backward(u_.data(), u_.data() + u_.size() - u_.rows(), u_.data() + u_.size());
  y_.col(0) = y;
  u_.col(0) = u_applied_prev;
  // x(k) = y(k) - [ -sum A_j y(k-lag_j) + sum_{l>=1} H_l u(k-l) + sum B_j u(k-lag_j) ]  (7.9);
  // H_0 u(k) is absent: designs require H_0 = 0. y(k) itself (column 0) has no weight.
  scratch_.noalias() = model_of_outputs_ * Eigen::Map<const Vector>(y_.data(), y_.size());
  scratch_.noalias() += model_of_inputs_ * Eigen::Map<const Vector>(u_.data(), u_.size());
  scratch_.noalias() += model_of_disturbances_ * Eigen::Map<const Vector>(d_.data(), d_.size());
  residual_ = y - scratch_;
}

Matrix LoopHistory::residual_map() const {
  const Eigen::Index ny = y_.rows();
  Matrix m(ny, y_.size() + u_.size() + d_.size());
  m.leftCols(y_.size()) = -model_of_outputs_;
  m.leftCols(ny) += Matrix::Identity(ny, ny);  // y(k): column 0 of the output lags
  m.middleCols(y_.size(), u_.size()) = -model_of_inputs_;
  m.rightCols(d_.size()) = -model_of_disturbances_;
  return m;
}

Matrix FreeResponsePredictor::filter_coefficients() const {
  Matrix c = Matrix::Zero(ny_, nc_ + 1);
  for (int i = 0; i < ny_; ++i) {
    const Polynomial& p = c_[static_cast<std::size_t>(i)];
    for (std::size_t l = 0; l < p.size(); ++l) c(i, static_cast<Eigen::Index>(l)) = p[l];
  }
  return c;
}

FreeResponsePredictor::FreeResponsePredictor(const ArmarkovModel& model, const ControllerTuning& tuning)
    : model_(&model),
      ny_(model.ny()),
      nu_(model.nu()),
      n2_(tuning.prediction_horizon),
      nd_(tuning.nd()),
      beyond_(tuning.beyond_disturbance_horizon) {
  for (int i = 0; i < ny_; ++i) {
    const Polynomial* c = tuning.c_poly(i);
    c_.push_back(c ? *c : Polynomial{1.0});
    nc_ = std::max(nc_, static_cast<int>(c_.back().size()) - 1);
  }
  // Beyond this index the disturbance prediction is constant and future inputs are held, so
  // the increments obey the autonomous recursion and the tail sum has a closed form.
  const int settled = std::max({n2_, nd_, nc_});
  extended_ = settled + model.memory() + 1;
  past_ = model.memory() + 1;
  xf_ = Matrix::Zero(ny_, nc_ + 1);
  traj_ = Matrix::Zero(ny_, past_ + extended_ + 1);
  disturbance_ = Matrix::Zero(ny_, extended_ + 1);
  Matrix a1 = Matrix::Identity(ny_, ny_);
  for (const auto& a : model.ar_blocks) a1 += a;
  a_at_one_.compute(a1);
  integrating_ = has_singular_steady_state(model);
  tail_ = Vector::Zero(ny_);
  tail_sum_ = Vector::Zero(ny_);
}

void FreeResponsePredictor::reset(const LoopHistory& history) {
  // Steady filter state: x^f = x / C(1) everywhere.
  for (int i = 0; i < ny_; ++i) {
    double c1 = 0.0;
    for (double v : c_[static_cast<std::size_t>(i)]) c1 += v;
    xf_.row(i).setConstant(history.residual()(i) / c1);
  }
}

void FreeResponsePredictor::update(const LoopHistory& history) {
  for (Eigen::Index l = xf_.cols() - 1; l > 0; --l) xf_.col(l) = xf_.col(l - 1);
  for (int i = 0; i < ny_; ++i) {
    const Polynomial& c = c_[static_cast<std::size_t>(i)];
    double v = history.residual()(i);
    for (std::size_t l = 1; l < c.size(); ++l) v -= c[l] * xf_(i, static_cast<Eigen::Index>(l));
    xf_(i, 0) = v;
  }
}

PredictionMap FreeResponsePredictor::prediction_map(const LoopHistory& shape) const {
  LoopHistory h = shape;
  FreeResponsePredictor p = *this;
  const Eigen::Index rows = (n2_ + 1) * ny_, lags = h.lags();
  Matrix y = Matrix::Zero(ny_, lags), u = Matrix::Zero(nu_, lags), d = Matrix::Zero(model_->nd(), lags);
  Vector f = Vector::Zero(n2_ * ny_), ss = Vector::Zero(ny_);
  PredictionMap map{Matrix(rows, y.size()), Matrix(rows, u.size()), Matrix(rows, d.size()), Matrix(rows, p.xf_.size())};
  auto column = [&](Matrix& dst, Eigen::Index c) {
    p.predict(h, f, ss);
    dst.col(c).head(f.size()) = f;
    dst.col(c).tail(ny_) = ss;
  };
  p.xf_.setZero();
  for (Eigen::Index c = 0; c < y.size(); ++c) {
    y.setZero();
    y(c) = 1.0;
    h.set_lags(y, u, d);
    column(map.outputs, c);
  }
  y.setZero();
  for (Eigen::Index c = 0; c < u.size(); ++c) {
    u.setZero();
    u(c) = 1.0;
    h.set_lags(y, u, d);
    column(map.inputs, c);
  }
  u.setZero();
  for (Eigen::Index c = 0; c < d.size(); ++c) {
    d.setZero();
    d(c) = 1.0;
    h.set_lags(y, u, d);
    column(map.disturbances, c);
  }
  d.setZero();
  h.set_lags(y, u, d);
  for (Eigen::Index c = 0; c < p.xf_.size(); ++c) {
    p.xf_.setZero();
    p.xf_(c) = 1.0;
    column(map.filter, c);
  }
  return map;
}

void FreeResponsePredictor::predict(const LoopHistory& history, Eigen::Ref<Vector> free_response,
                                    Eigen::Ref<Vector> steady_state) {
  const ArmarkovModel& m = *model_;
  // Disturbance prediction d(k+i) = F_i x^f(k) (7.5-7.10), F_i = g_i + sum_{l>=1} c_{i+l} z^-l,
  // g_i = c_0 + ... + c_i. Held or faded beyond Nd.
  for (int i = 0; i < ny_; ++i) {
    const Polynomial& c = c_[static_cast<std::size_t>(i)];
    const int nci = static_cast<int>(c.size()) - 1;
    double g = 0.0;
    for (int t = 0; t <= extended_; ++t) {
      if (t <= nci) g += c[static_cast<std::size_t>(t)];
      double d = g * xf_(i, 0);
      for (int l = 1; t + l <= nci; ++l) d += c[static_cast<std::size_t>(t + l)] * xf_(i, l);
      disturbance_(i, t) = d;
    }
    for (int t = nd_ + 1; t <= extended_; ++t) {
      if (beyond_ == DisturbanceBeyondHorizon::hold) {
        disturbance_(i, t) = disturbance_(i, nd_);
      } else {  // linear fade from d(k+Nd) to zero at N2 (and zero beyond)
        const double w = nd_ >= n2_ ? 0.0 : std::max(0.0, 1.0 - double(t - nd_) / double(n2_ - nd_));
        disturbance_(i, t) = w * disturbance_(i, nd_);
      }
    }
  }
  // Trajectory: measured outputs for t <= 0, predictions for t > 0:
  // y(k+t) = -sum A_j y(k+t-lag_j) + sum_{l>=1} H_l u(k+t-l) + sum B_j u(k+t-lag_j) + d(k+t),
  // with u(k+t) = u(k-1) for t >= 0 (future moves zero) (6.15, 7.10), and the measured
  // disturbances' terms + sum_{l>=0} Hd_l d(k+t-l) + sum Bd_j d(k+t-lag_j) with d(k+t) = d(k)
  // for t >= 0 (held: no preview of d, as MATLAB's MPC Toolbox assumes without one).
  for (int t = -past_; t <= 0; ++t) traj_.col(past_ + t) = history.y(-t);
  auto input = [&](int t) { return history.u(t <= -1 ? -t : 1); };
  auto measured = [&](int t) { return history.d(t <= 0 ? -t : 0); };
  const bool feed_forward = m.nd() > 0;
  for (int t = 1; t <= extended_; ++t) {
    auto out = traj_.col(past_ + t);
    out = disturbance_.col(t);
    for (int l = 1; l < m.mu(); ++l) out.noalias() += m.markov_blocks[static_cast<std::size_t>(l)] * input(t - l);
    if (feed_forward)
      for (int l = 0; l < m.mu(); ++l)
        out.noalias() += m.disturbance_markov_blocks[static_cast<std::size_t>(l)] * measured(t - l);
    for (int j = 1; j <= m.n(); ++j) {
      const int lag = m.output_lag(j);
      out.noalias() -= m.ar_blocks[static_cast<std::size_t>(j - 1)] * traj_.col(past_ + t - lag);
      out.noalias() += m.input_blocks[static_cast<std::size_t>(j - 1)] * input(t - lag);
      if (feed_forward)
        out.noalias() += m.disturbance_input_blocks[static_cast<std::size_t>(j - 1)] * measured(t - lag);
    }
  }
  for (int t = 1; t <= n2_; ++t) free_response.segment((t - 1) * ny_, ny_) = traj_.col(past_ + t);
  // Steady state: beyond index T the increments follow dy(t) = -sum A_j dy(t - lag_j); summing
  // over t > T gives (I + sum A) S = -sum_j A_j (y(T) - y(T - lag_j)), y(inf) = y(T) + S.
  const int T = extended_;
  tail_.setZero();
  for (int j = 1; j <= m.n(); ++j) {
    const int lag = m.output_lag(j);
    tail_sum_ = traj_.col(past_ + T) - traj_.col(past_ + T - lag);  // scratch: keeps the product temporary-free
    tail_.noalias() -= m.ar_blocks[static_cast<std::size_t>(j - 1)] * tail_sum_;
  }
  steady_state = traj_.col(past_ + T);
  // An integrating model has no steady state (I + sum A singular): the last predicted point is
  // returned instead, finite, and unused (gamma_inf is refused for such a model).
  if (m.n() > 0 && !integrating_) {
    tail_sum_ = a_at_one_.solve(tail_);
    steady_state += tail_sum_;
  }
}

}  // namespace armpc
