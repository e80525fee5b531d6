// One tuning run from a base gain set, as `fotune tune` and the Python module's fotune.tune do
// it: the start is the base gains' point of the space clamped into its bounds (and said so),
// evaluated first; then the optimiser; then the best resolved point (its step check at h/2: the
// optimum when it is resolved, else the best feasible evaluation that is, among at most
// kStepChecksPerTuning checks; ChooseResolved, step_check.h), its verdict, the exported gain file
// with provenance, the summary and the history. Front ends only load files, print and write
// what this returns.
//
//   TuningProblem problem(spec, space, objective, constraints);
//   std::unique_ptr<Optimizer> optimizer = MakeOptimizer("nlopt:LN_COBYLA", settings);
//   TuningRunOptions options;  options.case_file = "studies/cases/paper_chua.json";
//   TuningRun run = RunTuning(problem, *optimizer, base, options);
//   WriteFile("best_gains.json", run.best_gains.dump(2)); WriteFile("history.csv", HistoryCsv(..));
//
// Thread safety: RunTuning is reentrant (the problem and optimiser are const and thread-safe).
#pragma once

#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "sim/model/gains.h"
#include "tuning/optimizer.h"
#include "tuning/problem.h"
#include "tuning/space.h"
#include "tuning/step_check.h"

namespace fotune::tuning {

struct TuningRunOptions {
  std::string case_file;  // for the provenance block only ("" when the case came from memory)
  unsigned seed = 1;      // the optimiser's seed as recorded in provenance (OptimizerSettings)
  StepCheckOptions step_check;
  // The most threads the run uses (a robust objective's scenarios, Ceres' Jacobian columns),
  // in [0, util::kMaxThreads]; 0: all cores.
  int threads = 0;
};

struct TuningRun {
  // The base gains' coordinates outside the space, each clamped to its bound for the start.
  std::vector<Space::ClampedCoordinate> start_clamped;
  Evaluation start;  // evaluation 1: the (clamped) base point
  Evaluation best;   // the best resolved point (else the Tracker's best: best feasible, else
                     // least violating)
  OptimizerSummary optimizer;
  Verdict judged = Verdict::kUnconstrained;
  StepCheck step_check;  // of `best`
  // Step checks made to choose `best` (ChooseResolved: 1 when the optimum was resolved) and the
  // chosen point's rank among the candidates (0: the optimum itself).
  int step_checks = 0, resolved_rank = 0;
  double optimum_cost = 0.0;        // the Tracker's best cost (best.cost unless resolved_rank > 0)
  std::string verdict;              // VerdictWithStepCheck(VerdictName(judged), step_check)
  int evaluations = 0;              // the start and the optimiser's
  int failures = 0;                 // evaluations whose run failed
  std::vector<Evaluation> history;  // every evaluation, in order (the start first)
  // The conditions and limits failing at the best point, "name margin" ({:.3g}); empty when
  // feasible.
  std::vector<std::string> failing;
  nlohmann::json best_gains;  // the gain file of the best point with provenance (export.h)
  nlohmann::json summary;     // summary.json of `fotune tune`
};

// Runs the tuning described at the top. `on_start` (optional) is called once the start is
// evaluated, before the optimiser runs, with `start_clamped` and `start` filled (front ends print
// there). Throws std::invalid_argument when the optimiser cannot run the problem (CheckProblem)
// or the base gains do not fit the space, and whatever the problem's simulations throw
// (util::Cancelled when its cancel flag is set).
TuningRun RunTuning(const TuningProblem& problem, const Optimizer& optimizer,
                    const model::GainSet& base, const TuningRunOptions& options,
                    const std::function<void(const TuningRun&)>& on_start = {});

// The history of a tuning as a table: evaluation (1-based), cost, objective, feasible (0/1),
// failed (0/1), margin_<name> per chosen condition or limit, each space coordinate by label
// (natural units), then every metric of the table over the objective's window (NaN when the run
// failed). The columns of history.csv.
struct HistoryTable {
  std::vector<std::string> columns;
  std::vector<std::vector<double>> rows;
};
HistoryTable MakeHistoryTable(const TuningProblem& problem, const std::vector<Evaluation>& history);
// history.csv's text: the header, then one line per row; counts and flags as integers, margins
// with 10 significant digits, everything else with 17 (reads back to the same double).
std::string HistoryCsv(const HistoryTable& table);

}  // namespace fotune::tuning
