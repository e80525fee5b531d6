// pagmo2 backend: the single-objective algorithms of pagmo_algorithms.h searching a
// TuningProblem, through the module of tuning/internal/pagmo_module.h (loaded on first use).
//
// The first population is x0 (clamped) and population - 1 uniform draws in the box from
// std::mt19937_64(seed); then Generations() generations of `population` points each. Every
// population is evaluated as one batch by EvaluateBatch (nsga2.h: oneTBB in the calling arena,
// each evaluation written to its own slot by index) and recorded in the Tracker in batch order, so
// the history does not depend on the number of threads; pagmo's own parallelism (bfe threads,
// islands) is not used. The algorithm sees:
//   hard constraints, gaco:        the cost, then the hard constraints c_k <= 0 (pagmo's own);
//   hard constraints, the others:  FeasibilityFirstCost (pareto.h), NSGA-II's feasibility-first
//                                  rule for one objective;
//   penalty mode, no constraints:  the cost (penalties included).
// Deterministic for a given seed (pagmo's generator is seeded with it).
#pragma once

#include <string>
#include <vector>

#include "tuning/pagmo_algorithms.h"
#include "tuning/problem.h"

namespace fotune::tuning {

struct PagmoSummary {
  std::string algorithm;
  std::string termination;  // "GENERATIONS: 11 of 16 points after a first population of 16"
  int evaluations = 0;
  int generations = 0;
  double wall_time_s = 0.0;
  Evaluation best;  // the Tracker's best after the run
  bool feasible = false;
  std::string BriefReport() const;
  std::string FullReport() const;
};

// The fitness vector the algorithm `algorithm` minimises for `e` (see the top of this file).
std::vector<double> PagmoFitness(const TuningProblem& problem, const std::string& algorithm,
                                 const Evaluation& e);

// Minimises the problem's cost from x0. Throws std::invalid_argument for invalid options, and
// rethrows whatever the problem threw.
PagmoSummary RunPagmo(const TuningProblem& problem, const std::vector<double>& x0,
                      const PagmoOptions& options, Tracker& tracker);

}  // namespace fotune::tuning
