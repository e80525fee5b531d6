#include "sim/fde/solver.h"

#include <fmt/format.h>

#include <chrono>
#include <cmath>
#include <stdexcept>

#include "sim/fde/weights.h"

namespace fotune::fde {

Method MethodFromName(const std::string& name) {
  if (name == "pi1-explicit") return Method::kPi1Explicit;
  if (name == "pece") return Method::kPece;
  if (name == "pi2-implicit") return Method::kPi2Implicit;
  throw std::invalid_argument(
      fmt::format("method: unknown solver '{}' (valid: pi1-explicit, pece, pi2-implicit)", name));
}

const char* MethodName(Method method) {
  switch (method) {
    case Method::kPi1Explicit:
      return "pi1-explicit";
    case Method::kPece:
      return "pece";
    case Method::kPi2Implicit:
      return "pi2-implicit";
  }
  return "?";
}

double TheoreticalOrder(Method method, double alpha, int corrector_passes) {
  switch (method) {
    case Method::kPi1Explicit:
      return 1.0;
    case Method::kPece:
      return std::min(2.0, 1.0 + corrector_passes * alpha);
    case Method::kPi2Implicit:
      return 2.0;
  }
  return 0.0;
}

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

std::string FdeOptions::Validate() const {
  std::string out;
  if (!(alpha > 0.0 && alpha <= 1.0)) {
    out += fmt::format("alpha: {} is outside the allowed range (0, 1]\n", alpha);
  }
  if (!(final_time_s > 0.0) || !std::isfinite(final_time_s)) {
    out += fmt::format("T: {} must be finite and > 0\n", final_time_s);
  }
  if (!(step_s > 0.0) || !std::isfinite(step_s)) {
    out += fmt::format("h: {} must be finite and > 0\n", step_s);
  } else if (out.empty() && !(step_s <= final_time_s)) {
    out += fmt::format("h: {} must be <= T = {}\n", step_s, final_time_s);
  } else if (out.empty() && final_time_s / step_s > 1e8) {
    out += fmt::format("h: T/h = {:.3g} steps exceeds the limit 1e8\n", final_time_s / step_s);
  }
  try {
    MethodFromName(method);
  } catch (const std::invalid_argument& e) {
    out += std::string(e.what()) + "\n";
  }
  try {
    HistoryAlgorithmFromName(history);
  } catch (const std::invalid_argument& e) {
    out += std::string(e.what()) + "\n";
  }
  if (corrector_passes < 1) {
    out += fmt::format("corrector_passes: {} must be >= 1\n", corrector_passes);
  }
  if (!(newton_tolerance > 0.0)) {
    out += fmt::format("newton_tolerance: {} must be > 0\n", newton_tolerance);
  }
  if (newton_max_iterations < 1) {
    out += fmt::format("newton_max_iterations: {} must be >= 1\n", newton_max_iterations);
  }
  if (!(divergence_bound > 0.0)) {
    out += fmt::format("divergence_bound: {} must be > 0\n", divergence_bound);
  }
  return out;
}

int FdeOptions::NumSteps() const {
  return std::max(1, static_cast<int>(std::lround(final_time_s / step_s)));
}

std::string SolveSummary::BriefReport() const {
  if (status == SolveStatus::kOk) {
    return fmt::format("ok: {} steps to t = {:.6g} s, {} rhs evaluations, {:.3f} s", steps,
                       last_time_s, rhs_evaluations, wall_time_s);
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
      "wall time:            {:.6f} s\n",
      SolveStatusName(status), message.empty() ? "-" : message, steps, last_time_s, rhs_evaluations,
      jacobian_evaluations, wall_time_s);
}

FdeSolver::FdeSolver(const FdeOptions& options, int dim) : options_(options), dim_(dim) {
  const std::string problems = options.Validate();
  if (!problems.empty()) throw std::invalid_argument(problems);
  if (dim < 1) throw std::invalid_argument(fmt::format("dim: {} must be >= 1", dim));
  method_ = MethodFromName(options.method);
  num_steps_ = options.NumSteps();
  const int count = num_steps_ + 1;
  std::vector<std::vector<double>> kernels;
  KernelOrigin origin{options.alpha, {}};
  if (method_ != Method::kPi2Implicit) {
    const std::vector<double> b = RectangleWeights(options.alpha, count);
    std::vector<double> lagged(static_cast<size_t>(count), 0.0);
    for (int m = 1; m < count; ++m) lagged[static_cast<size_t>(m)] = b[static_cast<size_t>(m - 1)];
    rectangle_kernel_ = static_cast<int>(kernels.size());
    kernels.push_back(std::move(lagged));
    origin.bases.push_back(KernelBasis::kBox);
  }
  if (method_ != Method::kPi1Explicit) {
    std::vector<double> a = TrapezoidalWeights(options.alpha, count);
    const std::vector<double> at = TrapezoidalStartWeights(options.alpha, count);
    a0_ = a[0];
    start_correction_.resize(static_cast<size_t>(count));
    for (size_t m = 0; m < start_correction_.size(); ++m) start_correction_[m] = at[m] - a[m];
    trapezoid_kernel_ = static_cast<int>(kernels.size());
    kernels.push_back(std::move(a));
    origin.bases.push_back(KernelBasis::kHat);
  }
  history_ = std::make_unique<LaggedConvolution>(HistoryAlgorithmFromName(options.history),
                                                 std::move(kernels), num_steps_, dim, &origin);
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
  SolveSummary summary;
  const double h = options_.step_s;
  const double ha = std::pow(h, options_.alpha);
  const auto& rhs = system.rhs;
  const bool use_fd_jacobian = !system.jacobian;

  history_->Reset();
  Eigen::VectorXd f0(dim_), f(dim_), x(dim_), base(dim_), hist(dim_), trial(dim_);
  Eigen::VectorXd residual(dim_), fd(dim_);
  Eigen::MatrixXd jac(dim_, dim_), newton(dim_, dim_);
  Eigen::PartialPivLU<Eigen::MatrixXd> lu(dim_);
  bool have_factorisation = false;

  rhs(0.0, x0, f0);
  ++summary.rhs_evaluations;
  history_->Push(f0.data());
  if (observer) observer(0, 0.0, x0);
  x = x0;

  auto finish = [&](SolveStatus status, double t, std::string message) {
    summary.status = status;
    summary.failure_time_s = status == SolveStatus::kOk ? 0.0 : t;
    summary.message = std::move(message);
    summary.wall_time_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return summary;
  };
  auto bad_state = [&](const Eigen::VectorXd& v) {
    for (int i = 0; i < dim_; ++i) {
      if (!std::isfinite(v[i]) || std::abs(v[i]) > options_.divergence_bound) return i;
    }
    return -1;
  };

  for (int n = 1; n <= num_steps_; ++n) {
    const double t = n * h;
    if (trapezoid_kernel_ >= 0) {
      history_->History(trapezoid_kernel_, hist.data());
      base = x0 + ha * (hist + start_correction_[static_cast<size_t>(n)] * f0);
    }
    switch (method_) {
      case Method::kPi1Explicit: {
        history_->History(rectangle_kernel_, hist.data());
        x = x0 + ha * hist;
        break;
      }
      case Method::kPece: {
        history_->History(rectangle_kernel_, hist.data());
        x = x0 + ha * hist;
        for (int pass = 0; pass < options_.corrector_passes; ++pass) {
          rhs(t, x, f);
          ++summary.rhs_evaluations;
          x = base + (ha * a0_) * f;
        }
        break;
      }
      case Method::kPi2Implicit: {
        // Newton on G(X) = X - base - h^a a_0 F(t, X), from the previous state. With
        // reuse_jacobian the factorised I - h^a a_0 J is kept across iterations and steps and
        // made anew only when the iteration contracts slowly (simplified Newton).
        bool converged = false;
        double previous_step = INFINITY, ratio = 0.0;  // contraction of the last iteration
        for (int it = 0; it < options_.newton_max_iterations; ++it) {
          rhs(t, x, f);
          ++summary.rhs_evaluations;
          residual = x - base - (ha * a0_) * f;
          // Refresh when there is none, when not reusing, or when the iteration contracts by
          // less than 4x.
          if (!have_factorisation || !options_.reuse_jacobian || (it >= 2 && ratio > 0.25)) {
            if (use_fd_jacobian) {
              for (int j = 0; j < dim_; ++j) {
                trial = x;
                const double delta = 1.4901161193847656e-08 * std::max(1.0, std::abs(x[j]));
                trial[j] += delta;
                rhs(t, trial, fd);
                jac.col(j) = (fd - f) / delta;
              }
              summary.rhs_evaluations += dim_;
            } else {
              system.jacobian(t, x, jac);
            }
            ++summary.jacobian_evaluations;
            newton = -(ha * a0_) * jac;
            newton.diagonal().array() += 1.0;
            lu.compute(newton);
            have_factorisation = true;
          }
          trial = lu.solve(residual);
          x -= trial;
          if (!trial.allFinite() || !x.allFinite()) break;
          const double step = trial.lpNorm<Eigen::Infinity>();
          if (step <= options_.newton_tolerance * (1.0 + x.lpNorm<Eigen::Infinity>())) {
            converged = true;
            break;
          }
          ratio = std::isfinite(previous_step) ? step / previous_step : 0.0;
          previous_step = step;
        }
        if (!converged) {
          summary.last_time_s = (n - 1) * h;
          return finish(SolveStatus::kSolverFailed, t,
                        fmt::format("Newton's iteration did not converge in {} iterations at "
                                    "step {} (t = {:.6g} s)",
                                    options_.newton_max_iterations, n, t));
        }
        break;
      }
    }
    if (const int i = bad_state(x); i >= 0) {
      summary.last_time_s = (n - 1) * h;
      return finish(SolveStatus::kDiverged, t,
                    fmt::format("diverged at t = {:.6g} s: state {} = {} (bound {:g})", t, i, x[i],
                                options_.divergence_bound));
    }
    rhs(t, x, f);
    ++summary.rhs_evaluations;
    if (!f.allFinite()) {
      summary.last_time_s = (n - 1) * h;
      return finish(SolveStatus::kDiverged, t,
                    fmt::format("diverged at t = {:.6g} s: the right-hand side is not finite", t));
    }
    history_->Push(f.data());
    ++summary.steps;
    summary.last_time_s = t;
    if (observer) observer(n, t, x);
  }
  return finish(SolveStatus::kOk, summary.last_time_s, "");
}

}  // namespace fotune::fde
