#include "core/model/armarkov_model.hpp"

#include <iomanip>
#include <sstream>

namespace armpc {

Validation ArmarkovModel::validate() const {
  if (markov_blocks.empty()) return std::string("model: mu must be >= 1 (no Markov blocks given)");
  const auto rows = markov_blocks[0].rows(), cols = markov_blocks[0].cols();
  if (rows < 1 || cols < 1) return std::string("model: Markov block H_0 must be at least 1x1");
  for (std::size_t j = 0; j < markov_blocks.size(); ++j) {
    std::ostringstream where;
    where << "model: H_" << j;
    if (markov_blocks[j].rows() != rows || markov_blocks[j].cols() != cols)
      return where.str() + " has size " + std::to_string(markov_blocks[j].rows()) + "x" +
             std::to_string(markov_blocks[j].cols()) + ", expected " + std::to_string(rows) + "x" +
             std::to_string(cols);
    if (!markov_blocks[j].allFinite()) return where.str() + " has a non-finite entry";
  }
  if (ar_blocks.size() != input_blocks.size())
    return "model: " + std::to_string(ar_blocks.size()) + " A blocks but " + std::to_string(input_blocks.size()) +
           " B blocks (both must number n)";
  for (std::size_t j = 0; j < ar_blocks.size(); ++j) {
    const std::string a = "model: A_" + std::to_string(j + 1), b = "model: B_" + std::to_string(j + 1);
    if (ar_blocks[j].rows() != rows || ar_blocks[j].cols() != rows)
      return a + " must be " + std::to_string(rows) + "x" + std::to_string(rows);
    if (input_blocks[j].rows() != rows || input_blocks[j].cols() != cols)
      return b + " must be " + std::to_string(rows) + "x" + std::to_string(cols);
    if (!ar_blocks[j].allFinite()) return a + " has a non-finite entry";
    if (!input_blocks[j].allFinite()) return b + " has a non-finite entry";
  }
  if (disturbance_markov_blocks.empty() && disturbance_input_blocks.empty()) return std::nullopt;
  if (disturbance_markov_blocks.size() != markov_blocks.size())
    return "model: " + std::to_string(disturbance_markov_blocks.size()) +
           " measured-disturbance Markov blocks Hd but mu = " + std::to_string(markov_blocks.size());
  if (disturbance_input_blocks.size() != ar_blocks.size())
    return "model: " + std::to_string(disturbance_input_blocks.size()) +
           " measured-disturbance blocks Bd but n = " + std::to_string(ar_blocks.size());
  const auto nd = disturbance_markov_blocks[0].cols();
  if (nd < 1) return std::string("model: measured-disturbance blocks need at least one column");
  auto check = [&](const std::vector<Matrix>& blocks, const std::string& name, std::size_t first) -> Validation {
    for (std::size_t j = 0; j < blocks.size(); ++j) {
      const std::string b = "model: " + name + "_" + std::to_string(j + first);
      if (blocks[j].rows() != rows || blocks[j].cols() != nd)
        return b + " has size " + std::to_string(blocks[j].rows()) + "x" + std::to_string(blocks[j].cols()) +
               ", expected " + std::to_string(rows) + "x" + std::to_string(nd);
      if (!blocks[j].allFinite()) return b + " has a non-finite entry";
    }
    return std::nullopt;
  };
  if (auto e = check(disturbance_markov_blocks, "Hd", 0)) return e;
  return check(disturbance_input_blocks, "Bd", 1);
}

bool ArmarkovModel::has_feedthrough(double tol) const {
  return !markov_blocks.empty() && markov_blocks[0].cwiseAbs().maxCoeff() > tol;
}

Matrix simulate(const ArmarkovModel& model, const Matrix& inputs) {
  return simulate(model, inputs, Matrix::Zero(model.nd(), inputs.cols()));
}

Matrix simulate(const ArmarkovModel& model, const Matrix& inputs, const Matrix& disturbances) {
  const int ny = model.ny(), nu = model.nu(), mu = model.mu(), n = model.n(), nd = model.nd();
  if (inputs.rows() != nu) throw DesignError("simulate: inputs must have nu rows");
  if (disturbances.rows() != nd || disturbances.cols() != inputs.cols())
    throw DesignError("simulate: measured disturbances must have nd rows and as many samples as the inputs");
  const Eigen::Index T = inputs.cols();
  Matrix y = Matrix::Zero(ny, T);
  for (Eigen::Index k = 0; k < T; ++k) {
    Vector yk = Vector::Zero(ny);
    for (int j = 0; j < mu; ++j)
      if (k - j >= 0) {
        yk.noalias() += model.markov_blocks[j] * inputs.col(k - j);
        if (nd) yk.noalias() += model.disturbance_markov_blocks[j] * disturbances.col(k - j);
      }
    for (int j = 1; j <= n; ++j) {
      const Eigen::Index lag = model.output_lag(j);
      if (k - lag >= 0) {
        yk.noalias() -= model.ar_blocks[j - 1] * y.col(k - lag);
        yk.noalias() += model.input_blocks[j - 1] * inputs.col(k - lag);
        if (nd) yk.noalias() += model.disturbance_input_blocks[j - 1] * disturbances.col(k - lag);
      }
    }
    y.col(k) = yk;
  }
  return y;
}

ArmarkovModel split_measured_disturbances(const ArmarkovModel& joint, int nu) {
  const int total = joint.nu();
  if (joint.nd() != 0) throw DesignError("split_measured_disturbances: the model already has measured disturbances");
  if (nu < 1 || nu > total) throw DesignError("split_measured_disturbances: nu must be in 1.." + std::to_string(total));
  ArmarkovModel m;
  m.ar_blocks = joint.ar_blocks;
  const int nd = total - nu;
  for (const auto& h : joint.markov_blocks) {
    m.markov_blocks.push_back(h.leftCols(nu));
    if (nd) m.disturbance_markov_blocks.push_back(h.rightCols(nd));
  }
  for (const auto& b : joint.input_blocks) {
    m.input_blocks.push_back(b.leftCols(nu));
    if (nd) m.disturbance_input_blocks.push_back(b.rightCols(nd));
  }
  return m;
}

ArmarkovModel joint_inputs(const ArmarkovModel& model) {
  const int nd = model.nd(), nu = model.nu(), ny = model.ny();
  if (nd == 0) return model;
  ArmarkovModel m;
  m.ar_blocks = model.ar_blocks;
  auto join = [&](const Matrix& u, const Matrix& d) {
    Matrix j(ny, nu + nd);
    j << u, d;
    return j;
  };
  for (std::size_t j = 0; j < model.markov_blocks.size(); ++j)
    m.markov_blocks.push_back(join(model.markov_blocks[j], model.disturbance_markov_blocks[j]));
  for (std::size_t j = 0; j < model.input_blocks.size(); ++j)
    m.input_blocks.push_back(join(model.input_blocks[j], model.disturbance_input_blocks[j]));
  return m;
}

std::vector<Matrix> impulse_response(const ArmarkovModel& model, int length) {
  const int ny = model.ny(), nu = model.nu();
  std::vector<Matrix> h(static_cast<std::size_t>(std::max(length, 0)), Matrix::Zero(ny, nu));
  if (length <= 0) return h;
  // One simulation per input channel with a unit pulse at k = 0.
  for (int i = 0; i < nu; ++i) {
    Matrix u = Matrix::Zero(nu, length);
    u(i, 0) = 1.0;
    const Matrix y = simulate(model, u);
    for (int k = 0; k < length; ++k) h[static_cast<std::size_t>(k)].col(i) = y.col(k);
  }
  return h;
}

std::vector<Matrix> step_response(const ArmarkovModel& model, int length) {
  std::vector<Matrix> s = impulse_response(model, length);
  for (std::size_t k = 1; k < s.size(); ++k) s[k] += s[k - 1];
  return s;
}

namespace {
Matrix ar_sum_at_one(const ArmarkovModel& model) {  // A(1) = I + sum A_j
  Matrix a1 = Matrix::Identity(model.ny(), model.ny());
  for (const auto& a : model.ar_blocks) a1 += a;
  return a1;
}

void require_steady_state(const ArmarkovModel& model) {
  // A FullPivLU of I + sum A_j is "invertible" whenever no pivot is exactly zero, which round-off
  // guarantees for a sampled integrator (1 + a_1 + ... ~ 1e-17): test the conditioning instead.
  const double c = steady_state_conditioning(model);
  if (c >= kSingularSteadyState) return;
  std::ostringstream m;
  m << "steady-state gain: I + sum A_j is singular or nearly so (sigma_min relative to the AR coefficients "
    << std::setprecision(3) << c << " < " << kSingularSteadyState
    << "): the model integrates (a pole at z = 1) and has no steady state";
  throw DesignError(m.str());
}
}  // namespace

double steady_state_conditioning(const ArmarkovModel& model) {
  double scale = 1.0;
  for (const auto& a : model.ar_blocks) scale += Eigen::JacobiSVD<Matrix>(a).singularValues()(0);
  return Eigen::JacobiSVD<Matrix>(ar_sum_at_one(model)).singularValues().minCoeff() / scale;
}

bool has_singular_steady_state(const ArmarkovModel& model) {
  return !(steady_state_conditioning(model) >= kSingularSteadyState);
}

Matrix steady_state_gain(const ArmarkovModel& model) {
  require_steady_state(model);
  Matrix b1 = Matrix::Zero(model.ny(), model.nu());
  for (const auto& h : model.markov_blocks) b1 += h;
  for (const auto& b : model.input_blocks) b1 += b;
  return ar_sum_at_one(model).fullPivLu().solve(b1);
}

Matrix steady_state_gain_state_space(const ArmarkovModel& model) {
  // Integrator-free observer-form realization of the model as written (8.58): the state is the
  // vector of partial sums x_i(k) = sum over the terms of y(k+i) already determined at time k;
  // x(k+1) = Phi x(k) + theta u(k), y(k) = Hx x(k) + H_0 u(k). With d = memory() the state has d
  // blocks of ny; block i (1-based) collects lag-i coefficients:
  //   Phi(i, 1) = -A at lag i, Phi(i, i+1) = I, theta_i = H_i or B at lag i.
  // The gain at z = 1 is H_0 + Hx (I - Phi)^{-1} theta (8.60).
  const int ny = model.ny(), nu = model.nu(), d = model.memory();
  if (d == 0) return model.markov_blocks[0];
  Matrix phi = Matrix::Zero(d * ny, d * ny);
  Matrix theta = Matrix::Zero(d * ny, nu);
  for (int i = 1; i <= d; ++i) {
    const int r = (i - 1) * ny;
    if (i < d) phi.block(r, i * ny, ny, ny).setIdentity();
    Matrix a = Matrix::Zero(ny, ny), b = Matrix::Zero(ny, nu);
    if (i < model.mu()) b += model.markov_blocks[static_cast<std::size_t>(i)];
    const int j = i - model.mu() + 1;  // residual index with lag mu + j - 1 = i
    if (j >= 1 && j <= model.n()) {
      a += model.ar_blocks[static_cast<std::size_t>(j - 1)];
      b += model.input_blocks[static_cast<std::size_t>(j - 1)];
    }
    phi.block(r, 0, ny, ny) = -a;
    theta.block(r, 0, ny, nu) = b - a * model.markov_blocks[0];
  }
  Matrix hx = Matrix::Zero(ny, d * ny);
  hx.block(0, 0, ny, ny).setIdentity();
  // det(I - Phi_1) = det(I + sum A_j) (8.61): the same singularity test applies.
  require_steady_state(model);
  const Matrix i_minus_phi = Matrix::Identity(d * ny, d * ny) - phi;
  return model.markov_blocks[0] + hx * i_minus_phi.fullPivLu().solve(theta);
}

}  // namespace armpc
