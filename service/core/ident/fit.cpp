#include "core/ident/fit.hpp"
#include "core/model/realization.hpp"

#include <cmath>
#include <limits>

#include "core/ident/data.hpp"
#include "core/ident/regressor.hpp"

namespace armpc::ident {

namespace {
// One evaluation of the model equation at sample k from the signals ys (outputs used for the
// lagged terms) and us; all in the same variables (absolute or differenced).
void model_equation(const ArmarkovModel& m, const Matrix& ys, const Matrix& us, Eigen::Index k,
                    Eigen::Ref<Vector> out) {
  out.setZero();
  for (int j = 0; j < m.mu(); ++j) out.noalias() += m.markov_blocks[static_cast<std::size_t>(j)] * us.col(k - j);
  for (int j = 1; j <= m.n(); ++j) {
    const Eigen::Index lag = m.output_lag(j);
    out.noalias() -= m.ar_blocks[static_cast<std::size_t>(j - 1)] * ys.col(k - lag);
    out.noalias() += m.input_blocks[static_cast<std::size_t>(j - 1)] * us.col(k - lag);
  }
}
}  // namespace

Vector nrmse_percent(const Matrix& measured, const Matrix& estimated, Eigen::Index first) {
  if (measured.rows() != estimated.rows() || measured.cols() != estimated.cols())
    throw DesignError("nrmse: measured and estimated signals differ in size");
  const Eigen::Index count = measured.cols() - first;
  Vector out(measured.rows());
  for (Eigen::Index i = 0; i < measured.rows(); ++i) {
    if (count <= 0) {
      out(i) = std::numeric_limits<double>::quiet_NaN();
      continue;
    }
    const auto y = measured.row(i).tail(count);
    const auto e = estimated.row(i).tail(count);
    const double err = (y - e).norm();
    const double spread = (y.array() - y.mean()).matrix().norm();
    if (!std::isfinite(err)) out(i) = std::numeric_limits<double>::infinity();
    else if (spread > 0.0) out(i) = 100.0 * err / spread;
    else out(i) = err == 0.0 ? 0.0 : std::numeric_limits<double>::infinity();
  }
  return out;
}

Matrix free_run(const Realization& plant, const Matrix& outputs, const Matrix& inputs, Eigen::Index first,
                bool type_I) {
  const Matrix run = simulate(plant, inputs);
  Matrix out = outputs;
  const Vector level =
      type_I && first > 0 ? Vector(outputs.col(first - 1) - run.col(first - 1)) : Vector::Zero(outputs.rows());
  for (Eigen::Index k = first; k < outputs.cols(); ++k) out.col(k) = run.col(k) + level;
  return out;
}

FitReport evaluate_fit(const ArmarkovModel& model, const Matrix& outputs, const Matrix& inputs,
                       const FitOptions& options) {
  if (auto e = options.validate()) throw DesignError(*e);
  if (auto e = model.validate()) throw DesignError("fit: " + *e);
  check_data(outputs, inputs);
  if (outputs.rows() != model.ny() || inputs.rows() != model.nu())
    throw DesignError("fit: the model is " + std::to_string(model.ny()) + "x" + std::to_string(model.nu()) +
                      " but the data have " + std::to_string(outputs.rows()) + " outputs and " +
                      std::to_string(inputs.rows()) + " inputs");
  const Eigen::Index N = outputs.cols();
  const Eigen::Index first = model.memory() + (options.type_I ? 1 : 0);
  if (N <= first)
    throw DesignError("fit: too few samples: " + std::to_string(N) + " given, the model's memory needs more than " +
                      std::to_string(first));
  const int ny = model.ny();
  FitReport rep;
  rep.first_sample = first;
  const Matrix ys = options.type_I ? difference(outputs) : outputs;
  const Matrix us = options.type_I ? difference(inputs) : inputs;
  Vector v(ny);
  // Prediction (2.24) / (6.9) with measured outputs.
  rep.prediction = outputs;
  for (Eigen::Index k = first; k < N; ++k) {
    model_equation(model, ys, us, k, v);
    rep.prediction.col(k) = options.type_I ? Vector(outputs.col(k - 1) + v) : v;
  }
  // Free run through a minimal realization from rest at sample 0: the ARMarkov recursion itself
  // carries mu - 1 cancelling extra poles, some outside the unit circle for middle mu, and a
  // long free run of it would amplify rounding without bound. A type-I model is the same plant
  // model in increments: it runs on the absolute inputs and is anchored to the measured level at
  // sample first - 1 (the offset the differenced data do not see).
  rep.simulation = free_run(minimal_realization(model), outputs, inputs, first, options.type_I);
  rep.simulation_finite = rep.simulation.allFinite();
  rep.prediction_nrmse_percent = nrmse_percent(outputs, rep.prediction, first);
  rep.simulation_nrmse_percent = nrmse_percent(outputs, rep.simulation, first);
  rep.prediction_fit_percent = (100.0 - rep.prediction_nrmse_percent.array()).matrix();
  rep.simulation_fit_percent = (100.0 - rep.simulation_nrmse_percent.array()).matrix();
  return rep;
}

}  // namespace armpc::ident
