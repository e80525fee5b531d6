#include "tuning/nlopt_guard.h"

#include <fmt/format.h>

#include <cmath>
#include <exception>
#include <limits>
#include <stdexcept>

namespace fotune::tuning {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kWorst = 1e30;

// Shared by the objective and constraint callbacks of one OptimizeGuarded call.
struct GuardState {
  const ScalarFunction* objective = nullptr;
  const std::vector<ScalarFunction>* constraints = nullptr;
  bool maximize = true;
  double tol = 0.0;
  nlopt::opt* opt = nullptr;
  std::exception_ptr error;
  int evaluations = 0;
  // The constraint values at the last point seen.
  bool cached = false;
  std::vector<double> cache_x;
  std::vector<double> cache_c;
  // The best point so far.
  bool have_best = false;
  std::vector<double> best_x;
  double best_value = kNaN;
  double best_violation = 0.0;
  bool best_feasible = false;
};

struct ConstraintData {
  GuardState* state;
  size_t index;
};

void Fail(GuardState& s) {
  s.error = std::current_exception();
  s.opt->force_stop();
}

const std::vector<double>& ConstraintsAt(GuardState& s, const std::vector<double>& x) {
  if (!s.cached || s.cache_x != x) {
    s.cache_c.resize(s.constraints->size());
    for (size_t j = 0; j < s.constraints->size(); ++j) {
      const double c = (*s.constraints)[j](x);
      s.cache_c[j] = std::isfinite(c) ? c : kWorst;
    }
    s.cache_x = x;
    s.cached = true;
  }
  return s.cache_c;
}

// Whether (value, violation) beats the best so far: feasible first, then finite, then the
// objective (feasible) or the violation (infeasible).
bool Improves(const GuardState& s, double value, double violation, bool feasible) {
  if (!s.have_best) return true;
  if (feasible != s.best_feasible) return feasible;
  if (!feasible && violation != s.best_violation) return violation < s.best_violation;
  const bool finite = std::isfinite(value), best_finite = std::isfinite(s.best_value);
  if (finite != best_finite) return finite;
  if (!finite) return false;
  return s.maximize ? value > s.best_value : value < s.best_value;
}

void CheckNoGradient(const std::vector<double>& grad) {
  if (!grad.empty()) {
    throw std::invalid_argument(
        "OptimizeGuarded: the algorithm asked for a gradient; use a derivative-free one");
  }
}

double ObjectiveThunk(const std::vector<double>& x, std::vector<double>& grad, void* data) {
  GuardState& s = *static_cast<GuardState*>(data);
  const double worst = s.maximize ? -kWorst : kWorst;
  if (s.error) return worst;
  try {
    CheckNoGradient(grad);
    double violation = 0.0;
    bool feasible = true;
    if (!s.constraints->empty()) {
      for (double c : ConstraintsAt(s, x)) {
        violation = std::max(violation, c);
        feasible = feasible && c <= s.tol;
      }
    }
    const double f = (*s.objective)(x);
    ++s.evaluations;
    if (Improves(s, f, violation, feasible)) {
      s.have_best = true;
      s.best_x = x;
      s.best_value = f;
      s.best_violation = violation;
      s.best_feasible = feasible;
    }
    return std::isfinite(f) ? f : worst;
  } catch (...) {
    Fail(s);
    return worst;
  }
}

double ConstraintThunk(const std::vector<double>& x, std::vector<double>& grad, void* data) {
  const ConstraintData& d = *static_cast<ConstraintData*>(data);
  GuardState& s = *d.state;
  if (s.error) return kWorst;
  try {
    CheckNoGradient(grad);
    return ConstraintsAt(s, x)[d.index];
  } catch (...) {
    Fail(s);
    return kWorst;
  }
}

double Inert(const std::vector<double>&, std::vector<double>&, void*) { return 0.0; }

}  // namespace

nlopt::algorithm NloptAlgorithmFromName(const std::string& name) {
  const nlopt_algorithm a = nlopt_algorithm_from_string(name.c_str());
  if (static_cast<int>(a) < 0) throw std::invalid_argument("unknown NLopt algorithm " + name);
  return static_cast<nlopt::algorithm>(a);
}

std::string NloptResultName(nlopt::result r) {
  const char* s = nlopt_result_to_string(static_cast<nlopt_result>(r));
  return s ? s : fmt::format("{}", static_cast<int>(r));
}

GuardedResult OptimizeGuarded(nlopt::opt& opt, const ScalarFunction& objective, bool maximize,
                              std::vector<double> x0,
                              const std::vector<ScalarFunction>& constraints,
                              double constraint_tol) {
  const std::string name =
      nlopt_algorithm_to_string(static_cast<nlopt_algorithm>(opt.get_algorithm()));
  if (name.starts_with("LD_") || name.starts_with("GD_")) {
    throw std::invalid_argument("OptimizeGuarded: " + name +
                                " needs gradients; use a derivative-free algorithm");
  }
  GuardState state;
  state.objective = &objective;
  state.constraints = &constraints;
  state.maximize = maximize;
  state.tol = constraint_tol;
  state.opt = &opt;
  std::vector<ConstraintData> data(constraints.size());
  opt.remove_inequality_constraints();
  if (maximize) {
    opt.set_max_objective(ObjectiveThunk, &state);
  } else {
    opt.set_min_objective(ObjectiveThunk, &state);
  }
  for (size_t j = 0; j < constraints.size(); ++j) {
    data[j] = {&state, j};
    opt.add_inequality_constraint(ConstraintThunk, &data[j], constraint_tol);
  }
  // Leave opt without pointers into this frame, whatever happens.
  struct Detach {
    nlopt::opt& opt;
    ~Detach() {
      try {
        opt.remove_inequality_constraints();
        opt.set_min_objective(Inert, nullptr);
      } catch (...) {
      }
    }
  } detach{opt};

  GuardedResult out;
  std::vector<double> x = x0;
  double f = 0.0;
  try {
    out.result = opt.optimize(x, f);
  } catch (const nlopt::roundoff_limited&) {
    out.result = nlopt::ROUNDOFF_LIMITED;
  } catch (const nlopt::forced_stop&) {
    out.result = nlopt::FORCED_STOP;
  } catch (...) {
    if (state.error) std::rethrow_exception(state.error);
    throw;
  }
  if (state.error) std::rethrow_exception(state.error);
  out.evaluations = state.evaluations;
  if (state.have_best) {
    out.x = state.best_x;
    out.value = state.best_value;
    out.feasible = state.best_feasible;
    out.max_violation = state.best_violation;
  } else {
    out.x = std::move(x0);
    out.value = kNaN;
    out.feasible = constraints.empty();
  }
  return out;
}

}  // namespace fotune::tuning
