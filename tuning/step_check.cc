#include "tuning/step_check.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <optional>
#include <stdexcept>

#include "util/validation.h"

namespace fotune::tuning {

util::Problems StepCheckOptions::Validate() const {
  util::Problems out;
  if (!(std::isfinite(tolerance) && tolerance > 0)) {
    out.Add("step_check.tolerance",
            fmt::format("{} must be finite and > 0 (relative, 0.01 = 1%)", tolerance));
  }
  return out;
}

namespace {

double RelativeChange(double at_h, double at_h_half) {
  const double diff = std::abs(at_h - at_h_half);
  if (diff == 0) return 0.0;
  const double scale =
      at_h_half != 0 ? std::abs(at_h_half) : std::max(std::abs(at_h), std::abs(at_h_half));
  return diff / scale;
}

// The value of `name` in (name, value) pairs, or nullopt.
std::optional<double> Find(const std::vector<std::pair<std::string, double>>& pairs,
                           const std::string& name) {
  for (const auto& [key, value] : pairs) {
    if (key == name) return value;
  }
  return std::nullopt;
}

// c.metrics (judged) and c.reported from the two runs' objective values; c.resolved cleared when
// a judged change exceeds the tolerance.
void AddMetrics(const Objective& objective, const ObjectiveValue& v_h, const ObjectiveValue& v_half,
                StepCheck& c) {
  auto listed = [&c](const std::string& name) {
    return std::any_of(c.metrics.begin(), c.metrics.end(),
                       [&](const StepCheckMetric& m) { return m.name == name; });
  };
  auto add = [&](const std::string& name, double at_h, double at_h_half, bool judged) {
    StepCheckMetric m{name, at_h, at_h_half, RelativeChange(at_h, at_h_half)};
    if (judged && !(m.rel_change <= c.tolerance)) c.resolved = false;
    (judged ? c.metrics : c.reported).push_back(m);
  };
  for (size_t k = 0; k < v_h.parts.size() && k < v_half.parts.size(); ++k) {
    if (!listed(v_h.parts[k].first)) {
      add(v_h.parts[k].first, v_h.parts[k].second, v_half.parts[k].second, true);
    }
  }
  const auto& limits = objective.limits();
  for (size_t k = 0; k < limits.size(); ++k) {
    if (listed(limits[k].name) || k >= v_h.limit_values.size() || k >= v_half.limit_values.size()) {
      continue;
    }
    add(limits[k].name, v_h.limit_values[k], v_half.limit_values[k], true);
  }
  for (const char* effort : {"max_abs_u", "tv_u"}) {
    const auto a = Find(v_h.metrics, effort), b = Find(v_half.metrics, effort);
    if (a && b && !listed(effort)) add(effort, *a, *b, true);
  }
  for (const auto& [name, at_h] : v_h.metrics) {
    const auto at_half = Find(v_half.metrics, name);
    if (at_half && !listed(name)) add(name, at_h, *at_half, false);
  }
}

}  // namespace

StepCheck CheckStep(const TuningProblem& problem, const std::vector<double>& x,
                    const StepCheckOptions& options) {
  util::ThrowIfProblems(options.Validate());
  io::CaseSpec half_spec = problem.spec();
  half_spec.solver.step_s = problem.spec().solver.step_s / 2;
  const TuningProblem half(half_spec, problem.space(), problem.objective(), problem.constraints(),
                           problem.filter());
  const model::GainSet gains = problem.space().ToGains(x);
  TuningProblem::Workspace ws_h, ws_half;
  const model::SimulationResult run_h = problem.Simulate(gains, ws_h);
  const model::SimulationResult run_half = half.Simulate(gains, ws_half);
  const double T = problem.spec().solver.final_time_s;
  const ObjectiveValue v_h = problem.objective().Evaluate(run_h, T);
  const ObjectiveValue v_half = half.objective().Evaluate(run_half, T);

  StepCheck c;
  c.h = problem.spec().solver.step_s;
  c.h_half = half_spec.solver.step_s;
  c.tolerance = options.tolerance;
  c.resolved = !v_h.failed && !v_half.failed;
  if (v_h.failed) c.failure = "at h: " + v_h.failure;
  if (v_half.failed) c.failure += (c.failure.empty() ? "" : "; ") + ("at h/2: " + v_half.failure);
  AddMetrics(problem.objective(), v_h, v_half, c);
  const std::vector<double>&u_h = run_h.series.u, &u_half = run_half.series.u;
  const size_t common = std::min(u_h.size(), (u_half.size() + 1) / 2);
  double peak_diff = 0.0, peak_u = 0.0;
  for (size_t k = 0; k < common; ++k) {
    peak_diff = std::max(peak_diff, std::abs(u_h[k] - u_half[2 * k]));
    peak_u = std::max({peak_u, std::abs(u_h[k]), std::abs(u_half[2 * k])});
  }
  c.u_peak_rel_diff = peak_diff > 0 ? peak_diff / peak_u : 0.0;
  if (!(c.u_peak_rel_diff <= c.tolerance)) c.resolved = false;
  return c;
}

nlohmann::json StepCheck::ToJson() const {
  auto table = [](const std::vector<StepCheckMetric>& list) {
    nlohmann::json m = nlohmann::json::object();
    for (const auto& metric : list) {
      m[metric.name] = {metric.at_h, metric.at_h_half, metric.rel_change};
    }
    return m;
  };
  nlohmann::json j = {{"h", h},
                      {"h_half", h_half},
                      {"metrics", table(metrics)},
                      {"reported", table(reported)},
                      {"u_peak_rel_diff", u_peak_rel_diff},
                      {"tolerance", tolerance},
                      {"resolved", resolved}};
  if (!failure.empty()) j["failure"] = failure;
  return j;
}

std::string StepCheck::Summary() const {
  std::string largest = "no objective metric";
  double worst = -1;
  for (const auto& m : metrics) {
    if (m.rel_change > worst) {
      worst = m.rel_change;
      largest = fmt::format("{} changes by {:.3g}", m.name, m.rel_change);
    }
  }
  const std::string numbers =
      fmt::format("{}, u by {:.3g} of max|u| at the common points; tolerance {:g}", largest,
                  u_peak_rel_diff, tolerance);
  if (resolved) {
    return fmt::format("step check (h = {:g} against h/2 = {:g}): resolved: {}", h, h_half,
                       numbers);
  }
  return fmt::format(
      "STEP UNRESOLVED (h = {:g} against h/2 = {:g}): {}{}; these gains' numbers depend on the "
      "step: check them at a smaller case.step_s before use",
      h, h_half, numbers, failure.empty() ? "" : "; " + failure);
}

ResolvedChoice ChooseResolved(const TuningProblem& problem, const Evaluation& best,
                              const std::vector<Evaluation>& history,
                              const StepCheckOptions& options, int max_checks) {
  ResolvedChoice choice{best, CheckStep(problem, best.x, options), 1, 0};
  if (choice.check.resolved || !best.feasible || best.failed) return choice;
  std::vector<const Evaluation*> candidates;
  for (const Evaluation& e : history) {
    if (e.feasible && !e.failed && std::isfinite(e.cost)) candidates.push_back(&e);
  }
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const Evaluation* a, const Evaluation* b) { return a->cost < b->cost; });
  std::vector<const std::vector<double>*> seen = {&best.x};
  int rank = 0;
  for (const Evaluation* e : candidates) {
    if (choice.checked >= max_checks) break;
    if (std::any_of(seen.begin(), seen.end(), [&](const auto* x) { return *x == e->x; })) {
      continue;
    }
    seen.push_back(&e->x);
    ++rank;
    StepCheck check = CheckStep(problem, e->x, options);
    ++choice.checked;
    if (check.resolved) {
      choice.best = *e;
      choice.check = std::move(check);
      choice.rank = rank;
      break;
    }
  }
  return choice;
}

std::string VerdictWithStepCheck(const std::string& verdict, const StepCheck& check) {
  return check.resolved || verdict == "failed" ? verdict : verdict + ", step_unresolved";
}

}  // namespace fotune::tuning
