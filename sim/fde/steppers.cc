#include "sim/fde/steppers.h"

#include <fmt/format.h>

#include <cmath>
#include <stdexcept>

#include "sim/fde/solver.h"
#include "sim/fde/weights.h"

namespace fotune::fde {

namespace {

// X_n = X0 + h^a sum_{j<n} b_{n-1-j} f_j (h^a per component).
class RectangleStepper final : public Stepper {
 public:
  explicit RectangleStepper(const ComponentWeights& weights)
      : rectangle_(weights.rectangle), ha_(weights.ha), hist_(weights.ha.size()) {}

  std::optional<std::string> Step(const RunInputs& run, int, double, const History& history,
                                  Eigen::VectorXd& x, SolveSummary&) override {
    history.Sum(rectangle_, hist_.data());
    x = run.x0 + ha_.cwiseProduct(hist_);
    return std::nullopt;
  }

 private:
  int rectangle_;
  Eigen::VectorXd ha_, hist_;
};

// The known part of the trapezoidal rule at step n, X0 + h^a (C_n + (at_n - a_n) f_0): X_n is
// base + h^a a_0 F(t_n, X_n) (h^a, a_0 and at_n - a_n per component).
class TrapezoidBase {
 public:
  explicit TrapezoidBase(const ComponentWeights& weights)
      : weights_(weights),
        hist_(weights.ha.size()),
        start_(weights.ha.size()),
        base_(weights.ha.size()) {}

  const Eigen::VectorXd& Compute(const RunInputs& run, int n, const History& history) {
    history.Sum(weights_.trapezoid, hist_.data());
    weights_.StartCorrection(n, start_);
    base_ = run.x0 + weights_.ha.cwiseProduct(hist_ + start_.cwiseProduct(run.f0));
    return base_;
  }
  // h^a a_0 per component.
  const Eigen::VectorXd& ha_a0() const { return weights_.ha_a0; }
  const Eigen::VectorXd& ha() const { return weights_.ha; }

 private:
  ComponentWeights weights_;
  Eigen::VectorXd hist_, start_, base_;
};

// Rectangle predictor, then corrector_passes trapezoidal corrections.
class PeceStepper final : public Stepper {
 public:
  PeceStepper(const FdeOptions& options, const ComponentWeights& weights)
      : passes_(options.corrector_passes),
        rectangle_(weights.rectangle),
        trapezoid_(weights),
        hist_(weights.ha.size()),
        f_(weights.ha.size()) {}

  std::optional<std::string> Step(const RunInputs& run, int n, double t, const History& history,
                                  Eigen::VectorXd& x, SolveSummary& summary) override {
    const Eigen::VectorXd& base = trapezoid_.Compute(run, n, history);
    history.Sum(rectangle_, hist_.data());
    x = run.x0 + trapezoid_.ha().cwiseProduct(hist_);
    for (int pass = 0; pass < passes_; ++pass) {
      run.system.rhs(t, x, f_);
      ++summary.rhs_evaluations;
      x = base + trapezoid_.ha_a0().cwiseProduct(f_);
    }
    return std::nullopt;
  }

 private:
  int passes_;
  int rectangle_;
  TrapezoidBase trapezoid_;
  Eigen::VectorXd hist_, f_;
};

// Newton on G(X) = X - base - h^a a_0 F(t, X), from the previous state. With reuse_jacobian the
// factorised I - h^a a_0 J is kept across iterations and steps and made anew only when the
// iteration contracts slowly (simplified Newton). A step whose iteration fails (no convergence in
// newton_max_iterations, or a non-finite iterate: a stale Jacobian far from the current one can
// make it diverge) is retried by damped Newton: a fresh Jacobian at every iterate and a step halved
// until |G|_2 decreases (Armijo), for newton_retry_iterations, first from the previous state, then
// from the explicit trapezoidal predictor. When that stalls too (at a kink of G or a steep switch
// the line search cannot cross, |G| stops decreasing short of the root), a watchdog takes a full
// Newton step from the stalled iterate and resumes the damped iteration, newton_watchdog_steps
// times at most. Steps solved before the watchdog are not changed by it.
class TrapezoidNewtonStepper final : public Stepper {
 public:
  TrapezoidNewtonStepper(const FdeOptions& options, const ComponentWeights& weights)
      : TrapezoidNewtonStepper(options, weights, static_cast<int>(weights.ha.size())) {}
  TrapezoidNewtonStepper(const FdeOptions& options, const ComponentWeights& weights, int dim)
      : tolerance_(options.newton_tolerance),
        max_iterations_(options.newton_max_iterations),
        retry_iterations_(options.newton_retry_iterations),
        watchdog_steps_(options.newton_watchdog_steps),
        reuse_jacobian_(options.reuse_jacobian),
        dim_(dim),
        trapezoid_(weights),
        f_(dim),
        trial_(dim),
        residual_(dim),
        fd_(dim),
        start_(dim),
        direction_(dim),
        previous_(dim),
        jac_(dim, dim),
        newton_(dim, dim),
        lu_(dim) {}

  void Begin() override { have_factorisation_ = false; }

  std::optional<std::string> Step(const RunInputs& run, int n, double t, const History& history,
                                  Eigen::VectorXd& x, SolveSummary& summary) override {
    const Eigen::VectorXd& base = trapezoid_.Compute(run, n, history);
    start_ = x;
    if (SimplifiedNewton(run, t, base, x, summary)) return std::nullopt;
    // Damped Newton from X_{n-1}, then from the explicit trapezoidal predictor
    // base + h^a a_0 F(t, X_{n-1}).
    previous_ = start_;
    x = start_;
    if (DampedNewton(run, t, base, x, summary)) {
      ++summary.newton_retries;
      return std::nullopt;
    }
    Residual(run, t, base, previous_, summary);
    x = base + trapezoid_.ha_a0().cwiseProduct(f_);
    if (x.allFinite() && DampedNewton(run, t, base, x, summary)) {
      ++summary.newton_retries;
      return std::nullopt;
    }
    // The watchdog: from the stalled iterate of the second retry, a full Newton step.
    for (int kick = 0; kick < watchdog_steps_ && x.allFinite(); ++kick) {
      Residual(run, t, base, x, summary);
      Factorise(run, t, x, summary);
      x -= lu_.solve(residual_);
      if (!x.allFinite()) break;
      if (DampedNewton(run, t, base, x, summary)) {
        ++summary.newton_retries;
        ++summary.newton_watchdog_steps;
        return std::nullopt;
      }
    }
    return fmt::format(
        "Newton's iteration did not converge in {} iterations, nor in {} damped iterations with "
        "a fresh Jacobian, nor after {} watchdog steps, at step {} (t = {:.6g} s)",
        max_iterations_, retry_iterations_, watchdog_steps_, n, t);
  }

 private:
  // residual_ = G(x) (f_ = F(t, x)).
  void Residual(const RunInputs& run, double t, const Eigen::VectorXd& base,
                const Eigen::VectorXd& x, SolveSummary& summary) {
    run.system.rhs(t, x, f_);
    ++summary.rhs_evaluations;
    residual_ = x - base - trapezoid_.ha_a0().cwiseProduct(f_);
  }

  // Factorises I - diag(h^a_i a_0i) J(t, x); f_ must hold F(t, x).
  void Factorise(const RunInputs& run, double t, const Eigen::VectorXd& x, SolveSummary& summary) {
    if (!run.system.jacobian) {
      for (int j = 0; j < dim_; ++j) {
        trial_ = x;
        const double delta = 1.4901161193847656e-08 * std::max(1.0, std::abs(x[j]));
        trial_[j] += delta;
        run.system.rhs(t, trial_, fd_);
        jac_.col(j) = (fd_ - f_) / delta;
      }
      summary.rhs_evaluations += dim_;
    } else {
      run.system.jacobian(t, x, jac_);
    }
    ++summary.jacobian_evaluations;
    newton_.noalias() = (-trapezoid_.ha_a0()).asDiagonal() * jac_;
    newton_.diagonal().array() += 1.0;
    lu_.compute(newton_);
    have_factorisation_ = true;
  }

  bool Converged(double step, const Eigen::VectorXd& x) const {
    return step <= tolerance_ * (1.0 + x.lpNorm<Eigen::Infinity>());
  }

  bool SimplifiedNewton(const RunInputs& run, double t, const Eigen::VectorXd& base,
                        Eigen::VectorXd& x, SolveSummary& summary) {
    double previous_step = INFINITY, ratio = 0.0;  // contraction of the last iteration
    for (int it = 0; it < max_iterations_; ++it) {
      Residual(run, t, base, x, summary);
      // Refresh when there is none, when not reusing, or when the iteration contracts by less
      // than 4x.
      if (!have_factorisation_ || !reuse_jacobian_ || (it >= 2 && ratio > 0.25)) {
        Factorise(run, t, x, summary);
      }
      trial_ = lu_.solve(residual_);
      x -= trial_;
      if (!trial_.allFinite() || !x.allFinite()) return false;
      const double step = trial_.lpNorm<Eigen::Infinity>();
      if (Converged(step, x)) return true;
      ratio = std::isfinite(previous_step) ? step / previous_step : 0.0;
      previous_step = step;
    }
    return false;
  }

  bool DampedNewton(const RunInputs& run, double t, const Eigen::VectorXd& base, Eigen::VectorXd& x,
                    SolveSummary& summary) {
    constexpr int kHalvings = 30;
    Residual(run, t, base, x, summary);
    double norm = residual_.norm();
    for (int it = 0; it < retry_iterations_ && std::isfinite(norm); ++it) {
      Factorise(run, t, x, summary);
      direction_ = lu_.solve(residual_);
      if (!direction_.allFinite()) return false;
      start_ = x;  // the accepted iterate
      if (Converged(direction_.lpNorm<Eigen::Infinity>(), start_ - direction_)) {
        x -= direction_;  // as the simplified iteration ends
        return true;
      }
      double lambda = 1.0;
      for (int k = 0;; ++k) {
        x = start_ - lambda * direction_;
        Residual(run, t, base, x, summary);
        const double trial_norm = residual_.norm();
        if (std::isfinite(trial_norm) && trial_norm <= (1.0 - 1e-4 * lambda) * norm) {
          norm = trial_norm;
          break;
        }
        if (k == kHalvings) return false;
        lambda *= 0.5;
      }
      if (norm == 0.0) return true;
    }
    return false;
  }

  double tolerance_;
  int max_iterations_;
  int retry_iterations_;
  int watchdog_steps_;
  bool reuse_jacobian_;
  int dim_;
  TrapezoidBase trapezoid_;
  Eigen::VectorXd f_, trial_, residual_, fd_, start_, direction_, previous_;
  Eigen::MatrixXd jac_, newton_;
  Eigen::PartialPivLU<Eigen::MatrixXd> lu_;
  bool have_factorisation_ = false;
};

double FirstOrder(double, int) { return 1.0; }
double PeceOrder(double alpha, int corrector_passes) {
  return std::min(2.0, 1.0 + corrector_passes * alpha);
}
double SecondOrder(double, int) { return 2.0; }

std::unique_ptr<Stepper> MakeRectangle(const FdeOptions&, const ComponentWeights& weights) {
  return std::make_unique<RectangleStepper>(weights);
}
std::unique_ptr<Stepper> MakePece(const FdeOptions& options, const ComponentWeights& weights) {
  return std::make_unique<PeceStepper>(options, weights);
}
std::unique_ptr<Stepper> MakeTrapezoidNewton(const FdeOptions& options,
                                             const ComponentWeights& weights) {
  return std::make_unique<TrapezoidNewtonStepper>(options, weights);
}

constexpr MethodInfo kMethods[] = {
    {"pi1-explicit", Method::kPi1Explicit, true, false, FirstOrder, MakeRectangle},
    {"pece", Method::kPece, true, true, PeceOrder, MakePece},
    {"pi2-implicit", Method::kPi2Implicit, false, true, SecondOrder, MakeTrapezoidNewton},
};

const MethodInfo* InfoOf(Method method) {
  for (const MethodInfo& info : kMethods) {
    if (info.method == method) return &info;
  }
  return nullptr;
}

const MethodInfo& CheckedInfoOf(Method method) {
  const MethodInfo* info = InfoOf(method);
  if (info == nullptr) throw std::invalid_argument("method: a method outside the table");
  return *info;
}

}  // namespace

std::span<const MethodInfo> Methods() { return kMethods; }

std::vector<std::string> MethodNames() {
  std::vector<std::string> names;
  for (const MethodInfo& info : kMethods) names.emplace_back(info.name);
  return names;
}

Method MethodFromName(const std::string& name) {
  for (const MethodInfo& info : kMethods) {
    if (name == info.name) return info.method;
  }
  throw std::invalid_argument(
      fmt::format("method: unknown solver '{}' (valid: {})", name, fmt::join(MethodNames(), ", ")));
}

const char* MethodName(Method method) {
  const MethodInfo* info = InfoOf(method);
  return info ? info->name : "?";
}

double TheoreticalOrder(Method method, double alpha, int corrector_passes) {
  const MethodInfo* info = InfoOf(method);
  return info ? info->order(alpha, corrector_passes) : 0.0;
}

MethodKernels MakeMethodKernels(Method method, double alpha, int num_steps) {
  const MethodInfo& info = CheckedInfoOf(method);
  const int count = num_steps + 1;
  MethodKernels out;
  out.origin.alpha = alpha;
  if (info.uses_rectangle) {
    const std::vector<double> b = RectangleWeights(alpha, count);
    std::vector<double> lagged(static_cast<size_t>(count), 0.0);
    for (int m = 1; m < count; ++m) lagged[static_cast<size_t>(m)] = b[static_cast<size_t>(m - 1)];
    out.rectangle = static_cast<int>(out.kernels.size());
    out.kernels.push_back(std::move(lagged));
    out.origin.bases.push_back(KernelBasis::kBox);
  }
  if (info.uses_trapezoid) {
    std::vector<double> a = TrapezoidalWeights(alpha, count);
    const std::vector<double> at = TrapezoidalStartWeights(alpha, count);
    out.a0 = a[0];
    out.start_correction.resize(static_cast<size_t>(count));
    for (size_t m = 0; m < out.start_correction.size(); ++m) {
      out.start_correction[m] = at[m] - a[m];
    }
    out.trapezoid = static_cast<int>(out.kernels.size());
    out.kernels.push_back(std::move(a));
    out.origin.bases.push_back(KernelBasis::kHat);
  }
  return out;
}

void ComponentWeights::StartCorrection(int n, Eigen::VectorXd& out) const {
  for (size_t i = 0; i < group.size(); ++i) {
    out[static_cast<Eigen::Index>(i)] =
        start_correction[static_cast<size_t>(group[i])][static_cast<size_t>(n)];
  }
}

ComponentWeights MakeComponentWeights(const std::vector<const MethodKernels*>& kernels,
                                      const std::vector<double>& alphas,
                                      const std::vector<int>& group, double h) {
  if (kernels.empty() || kernels.size() != alphas.size() || group.empty()) {
    throw std::invalid_argument("MakeComponentWeights: one kernel set per order, dim >= 1");
  }
  ComponentWeights w;
  w.rectangle = kernels.front()->rectangle;
  w.trapezoid = kernels.front()->trapezoid;
  const auto dim = static_cast<Eigen::Index>(group.size());
  w.ha.resize(dim);
  w.ha_a0.resize(dim);
  w.group = group;
  for (Eigen::Index i = 0; i < dim; ++i) {
    const auto g = static_cast<size_t>(group[static_cast<size_t>(i)]);
    if (g >= kernels.size()) throw std::invalid_argument("MakeComponentWeights: bad group");
    w.ha[i] = std::pow(h, alphas[g]);
    w.ha_a0[i] = w.ha[i] * kernels[g]->a0;  // as the one-order (h^a * a_0) * f
  }
  for (const MethodKernels* k : kernels) w.start_correction.push_back(k->start_correction);
  return w;
}

std::unique_ptr<Stepper> MakeStepper(Method method, const FdeOptions& options,
                                     const ComponentWeights& weights) {
  return CheckedInfoOf(method).make(options, weights);
}

}  // namespace fotune::fde
