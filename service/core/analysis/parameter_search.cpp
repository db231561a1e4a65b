#include "core/analysis/parameter_search.hpp"

#include <nlopt.h>

#include <cmath>

namespace armpc::analysis {

const char* to_string(SearchAlgorithm a) { return name_in(kSearchAlgorithmNames, a, "unknown"); }

Validation ScalarSearchOptions::validate() const {
  if (!std::isfinite(lower) || !std::isfinite(upper) || !(lower < upper))
    return std::string("search: lower < upper, both finite, required");
  if (grid_points < 2) return std::string("search: grid_points must be >= 2");
  if (max_evaluations < 1) return std::string("search: max_evaluations must be >= 1");
  if (!(x_tolerance > 0.0)) return std::string("search: x_tolerance must be > 0");
  return std::nullopt;
}

namespace {
const char* result_text(nlopt_result r) {
  switch (r) {
    case NLOPT_SUCCESS: return "success";
    case NLOPT_STOPVAL_REACHED: return "stopval reached";
    case NLOPT_FTOL_REACHED: return "ftol reached";
    case NLOPT_XTOL_REACHED: return "xtol reached";
    case NLOPT_MAXEVAL_REACHED: return "max evaluations reached";
    case NLOPT_MAXTIME_REACHED: return "max time reached";
    case NLOPT_ROUNDOFF_LIMITED: return "roundoff limited";
    case NLOPT_FORCED_STOP: return "forced stop";
    case NLOPT_INVALID_ARGS: return "invalid arguments";
    case NLOPT_OUT_OF_MEMORY: return "out of memory";
    default: return "failure";
  }
}

struct Search {
  const ScalarObjective* objective;
  const SearchProgress* progress;
  bool constrained;
  ScalarSearchResult result;
  bool have_best = false;
  // Cache of the last evaluation: COBYLA asks for objective and constraint at the same x.
  double last_x = NAN;
  SearchEvaluation last;

  // Feasible beats infeasible; among feasible the lower objective, among infeasible the lower violation.
  static bool better(const SearchEvaluation& a, const SearchEvaluation& b, bool constrained) {
    if (!constrained) return a.objective < b.objective;
    const bool fa = a.constraint <= 0.0, fb = b.constraint <= 0.0;
    if (fa != fb) return fa;
    return fa ? a.objective < b.objective : a.constraint < b.constraint;
  }

  const SearchEvaluation& evaluate(double x) {
    if (x == last_x) return last;
    SearchEvaluation e;
    try {
      e = (*objective)(x);
    } catch (const DesignError&) {
      e = {INFINITY, INFINITY};
    }
    if (!std::isfinite(e.objective)) e.objective = 1e300;
    if (std::isnan(e.constraint)) e.constraint = 1e300;
    ++result.evaluations;
    if (*progress) (*progress)(result.evaluations, x, e);
    if (!have_best || better(e, result.best, constrained)) {
      have_best = true;
      result.best = e;
      result.x = x;
    }
    last_x = x;
    last = e;
    return last;
  }
  static double f(unsigned, const double* x, double*, void* data) {
    return static_cast<Search*>(data)->evaluate(x[0]).objective;
  }
  static double g(unsigned, const double* x, double*, void* data) {
    return static_cast<Search*>(data)->evaluate(x[0]).constraint;
  }
};

struct OptGuard {
  nlopt_opt opt;
  ~OptGuard() { nlopt_destroy(opt); }
};
}  // namespace

ScalarSearchResult search_scalar(const ScalarObjective& objective, const ScalarSearchOptions& o,
                                 const SearchProgress& progress) {
  if (auto e = o.validate()) throw DesignError(*e);
  Search s{&objective, &progress, o.constrained, {}, false, NAN, {}};
  s.result.algorithm = o.constrained ? SearchAlgorithm::cobyla : o.algorithm;
  // Coarse scan for the start.
  for (int i = 0; i < o.grid_points; ++i) s.evaluate(o.lower + (o.upper - o.lower) * i / (o.grid_points - 1));
  const double width = o.upper - o.lower, step = width / (o.grid_points - 1);
  double x = s.result.x;
  // Refine inside the bracket of the best grid point.
  const double lb = std::max(o.lower, x - step), ub = std::min(o.upper, x + step);
  OptGuard guard{nlopt_create(s.result.algorithm == SearchAlgorithm::bobyqa ? NLOPT_LN_BOBYQA : NLOPT_LN_COBYLA, 1)};
  if (guard.opt == nullptr) throw DesignError("search: NLopt could not create the optimizer");
  bool ok = nlopt_set_lower_bounds(guard.opt, &lb) == NLOPT_SUCCESS;
  ok &= nlopt_set_upper_bounds(guard.opt, &ub) == NLOPT_SUCCESS;
  ok &= nlopt_set_min_objective(guard.opt, &Search::f, &s) == NLOPT_SUCCESS;
  if (o.constrained) ok &= nlopt_add_inequality_constraint(guard.opt, &Search::g, &s, 0.0) == NLOPT_SUCCESS;
  ok &= nlopt_set_xtol_abs1(guard.opt, o.x_tolerance * width) == NLOPT_SUCCESS;
  ok &= nlopt_set_maxeval(guard.opt, o.max_evaluations) == NLOPT_SUCCESS;
  ok &= nlopt_set_initial_step1(guard.opt, 0.5 * (ub - lb)) == NLOPT_SUCCESS;
  if (!ok) throw DesignError("search: NLopt rejected the options");
  double fval = 0.0;
  if (ub > lb) {
    const nlopt_result r = nlopt_optimize(guard.opt, &x, &fval);
    s.result.stop_reason = result_text(r);
  } else {
    s.result.stop_reason = "empty bracket";
  }
  s.result.feasible = !o.constrained || s.result.best.constraint <= 0.0;
  return s.result;
}

}  // namespace armpc::analysis
