// The step check of an exported gain set: is its run resolved in h? The gain set is simulated
// with the problem's case at h and again at h/2 (same method, history, T and everything else),
// and compared, each value with rel_change = |m(h) - m(h/2)| / |m(h/2)| (over max(|m(h)|,
// |m(h/2)|) when m(h/2) = 0; 0 when both are 0):
//   - judged: every objective metric (the objective's terms, unweighted, over its window), every
//     limited metric (the objective's limits, by name) and the effort a cost is quoted with,
//     max_abs_u and tv_u;
//   - reported only: every other metric of the table over the window. max_abs_du_dt is among
//     them unless a term or limit names it: the slope of u in the first step of a fractional
//     loop grows as h shrinks (the solution's derivative behaves like t^(a-1) at 0), so its peak
//     over [0, T] is a property of the step, not of the gains;
//   - the control: u_peak_rel_diff = max_k |u_h(t_k) - u_{h/2}(t_k)| / max_k max(|u_h|, |u_{h/2}|)
//     over the common grid points t_k = k h (0 when u is 0 there).
// The run is resolved when both runs reach T and every judged relative change and u_peak_rel_diff
// is <= tolerance. An unresolved gain set's numbers (metrics, and what an objective on u rewards)
// belong to the step, not to the model: its exported verdict carries "step_unresolved".
//
// Cost: one run at h and one at h/2 (about three evaluations). Thread safety: CheckStep is
// const on the problem and may run on several threads at once.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "tuning/problem.h"
#include "util/validation.h"

namespace fotune::tuning {

struct StepCheckOptions {
  double tolerance = 0.01;  // relative, > 0 and finite (1%)

  // Every problem ({"step_check.tolerance", ...}, util/validation.h); empty when valid.
  util::Problems Validate() const;
};

struct StepCheckMetric {
  std::string name;  // a metric of the table, or tail_abs_s1 (ObjectiveMetricNames)
  double at_h = 0.0, at_h_half = 0.0;
  double rel_change = 0.0;
};

struct StepCheck {
  double h = 0.0, h_half = 0.0;           // [s]
  std::vector<StepCheckMetric> metrics;   // judged: terms, then limits, then max_abs_u, tv_u
  std::vector<StepCheckMetric> reported;  // the table's other metrics, in table order
  double u_peak_rel_diff = 0.0;
  double tolerance = 0.0;
  bool resolved = false;
  std::string failure;  // why a run did not reach T ("at h/2: diverged at t = ..."), or empty

  // {h, h_half, metrics {name: [at_h, at_h_half, rel_change]}, reported {same form},
  // u_peak_rel_diff, tolerance, resolved, failure (only when a run failed)}:
  // provenance.step_check of an exported gain file.
  nlohmann::json ToJson() const;
  // One line for the CLI: "step check (h = 0.001 vs h/2): resolved ..." or
  // "STEP UNRESOLVED: ...", naming the largest change.
  std::string Summary() const;
};

// Checks gain-space point `x` of `problem` (see the top of this file). Throws
// std::invalid_argument when options are invalid or the h/2 run is too large for the solver.
StepCheck CheckStep(const TuningProblem& problem, const std::vector<double>& x,
                    const StepCheckOptions& options = {});

// The best point that passes the step check. `best` itself when it does; otherwise, when `best`
// is feasible, the other feasible evaluations of `history` (distinct points, by cost, the
// earliest first among equal costs), each step-checked in turn, up to `max_checks` checks in
// all: the first resolved one is chosen. When none is (or `best` is not feasible), `best` stays
// with its unresolved check. `checked` counts the checks made, `rank` the chosen point's place
// in that order (0: `best`).
struct ResolvedChoice {
  Evaluation best;
  StepCheck check;
  int checked = 0;
  int rank = 0;
};
inline constexpr int kStepChecksPerTuning = 8;
ResolvedChoice ChooseResolved(const TuningProblem& problem, const Evaluation& best,
                              const std::vector<Evaluation>& history,
                              const StepCheckOptions& options = {},
                              int max_checks = kStepChecksPerTuning);

// `verdict` ("feasible", ...) with ", step_unresolved" appended when the check is not resolved
// ("failed" stays as it is: the run at h did not reach T, there is nothing to resolve).
std::string VerdictWithStepCheck(const std::string& verdict, const StepCheck& check);

}  // namespace fotune::tuning
