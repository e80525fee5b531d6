// Multi-objective tuning: the axes of a Pareto front, the nondominated filter, the hypervolume
// (pagmo2's utility) and the feasibility-first fitness that lets an unconstrained
// multi-objective algorithm (pagmo's NSGA-II) respect hard constraints.
//
// Every axis is a metric of the table (sim/model/metrics.h), read from Evaluation::metrics by
// name (so an objective whose metrics are aggregates over scenarios gives aggregate axes), and
// minimised. A point of a front is an evaluation that finished (not failed), has finite axis
// values, and whose margins are all > 0 except the ones the caller names as "level" margins
// (the epsilon-constraint method's own limits on the axes, which do not restrict the front).
//
// Thread safety: everything here is a pure function or const; ParetoAxes may be shared.
#pragma once

#include <string>
#include <vector>

#include "tuning/problem.h"

namespace fotune::tuning {

class ParetoAxes {
 public:
  // `metrics`: 2 or 3 distinct metric names of the table; `level_margins`: margin names that
  // do not decide whether an evaluation is a point (may be empty). Throws std::invalid_argument
  // ("objectives: ...") for an unknown, repeated or missing metric, or a count outside [2, 3].
  ParetoAxes(std::vector<std::string> metrics, std::vector<std::string> level_margins = {});

  const std::vector<std::string>& metrics() const { return metrics_; }
  size_t size() const { return metrics_.size(); }
  // The axis values of `e` (NaN where e has no such metric or the run failed).
  std::vector<double> Values(const Evaluation& e) const;
  // Whether `e` counts as a point of the front (see the top of this file).
  bool IsPoint(const Evaluation& e) const;
  // The margins of `e` that constrain the front (all but the level margins), in e's order.
  std::vector<std::pair<std::string, double>> FrontMargins(const Evaluation& e) const;
  // The total violation sum_k max(0, -(margin_k + tolerance_k)) over FrontMargins (0 for a
  // feasible point).
  double Violation(const Evaluation& e) const;

  // The fitness an unconstrained multi-objective algorithm minimises, feasibility first:
  //   a point:                      its axis values (capped at 1e99);
  //   finished but infeasible:      every component 1e100 (1 + violation) (capped at 1e150);
  //   failed (diverged, not finite): every component 1e200 * cost / divergence_penalty (in
  //                                 [1e200, 2e200], larger the earlier the run failed).
  // So every point dominates every infeasible evaluation, the less violating dominates the more
  // violating, and failures come last: Pareto ranking becomes feasibility-first ranking.
  std::vector<double> RankedFitness(const Evaluation& e, double divergence_penalty) const;

 private:
  std::vector<std::string> metrics_;
  std::vector<std::string> level_margins_;
  // Whether `margin` is a level margin (it sets the front's level; not judged as a limit).
  bool IsLevel(const std::string& margin) const;
};

// RankedFitness's tiers for one value: `value` (capped at 1e99) when `point`; 1e100 (1 +
// violation) (capped at 1e150) when not a point but finished; 1e200 * clamp(objective /
// divergence_penalty, 1, 2) when `failed`.
double FeasibilityFirstTier(double value, bool point, bool failed, double violation,
                            double objective, double divergence_penalty);

// The single-objective fitness of the same rule (the pagmo: optimizers with hard constraints):
// FeasibilityFirstTier of e.cost, a point when e.feasible, the violation summed over every margin
// (beyond its tolerance), failed when e.failed or the cost is not finite.
double FeasibilityFirstCost(const Evaluation& e, double divergence_penalty);

// Whether a dominates b (minimisation): a <= b in every component and < in one.
bool Dominates(const std::vector<double>& a, const std::vector<double>& b);

// The indices of the nondominated vectors of `points` (all of one size), in input order. Of
// several equal vectors only the first is kept. O(n^2).
std::vector<size_t> NondominatedIndices(const std::vector<std::vector<double>>& points);

struct HypervolumeResult {
  double value = 0.0;  // the volume dominated by the counted points and bounded by the reference
  int counted = 0;     // points strictly better than the reference in every component
  int excluded = 0;    // the others (they add nothing)
};

// The hypervolume of `points` against `reference` (pagmo::hypervolume, exact), counting only the
// points strictly below the reference in every component. Throws std::invalid_argument when a
// point's size differs from the reference's or a value is not finite.
HypervolumeResult Hypervolume(const std::vector<std::vector<double>>& points,
                              const std::vector<double>& reference);

}  // namespace fotune::tuning
