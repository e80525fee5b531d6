#include "sim/fde/solver.h"

#include <fmt/format.h>

#include <chrono>
#include <cmath>
#include <optional>
#include <stdexcept>

#include "sim/fde/multi_order.h"
#include "sim/fde/step_loop.h"
#include "util/validation.h"

namespace fotune::fde {

const char* SolveStatusName(SolveStatus status) {
  switch (status) {
    case SolveStatus::kOk:
      return "ok";
    case SolveStatus::kDiverged:
      return "diverged";
    case SolveStatus::kSolverFailed:
      return "solver_failed";
  }
  return "?";
}

util::Problems FdeOptions::Validate() const {
  util::Problems out;
  if (!(alpha > 0.0 && alpha <= 1.0)) {
    out.Add("alpha", fmt::format("{} is outside the allowed range (0, 1]", alpha));
  }
  if (!(final_time_s > 0.0) || !std::isfinite(final_time_s)) {
    out.Add("T", fmt::format("{} must be finite and > 0", final_time_s));
  }
  if (!(step_s > 0.0) || !std::isfinite(step_s)) {
    out.Add("h", fmt::format("{} must be finite and > 0", step_s));
  } else if (out.empty() && !(step_s <= final_time_s)) {
    out.Add("h", fmt::format("{} must be <= T = {}", step_s, final_time_s));
  } else if (out.empty() && final_time_s / step_s > 1e8) {
    out.Add("h", fmt::format("T/h = {:.3g} steps exceeds the limit 1e8", final_time_s / step_s));
  }
  for (size_t i = 0; i < component_alpha.size(); ++i) {
    const double a = component_alpha[i];
    if (!(a > 0.0 && a <= 1.0)) {
      out.Add(fmt::format("component_alpha[{}]", i),
              fmt::format("{} is outside the allowed range (0, 1]", a));
    }
  }
  if (corrector_passes < 1) {
    out.Add("corrector_passes", fmt::format("{} must be >= 1", corrector_passes));
  }
  if (!(newton_tolerance > 0.0)) {
    out.Add("newton_tolerance", fmt::format("{} must be > 0", newton_tolerance));
  }
  if (newton_max_iterations < 1) {
    out.Add("newton_max_iterations", fmt::format("{} must be >= 1", newton_max_iterations));
  }
  if (newton_retry_iterations < 0) {
    out.Add("newton_retry_iterations", fmt::format("{} must be >= 0", newton_retry_iterations));
  }
  if (newton_watchdog_steps < 0) {
    out.Add("newton_watchdog_steps", fmt::format("{} must be >= 0", newton_watchdog_steps));
  }
  if (!(divergence_bound > 0.0)) {
    out.Add("divergence_bound", fmt::format("{} must be > 0", divergence_bound));
  }
  return out;
}

int FdeOptions::NumSteps() const {
  return std::max(1, static_cast<int>(std::lround(final_time_s / step_s)));
}

std::vector<double> FdeOptions::ComponentAlphas(int dim) const {
  if (!component_alpha.empty()) return component_alpha;
  return std::vector<double>(static_cast<size_t>(std::max(dim, 0)), alpha);
}

std::string SolveSummary::BriefReport() const {
  if (status == SolveStatus::kOk) {
    std::string newton;
    if (newton_retries > 0) {
      newton = fmt::format(", {} damped Newton retries ({} with watchdog steps)", newton_retries,
                           newton_watchdog_steps);
    }
    return fmt::format("ok: {} steps to t = {:.6g} s, {} rhs evaluations{}, {:.3f} s", steps,
                       last_time_s, rhs_evaluations, newton, wall_time_s);
  }
  return fmt::format("{} at t = {:.6g} s: {}", SolveStatusName(status), failure_time_s, message);
}

std::string SolveSummary::FullReport() const {
  return fmt::format(
      "status:               {}\n"
      "message:              {}\n"
      "accepted steps:       {}\n"
      "last accepted time:   {:.9g} s\n"
      "rhs evaluations:      {}\n"
      "jacobian evaluations: {}\n"
      "damped retries:       {}\n"
      "watchdog-solved:      {}\n"
      "wall time:            {:.6f} s\n",
      SolveStatusName(status), message.empty() ? "-" : message, steps, last_time_s, rhs_evaluations,
      jacobian_evaluations, newton_retries, newton_watchdog_steps, wall_time_s);
}

FdeSolver::FdeSolver(const FdeOptions& options, int dim) : options_(options), dim_(dim) {
  if (const util::Problems problems = options.Validate(); !problems.empty()) {
    throw std::invalid_argument(problems.Lines());
  }
  if (dim < 1) throw std::invalid_argument(fmt::format("dim: {} must be >= 1", dim));
  if (!options.component_alpha.empty() &&
      options.component_alpha.size() != static_cast<size_t>(dim)) {
    throw std::invalid_argument(fmt::format("component_alpha: has {} entries, must have dim = {}",
                                            options.component_alpha.size(), dim));
  }
  const double values = static_cast<double>(options.NumSteps() + 1) * dim;
  if (values > kMaxHistoryValues) {
    throw std::invalid_argument(fmt::format(
        "T: a run of T/h = {} steps of {} states keeps {:.3g} values ({:.3g} GB) per history, "
        "more than the limit {:.0e}: shorten T or lengthen h",
        options.NumSteps(), dim, values, values * 8e-9, kMaxHistoryValues));
  }
  method_ = options.method;
  num_steps_ = options.NumSteps();
  MethodParts parts = MakeMethodParts(options, dim);
  stepper_ = std::move(parts.stepper);
  history_ = std::move(parts.history);
}

FdeSolver::~FdeSolver() = default;

SolveSummary FdeSolver::Solve(const FdeSystem& system, const Eigen::VectorXd& x0,
                              const StepObserver& observer) {
  if (system.dim != dim_) {
    throw std::invalid_argument(
        fmt::format("system.dim: {} differs from the solver's dim {}", system.dim, dim_));
  }
  if (x0.size() != dim_) {
    throw std::invalid_argument(fmt::format("x0: has {} entries, must have {}", x0.size(), dim_));
  }
  for (int i = 0; i < dim_; ++i) {
    if (!std::isfinite(x0[i])) {
      throw std::invalid_argument(fmt::format("x0[{}]: must be finite, got {}", i, x0[i]));
    }
  }
  if (!system.rhs) throw std::invalid_argument("system.rhs: is empty");

  const auto start = std::chrono::steady_clock::now();
  StepperEngine engine(*stepper_, *history_);
  const StepLoopSettings settings{num_steps_, options_.step_s, options_.divergence_bound};
  LaneObserver each;
  if (observer) {
    each = [&observer](int n, double t, const Eigen::VectorXd& x, const std::vector<char>&) {
      observer(n, t, x);
    };
  }
  SolveSummary summary =
      std::move(RunStepLoop(engine, system, x0, {1, dim_, 1}, settings, each).summary[0]);
  summary.wall_time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace fotune::fde
