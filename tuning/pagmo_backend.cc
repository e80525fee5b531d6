#include "tuning/pagmo_backend.h"

#include <fmt/format.h>

#include <chrono>
#include <cmath>
#include <random>

#include "tuning/internal/pagmo_module.h"
#include "tuning/nsga2.h"
#include "tuning/pareto.h"

namespace fotune::tuning {

namespace {

bool NativeConstraints(const TuningProblem& problem, const std::string& algorithm) {
  const PagmoAlgorithmInfo* info = FindPagmoAlgorithm(algorithm);
  return info != nullptr && info->takes_constraints && problem.num_hard_constraints() > 0;
}

}  // namespace

std::vector<double> PagmoFitness(const TuningProblem& problem, const std::string& algorithm,
                                 const Evaluation& e) {
  const double penalty = problem.objective().divergence_penalty();
  if (NativeConstraints(problem, algorithm)) {
    std::vector<double> f = {std::isfinite(e.cost) ? std::min(e.cost, 1e99) : 2e200};
    for (size_t k = 0; k < static_cast<size_t>(problem.num_hard_constraints()); ++k) {
      const double c = k < e.constraints.size() ? e.constraints[k] : NAN;
      f.push_back(std::isfinite(c) ? c : 1e100);
    }
    return f;
  }
  if (problem.constraints().mode == ConstraintMode::kHard) {
    return {FeasibilityFirstCost(e, penalty)};
  }
  return {std::isfinite(e.cost) ? std::min(e.cost, 1e99) : 2e200};
}

std::string PagmoSummary::BriefReport() const {
  return fmt::format("pagmo:{} {}: {} evaluations in {:.1f} s, best cost {:.6g} ({})", algorithm,
                     termination, evaluations, wall_time_s, best.cost,
                     feasible ? "feasible" : "infeasible");
}

std::string PagmoSummary::FullReport() const {
  std::string s = fmt::format(
      "optimizer:         pagmo:{}\ntermination:       {}\nevaluations:       {}\n"
      "generations:       {}\nwall time:         {:.3f} s\nbest cost:         {:.10g}\n"
      "objective:         {:.10g}\nverdict:           {}\n",
      algorithm, termination, evaluations, generations, wall_time_s, best.cost, best.objective,
      feasible ? "feasible" : "infeasible");
  for (const auto& [name, v] : best.parts) s += fmt::format("  part {:<16} {:.10g}\n", name, v);
  for (size_t k = 0; k < best.margins.size(); ++k) {
    const auto& [name, v] = best.margins[k];
    s += fmt::format("  margin {:<14} {:+.6g} {}\n", name, v, best.Holds(k) ? "holds" : "FAILS");
  }
  if (best.failed) s += "  best run failed: " + best.failure + "\n";
  return s;
}

PagmoSummary RunPagmo(const TuningProblem& problem, const std::vector<double>& x0,
                      const PagmoOptions& options, Tracker& tracker) {
  util::ThrowIfProblems(options.Validate(), "optimizer pagmo:" + options.algorithm);
  const auto start = std::chrono::steady_clock::now();
  const int before = tracker.count();
  const Space& space = problem.space();
  internal::PagmoSingleRequest request;
  request.algorithm = options.algorithm;
  request.lower = problem.LowerBounds();
  request.upper = problem.UpperBounds();
  request.inequality_constraints =
      NativeConstraints(problem, options.algorithm) ? problem.num_hard_constraints() : 0;
  request.knobs = options.ResolvedKnobs();
  request.generations = static_cast<unsigned>(options.Generations());
  request.seed = options.seed;
  // One batch: evaluated in parallel, recorded and scored in index order.
  const auto evaluate = [&](const std::vector<std::vector<double>>& points) {
    const std::vector<Evaluation> done = EvaluateBatch(problem, points);
    std::vector<std::vector<double>> fitness;
    for (const Evaluation& e : done) {
      tracker.Record(e);
      fitness.push_back(PagmoFitness(problem, options.algorithm, e));
    }
    return fitness;
  };
  std::mt19937_64 rng(options.seed);
  request.population.push_back(space.Clamp(x0));
  while (static_cast<int>(request.population.size()) < options.population) {
    std::vector<double> x;
    for (size_t k = 0; k < request.lower.size(); ++k) {
      x.push_back(std::uniform_real_distribution<double>(request.lower[k], request.upper[k])(rng));
    }
    request.population.push_back(std::move(x));
  }
  request.fitness = evaluate(request.population);
  const size_t n = request.lower.size();
  request.batch_fitness = [&](const std::vector<double>& flat) {
    std::vector<std::vector<double>> points;
    for (size_t at = 0; at + n <= flat.size(); at += n) {
      points.push_back(space.Clamp(std::vector<double>(&flat[at], &flat[at] + n)));
    }
    std::vector<double> out;
    for (const auto& f : evaluate(points)) out.insert(out.end(), f.begin(), f.end());
    return out;
  };
  PagmoSummary s;
  s.algorithm = options.algorithm;
  s.generations = static_cast<int>(internal::Pagmo().evolve_single(request));
  s.termination = fmt::format("GENERATIONS: {} of {} points after a first population of {}",
                              s.generations, options.population, options.population);
  s.evaluations = tracker.count() - before;
  s.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  tracker.Best(s.best);
  s.feasible = s.best.feasible;
  return s;
}

}  // namespace fotune::tuning
