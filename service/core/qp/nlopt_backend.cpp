// NLopt stage of the move-problem chain: LD_SLSQP (sequential least squares QP) with the
// analytic objective gradient H x + c and the constant constraint Jacobian (docs/design.md section 3: it
// handles the linear inequalities; LD_CCSAQ / LD_MMA would need the same rows but converge
// slower). The fallback when Ipopt fails, and a cross-check.
#include "core/qp/qp_backends.hpp"

#include <nlopt.h>

#include <cmath>
#include <vector>

namespace armpc::qp::detail {

struct NloptBackend::Impl {
  nlopt_opt opt = nullptr;
  DenseQp qp;
  MoveSolverOptions o;
  // Inequalities c_t(x) <= 0: side +1 -> a x - hi, side -1 -> lo - a x (finite sides only).
  std::vector<int> con_row, con_side;
  std::vector<double> con_tol, lb, ub, xbuf;
  Eigen::VectorXd grad_tmp;

  ~Impl() {
    if (opt != nullptr) nlopt_destroy(opt);
  }

  static double objective(unsigned n, const double* x, double* grad, void* data) {
    Impl& s = *static_cast<Impl*>(data);
    const Eigen::Map<const Eigen::VectorXd> xv(x, n);
    Eigen::VectorXd& hx = s.grad_tmp;
    hx.noalias() = *s.qp.H * xv;
    if (grad != nullptr) {
      Eigen::Map<Eigen::VectorXd> g(grad, n);
      g = hx + *s.qp.c;
    }
    return 0.5 * xv.dot(hx) + s.qp.c->dot(xv);
  }

  static void constraints(unsigned m, double* result, unsigned n, const double* x, double* grad, void* data) {
    const Impl& s = *static_cast<const Impl*>(data);
    const Eigen::Map<const Eigen::VectorXd> xv(x, n);
    for (unsigned t = 0; t < m; ++t) {
      const int row = s.con_row[t];
      const double side = s.con_side[t];
      const double ax = s.qp.A->row(row).dot(xv);
      result[t] = side > 0 ? ax - (*s.qp.hi)[row] : (*s.qp.lo)[row] - ax;
      if (grad != nullptr)
        for (unsigned j = 0; j < n; ++j) grad[t * n + j] = side * (*s.qp.A)(row, j);
    }
  }

  bool apply(const MoveSolverOptions& opts) {
    o = opts;
    if (opt == nullptr) return false;
    bool ok = nlopt_set_xtol_rel(opt, o.nlopt_xtol_rel) == NLOPT_SUCCESS;
    ok &= nlopt_set_ftol_rel(opt, o.nlopt_ftol_rel) == NLOPT_SUCCESS;
    ok &= nlopt_set_maxeval(opt, o.nlopt_max_evaluations) == NLOPT_SUCCESS;
    return ok;
  }
};

NloptBackend::NloptBackend() : impl_(std::make_unique<Impl>()) {}
NloptBackend::~NloptBackend() = default;

bool NloptBackend::setup(const DenseQp& qp, const MoveSolverOptions& o) {
  Impl& s = *impl_;
  if (s.opt != nullptr) nlopt_destroy(s.opt);
  const auto nx = static_cast<unsigned>(qp.H->rows());
  s.qp = qp;
  s.opt = nlopt_create(NLOPT_LD_SLSQP, nx);
  if (s.opt == nullptr) return false;
  if (nlopt_set_min_objective(s.opt, &Impl::objective, &s) != NLOPT_SUCCESS) return false;
  const std::size_t max_con = 2 * static_cast<std::size_t>(qp.general_rows->size());
  s.con_row.reserve(max_con);
  s.con_side.reserve(max_con);
  s.con_tol.assign(max_con, 0.0);
  s.lb.assign(nx, -HUGE_VAL);
  s.ub.assign(nx, HUGE_VAL);
  s.xbuf.assign(nx, 0.0);
  s.grad_tmp = Eigen::VectorXd::Zero(nx);
  return s.apply(o);
}

bool NloptBackend::apply_options(const MoveSolverOptions& o) { return impl_->apply(o); }

BackendResult NloptBackend::solve(const Eigen::VectorXd& x0, double time_limit_s, Eigen::VectorXd& x) {
  BackendResult r;
  Impl& s = *impl_;
  if (s.opt == nullptr) {
    r.status = SolveStatus::numerical_error;
    return r;
  }
  const DenseQp& qp = s.qp;
  const std::size_t nx = s.xbuf.size();
  for (std::size_t v = 0; v < nx; ++v) {
    const int row = (*qp.var_row)[static_cast<Eigen::Index>(v)];
    s.lb[v] = (row >= 0 && std::isfinite((*qp.lo)[row])) ? (*qp.lo)[row] : -HUGE_VAL;
    s.ub[v] = (row >= 0 && std::isfinite((*qp.hi)[row])) ? (*qp.hi)[row] : HUGE_VAL;
    // Start inside the bounds (SLSQP works from a point that satisfies them).
    s.xbuf[v] = std::min(std::max(x0[static_cast<Eigen::Index>(v)], s.lb[v]), s.ub[v]);
  }
  // Which general rows have finite sides depends on u_prev (recovery frees rows) and on the
  // limits, so the constraint set is rebuilt every solve; the NLopt path allocates anyway.
  s.con_row.clear();
  s.con_side.clear();
  for (Eigen::Index g = 0; g < qp.general_rows->size(); ++g) {
    const int row = (*qp.general_rows)[g];
    if (std::isfinite((*qp.hi)[row])) {
      s.con_row.push_back(row);
      s.con_side.push_back(+1);
    }
    if (std::isfinite((*qp.lo)[row])) {
      s.con_row.push_back(row);
      s.con_side.push_back(-1);
    }
  }
  bool ok = nlopt_set_lower_bounds(s.opt, s.lb.data()) == NLOPT_SUCCESS;
  ok &= nlopt_set_upper_bounds(s.opt, s.ub.data()) == NLOPT_SUCCESS;
  ok &= nlopt_remove_inequality_constraints(s.opt) == NLOPT_SUCCESS;
  if (!s.con_row.empty())
    ok &= nlopt_add_inequality_mconstraint(s.opt, static_cast<unsigned>(s.con_row.size()), &Impl::constraints, &s,
                                           s.con_tol.data()) == NLOPT_SUCCESS;
  // maxtime <= 0 means no limit for NLopt.
  ok &= nlopt_set_maxtime(s.opt, time_limit_s > 0.0 ? time_limit_s : 0.0) == NLOPT_SUCCESS;
  if (!ok) {
    r.status = SolveStatus::numerical_error;
    return r;
  }
  double fval = 0.0;
  const nlopt_result res = nlopt_optimize(s.opt, s.xbuf.data(), &fval);
  r.iterations = nlopt_get_numevals(s.opt);
  switch (res) {
    case NLOPT_SUCCESS:
    case NLOPT_STOPVAL_REACHED:
    case NLOPT_FTOL_REACHED:
    case NLOPT_XTOL_REACHED: r.status = SolveStatus::solved; break;
    // SLSQP stops "roundoff limited" near a QP optimum it cannot improve in floating point;
    // the point is usually good: let the polish decide.
    case NLOPT_ROUNDOFF_LIMITED: r.status = SolveStatus::solved_inaccurate; break;
    case NLOPT_MAXEVAL_REACHED: r.status = SolveStatus::iteration_limit; break;
    case NLOPT_MAXTIME_REACHED: r.status = SolveStatus::time_limit; break;
    case NLOPT_INVALID_ARGS: r.status = SolveStatus::invalid_input; break;
    default: r.status = SolveStatus::numerical_error; break;
  }
  for (std::size_t v = 0; v < nx; ++v) x[static_cast<Eigen::Index>(v)] = s.xbuf[v];
  return r;
}

}  // namespace armpc::qp::detail
