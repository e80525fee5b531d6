#include "tuning/tuning_run.h"

#include <fmt/format.h>
#include <oneapi/tbb/global_control.h>

#include <cmath>
#include <optional>

#include "sim/model/metrics.h"
#include "tuning/export.h"
#include "tuning/feasibility.h"

namespace fotune::tuning {

TuningRun RunTuning(const TuningProblem& problem, const Optimizer& optimizer,
                    const model::GainSet& base, const TuningRunOptions& options,
                    const std::function<void(const TuningRun&)>& on_start) {
  optimizer.CheckProblem(problem);
  if (const util::Problems p = options.step_check.Validate(); !p.empty()) {
    throw std::invalid_argument("step_check: " + p.OneLine());
  }
  util::Problems threads;
  util::CheckThreads(threads, "threads", options.threads);
  util::ThrowIfProblems(threads);
  std::optional<oneapi::tbb::global_control> cap;
  if (options.threads > 0) {
    cap.emplace(oneapi::tbb::global_control::max_allowed_parallelism,
                static_cast<size_t>(options.threads));
  }
  const Space& space = problem.space();
  TuningRun run;
  const std::vector<double> base_point = space.FromGains(base);
  const std::vector<double> x0 = space.Clamp(base_point);
  run.start_clamped = space.ClampedCoordinates(base_point);
  Tracker tracker;
  TuningProblem::Workspace workspace;
  run.start = problem.Evaluate(x0, workspace);
  tracker.Record(run.start);
  if (on_start) on_start(run);

  run.optimizer = optimizer.Run(problem, x0, tracker);
  tracker.Best(run.best);
  run.evaluations = tracker.count();
  run.failures = tracker.failures();
  run.history = tracker.History();
  // The best point is the best resolved one (step_check.h): an unresolved optimum's numbers
  // belong to the step.
  run.optimum_cost = run.best.cost;
  ResolvedChoice choice = ChooseResolved(problem, run.best, run.history, options.step_check);
  run.best = std::move(choice.best);
  run.step_check = std::move(choice.check);
  run.step_checks = choice.checked;
  run.resolved_rank = choice.rank;
  run.judged = JudgeTuning(problem, run.best);
  run.verdict = VerdictWithStepCheck(VerdictName(run.judged), run.step_check);

  const Provenance provenance{
      options.case_file, optimizer.name(),          optimizer.SettingsJson(),
      run.evaluations,   run.optimizer.wall_time_s, options.seed,
      run.verdict,       run.step_check.ToJson()};
  run.best_gains = BestGainsJson(problem, run.best, provenance);
  if (run.step_checks > 1) {
    run.best_gains["provenance"]["step_check"]["selection"] = {{"checked", run.step_checks},
                                                               {"rank", run.resolved_rank}};
  }
  if (!run.start_clamped.empty()) {
    nlohmann::json clamped = nlohmann::json::array();
    for (const Space::ClampedCoordinate& c : run.start_clamped) {
      clamped.push_back({{"coordinate", c.label}, {"given", c.given}, {"used", c.used}});
    }
    run.best_gains["provenance"]["start_clamped"] = clamped;
  }
  const double start_cost = run.start.cost, best_cost = run.best.cost;
  run.summary = {{"case", problem.spec().name},
                 {"optimizer", optimizer.name()},
                 {"termination", run.optimizer.termination},
                 {"verdict", run.verdict},
                 {"start_cost", start_cost},
                 {"best_cost", best_cost},
                 {"best_objective", run.best.objective},
                 {"improvement", start_cost > 0 ? 1.0 - best_cost / start_cost : 0.0},
                 {"evaluations", run.evaluations},
                 {"failed_evaluations", run.failures},
                 {"wall_time_s", run.optimizer.wall_time_s},
                 {"brief", run.optimizer.brief},
                 {"report", run.optimizer.full},
                 {"provenance", run.best_gains["provenance"]}};
  for (size_t k = 0; k < run.best.margins.size(); ++k) {
    const auto& [name, margin] = run.best.margins[k];
    if (!run.best.Holds(k)) run.failing.push_back(fmt::format("{} {:.3g}", name, margin));
  }
  run.summary["failing_constraints"] = run.failing;
  const std::vector<std::string>& conditions = problem.constraints().conditions;
  if (!conditions.empty()) {
    run.summary["proved_infeasible"] = ProvablyInfeasible(conditions, problem.spec().order());
  }
  return run;
}

HistoryTable MakeHistoryTable(const TuningProblem& problem,
                              const std::vector<Evaluation>& history) {
  HistoryTable table;
  table.columns = {"evaluation", "cost", "objective", "feasible", "failed"};
  if (!history.empty()) {
    for (const auto& [name, v] : history.front().margins) table.columns.push_back("margin_" + name);
  }
  for (const auto& c : problem.space().coordinates()) table.columns.push_back(c.label);
  const std::vector<std::string> metrics = model::MetricNames();
  for (const auto& name : metrics) table.columns.push_back(name);
  for (size_t k = 0; k < history.size(); ++k) {
    const Evaluation& e = history[k];
    std::vector<double> row = {static_cast<double>(k + 1), e.cost, e.objective,
                               e.feasible ? 1.0 : 0.0, e.failed ? 1.0 : 0.0};
    for (const auto& [name, v] : e.margins) row.push_back(v);
    for (double v : problem.space().NaturalValues(e.x)) row.push_back(v);
    for (size_t i = 0; i < metrics.size(); ++i) {
      const bool known = i < e.metrics.size() && e.metrics[i].first == metrics[i] && !e.failed;
      row.push_back(known ? e.metrics[i].second : NAN);
    }
    table.rows.push_back(std::move(row));
  }
  return table;
}

std::string HistoryCsv(const HistoryTable& table) {
  std::string out;
  for (size_t c = 0; c < table.columns.size(); ++c) {
    out += (c == 0 ? "" : ",") + table.columns[c];
  }
  out += "\n";
  for (const std::vector<double>& row : table.rows) {
    for (size_t c = 0; c < row.size(); ++c) {
      const std::string& name = table.columns[c];
      if (c > 0) out += ",";
      if (c == 0 || c == 3 || c == 4) {  // evaluation, feasible, failed
        out += fmt::format("{}", static_cast<long>(row[c]));
      } else if (name.starts_with("margin_")) {
        out += fmt::format("{:.10g}", row[c]);
      } else {
        out += fmt::format("{:.17g}", row[c]);
      }
    }
    out += "\n";
  }
  return out;
}

}  // namespace fotune::tuning
