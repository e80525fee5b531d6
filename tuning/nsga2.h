// NSGA-II over a TuningProblem with pagmo2 (pagmo::nsga2), one generation per call, so that a
// caller can journal every generation and continue from any of them:
//
//   ParetoAxes axes({"ise", "max_abs_u"});
//   std::vector<Evaluation> seen;
//   Nsga2Population pop = Nsga2Initial(problem, axes, options, base_x, seed0, &seen);
//   for (g = 1..G) pop = Nsga2Generation(problem, axes, options, pop, seed_g, &seen);
//
// pagmo's nsga2 refuses constrained problems, so it sees the feasibility-first fitness of
// ParetoAxes::RankedFitness: every feasible point ranks ahead of every infeasible one, the less
// violating ahead of the more violating, failed runs last. A generation's offspring are one batch
// (a pagmo user-defined batch fitness evaluator) evaluated by EvaluateBatch: in parallel with
// oneTBB in the calling arena, each evaluation written to its own slot by index, so results do
// not depend on the number of threads (or by EvaluatePacked, the simulations batched 8 points to a
// pass, or by a caller's BatchEvaluator, which must keep that). Each
// generation's randomness comes from its own seed (a fresh nsga2(1 generation, ..., seed)), so
// generation g is a function of generation g-1 and seed g alone: what resuming from a journal
// needs.
//
// Thread safety: the functions may run concurrently on distinct problems or the same const
// problem; each uses TBB inside.
#pragma once

#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "tuning/pareto.h"
#include "tuning/problem.h"
#include "util/validation.h"

namespace fotune::tuning {

// Evaluates every point of `points` (optimiser coordinates) in parallel (tbb::parallel_for in the
// current arena, one workspace per thread); result k is points[k]'s, whatever the threads.
std::vector<Evaluation> EvaluateBatch(const TuningProblem& problem,
                                      const std::vector<std::vector<double>>& points);

// The points in packs of `lanes` (>= 1) consecutive points by index: pack j holds points
// [j * lanes, (j + 1) * lanes), the last one fewer when the count is not a multiple.
std::vector<std::vector<std::vector<double>>> Packs(const std::vector<std::vector<double>>& points,
                                                    int lanes);

// EvaluateBatch with the simulations batched: the points in Packs of kPointBatchLanes, each pack
// evaluated by TuningProblem::EvaluateMany (one batched pass), the packs in parallel (one
// workspace per thread); result k is points[k]'s, whatever the threads (a lane does not depend
// on its pass's other points, nor a pack on its thread).
std::vector<Evaluation> EvaluatePacked(const TuningProblem& problem,
                                       const std::vector<std::vector<double>>& points);

// Evaluates a batch of points (optimiser coordinates): result k is points[k]'s, whatever runs them
// (another process, the worker ranks of an MPI job: studies/kinds/pareto.cc). Must return
// exactly points.size() evaluations; throw to fail the batch. Empty: EvaluateBatch.
using BatchEvaluator =
    std::function<std::vector<Evaluation>(const std::vector<std::vector<double>>& points)>;

// An Evaluation as JSON and back, exactly: every field, doubles as JSON numbers (nlohmann prints
// the shortest text that parses back to the same double) or, when not finite, as the strings
// "nan", "-nan", "inf", "-inf"; the named values as [name, value] pairs in their order. What a
// BatchEvaluator that runs elsewhere sends back. EvaluationFromJson throws std::invalid_argument
// naming the field for JSON that EvaluationToJson did not write.
nlohmann::json EvaluationToJson(const Evaluation& e);
Evaluation EvaluationFromJson(const nlohmann::json& j);

// pagmo::nsga2's parameters (the same ranges pagmo checks).
struct Nsga2Options {
  int population = 32;                  // >= 8 and a multiple of 4 (pagmo: >= 5, multiple of 4)
  int generations = 20;                 // >= 1 (used by the callers: one call per generation)
  double crossover_probability = 0.95;  // in [0, 1)
  double crossover_eta = 10.0;          // SBX distribution index, in [1, 100]
  double mutation_probability = -1.0;   // in [0, 1]; < 0: 1 / dimension
  double mutation_eta = 50.0;           // polynomial mutation distribution index, in [1, 100]

  // Every problem ({"population", ...}, util/validation.h), empty when valid.
  util::Problems Validate() const;
};

// A population: the decision vectors (optimiser coordinates) and their RankedFitness.
struct Nsga2Population {
  std::vector<std::vector<double>> x;
  std::vector<std::vector<double>> fitness;
};

// The first population: `base` (clamped into the space) first when given, then uniform draws in
// the bounds from std::mt19937_64(seed); evaluated as one batch (by `evaluate`, empty:
// EvaluateBatch), appended to *evaluated.
Nsga2Population Nsga2Initial(const TuningProblem& problem, const ParetoAxes& axes,
                             const Nsga2Options& options,
                             const std::optional<std::vector<double>>& base, uint64_t seed,
                             std::vector<Evaluation>* evaluated,
                             const BatchEvaluator& evaluate = {});

// One generation of pagmo::nsga2 from `parents` (options.population members) with `seed`:
// offspring evaluated as one batch (by `evaluate`, empty: EvaluateBatch; appended to *offspring
// in batch order), then the best population-many of parents and offspring. Throws
// std::invalid_argument for a population of the wrong size or invalid options.
Nsga2Population Nsga2Generation(const TuningProblem& problem, const ParetoAxes& axes,
                                const Nsga2Options& options, const Nsga2Population& parents,
                                unsigned seed, std::vector<Evaluation>* offspring,
                                const BatchEvaluator& evaluate = {});

}  // namespace fotune::tuning
