// Ipopt stage of the move-problem chain (docs/design.md sections 3 and 4): the chain's row-form QP
// as a TNLP with constant Hessian and Jacobians, one IpoptApplication for the life of the
// chain (Initialize once in setup, OptimizeTNLP per solve).
#include "core/qp/qp_backends.hpp"

#include <IpIpoptApplication.hpp>
#include <IpSolveStatistics.hpp>
#include <IpTNLP.hpp>

#include <malloc.h>

#include <chrono>
#include <cmath>
#include <mutex>
#include <string>

namespace armpc::qp::detail {

namespace {

using Ipopt::Index;
using Ipopt::Number;

// Ipopt treats |bound| >= 1e19 (nlp_lower/upper_bound_inf) as no bound.
constexpr Number kIpoptInf = 1e20;

Number to_ipopt(double b) {
  if (b <= -kIpoptInf) return -kIpoptInf;
  if (b >= kIpoptInf) return kIpoptInf;
  return b;
}

// The TNLP reads the chain's workspace through the DenseQp pointers, so the same object
// serves every interval; only the bounds' and c's values change between solves.
class MoveQpTnlp : public Ipopt::TNLP {
 public:
  explicit MoveQpTnlp(const DenseQp& qp) : qp_(qp) {
    const Eigen::Index nx = qp.H->rows();
    const Eigen::Index m = qp.A->rows();
    x0_ = Eigen::VectorXd::Zero(nx);
    x_ = Eigen::VectorXd::Zero(nx);
    z_l_ = Eigen::VectorXd::Zero(nx);
    z_u_ = Eigen::VectorXd::Zero(nx);
    lambda_ = Eigen::VectorXd::Zero(qp.general_rows->size());
    row_mult_ = Eigen::VectorXd::Zero(m);
  }

  bool get_nlp_info(Index& n, Index& m, Index& nnz_jac_g, Index& nnz_h_lag, IndexStyleEnum& index_style) override {
    n = static_cast<Index>(qp_.H->rows());
    m = static_cast<Index>(qp_.general_rows->size());
    nnz_jac_g = static_cast<Index>(qp_.jac_row->size());
    nnz_h_lag = static_cast<Index>(qp_.hess_row->size());
    index_style = C_STYLE;
    return true;
  }

  bool get_bounds_info(Index n, Number* x_l, Number* x_u, Index m, Number* g_l, Number* g_u) override {
    for (Index v = 0; v < n; ++v) {
      const int row = (*qp_.var_row)[v];
      x_l[v] = row >= 0 ? to_ipopt((*qp_.lo)[row]) : -kIpoptInf;
      x_u[v] = row >= 0 ? to_ipopt((*qp_.hi)[row]) : kIpoptInf;
    }
    for (Index g = 0; g < m; ++g) {
      const int row = (*qp_.general_rows)[g];
      g_l[g] = to_ipopt((*qp_.lo)[row]);
      g_u[g] = to_ipopt((*qp_.hi)[row]);
    }
    return true;
  }

  bool get_starting_point(Index n, bool init_x, Number* x, bool init_z, Number* z_L, Number* z_U, Index m,
                          bool init_lambda, Number* lambda) override {
    if (init_x)
      for (Index v = 0; v < n; ++v) x[v] = warm_ ? x_[v] : x0_[v];
    if (init_z)
      for (Index v = 0; v < n; ++v) {
        z_L[v] = z_l_[v];
        z_U[v] = z_u_[v];
      }
    if (init_lambda)
      for (Index g = 0; g < m; ++g) lambda[g] = lambda_[g];
    return true;
  }

  bool eval_f(Index n, const Number* x, bool, Number& obj_value) override {
    const Eigen::Map<const Eigen::VectorXd> xv(x, n);
    obj_value = 0.5 * xv.dot(*qp_.H * xv) + qp_.c->dot(xv);
    return true;
  }

  bool eval_grad_f(Index n, const Number* x, bool, Number* grad_f) override {
    const Eigen::Map<const Eigen::VectorXd> xv(x, n);
    Eigen::Map<Eigen::VectorXd> g(grad_f, n);
    g.noalias() = *qp_.H * xv;
    g += *qp_.c;
    return true;
  }

  bool eval_g(Index n, const Number* x, bool, Index m, Number* g) override {
    const Eigen::Map<const Eigen::VectorXd> xv(x, n);
    for (Index i = 0; i < m; ++i) g[i] = qp_.A->row((*qp_.general_rows)[i]).dot(xv);
    return true;
  }

  bool eval_jac_g(Index, const Number*, bool, Index, Index nele_jac, Index* iRow, Index* jCol,
                  Number* values) override {
    if (values == nullptr) {
      for (Index e = 0; e < nele_jac; ++e) {
        iRow[e] = (*qp_.jac_row)[e];
        jCol[e] = (*qp_.jac_col)[e];
      }
    } else {
      for (Index e = 0; e < nele_jac; ++e)
        values[e] = (*qp_.A)((*qp_.general_rows)[(*qp_.jac_row)[e]], (*qp_.jac_col)[e]);
    }
    return true;
  }

  bool eval_h(Index, const Number*, bool, Number obj_factor, Index, const Number*, bool, Index nele_hess, Index* iRow,
              Index* jCol, Number* values) override {
    // Constraints are linear: the Lagrangian Hessian is obj_factor * H.
    if (values == nullptr) {
      for (Index e = 0; e < nele_hess; ++e) {
        iRow[e] = (*qp_.hess_row)[e];
        jCol[e] = (*qp_.hess_col)[e];
      }
    } else {
      for (Index e = 0; e < nele_hess; ++e) values[e] = obj_factor * (*qp_.H)((*qp_.hess_row)[e], (*qp_.hess_col)[e]);
    }
    return true;
  }

  void finalize_solution(Ipopt::SolverReturn status, Index n, const Number* x, const Number* z_L, const Number* z_U,
                         Index m, const Number*, const Number* lambda, Number, const Ipopt::IpoptData*,
                         Ipopt::IpoptCalculatedQuantities*) override {
    final_status_ = status;
    for (Index v = 0; v < n; ++v) {
      x_[v] = x[v];
      z_l_[v] = z_L[v];
      z_u_[v] = z_U[v];
    }
    for (Index g = 0; g < m; ++g) lambda_[g] = lambda[g];
    // Row multipliers in the chain's convention (>= 0 at an upper bound, <= 0 at a lower).
    row_mult_.setZero();
    for (Index v = 0; v < n; ++v) {
      const int row = (*qp_.var_row)[v];
      if (row >= 0) row_mult_[row] = z_U[v] - z_L[v];
    }
    for (Index g = 0; g < m; ++g) row_mult_[(*qp_.general_rows)[g]] = lambda[g];
    have_solution_ = true;
  }

  Eigen::VectorXd x0_, x_, z_l_, z_u_, lambda_, row_mult_;
  bool warm_ = false;
  bool have_solution_ = false;
  Ipopt::SolverReturn final_status_ = Ipopt::INTERNAL_ERROR;

 private:
  DenseQp qp_;
};

SolveStatus map_status(Ipopt::ApplicationReturnStatus s) {
  switch (s) {
    case Ipopt::Solve_Succeeded: return SolveStatus::solved;
    case Ipopt::Solved_To_Acceptable_Level: return SolveStatus::solved_inaccurate;
    case Ipopt::Infeasible_Problem_Detected: return SolveStatus::infeasible;
    case Ipopt::Maximum_Iterations_Exceeded: return SolveStatus::iteration_limit;
    case Ipopt::Maximum_CpuTime_Exceeded: return SolveStatus::time_limit;
    case Ipopt::Invalid_Problem_Definition:
    case Ipopt::Invalid_Option:
    case Ipopt::Invalid_Number_Detected: return SolveStatus::invalid_input;
    default: return SolveStatus::numerical_error;
  }
}

// The backend's settings: measured by tests/bench/bench_qp (instruction counts under
// callgrind and CPU time per solve, both sequences; docs/benchmarks.md).
// Field by field: a line a setting, each measured on its own (alike in shape only to other record fills).
IpoptSpeedSettings tuned_speed_settings() {
  IpoptSpeedSettings s;
  s.mumps_mem_percent = 5;
  s.mu_init = 1e-3;
  s.no_nlp_scaling = true;
  s.mmap_threshold = true;
  s.reoptimize = true;
  s.fast_step = true;
  s.no_ls_mult_init = true;
  return s;
}

IpoptSpeedSettings g_speed = tuned_speed_settings();

// Every IpoptApplication the factory makes registers Ipopt's ~300 options anew: 650 us and a
// map of its own (two a constrained loop: 6 s of a 5000-loop service's start-up). One made on a
// thread's registry costs a few microseconds. Ipopt's reference counts are not atomic, so the
// registry is per thread and a chain's application is made at its first Ipopt solve, on the
// thread that solves with it (one thread uses a chain).
Ipopt::SmartPtr<Ipopt::IpoptApplication> thread_application() {
  thread_local const Ipopt::SmartPtr<Ipopt::IpoptApplication> registry = IpoptApplicationFactory();
  Ipopt::SmartPtr<Ipopt::Journalist> journalist = new Ipopt::Journalist();  // no journal: prints nothing
  Ipopt::SmartPtr<Ipopt::OptionsList> options = new Ipopt::OptionsList();
  options->SetRegisteredOptions(registry->RegOptions());
  options->SetJournalist(journalist);
  return new Ipopt::IpoptApplication(registry->RegOptions(), options, journalist);
}

// MUMPS, Ipopt's linear solver here (Debian's sequential build), keeps its state in Fortran module
// variables: two Ipopt solves at once corrupt the heap (two service workers falling back to
// Ipopt together; the test of two solving threads crashed in DMUMPS_LOAD_INIT). So one Ipopt solve
// (or application's end, which ends its MUMPS instance) at a time in the process.
// Never destroyed: a chain in a static object may end after function-local statics do.
std::timed_mutex& mumps_turn() {
  static std::timed_mutex* const turn = new std::timed_mutex;
  return *turn;
}

// The chain's options on an application, then its Initialize: false when Ipopt refuses one.
bool configure(Ipopt::IpoptApplication& app, const MoveSolverOptions& o) {
  Ipopt::SmartPtr<Ipopt::OptionsList> ol = app.Options();
  bool ok = true;
  ok &= ol->SetStringValue("sb", "yes");  // no banner
  ok &= ol->SetIntegerValue("print_level", 0);
  ok &= ol->SetStringValue("hessian_constant", "yes");
  ok &= ol->SetStringValue("jac_c_constant", "yes");
  ok &= ol->SetStringValue("jac_d_constant", "yes");
  // Bounds are the plant's limits: Ipopt must not relax them.
  ok &= ol->SetNumericValue("bound_relax_factor", 0.0);
  ok &= ol->SetNumericValue("tol", o.ipopt_tolerance);
  ok &= ol->SetIntegerValue("max_iter", o.ipopt_max_iterations);
  if (o.ipopt_warm_start) {
    ok &= ol->SetNumericValue("warm_start_bound_push", 1e-9);
    ok &= ol->SetNumericValue("warm_start_mult_bound_push", 1e-9);
    ok &= ol->SetNumericValue("mu_init", 1e-6);
  }
  const IpoptSpeedSettings& sp = g_speed;
  if (sp.mehrotra) ok &= ol->SetStringValue("mehrotra_algorithm", "yes");
  if (sp.adaptive_mu || sp.mehrotra) ok &= ol->SetStringValue("mu_strategy", "adaptive");
  ok &= ol->SetIntegerValue("mumps_mem_percent", sp.mumps_mem_percent);
  if (sp.mu_init > 0.0 && !o.ipopt_warm_start) ok &= ol->SetNumericValue("mu_init", sp.mu_init);
  if (sp.no_nlp_scaling) ok &= ol->SetStringValue("nlp_scaling_method", "none");
  if (sp.fast_step) ok &= ol->SetStringValue("fast_step_computation", "yes");
  if (sp.no_ls_mult_init) ok &= ol->SetNumericValue("constr_mult_init_max", 0.0);
  // "" skips the ipopt.opt params file: the core reads no files.
  return ok && app.Initialize(std::string()) == Ipopt::Solve_Succeeded;
}

}  // namespace

const IpoptSpeedSettings& ipopt_speed_settings() { return g_speed; }
void set_ipopt_speed_settings(const IpoptSpeedSettings& s) { g_speed = s; }

void prepare_ipopt_for_this_thread() { (void)thread_application(); }

struct IpoptBackend::Impl {
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app;  // made at the first solve (thread_application)
  MoveSolverOptions options;
  Ipopt::SmartPtr<MoveQpTnlp> tnlp;
  DenseQp qp;
  bool warm_start = false;
  // ReOptimizeTNLP bookkeeping (IpoptSpeedSettings::reoptimize).
  bool can_reoptimize = false;  // an OptimizeTNLP succeeded and nothing changed since
  Eigen::MatrixXd H_seen, A_seen;
};

IpoptBackend::IpoptBackend() : impl_(std::make_unique<Impl>()) {}
IpoptBackend::~IpoptBackend() {
  std::lock_guard<std::timed_mutex> turn(mumps_turn());
  impl_.reset();
}

// Checked on a throw-away application of this thread's registry; the chain's own application
// takes them now when it exists, else when it is made.
bool IpoptBackend::apply_options(const MoveSolverOptions& o) {
  impl_->options = o;
  impl_->warm_start = o.ipopt_warm_start;
  impl_->can_reoptimize = false;  // options take effect through a fresh OptimizeTNLP
  if (Ipopt::IsValid(impl_->app)) return configure(*impl_->app, o);
  return configure(*thread_application(), o);
}

bool IpoptBackend::setup(const DenseQp& qp, const MoveSolverOptions& o) {
  if (o.tune_heap && g_speed.mmap_threshold) mallopt(M_MMAP_THRESHOLD, 64 * 1024 * 1024);
  {
    std::lock_guard<std::timed_mutex> turn(mumps_turn());
    impl_->app = nullptr;
  }
  if (!apply_options(o)) return false;
  impl_->tnlp = new MoveQpTnlp(qp);
  impl_->qp = qp;
  impl_->H_seen = *qp.H;
  impl_->A_seen = *qp.A;
  impl_->can_reoptimize = false;
  return true;
}

BackendResult IpoptBackend::solve(const Eigen::VectorXd& x0, double time_limit_s, Eigen::VectorXd& x,
                                  Eigen::VectorXd& row_mult) {
  BackendResult r;
  Impl& s = *impl_;
  if (!Ipopt::IsValid(s.tnlp)) {
    r.status = SolveStatus::numerical_error;
    return r;
  }
  if (!Ipopt::IsValid(s.app)) {
    s.app = thread_application();
    if (!configure(*s.app, s.options)) {
      s.app = nullptr;
      r.status = SolveStatus::invalid_input;
      return r;
    }
  }
  // MUMPS's turn (mumps_turn), waited for within the time budget: a solve that does not get it
  // in time declines, and the chain goes on to its next stage.
  std::unique_lock<std::timed_mutex> turn(mumps_turn(), std::defer_lock);
  if (time_limit_s > 0.0) {
    const auto asked = std::chrono::steady_clock::now();
    const bool got_turn = turn.try_lock_for(std::chrono::duration<double>(time_limit_s));
    time_limit_s -= std::chrono::duration<double>(std::chrono::steady_clock::now() - asked).count();
    if (!got_turn || time_limit_s <= 0.0) {
      r.status = SolveStatus::time_limit;
      return r;
    }
  } else {
    turn.lock();
  }
  Ipopt::SmartPtr<Ipopt::OptionsList> ol = s.app->Options();
  // max_cpu_time is Ipopt's own budget; 1e6 s stands for none.
  ol->SetNumericValue("max_cpu_time", time_limit_s > 0.0 ? time_limit_s : 1e6);
  const bool warm = s.warm_start && s.tnlp->have_solution_;
  ol->SetStringValue("warm_start_init_point", warm ? "yes" : "no");
  s.tnlp->warm_ = warm;
  s.tnlp->x0_ = x0;
  s.tnlp->have_solution_ = false;
  // Same matrices as the last successful solve: reuse its algorithm objects. The compare
  // touches n^2 + m n doubles (a few hundred here), nothing next to one Ipopt iteration.
  bool reopt = false;
  if (g_speed.reoptimize) {
    const bool same = s.H_seen == *s.qp.H && s.A_seen == *s.qp.A;
    if (!same) {
      s.H_seen = *s.qp.H;  // same sizes: copies, no allocation
      s.A_seen = *s.qp.A;
    }
    reopt = same && s.can_reoptimize;
  }
  Ipopt::ApplicationReturnStatus st = Ipopt::Internal_Error;
  try {
    const Ipopt::SmartPtr<Ipopt::TNLP> nlp(GetRawPtr(s.tnlp));
    st = reopt ? s.app->ReOptimizeTNLP(nlp) : s.app->OptimizeTNLP(nlp);
  } catch (...) {
    st = Ipopt::Internal_Error;
  }
  r.status = map_status(st);
  // After any failure the next solve rebuilds everything (a failed build may leave stale
  // algorithm objects behind).
  s.can_reoptimize =
      g_speed.reoptimize && (r.status == SolveStatus::solved || r.status == SolveStatus::solved_inaccurate);
  Ipopt::SmartPtr<Ipopt::SolveStatistics> stats = s.app->Statistics();
  r.iterations = Ipopt::IsValid(stats) ? stats->IterationCount() : 0;
  if (!s.tnlp->have_solution_) {
    if (r.status == SolveStatus::solved || r.status == SolveStatus::solved_inaccurate)
      r.status = SolveStatus::numerical_error;
    return r;
  }
  x = s.tnlp->x_;
  row_mult = s.tnlp->row_mult_;
  return r;
}

}  // namespace armpc::qp::detail
