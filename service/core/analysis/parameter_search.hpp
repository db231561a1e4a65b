// Automatic tuning of one scalar (alpha, or a controller's lambda or gamma_inf; chapter 11):
// derivative-free NLopt search of a callable objective with an optional inequality constraint,
// e.g. minimise J subject to var(du) <= limit. A coarse grid first picks the start (the
// objectives from simulation are piecewise smooth in the parameter, settling times are integer),
// then BOBYQA (no constraint) or COBYLA (with one) refines it inside the bounds.
#pragma once

#include <functional>
#include <string>

#include "core/common.hpp"
#include "core/enum_names.hpp"

namespace armpc::analysis {

/// Value of the objective at one parameter value; constraint <= 0 means feasible.
struct SearchEvaluation {
  double objective = 0.0;
  double constraint = -1.0;
};
using ScalarObjective = std::function<SearchEvaluation(double)>;
/// Called after every evaluation: its number (1-based), the parameter, the evaluation.
using SearchProgress = std::function<void(int, double, const SearchEvaluation&)>;

enum class SearchAlgorithm { bobyqa, cobyla };
inline constexpr std::array<EnumName<SearchAlgorithm>, 2> kSearchAlgorithmNames{
    {{SearchAlgorithm::bobyqa, "BOBYQA"}, {SearchAlgorithm::cobyla, "COBYLA"}}};
const char* to_string(SearchAlgorithm a);

struct ScalarSearchOptions {
  double lower = 0.0, upper = 1.0;
  int grid_points = 11;      ///< coarse scan (>= 2), including both bounds
  bool constrained = false;  ///< use the constraint (forces COBYLA)
  SearchAlgorithm algorithm = SearchAlgorithm::bobyqa;
  int max_evaluations = 60;   ///< of the NLopt stage
  double x_tolerance = 1e-5;  ///< relative to the interval
  Validation validate() const;
};

struct ScalarSearchResult {
  double x = 0.0;
  SearchEvaluation best;
  bool feasible = false;  ///< best.constraint <= 0 (always true unconstrained)
  int evaluations = 0;
  SearchAlgorithm algorithm = SearchAlgorithm::bobyqa;
  std::string stop_reason;  ///< NLopt's result
};

/// Best feasible point found (the least infeasible when none is feasible). Throws DesignError on
/// invalid options; the objective may throw DesignError for a parameter value it cannot use
/// (scored as infinitely bad).
ScalarSearchResult search_scalar(const ScalarObjective& objective, const ScalarSearchOptions& options,
                                 const SearchProgress& progress = {});

}  // namespace armpc::analysis
