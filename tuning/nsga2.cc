#include "tuning/nsga2.h"

#include <fmt/format.h>
#include <oneapi/tbb/blocked_range.h>
#include <oneapi/tbb/enumerable_thread_specific.h>
#include <oneapi/tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <type_traits>

#include "tuning/internal/pagmo_module.h"
#include "util/validation.h"

namespace fotune::tuning {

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

std::vector<std::vector<std::vector<double>>> Packs(const std::vector<std::vector<double>>& points,
                                                    int lanes) {
  if (lanes < 1) throw std::invalid_argument(fmt::format("Packs: {} lanes must be >= 1", lanes));
  std::vector<std::vector<std::vector<double>>> out;
  for (size_t first = 0; first < points.size(); first += static_cast<size_t>(lanes)) {
    const size_t last = std::min(points.size(), first + static_cast<size_t>(lanes));
    out.emplace_back(points.begin() + static_cast<std::ptrdiff_t>(first),
                     points.begin() + static_cast<std::ptrdiff_t>(last));
  }
  return out;
}

std::vector<Evaluation> EvaluatePacked(const TuningProblem& problem,
                                       const std::vector<std::vector<double>>& points) {
  const std::vector<std::vector<std::vector<double>>> packs = Packs(points, kPointBatchLanes);
  std::vector<std::vector<Evaluation>> done(packs.size());
  oneapi::tbb::enumerable_thread_specific<TuningProblem::Workspace> workspaces;
  oneapi::tbb::parallel_for(oneapi::tbb::blocked_range<size_t>(0, packs.size(), 1),
                            [&](const oneapi::tbb::blocked_range<size_t>& range) {
                              TuningProblem::Workspace& ws = workspaces.local();
                              for (size_t k = range.begin(); k != range.end(); ++k) {
                                done[k] = problem.EvaluateMany(packs[k], ws);
                              }
                            });
  std::vector<Evaluation> out;
  out.reserve(points.size());
  for (auto& pack : done) {
    for (auto& e : pack) out.push_back(std::move(e));
  }
  return out;
}

namespace {

using nlohmann::json;

json Real(double v) {
  if (std::isfinite(v)) return v;
  if (std::isnan(v)) return std::signbit(v) ? "-nan" : "nan";
  return v > 0 ? "inf" : "-inf";
}

double RealFrom(const json& j, const std::string& path) {
  if (j.is_number()) return j.get<double>();
  if (j.is_string()) {
    const std::string& s = j.get_ref<const std::string&>();
    if (s == "nan") return std::numeric_limits<double>::quiet_NaN();
    if (s == "-nan") return -std::numeric_limits<double>::quiet_NaN();
    if (s == "inf") return HUGE_VAL;
    if (s == "-inf") return -HUGE_VAL;
  }
  throw std::invalid_argument(fmt::format(
      "{}: {} must be a number or \"nan\", \"-nan\", \"inf\", \"-inf\"", path, j.dump()));
}

json Named(const std::vector<std::pair<std::string, double>>& values) {
  json out = json::array();
  for (const auto& [name, value] : values) out.push_back({name, Real(value)});
  return out;
}

const json& Field(const json& j, const char* name) {
  if (!j.is_object() || !j.contains(name)) {
    throw std::invalid_argument(fmt::format("evaluation.{}: is required", name));
  }
  return j[name];
}

std::vector<double> RealsFrom(const json& j, const char* name) {
  const json& a = Field(j, name);
  if (!a.is_array())
    throw std::invalid_argument(fmt::format("evaluation.{}: must be an array", name));
  std::vector<double> out;
  for (size_t k = 0; k < a.size(); ++k) {
    out.push_back(RealFrom(a[k], fmt::format("evaluation.{}[{}]", name, k)));
  }
  return out;
}

std::vector<std::pair<std::string, double>> NamedFrom(const json& j, const char* name) {
  const json& a = Field(j, name);
  if (!a.is_array())
    throw std::invalid_argument(fmt::format("evaluation.{}: must be an array", name));
  std::vector<std::pair<std::string, double>> out;
  for (size_t k = 0; k < a.size(); ++k) {
    const std::string path = fmt::format("evaluation.{}[{}]", name, k);
    if (!a[k].is_array() || a[k].size() != 2 || !a[k][0].is_string()) {
      throw std::invalid_argument(path + ": must be [name, value]");
    }
    out.emplace_back(a[k][0].get<std::string>(), RealFrom(a[k][1], path + "[1]"));
  }
  return out;
}

template <typename T>
T Get(const json& j, const char* name) {
  const json& v = Field(j, name);
  if constexpr (std::is_integral_v<T> && !std::is_same_v<T, bool>) {
    // nlohmann's get<int> truncates 1.5 to 1: an integer field must hold an integer in range.
    if (!v.is_number_integer() ||
        (v.is_number_unsigned()
             ? v.get<uint64_t>() > static_cast<uint64_t>(std::numeric_limits<T>::max())
             : v.get<int64_t>() < std::numeric_limits<T>::min() ||
                   v.get<int64_t>() > std::numeric_limits<T>::max())) {
      throw std::invalid_argument(fmt::format("evaluation.{}: {} must be an integer in [{}, {}]",
                                              name, v.dump(), std::numeric_limits<T>::min(),
                                              std::numeric_limits<T>::max()));
    }
  }
  try {
    return v.get<T>();
  } catch (const json::exception&) {
    throw std::invalid_argument(
        fmt::format("evaluation.{}: {} has the wrong type", name, v.dump()));
  }
}

}  // namespace

json EvaluationToJson(const Evaluation& e) {
  json x = json::array(), constraints = json::array();
  for (const double v : e.x) x.push_back(Real(v));
  for (const double v : e.constraints) constraints.push_back(Real(v));
  json out = {{"x", x},
              {"cost", Real(e.cost)},
              {"objective", Real(e.objective)},
              {"parts", Named(e.parts)},
              {"metrics", Named(e.metrics)},
              {"margins", Named(e.margins)},
              {"constraints", constraints},
              {"feasible", e.feasible},
              {"failed", e.failed},
              {"failure", e.failure},
              {"rhs_evals", e.rhs_evals},
              {"scenarios", e.scenarios},
              {"yield", Real(e.yield)},
              {"failed_scenarios", e.failed_scenarios},
              {"batched_scenarios", e.batched_scenarios},
              {"batched", e.batched}};
  // Only of a robust evaluation: the bytes of nominal ones are kept.
  if (e.scenarios > 0) out["violated_draws"] = e.violated_draws;
  // Only when a limit has a tolerance: the bytes of every other evaluation are kept.
  if (!e.margin_tolerances.empty()) {
    json t = json::array();
    for (const double v : e.margin_tolerances) t.push_back(Real(v));
    out["margin_tolerances"] = t;
  }
  return out;
}

Evaluation EvaluationFromJson(const json& j) {
  Evaluation e;
  e.x = RealsFrom(j, "x");
  e.cost = RealFrom(Field(j, "cost"), "evaluation.cost");
  e.objective = RealFrom(Field(j, "objective"), "evaluation.objective");
  e.parts = NamedFrom(j, "parts");
  e.metrics = NamedFrom(j, "metrics");
  e.margins = NamedFrom(j, "margins");
  if (j.is_object() && j.contains("margin_tolerances")) {
    e.margin_tolerances = RealsFrom(j, "margin_tolerances");
  }
  e.constraints = RealsFrom(j, "constraints");
  e.feasible = Get<bool>(j, "feasible");
  e.failed = Get<bool>(j, "failed");
  e.failure = Get<std::string>(j, "failure");
  e.rhs_evals = Get<long>(j, "rhs_evals");
  e.scenarios = Get<int>(j, "scenarios");
  e.yield = RealFrom(Field(j, "yield"), "evaluation.yield");
  e.failed_scenarios = Get<int>(j, "failed_scenarios");
  if (j.is_object() && j.contains("violated_draws"))
    e.violated_draws = Get<int>(j, "violated_draws");
  e.batched_scenarios = Get<int>(j, "batched_scenarios");
  e.batched = Get<bool>(j, "batched");
  return e;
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

namespace {

std::vector<Evaluation> Evaluated(const TuningProblem& problem,
                                  const std::vector<std::vector<double>>& points,
                                  const BatchEvaluator& evaluate) {
  if (!evaluate) return EvaluateBatch(problem, points);
  std::vector<Evaluation> out = evaluate(points);
  if (out.size() != points.size()) {
    throw std::logic_error(
        fmt::format("nsga2: the batch evaluator returned {} evaluations for {} points", out.size(),
                    points.size()));
  }
  return out;
}

}  // namespace

Nsga2Population Nsga2Initial(const TuningProblem& problem, const ParetoAxes& axes,
                             const Nsga2Options& options,
                             const std::optional<std::vector<double>>& base, uint64_t seed,
                             std::vector<Evaluation>* evaluated, const BatchEvaluator& evaluate) {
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
  const std::vector<Evaluation> done = Evaluated(problem, pop.x, evaluate);
  for (const Evaluation& e : done) {
    pop.fitness.push_back(axes.RankedFitness(e, problem.objective().divergence_penalty()));
  }
  if (evaluated != nullptr) evaluated->insert(evaluated->end(), done.begin(), done.end());
  return pop;
}

Nsga2Population Nsga2Generation(const TuningProblem& problem, const ParetoAxes& axes,
                                const Nsga2Options& options, const Nsga2Population& parents,
                                unsigned seed, std::vector<Evaluation>* offspring,
                                const BatchEvaluator& evaluate) {
  util::ThrowIfProblems(options.Validate(), "nsga2");
  if (static_cast<int>(parents.x.size()) != options.population ||
      parents.fitness.size() != parents.x.size()) {
    throw std::invalid_argument(
        fmt::format("nsga2: the parents have {} members ({} fitness vectors), expected {}",
                    parents.x.size(), parents.fitness.size(), options.population));
  }
  internal::PagmoNsga2Request request;
  request.lower = problem.LowerBounds();
  request.upper = problem.UpperBounds();
  request.objectives = axes.size();
  request.parents = parents.x;
  request.parent_fitness = parents.fitness;
  request.crossover_probability = options.crossover_probability;
  request.crossover_eta = options.crossover_eta;
  request.mutation_probability =
      options.mutation_probability < 0.0 ? 1.0 / problem.dimension() : options.mutation_probability;
  request.mutation_eta = options.mutation_eta;
  request.seed = seed;
  // The offspring (and pagmo's single evaluations) are evaluated by fotune, in parallel.
  const size_t n = request.lower.size();
  request.batch_fitness = [&](const std::vector<double>& flat) {
    std::vector<std::vector<double>> points;
    for (size_t at = 0; at < flat.size(); at += n) points.emplace_back(&flat[at], &flat[at] + n);
    const std::vector<Evaluation> done = Evaluated(problem, points, evaluate);
    std::vector<double> out;
    for (const Evaluation& e : done) {
      const auto f = axes.RankedFitness(e, problem.objective().divergence_penalty());
      out.insert(out.end(), f.begin(), f.end());
    }
    if (offspring != nullptr) offspring->insert(offspring->end(), done.begin(), done.end());
    return out;
  };
  Nsga2Population next;
  internal::Pagmo().nsga2_generation(request, &next.x, &next.fitness);
  return next;
}

}  // namespace fotune::tuning
