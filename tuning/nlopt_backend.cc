#include "tuning/nlopt_backend.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <nlopt.hpp>
#include <stdexcept>

#include "tuning/nlopt_algorithms.h"
#include "tuning/nlopt_guard.h"
#include "util/validation.h"

namespace fotune::tuning {

const std::vector<std::string>& NloptAlgorithmNames() {
  static const std::vector<std::string> names = NloptTuneAlgorithms();
  return names;
}

namespace {

// fotune's names are NLopt's, except GN_MLSL (G_MLSL_LDS): the table's nlopt_name.
nlopt::algorithm AlgorithmFromName(const std::string& name) {
  const NloptAlgorithmInfo* info = FindNloptAlgorithm(name);
  return NloptAlgorithmFromName(info ? info->nlopt_name : name);
}

}  // namespace

bool NloptTakesConstraints(const std::string& algorithm) {
  const NloptAlgorithmInfo* info = FindNloptAlgorithm(algorithm);
  return info && info->takes_constraints;
}

util::Problems NloptOptions::Validate() const {
  util::Problems out;
  const auto& names = NloptAlgorithmNames();
  static const std::vector<std::string> kLocal = NloptLocalAlgorithms();
  if (std::find(names.begin(), names.end(), algorithm) == names.end()) {
    out.Add("optimizer", fmt::format("unknown NLopt algorithm '{}' (valid: nlopt:{})", algorithm,
                                     fmt::join(names, ", nlopt:")));
  }
  const NloptAlgorithmInfo* info = FindNloptAlgorithm(algorithm);
  if (info && info->needs_local &&
      std::find(kLocal.begin(), kLocal.end(), local_algorithm) == kLocal.end()) {
    out.Add("local_algorithm",
            fmt::format("'{}' is not one of {}", local_algorithm, fmt::join(kLocal, ", ")));
  }
  if (max_evaluations < 1)
    out.Add("max_evaluations", fmt::format("{} must be >= 1", max_evaluations));
  if (!(max_time_s >= 0)) out.Add("max_time_s", fmt::format("{} must be >= 0", max_time_s));
  if (!(xtol_rel >= 0)) out.Add("xtol_rel", fmt::format("{} must be >= 0", xtol_rel));
  if (!(ftol_rel >= 0)) out.Add("ftol_rel", fmt::format("{} must be >= 0", ftol_rel));
  if (!(initial_step >= 0)) out.Add("initial_step", fmt::format("{} must be >= 0", initial_step));
  return out;
}

std::string NloptSummary::BriefReport() const {
  return fmt::format("nlopt:{} {}: {} evaluations in {:.1f} s, best cost {:.6g} ({})", algorithm,
                     result, evaluations, wall_time_s, best.cost,
                     feasible ? "feasible" : "infeasible");
}

std::string NloptSummary::FullReport() const {
  std::string s = fmt::format(
      "optimizer:         nlopt:{}\ntermination:       {}\nevaluations:       {}\n"
      "wall time:         {:.3f} s\nbest cost:         {:.10g}\nobjective:         {:.10g}\n"
      "verdict:           {}\n",
      algorithm, result, evaluations, wall_time_s, best.cost, best.objective,
      feasible ? "feasible" : "infeasible");
  for (const auto& [name, v] : best.parts) s += fmt::format("  part {:<16} {:.10g}\n", name, v);
  for (size_t k = 0; k < best.margins.size(); ++k) {
    const auto& [name, v] = best.margins[k];
    s += fmt::format("  margin {:<14} {:+.6g} {}\n", name, v, best.Holds(k) ? "holds" : "FAILS");
  }
  if (best.failed) s += "  best run failed: " + best.failure + "\n";
  return s;
}

NloptSummary RunNlopt(const TuningProblem& problem, std::vector<double> x0,
                      const NloptOptions& options, Tracker& tracker) {
  TuningProblem::Workspace workspace;
  return MinimizeWithNlopt(
      [&](const std::vector<double>& x) { return problem.Evaluate(x, workspace); },
      problem.LowerBounds(), problem.UpperBounds(), problem.num_hard_constraints(),
      problem.hard_constraint_names(), std::move(x0), options, tracker);
}

NloptSummary MinimizeWithNlopt(const EvaluationFunction& evaluate_point,
                               const std::vector<double>& lower, const std::vector<double>& upper,
                               int num_constraints,
                               const std::vector<std::string>& constraint_names,
                               std::vector<double> x0, const NloptOptions& options,
                               Tracker& tracker) {
  util::ThrowIfProblems(options.Validate());
  if (num_constraints > 0 && !NloptTakesConstraints(options.algorithm)) {
    throw std::invalid_argument(
        fmt::format("optimizer: nlopt:{} does not take hard constraints ({}); use nlopt:GN_ISRES, "
                    "nlopt:LN_COBYLA or nlopt:AUGLAG, or --constraint-mode penalty",
                    options.algorithm, fmt::join(constraint_names, ", ")));
  }
  const auto start = std::chrono::steady_clock::now();
  const unsigned dim = static_cast<unsigned>(lower.size());
  nlopt::opt opt(AlgorithmFromName(options.algorithm), dim);
  opt.set_lower_bounds(lower);
  opt.set_upper_bounds(upper);
  opt.set_maxeval(options.max_evaluations);
  if (options.max_time_s > 0) opt.set_maxtime(options.max_time_s);
  opt.set_xtol_rel(options.xtol_rel);
  opt.set_ftol_rel(options.ftol_rel);
  if (options.initial_step > 0 && options.algorithm.starts_with("LN_")) {
    opt.set_initial_step(options.initial_step);
  }
  if (options.algorithm == "GN_MLSL" || options.algorithm == "AUGLAG") {
    nlopt::opt local(AlgorithmFromName(options.local_algorithm), dim);
    local.set_xtol_rel(options.xtol_rel);
    local.set_ftol_rel(options.ftol_rel);
    local.set_maxeval(std::max(10, options.max_evaluations / 10));
    opt.set_local_optimizer(local);
  }
  nlopt::srand(options.seed);

  // Objective and constraints at one point come from one evaluation: cache the last one.
  std::vector<double> cached_x;
  Evaluation cached;
  auto evaluate = [&](const std::vector<double>& x) -> const Evaluation& {
    if (x != cached_x) {
      cached = evaluate_point(x);
      cached_x = x;
      tracker.Record(cached);
    }
    return cached;
  };
  std::vector<ScalarFunction> constraints;
  for (int k = 0; k < num_constraints; ++k) {
    constraints.push_back([&, k](const std::vector<double>& x) {
      return evaluate(x).constraints.at(static_cast<size_t>(k));
    });
  }
  for (size_t i = 0; i < x0.size(); ++i) x0[i] = std::clamp(x0[i], lower[i], upper[i]);
  const int before = tracker.count();
  const GuardedResult r = OptimizeGuarded(
      opt, [&](const std::vector<double>& x) { return evaluate(x).cost; }, false, x0, constraints,
      0.0);

  NloptSummary s;
  s.algorithm = options.algorithm;
  s.result = NloptResultName(r.result);
  s.evaluations = tracker.count() - before;
  s.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  tracker.Best(s.best);
  s.feasible = s.best.feasible;
  return s;
}

}  // namespace fotune::tuning
