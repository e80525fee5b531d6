#include "tuning/ceres_backend.h"

#include <ceres/ceres.h>
#include <fmt/format.h>
#include <oneapi/tbb/info.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <limits>
#include <memory>
#include <stdexcept>

#include "tuning/conditions.h"
#include "tuning/feasibility.h"
#include "tuning/internal/difference_evaluator.h"
#include "util/validation.h"

namespace fotune::tuning {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string Fmt(double v) { return std::isnan(v) ? std::string("n/a") : fmt::format("{:.6g}", v); }

using internal::DifferenceEvaluator;

// One parameter block of size 1 per coordinate: one held on its bound is constant (no column).
class DifferenceCostFunction : public ceres::CostFunction {
 public:
  DifferenceCostFunction(DifferenceEvaluator& evaluator, int dimension, int residuals)
      : evaluator_(evaluator), x_(static_cast<size_t>(dimension)) {
    set_num_residuals(residuals);
    for (int j = 0; j < dimension; ++j) mutable_parameter_block_sizes()->push_back(1);
  }

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    for (size_t j = 0; j < x_.size(); ++j) x_[j] = parameters[j][0];
    return evaluator_.Evaluate(x_.data(), residuals, jacobians);
  }

 private:
  DifferenceEvaluator& evaluator_;
  mutable std::vector<double> x_;  // Ceres calls with num_threads = 1
};

// Aborts after an exception; stops when another iteration could exceed the budget, or when a
// free coordinate reaches a bound with the cost decreasing outwards (the active set changes).
class Guard : public ceres::IterationCallback {
 public:
  Guard(const DifferenceEvaluator& evaluator, const std::vector<bool>& fixed, int per_iteration,
        int budget)
      : evaluator_(evaluator), fixed_(fixed), per_iteration_(per_iteration), budget_(budget) {}

  ceres::CallbackReturnType operator()(const ceres::IterationSummary& summary) override {
    if (evaluator_.error()) return ceres::SOLVER_ABORT;
    if (evaluator_.simulations() + per_iteration_ > budget_) {
      budget_reached_ = true;
      return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
    }
    if (summary.step_is_successful && !evaluator_.OutwardAtBounds(fixed_).empty()) {
      bound_reached_ = true;
      return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
    }
    return ceres::SOLVER_CONTINUE;
  }

  bool budget_reached() const { return budget_reached_; }
  bool bound_reached() const { return bound_reached_; }

 private:
  const DifferenceEvaluator& evaluator_;
  const std::vector<bool>& fixed_;
  const int per_iteration_;
  const int budget_;
  bool budget_reached_ = false;
  bool bound_reached_ = false;
};

void CheckProblem(const BoxLeastSquares& p, const CeresOptions& options) {
  util::Problems problems = options.Validate();
  if (p.dimension < 1) problems.Add(fmt::format("dimension {}", p.dimension), "must be >= 1");
  if (p.num_residuals < 1) {
    problems.Add(fmt::format("residual count {}", p.num_residuals), "must be >= 1");
  }
  if (!p.residuals) problems.Add("residual function", "missing");
  const size_t d = static_cast<size_t>(std::max(p.dimension, 0));
  if (p.lower.size() != d || p.upper.size() != d) {
    problems.Add("bounds", fmt::format("{} lower and {} upper for dimension {}", p.lower.size(),
                                       p.upper.size(), p.dimension));
  } else {
    for (size_t j = 0; j < d; ++j) {
      if (!(p.lower[j] < p.upper[j])) {
        problems.Add(fmt::format("bounds[{}]", j),
                     fmt::format("lower {} must be < upper {}", p.lower[j], p.upper[j]));
      }
    }
  }
  util::ThrowIfProblems(problems, "ceres");
}

std::vector<double> ClampStart(const BoxLeastSquares& p, std::vector<double> x) {
  if (x.size() != static_cast<size_t>(p.dimension)) {
    throw std::invalid_argument(
        fmt::format("ceres: start point has {} entries, the problem {}", x.size(), p.dimension));
  }
  for (size_t j = 0; j < x.size(); ++j) {
    if (!std::isfinite(x[j])) {
      throw std::invalid_argument(
          fmt::format("ceres: start point x[{}] = {} is not finite", j, x[j]));
    }
    x[j] = std::clamp(x[j], p.lower[j], p.upper[j]);
  }
  return x;
}

std::string Margins(const Evaluation& e) {
  std::string out;
  for (size_t k = 0; k < e.margins.size(); ++k) {
    out += fmt::format("    {:<14} {:>12}  {}\n", e.margins[k].first, Fmt(e.margins[k].second),
                       e.Holds(k) ? "pass" : "FAIL");
  }
  return out;
}

}  // namespace

util::Problems CeresOptions::Validate() const {
  util::Problems out;
  if (max_iterations < 1) out.Add("max_iterations", fmt::format("{} must be >= 1", max_iterations));
  if (max_evaluations < 1) {
    out.Add("max_evaluations", fmt::format("{} must be >= 1", max_evaluations));
  }
  if (!(relative_step >= 1e-10 && relative_step <= 0.1)) {
    out.Add("relative_step", fmt::format("{} must be in [1e-10, 0.1]", relative_step));
  }
  util::CheckThreads(out, "threads", threads);
  const auto tolerance = [&](const char* name, double v) {
    if (!(v >= 0.0 && std::isfinite(v))) {
      out.Add(fmt::format("{}", name), fmt::format("{} must be finite and >= 0", v));
    }
  };
  tolerance("function_tolerance", function_tolerance);
  tolerance("gradient_tolerance", gradient_tolerance);
  tolerance("parameter_tolerance", parameter_tolerance);
  return out;
}

util::Problems CeresBudgetProblem(const CeresOptions& options, int dimension) {
  util::Problems out;
  const int first = 2 * dimension + 1;
  if (options.max_evaluations < first) {
    out.Add("max_evaluations",
            fmt::format("{} is below the {} simulations of the first Jacobian (2 D + 1, D = {} "
                        "coordinates)",
                        options.max_evaluations, first, dimension));
  }
  return out;
}

int CeresThreadCount(const CeresOptions& options, int dimension) {
  const int wanted =
      options.threads > 0 ? options.threads : oneapi::tbb::info::default_concurrency();
  return std::max(1, std::min(wanted, 2 * std::max(dimension, 1)));
}

std::string CeresSummary::BriefReport() const {
  std::string feasibility = feasible ? "feasible" : "infeasible";
  if (!best.margins.empty())
    feasibility += fmt::format(" (smallest margin {})", Fmt(SmallestMargin(best)));
  return fmt::format("ceres: {} after {} iterations, {} simulations, {:.3g} s; best cost {}, {}",
                     termination_type, iterations, simulations, wall_time_s, Fmt(best.cost),
                     feasibility);
}

std::string CeresSummary::FullReport() const {
  std::string out = "Ceres Solver: Levenberg-Marquardt, DENSE_QR, central differences\n";
  out += fmt::format("  termination: {}\n", termination);
  out += fmt::format("  iterations: {} ({} successful, {} unsuccessful), Ceres solves: {}\n",
                     iterations, successful_iterations, unsuccessful_iterations, phases);
  out += fmt::format("  simulations: {} ({} failed), Jacobians: {}, threads: {}\n", simulations,
                     failed_simulations, jacobian_evaluations, threads);
  out += fmt::format("  wall time: {:.3f} s\n", wall_time_s);
  out += fmt::format("  sum of squared residuals: start {}, final {}\n", Fmt(initial_cost),
                     Fmt(final_cost));
  out += fmt::format("  best: cost {}, objective {}, {}{}\n", Fmt(best.cost), Fmt(best.objective),
                     feasible ? "feasible" : "infeasible",
                     best.failed ? " (run failed: " + best.failure + ")" : "");
  const auto label = [&](int j) {
    return static_cast<size_t>(j) < point.size() ? point[static_cast<size_t>(j)].first
                                                 : fmt::format("x[{}]", j);
  };
  std::vector<std::string> active;
  for (int j : active_lower) active.push_back(label(j) + " at its lower bound");
  for (int j : active_upper) active.push_back(label(j) + " at its upper bound");
  out += fmt::format("  active bounds: {}\n",
                     active.empty() ? "none" : fmt::format("{}", fmt::join(active, ", ")));
  if (!best.parts.empty()) {
    out += "  objective parts:\n";
    for (const auto& [name, v] : best.parts)
      out += fmt::format("    {:<14} {:>12}\n", name, Fmt(v));
  }
  if (!best.margins.empty()) {
    out += "  margins (normalised, > 0 holds):\n" + Margins(best);
  }
  if (!point.empty()) {
    out += "  best point:\n";
    for (const auto& [label, v] : point) out += fmt::format("    {:<14} {:>12}\n", label, Fmt(v));
  }
  return out;
}

bool DifferenceJacobian(const BoxLeastSquares& problem, const std::vector<double>& x,
                        const CeresOptions& options, std::vector<double>& residuals,
                        std::vector<double>& jacobian) {
  CheckProblem(problem, options);
  if (ClampStart(problem, x) != x) throw std::invalid_argument("ceres: x is outside the box");
  const size_t m = static_cast<size_t>(problem.num_residuals);
  const size_t d = static_cast<size_t>(problem.dimension);
  DifferenceEvaluator evaluator(problem, options);
  std::vector<std::vector<double>> storage(d, std::vector<double>(m));
  std::vector<double*> columns(d);
  for (size_t j = 0; j < d; ++j) columns[j] = storage[j].data();
  residuals.assign(m, 0.0);
  const bool ok = evaluator.Evaluate(x.data(), residuals.data(), columns.data());
  if (evaluator.error()) std::rethrow_exception(evaluator.error());
  jacobian.assign(m * d, 0.0);
  for (size_t i = 0; i < m; ++i) {
    for (size_t j = 0; j < d; ++j) jacobian[i * d + j] = storage[j][i];
  }
  return ok;
}

CeresSummary SolveBoxLeastSquares(const BoxLeastSquares& problem, std::vector<double> x0,
                                  const CeresOptions& options) {
  CheckProblem(problem, options);
  util::ThrowIfProblems(CeresBudgetProblem(options, problem.dimension));
  x0 = ClampStart(problem, std::move(x0));
  const auto start = std::chrono::steady_clock::now();
  const int d = problem.dimension;
  const int per_iteration = 2 * d + 1;

  DifferenceEvaluator evaluator(problem, options);
  DifferenceCostFunction cost(evaluator, d, problem.num_residuals);
  std::vector<double> x = x0;
  std::vector<double*> blocks;
  for (double& v : x) blocks.push_back(&v);
  ceres::Problem::Options problem_options;
  problem_options.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem ceres_problem(problem_options);
  ceres_problem.AddResidualBlock(&cost, nullptr, blocks);
  for (int j = 0; j < d; ++j) {
    const size_t k = static_cast<size_t>(j);
    if (std::isfinite(problem.lower[k]))
      ceres_problem.SetParameterLowerBound(blocks[k], 0, problem.lower[k]);
    if (std::isfinite(problem.upper[k]))
      ceres_problem.SetParameterUpperBound(blocks[k], 0, problem.upper[k]);
  }

  ceres::Solver::Options solver_options;
  solver_options.minimizer_type = ceres::TRUST_REGION;
  solver_options.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  solver_options.linear_solver_type = ceres::DENSE_QR;
  solver_options.num_threads = 1;
  solver_options.function_tolerance = options.function_tolerance;
  solver_options.gradient_tolerance = options.gradient_tolerance;
  solver_options.parameter_tolerance = options.parameter_tolerance;
  // With bounds, Ceres runs a projected Armijo line search along every step; with one trial and
  // function values only (no Jacobians) it evaluates just the step itself, served from the cache.
  solver_options.line_search_interpolation_type = ceres::QUADRATIC;
  solver_options.max_num_line_search_step_size_iterations = 1;
  solver_options.logging_type = ceres::SILENT;
  solver_options.minimizer_progress_to_stdout = false;

  CeresSummary s;
  std::vector<bool> fixed(static_cast<size_t>(d), false);
  const int max_phases = 3 * d + 3;
  for (int round = 1;; ++round) {
    s.phases = round;
    if (std::find(fixed.begin(), fixed.end(), false) == fixed.end()) {
      s.termination_type = "CONVERGENCE";
      s.termination = "CONVERGENCE: every coordinate is held on a bound the cost decreases across";
      break;
    }
    if (s.iterations >= options.max_iterations) {
      s.termination_type = "NO_CONVERGENCE";
      s.termination = fmt::format("NO_CONVERGENCE: maximum number of iterations ({}) reached",
                                  options.max_iterations);
      break;
    }
    for (int j = 0; j < d; ++j) {
      if (fixed[static_cast<size_t>(j)]) {
        ceres_problem.SetParameterBlockConstant(blocks[static_cast<size_t>(j)]);
      } else {
        ceres_problem.SetParameterBlockVariable(blocks[static_cast<size_t>(j)]);
      }
    }
    Guard guard(evaluator, fixed, per_iteration, options.max_evaluations);
    solver_options.max_num_iterations = options.max_iterations - s.iterations;
    solver_options.callbacks = {&guard};
    std::string invalid;
    if (!solver_options.IsValid(&invalid)) throw std::invalid_argument("ceres: " + invalid);

    ceres::Solver::Summary phase;
    ceres::Solve(solver_options, &ceres_problem, &phase);
    if (evaluator.error()) std::rethrow_exception(evaluator.error());
    // Iteration 0 (the start of a phase) counts as a successful step in Ceres.
    const int zero = phase.iterations.empty() ? 0 : 1;
    s.successful_iterations += phase.num_successful_steps - zero;
    s.unsuccessful_iterations += phase.num_unsuccessful_steps;
    s.iterations = s.successful_iterations + s.unsuccessful_iterations;
    if (!phase.iterations.empty()) {
      solver_options.initial_trust_region_radius = phase.iterations.back().trust_region_radius;
    }
    if (guard.budget_reached()) {
      s.termination_type = "BUDGET";
      s.termination =
          fmt::format("BUDGET: {} of {} simulations used; another iteration could need {}",
                      evaluator.simulations(), options.max_evaluations, per_iteration);
      break;
    }
    const bool converged = phase.termination_type == ceres::CONVERGENCE;
    if (!converged && !guard.bound_reached()) {
      s.termination_type = ceres::TerminationTypeToString(phase.termination_type);
      s.termination = s.termination_type + ": " + phase.message;
      if (phase.termination_type == ceres::NO_CONVERGENCE &&
          s.iterations >= options.max_iterations) {
        s.termination = fmt::format("NO_CONVERGENCE: maximum number of iterations ({}) reached",
                                    options.max_iterations);
      }
      break;
    }
    // The active set at x: the coordinates on a bound that the cost decreases across.
    if (round >= max_phases) {
      s.termination_type = "NO_CONVERGENCE";
      s.termination = fmt::format("NO_CONVERGENCE: the active set changed {} times", round);
      break;
    }
    if (evaluator.simulations() + 2 * d > options.max_evaluations) {
      s.termination_type = "BUDGET";
      s.termination =
          fmt::format("BUDGET: {} of {} simulations used; the bound check could need {}",
                      evaluator.simulations(), options.max_evaluations, 2 * d);
      break;
    }
    std::vector<double> g;
    if (!evaluator.Gradient(x, g)) {
      if (evaluator.error()) std::rethrow_exception(evaluator.error());
      s.termination_type = "FAILURE";
      s.termination = "FAILURE: the gradient at the final point could not be evaluated";
      break;
    }
    std::vector<bool> active(static_cast<size_t>(d), false);
    for (size_t k = 0; k < active.size(); ++k) {
      active[k] =
          (x[k] == problem.lower[k] && g[k] > 0.0) || (x[k] == problem.upper[k] && g[k] < 0.0);
    }
    if (converged && active == fixed) {
      s.termination_type = "CONVERGENCE";
      s.termination = "CONVERGENCE: " + phase.message;
      break;
    }
    fixed = active;
  }

  for (int j = 0; j < d; ++j) {
    if (!fixed[static_cast<size_t>(j)]) continue;
    (x[static_cast<size_t>(j)] == problem.lower[static_cast<size_t>(j)] ? s.active_lower
                                                                        : s.active_upper)
        .push_back(j);
  }
  s.simulations = evaluator.simulations();
  s.failed_simulations = evaluator.failures();
  s.jacobian_evaluations = evaluator.jacobians();
  s.threads = evaluator.threads();
  s.initial_cost = evaluator.CentreCost(x0);
  s.final_cost = evaluator.CentreCost(x);
  s.x0 = x0;
  s.x = x;
  if (evaluator.have_best()) {
    s.best.x = evaluator.best_x();
    s.best.cost = s.best.objective = evaluator.best_cost();
    s.best.feasible = s.feasible = true;
  } else {
    s.best.x = x0;
    s.best.cost = s.best.objective = kNaN;
    s.best.feasible = s.feasible = false;
    s.best.failed = true;
    s.best.failure = "no point could be evaluated";
  }
  for (int j = 0; j < d; ++j)
    s.point.emplace_back(fmt::format("x[{}]", j), s.best.x[static_cast<size_t>(j)]);
  s.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return s;
}

Evaluation EvaluateWithResiduals(const TuningProblem& problem, const std::vector<double>& x,
                                 TuningProblem::Workspace& workspace, double* residuals,
                                 bool& residuals_ok) {
  return problem.Evaluate(x, workspace, residuals, &residuals_ok);
}

CeresSummary RunCeres(const TuningProblem& problem, std::vector<double> x0,
                      const CeresOptions& options, Tracker& tracker) {
  if (!problem.objective().IsLeastSquares()) {
    throw std::invalid_argument(
        fmt::format("ceres: the objective must be least squares (terms among {})",
                    fmt::join(LeastSquaresMetricNames(), ", ")));
  }
  util::ThrowIfProblems(options.Validate(), "ceres");
  const auto start = std::chrono::steady_clock::now();
  const int d = problem.dimension();
  std::vector<TuningProblem::Workspace> workspaces(
      static_cast<size_t>(CeresThreadCount(options, d)));
  std::vector<Evaluation> batch(static_cast<size_t>(2 * d + 1));
  Tracker run_tracker;  // this run's evaluations only, for its best point

  BoxLeastSquares ls;
  ls.dimension = d;
  ls.num_residuals = problem.ResidualCount();
  ls.lower = problem.LowerBounds();
  ls.upper = problem.UpperBounds();
  ls.residuals = [&](const std::vector<double>& x, const EvaluationContext& at, double* r) {
    bool ok = false;
    batch[static_cast<size_t>(at.index)] =
        EvaluateWithResiduals(problem, x, workspaces[static_cast<size_t>(at.workspace)], r, ok);
    return ok;
  };
  ls.observer = [&](const std::vector<double>&, const EvaluationContext& at, bool, double) {
    const Evaluation& e = batch[static_cast<size_t>(at.index)];
    tracker.Record(e);
    run_tracker.Record(e);
  };
  CeresSummary s = SolveBoxLeastSquares(ls, std::move(x0), options);

  Evaluation best;
  if (run_tracker.Best(best)) {
    s.best = best;  // as TuningProblem::Evaluate gives it: no simulation beyond the budget
    s.feasible = s.best.feasible;
  } else {
    s.feasible = false;
  }
  s.point.clear();
  const std::vector<double> natural = problem.space().NaturalValues(s.best.x);
  for (int j = 0; j < d; ++j) {
    s.point.emplace_back(problem.space().coordinates()[static_cast<size_t>(j)].label,
                         natural[static_cast<size_t>(j)]);
  }
  s.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return s;
}

}  // namespace fotune::tuning
