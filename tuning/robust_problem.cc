// TuningProblem's robust evaluation (robust.h): every scenario in parallel into its own slot,
// then the aggregation, serially in scenario order.
#include <oneapi/tbb/blocked_range.h>
#include <oneapi/tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

#include "sim/model/batch_plan.h"
#include "tuning/problem.h"

namespace fotune::tuning {

namespace {

// What the aggregation needs of one scenario's run.
struct ScenarioOutcome {
  ObjectiveValue value;
  double pass_margin = 0.0;
  long rhs_evals = 0;
};

// `value` if finite and the run did not fail, else the scenario's divergence cost.
double Counted(double value, const ObjectiveValue& v, double failed_cost) {
  return !v.failed && std::isfinite(value) ? value : failed_cost;
}

// The passed scenarios and the yield surrogate's sum; e's rhs_evals, failed_scenarios,
// violated_draws and first failure. Serial, in scenario order.
struct Tally {
  int passed = 0;
  double surrogate = 0.0;
};
Tally TallyScenarios(const std::vector<ScenarioOutcome>& outcomes, const RobustSpec& robust,
                     Evaluation& e) {
  Tally t;
  e.failed_scenarios = 0;
  e.violated_draws = 0;
  const size_t first_draw = robust.include_nominal ? 1 : 0;
  for (size_t s = 0; s < outcomes.size(); ++s) {
    const ScenarioOutcome& o = outcomes[s];
    e.rhs_evals += o.rhs_evals;
    const bool pass = !o.value.failed && o.pass_margin >= 0;
    if (o.value.failed) {
      ++e.failed_scenarios;
      if (e.failure.empty()) e.failure = o.value.failure;
    }
    if (pass) ++t.passed;
    if (!pass && s >= first_draw) ++e.violated_draws;
    t.surrogate += YieldSurrogate(o.pass_margin, robust.yield_temperature);
  }
  return t;
}

}  // namespace

void TuningProblem::EvaluateRobust(const model::GainSet& gains, Workspace& workspace,
                                   Evaluation& e) const {
  const RobustSpec& robust = *objective_.robust();
  const size_t count = scenarios_.size();
  if (workspace.scenarios_owner != this || workspace.scenarios.size() != count) {
    workspace.scenarios.clear();
    workspace.scenarios.resize(count);
    workspace.scenarios_owner = this;
  }
  const double T = spec_.solver.final_time_s;
  std::vector<ScenarioOutcome> outcomes(count);
  auto score = [&](size_t s, const model::SimulationResult& run) {
    ScenarioOutcome& out = outcomes[s];
    out.value = objective_.Evaluate(run, T);
    out.rhs_evals = run.solve.rhs_evaluations;
    out.pass_margin = out.value.failed ? -INFINITY : PassMargin(robust.pass, out.value.metrics);
  };
  // The work: batches of scenarios (robust "simulation": "batch", model::PlanBatches' rule,
  // kRobustBatchLanes to a pass and at least kRobustBatchMinLanes) and single scenarios; a
  // lane's result does not depend on its batch, so neither do the sums below.
  std::vector<std::vector<size_t>> batches;
  std::vector<size_t> singles;
  if (robust.simulation == RobustSimulation::kBatch) {
    std::vector<const model::ClosedLoop*> loops;
    std::vector<fde::FdeOptions> solver;
    for (size_t s = 0; s < count; ++s) {
      loops.push_back(&PrepareLoop(scenarios_[s], gains, workspace.scenarios[s]));
      solver.push_back(scenarios_[s].solver);
    }
    model::BatchPlan plan =
        model::PlanBatches(loops, solver, kRobustBatchLanes, kRobustBatchMinLanes);
    batches = std::move(plan.passes);
    singles = std::move(plan.singles);
  } else {
    for (size_t s = 0; s < count; ++s) singles.push_back(s);
  }
  if (workspace.batches.size() < batches.size()) workspace.batches.resize(batches.size());
  for (auto& b : workspace.batches) {
    if (!b) b = std::make_unique<model::BatchSimulator>();
  }
  const size_t items = batches.size() + singles.size();
  tbb::parallel_for(tbb::blocked_range<size_t>(0, items), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t item = r.begin(); item != r.end(); ++item) {
      if (item < batches.size()) {
        const std::vector<size_t>& batch = batches[item];
        std::vector<const model::ClosedLoop*> loops;
        std::vector<Eigen::VectorXd> x0;
        for (const size_t s : batch) {
          loops.push_back(workspace.scenarios[s].loop.get());
          x0.push_back(scenarios_[s].x0);
        }
        model::SimulationOptions options;
        options.record_trace = false;
        options.cancel = cancel_;
        const std::vector<model::SimulationResult> runs =
            workspace.batches[item]->Simulate(loops, x0, scenarios_[batch[0]].solver, options);
        for (size_t k = 0; k < batch.size(); ++k) score(batch[k], runs[k]);
      } else {
        const size_t s = singles[item - batches.size()];
        score(s, SimulateCase(scenarios_[s], gains, workspace.scenarios[s], false));
      }
    }
  });
  e.batched_scenarios = static_cast<int>(count - singles.size());

  // Serial, in scenario order: the same sums at any thread count.
  const Tally tally = TallyScenarios(outcomes, robust, e);
  const int passed = tally.passed;
  const double surrogate = tally.surrogate;
  const double S = static_cast<double>(count);
  e.scenarios = static_cast<int>(count);
  e.yield = passed / S;
  e.failed = e.failed_scenarios == e.scenarios;
  if (!e.failed) e.failure.clear();
  if (e.failed_scenarios > 0 && !e.failed) {
    e.failure =
        std::to_string(e.failed_scenarios) + " of " + std::to_string(count) + " scenarios failed";
  }

  const Aggregate metric_aggregate = robust.MetricAggregate();
  std::vector<double> values(count);
  const auto aggregate_metric = [&](size_t index, const Aggregate& a) {
    for (size_t s = 0; s < count; ++s) {
      const ObjectiveValue& v = outcomes[s].value;
      values[s] = Counted(v.metrics[index].second, v, v.cost);
    }
    return a.Of(values);
  };
  const auto& metric_names = outcomes.front().value.metrics;
  e.metrics.clear();
  for (size_t k = 0; k < metric_names.size(); ++k) {
    e.metrics.emplace_back(metric_names[k].first, aggregate_metric(k, metric_aggregate));
  }
  double weighted = 0.0;
  e.parts.clear();
  for (const ObjectiveTerm& term : objective_.terms()) {
    double value = 0.0;
    for (const auto& [name, v] : e.metrics) {
      if (name == term.metric) value = v;
    }
    e.parts.emplace_back(term.metric, value);
    weighted += term.weight * value;
  }
  if (robust.aggregate.kind == AggregateKind::kYield) {
    e.objective = 1.0 - surrogate / S + robust.tie_break * weighted;
  } else {
    e.objective = weighted;
  }
  const auto& limits = objective_.limits();
  for (size_t l = 0; l < limits.size(); ++l) {
    for (size_t s = 0; s < count; ++s) {
      const ObjectiveValue& v = outcomes[s].value;
      values[s] = Counted(v.limit_values[l], v, v.cost);
    }
    const double value = limits[l].aggregate.value_or(metric_aggregate).Of(values);
    e.margins.emplace_back(limits[l].name, (limits[l].bound - value) / limits[l].bound);
  }
}

}  // namespace fotune::tuning
