#include "tuning/nsga2.h"

#include <fmt/format.h>
#include <oneapi/tbb/blocked_range.h>
#include <oneapi/tbb/enumerable_thread_specific.h>
#include <oneapi/tbb/parallel_for.h>

#include <pagmo/algorithms/nsga2.hpp>
#include <pagmo/bfe.hpp>
#include <pagmo/population.hpp>
#include <pagmo/problem.hpp>
#include <random>
#include <stdexcept>

#include "util/validation.h"

namespace fotune::tuning {

namespace {

// The problem as pagmo sees it: bounds, objectives and the feasibility-first fitness. Pointers
// (pagmo wants a default-constructible, copyable UDP) to objects that outlive the generation.
struct PagmoProblem {
  const TuningProblem* problem = nullptr;
  const ParetoAxes* axes = nullptr;

  pagmo::vector_double fitness(const pagmo::vector_double& x) const {
    TuningProblem::Workspace ws;
    return axes->RankedFitness(problem->Evaluate(x, ws), problem->objective().divergence_penalty());
  }
  std::pair<pagmo::vector_double, pagmo::vector_double> get_bounds() const {
    return {problem->LowerBounds(), problem->UpperBounds()};
  }
  pagmo::vector_double::size_type get_nobj() const { return axes->size(); }
  std::string get_name() const { return "fotune tuning problem"; }
};

// The batch evaluator nsga2 hands a generation's offspring to (a pagmo UDBFE).
struct BatchFitness {
  std::vector<Evaluation>* sink = nullptr;

  pagmo::vector_double operator()(const pagmo::problem& p, const pagmo::vector_double& dvs) const {
    const PagmoProblem* udp = p.extract<PagmoProblem>();
    const size_t n = p.get_nx();
    std::vector<std::vector<double>> points;
    for (size_t at = 0; at < dvs.size(); at += n) points.emplace_back(&dvs[at], &dvs[at] + n);
    const std::vector<Evaluation> done = EvaluateBatch(*udp->problem, points);
    pagmo::vector_double out;
    for (const Evaluation& e : done) {
      const auto f = udp->axes->RankedFitness(e, udp->problem->objective().divergence_penalty());
      out.insert(out.end(), f.begin(), f.end());
    }
    if (sink != nullptr) sink->insert(sink->end(), done.begin(), done.end());
    return out;
  }
};

}  // namespace

std::vector<Evaluation> EvaluateBatch(const TuningProblem& problem,
                                      const std::vector<std::vector<double>>& points) {
  std::vector<Evaluation> out(points.size());
  oneapi::tbb::enumerable_thread_specific<TuningProblem::Workspace> workspaces;
  oneapi::tbb::parallel_for(oneapi::tbb::blocked_range<size_t>(0, points.size(), 1),
                            [&](const oneapi::tbb::blocked_range<size_t>& range) {
                              TuningProblem::Workspace& ws = workspaces.local();
                              for (size_t k = range.begin(); k != range.end(); ++k) {
                                out[k] = problem.Evaluate(points[k], ws);
                              }
                            });
  return out;
}

util::Problems Nsga2Options::Validate() const {
  util::Problems out;
  if (population < 8 || population % 4 != 0 || population > 100000) {
    out.Add("population", fmt::format("{} must be a multiple of 4 in [8, 100000]", population));
  }
  if (generations < 1 || generations > 100000) {
    out.Add("generations", fmt::format("{} must be in [1, 100000]", generations));
  }
  if (!(crossover_probability >= 0.0 && crossover_probability < 1.0)) {
    out.Add("crossover_probability", fmt::format("{} must be in [0, 1)", crossover_probability));
  }
  if (!(crossover_eta >= 1.0 && crossover_eta <= 100.0)) {
    out.Add("crossover_eta", fmt::format("{} must be in [1, 100]", crossover_eta));
  }
  if (!(mutation_probability < 0.0 || mutation_probability <= 1.0)) {
    out.Add("mutation_probability", fmt::format("{} must be in [0, 1]", mutation_probability));
  }
  if (!(mutation_eta >= 1.0 && mutation_eta <= 100.0)) {
    out.Add("mutation_eta", fmt::format("{} must be in [1, 100]", mutation_eta));
  }
  return out;
}

Nsga2Population Nsga2Initial(const TuningProblem& problem, const ParetoAxes& axes,
                             const Nsga2Options& options,
                             const std::optional<std::vector<double>>& base, uint64_t seed,
                             std::vector<Evaluation>* evaluated) {
  util::ThrowIfProblems(options.Validate(), "nsga2");
  const auto lo = problem.LowerBounds(), hi = problem.UpperBounds();
  std::mt19937_64 rng(seed);
  Nsga2Population pop;
  if (base) pop.x.push_back(problem.space().Clamp(*base));
  while (static_cast<int>(pop.x.size()) < options.population) {
    std::vector<double> x;
    for (size_t k = 0; k < lo.size(); ++k) {
      x.push_back(std::uniform_real_distribution<double>(lo[k], hi[k])(rng));
    }
    pop.x.push_back(std::move(x));
  }
  const std::vector<Evaluation> done = EvaluateBatch(problem, pop.x);
  for (const Evaluation& e : done) {
    pop.fitness.push_back(axes.RankedFitness(e, problem.objective().divergence_penalty()));
  }
  if (evaluated != nullptr) evaluated->insert(evaluated->end(), done.begin(), done.end());
  return pop;
}

Nsga2Population Nsga2Generation(const TuningProblem& problem, const ParetoAxes& axes,
                                const Nsga2Options& options, const Nsga2Population& parents,
                                unsigned seed, std::vector<Evaluation>* offspring) {
  util::ThrowIfProblems(options.Validate(), "nsga2");
  if (static_cast<int>(parents.x.size()) != options.population ||
      parents.fitness.size() != parents.x.size()) {
    throw std::invalid_argument(
        fmt::format("nsga2: the parents have {} members ({} fitness vectors), expected {}",
                    parents.x.size(), parents.fitness.size(), options.population));
  }
  const pagmo::problem prob{PagmoProblem{&problem, &axes}};
  pagmo::population pop(prob, 0u, seed);
  for (size_t k = 0; k < parents.x.size(); ++k) pop.push_back(parents.x[k], parents.fitness[k]);
  const double m =
      options.mutation_probability < 0.0 ? 1.0 / problem.dimension() : options.mutation_probability;
  pagmo::nsga2 algorithm(1u, options.crossover_probability, options.crossover_eta, m,
                         options.mutation_eta, seed);
  algorithm.set_bfe(pagmo::bfe{BatchFitness{offspring}});
  pop = algorithm.evolve(pop);
  Nsga2Population next;
  next.x = pop.get_x();
  next.fitness = pop.get_f();
  return next;
}

}  // namespace fotune::tuning
