#include "tuning/optimizer.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <functional>
#include <stdexcept>

#include "tuning/ceres_backend.h"
#include "tuning/nlopt_algorithms.h"
#include "tuning/nlopt_backend.h"
#include "tuning/objective.h"
#include "tuning/pagmo_backend.h"
#include "util/validation.h"

namespace fotune::tuning {

namespace {

class NloptOptimizer : public Optimizer {
 public:
  NloptOptimizer(std::string name, const OptimizerSettings& settings) : name_(std::move(name)) {
    options_.algorithm = name_.substr(6);
    options_.local_algorithm = settings.local_algorithm;
    options_.max_evaluations = settings.max_evaluations;
    options_.max_time_s = settings.max_time_s;
    options_.seed = settings.seed;
    util::ThrowIfProblems(options_.Validate());
  }
  const std::string& name() const override { return name_; }
  nlohmann::json SettingsJson() const override {
    return {{"algorithm", options_.algorithm},
            {"local_algorithm", options_.local_algorithm},
            {"max_evaluations", options_.max_evaluations},
            {"max_time_s", options_.max_time_s},
            {"xtol_rel", options_.xtol_rel},
            {"ftol_rel", options_.ftol_rel}};
  }
  bool UsesSetting(const std::string& setting) const override {
    const NloptAlgorithmInfo* info = FindNloptAlgorithm(options_.algorithm);
    if (setting == "local_algorithm") return info && info->needs_local;
    if (setting == "seed") return info && info->random;  // a deterministic search ignores it
    return setting == "max_evaluations" || setting == "max_time_s";
  }
  void CheckProblem(const TuningProblem& problem) const override {
    if (problem.num_hard_constraints() > 0 && !NloptTakesConstraints(options_.algorithm)) {
      throw std::invalid_argument(fmt::format(
          "optimizer: {} does not take hard constraints; use nlopt:GN_ISRES, nlopt:LN_COBYLA or "
          "nlopt:AUGLAG, or constraint mode penalty",
          name_));
    }
  }
  OptimizerSummary Run(const TuningProblem& problem, const std::vector<double>& x0,
                       Tracker& tracker) const override {
    const NloptSummary s = RunNlopt(problem, x0, options_, tracker);
    return {name_,  s.result,   s.evaluations,   s.wall_time_s,
            s.best, s.feasible, s.BriefReport(), s.FullReport()};
  }

 private:
  std::string name_;
  NloptOptions options_;
};

class CeresOptimizer : public Optimizer {
 public:
  explicit CeresOptimizer(const OptimizerSettings& settings) {
    options_.max_evaluations = settings.max_evaluations;
    options_.threads = settings.threads;
    util::ThrowIfProblems(options_.Validate());
  }
  const std::string& name() const override { return name_; }
  nlohmann::json SettingsJson() const override {
    return {{"max_evaluations", options_.max_evaluations},
            {"max_iterations", options_.max_iterations},
            {"relative_step", options_.relative_step},
            {"derivatives", "central differences, columns in parallel"},
            {"constraints", "penalty residuals"}};
  }
  bool UsesSetting(const std::string& setting) const override {
    return setting == "max_evaluations" || setting == "threads";
  }
  void CheckProblem(const TuningProblem& problem) const override {
    util::ThrowIfProblems(CeresBudgetProblem(options_, problem.dimension()), "optimizer ceres");
    if (problem.objective().robust()) {
      throw std::invalid_argument(
          "optimizer ceres: objective.robust: Ceres cannot tune a robust objective (its residuals "
          "are one run's); use an NLopt algorithm such as nlopt:LN_COBYLA");
    }
    if (!problem.objective().IsLeastSquares()) {
      throw std::invalid_argument(
          fmt::format("optimizer ceres: the objective must be a sum of squares (terms among {})",
                      fmt::join(LeastSquaresMetricNames(), ", ")));
    }
  }
  OptimizerSummary Run(const TuningProblem& problem, const std::vector<double>& x0,
                       Tracker& tracker) const override {
    const CeresSummary s = RunCeres(problem, x0, options_, tracker);
    return {name_,  s.termination, s.simulations,   s.wall_time_s,
            s.best, s.feasible,    s.BriefReport(), s.FullReport()};
  }

 private:
  std::string name_ = "ceres";
  CeresOptions options_;
};

class PagmoOptimizer : public Optimizer {
 public:
  PagmoOptimizer(std::string name, const OptimizerSettings& settings) : name_(std::move(name)) {
    options_.algorithm = name_.substr(6);
    options_.population = settings.population;
    options_.generations = settings.generations;
    options_.max_evaluations = settings.max_evaluations;
    options_.seed = settings.seed;
    options_.knobs = settings.algorithm_options;
    util::ThrowIfProblems(options_.Validate());
  }
  const std::string& name() const override { return name_; }
  nlohmann::json SettingsJson() const override {
    nlohmann::json knobs = nlohmann::json::object();
    for (const auto& [k, v] : options_.ResolvedKnobs()) knobs[k] = v;
    return {{"algorithm", options_.algorithm},
            {"population", options_.population},
            {"generations", options_.Generations()},
            {"max_evaluations", options_.max_evaluations},
            {"seed", options_.seed},
            {"algorithm_options", knobs},
            {"evaluation", "one batch per population, in parallel, by index"},
            {"constraints", FindPagmoAlgorithm(options_.algorithm)->takes_constraints
                                ? "pagmo's inequality constraints"
                                : "feasibility-first fitness"}};
  }
  bool UsesSetting(const std::string& setting) const override {
    return setting == "max_evaluations" || setting == "seed" || setting == "population" ||
           setting == "generations" || setting == "algorithm_options";
  }
  void CheckProblem(const TuningProblem&) const override {}  // every problem (see pagmo_backend.h)
  OptimizerSummary Run(const TuningProblem& problem, const std::vector<double>& x0,
                       Tracker& tracker) const override {
    const PagmoSummary s = RunPagmo(problem, x0, options_, tracker);
    return {name_,  s.termination, s.evaluations,   s.wall_time_s,
            s.best, s.feasible,    s.BriefReport(), s.FullReport()};
  }

 private:
  std::string name_;
  PagmoOptions options_;
};

// The registry: a name pattern, whether a name matches it, and the factory.
struct Backend {
  const char* pattern;
  std::function<bool(const std::string&)> matches;
  std::function<std::unique_ptr<Optimizer>(const std::string&, const OptimizerSettings&)> make;
};

const std::vector<Backend>& Backends() {
  static const std::vector<Backend> backends = {
      {"nlopt:NAME", [](const std::string& n) { return n.starts_with("nlopt:"); },
       [](const std::string& n, const OptimizerSettings& s) -> std::unique_ptr<Optimizer> {
         return std::make_unique<NloptOptimizer>(n, s);
       }},
      {"ceres", [](const std::string& n) { return n == "ceres"; },
       [](const std::string&, const OptimizerSettings& s) -> std::unique_ptr<Optimizer> {
         return std::make_unique<CeresOptimizer>(s);
       }},
      {"pagmo:NAME", [](const std::string& n) { return n.starts_with("pagmo:"); },
       [](const std::string& n, const OptimizerSettings& s) -> std::unique_ptr<Optimizer> {
         return std::make_unique<PagmoOptimizer>(n, s);
       }},
  };
  return backends;
}

const Backend* FindBackend(const std::string& name) {
  for (const Backend& b : Backends()) {
    if (b.matches(name)) return &b;
  }
  return nullptr;
}

std::string ValidNames() {
  return fmt::format("ceres or nlopt:NAME with NAME one of {} or pagmo:NAME with NAME one of {}",
                     fmt::join(NloptAlgorithmNames(), ", "),
                     fmt::join(PagmoAlgorithmNames(), ", "));
}

}  // namespace

std::vector<std::string> OptimizerNamePatterns() {
  std::vector<std::string> out;
  for (const Backend& b : Backends()) out.push_back(b.pattern);
  return out;
}

std::string OptimizerNameProblem(const std::string& name) {
  const Backend* backend = FindBackend(name);
  if (backend == nullptr) return fmt::format("'{}' must be {}", name, ValidNames());
  if (name.starts_with("nlopt:")) {
    const auto& names = NloptAlgorithmNames();
    if (std::find(names.begin(), names.end(), name.substr(6)) == names.end()) {
      return fmt::format("'{}' must be {}", name, ValidNames());
    }
  }
  if (name.starts_with("pagmo:") && FindPagmoAlgorithm(name.substr(6)) == nullptr) {
    return fmt::format("'{}' must be {}", name, ValidNames());
  }
  return "";
}

std::unique_ptr<Optimizer> MakeOptimizer(const std::string& name,
                                         const OptimizerSettings& settings) {
  if (const std::string p = OptimizerNameProblem(name); !p.empty()) {
    throw std::invalid_argument("optimizer: " + p);
  }
  return FindBackend(name)->make(name, settings);
}

const char* VerdictName(Verdict verdict) {
  switch (verdict) {
    case Verdict::kUnconstrained:
      return "unconstrained";
    case Verdict::kFeasible:
      return "feasible";
    case Verdict::kInfeasible:
      return "infeasible";
    case Verdict::kFailed:
      return "failed";
  }
  return "?";
}

Verdict JudgeTuning(const TuningProblem& problem, const Evaluation& best) {
  if (best.failed) return Verdict::kFailed;
  const bool constrained =
      !problem.constraints().conditions.empty() || !problem.objective().limits().empty();
  if (!constrained) return Verdict::kUnconstrained;
  return best.feasible ? Verdict::kFeasible : Verdict::kInfeasible;
}

}  // namespace fotune::tuning
