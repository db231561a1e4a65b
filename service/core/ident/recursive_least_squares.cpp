#include "core/ident/recursive_least_squares.hpp"

#include <cmath>

namespace armpc::ident {

Validation RecursiveLeastSquaresOptions::validate() const {
  if (!(forgetting_factor > 0.0 && forgetting_factor <= 1.0))
    return std::string("recursive least squares: forgetting_factor must lie in (0, 1]");
  return std::nullopt;
}

RecursiveLeastSquares::RecursiveLeastSquares(int parameters, int outputs, const RecursiveLeastSquaresOptions& options)
    : options_(options) {
  if (auto e = options.validate()) throw DesignError(*e);
  if (parameters < 1 || outputs < 1) throw DesignError("recursive least squares: parameters and outputs must be >= 1");
  covariance_ = Matrix::Identity(parameters, parameters) * 1e6;
  weights_ = Matrix::Zero(outputs, parameters);
  p_phi_ = Vector::Zero(parameters);
  gain_ = Vector::Zero(parameters);
  error_ = Vector::Zero(outputs);
}

void RecursiveLeastSquares::initialize(const Matrix& P0, const Matrix& W0) {
  const Eigen::Index p = covariance_.rows();
  if (P0.rows() != p || P0.cols() != p)
    throw DesignError("recursive least squares: P0 must be " + std::to_string(p) + "x" + std::to_string(p));
  if (W0.rows() != weights_.rows() || W0.cols() != p)
    throw DesignError("recursive least squares: W0 must be " + std::to_string(weights_.rows()) + "x" +
                      std::to_string(p));
  if (!P0.allFinite() || !W0.allFinite()) throw DesignError("recursive least squares: P0 or W0 has a non-finite entry");
  if ((P0 - P0.transpose()).cwiseAbs().maxCoeff() > 1e-9 * std::max(1.0, P0.cwiseAbs().maxCoeff()))
    throw DesignError("recursive least squares: P0 must be symmetric");
  Eigen::LLT<Matrix> llt(P0);
  if (llt.info() != Eigen::Success) throw DesignError("recursive least squares: P0 must be positive definite");
  covariance_ = 0.5 * (P0 + P0.transpose());
  weights_ = W0;
  error_.setZero();
  updates_ = 0;
}

void RecursiveLeastSquares::initialize_from_batch(const LeastSquaresResult& batch) {
  initialize(batch.information_inverse, batch.weights);  // (2.37) with alpha_k = 1
}

RecursiveLeastSquares RecursiveLeastSquares::from_batch(const LeastSquaresResult& batch,
                                                        const RecursiveLeastSquaresOptions& options) {
  RecursiveLeastSquares rls(batch.parameters, static_cast<int>(batch.weights.rows()), options);
  rls.initialize_from_batch(batch);
  return rls;
}

bool RecursiveLeastSquares::update(const Eigen::Ref<const Vector>& y, const Eigen::Ref<const Vector>& phi) {
  if (y.size() != weights_.rows() || phi.size() != covariance_.rows()) return false;
  if (!y.allFinite() || !phi.allFinite()) return false;
  const double lambda = options_.forgetting_factor;
  p_phi_.noalias() = covariance_ * phi;
  const double denominator = lambda + phi.dot(p_phi_);
  if (!(denominator > 0.0) || !std::isfinite(denominator)) return false;
  gain_ = p_phi_ / denominator;  // L(t) (2.36)
  error_ = y;
  error_.noalias() -= weights_ * phi;  // a-priori error
  weights_.noalias() += error_ * gain_.transpose();
  covariance_.noalias() -= gain_ * p_phi_.transpose();
  if (lambda != 1.0) covariance_ /= lambda;
  // Keep P symmetric against rounding drift (in place, no temporary).
  const Eigen::Index p = covariance_.rows();
  for (Eigen::Index j = 0; j < p; ++j)
    for (Eigen::Index i = j + 1; i < p; ++i) {
      const double v = 0.5 * (covariance_(i, j) + covariance_(j, i));
      covariance_(i, j) = v;
      covariance_(j, i) = v;
    }
  ++updates_;
  return true;
}

}  // namespace armpc::ident
