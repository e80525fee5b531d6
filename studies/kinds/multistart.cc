// The multistart kind: every trial is one tuning (NLopt, Ceres or pagmo, optimizers[i % k]) from a
// random start drawn with the trial's seed (trial 0 from the base gains with base_start); the
// summary is the best feasible trial, the spread
// of the feasible trials' costs with the infeasible trials counted (and spread) apart, and
// best_gains.json the best trial's gain set. A trial records its best point's cost, the
// objective's parts, the margins and, with a nominal objective, every metric over the
// objective's window (what the report shows of it: multistart_report.cc).
#include <fmt/format.h>
#include <fmt/ranges.h>

#include <cmath>
#include <random>
#include <stdexcept>

#include "studies/kinds/kind.h"
#include "studies/kinds/optimizer_settings.h"
#include "studies/kinds/stats.h"
#include "tuning/export.h"
#include "tuning/feasibility.h"
#include "tuning/optimizer.h"
#include "tuning/step_check.h"
#include "util/atomic_file.h"

namespace fotune::studies {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// The section's "optimizers" (default: COBYLA alone), each name checked.
std::vector<std::string> ReadOptimizers(const io::JsonReader& m) {
  if (!m.Has("optimizers")) return {"nlopt:LN_COBYLA"};
  const json& o = m.Raw("optimizers");
  if (!o.is_array() || o.empty()) {
    throw std::invalid_argument(
        fmt::format("{}: must be a non-empty array", m.PathOf("optimizers")));
  }
  std::vector<std::string> optimizers;
  for (size_t k = 0; k < o.size(); ++k) {
    const std::string path = fmt::format("{}[{}]", m.PathOf("optimizers"), k);
    if (!o[k].is_string()) throw std::invalid_argument(path + ": must be a string");
    const std::string name = o[k].get<std::string>();
    if (const std::string problem = tuning::OptimizerNameProblem(name); !problem.empty()) {
      throw std::invalid_argument(fmt::format("{}: {}", path, problem));
    }
    optimizers.push_back(name);
  }
  return optimizers;
}

// {"name": value, ...} in the given order.
json NamedJson(const std::vector<std::pair<std::string, double>>& values) {
  json j = json::object();
  for (const auto& [k, v] : values) j[k] = v;
  return j;
}

// convergence.csv: every trial's evaluations, a blank line between trials. A history entry
// that is not a [cost, feasible] pair (a hand-edited journal) is std::invalid_argument.
std::string ConvergenceCsv(const fs::path& out, const TrialRecords& trials) {
  std::string csv = "trial,evaluation,cost,feasible\n";
  for (const auto& t : trials) {
    if (!t || !t->ok || !t->result.contains("history")) continue;
    int k = 0;
    for (const json& e : t->result["history"]) {
      if (!e.is_array() || e.size() != 2) {
        throw std::invalid_argument(
            fmt::format("{}: trial {}: result.history: must hold [cost, feasible] pairs, got {}",
                        (out / "trials.jsonl").string(), t->trial, e.dump()));
      }
      csv += fmt::format("{},{},{:.17g},{}\n", t->trial, ++k, e[0].get<double>(),
                         e[1].get<bool>() ? 1 : 0);
    }
    csv += "\n";
  }
  return csv;
}

}  // namespace

LoadedStudy LoadMultistart(const StudyInputs& c, const io::JsonReader& in) {
  if (!c.space) throw std::invalid_argument("study.space: is required for kind multistart");
  const io::JsonReader m(in.Raw("multistart"), in.PathOf("multistart"));
  const int starts = m.Integer("starts", 8, 1, 100000);
  const std::vector<std::string> optimizers = ReadOptimizers(m);
  tuning::OptimizerSettings settings;
  settings.max_evaluations = m.Integer("max_evals", 100, 1, 10000000);
  // Starts uniform in the box shrunk by start_spread around the base point (optimiser
  // coordinates): 1 is the whole box.
  const double spread = m.Number("start_spread", 1.0);
  if (!(spread > 0 && spread <= 1)) {
    throw std::invalid_argument(
        fmt::format("{}: must be in (0, 1] (1: the whole box)", m.PathOf("start_spread")));
  }
  const bool base_start = m.Boolean("base_start", false);
  tuning::ConstraintOptions constraints;
  const std::string conditions = m.String("conditions", "none");
  if (conditions != "none")
    constraints.conditions = tuning::ParseConditionList(conditions, c.spec().order());
  constraints.mode =
      tuning::ConstraintModeFromName(m.Choice("constraint_mode", {"hard", "penalty"}, "hard"));
  settings.threads = 1;
  ReadOptimizerSettings(m, optimizers, m.PathOf("optimizers"), settings);
  m.Finish();
  auto problem = std::make_shared<tuning::TuningProblem>(MakeProblem(c, c.spec(), constraints));
  // Every optimiser can run this problem (hard constraints, a least-squares objective), checked
  // before any trial. Trials run in parallel already: Ceres' Jacobian uses one thread.
  for (size_t k = 0; k < optimizers.size(); ++k) {
    try {
      tuning::MakeOptimizer(optimizers[k], settings)->CheckProblem(*problem);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(fmt::format("{}[{}]: {}", m.PathOf("optimizers"), k, e.what()));
    }
  }

  LoadedStudy s;
  s.study.trial_count = starts;
  const std::vector<double> base = c.space->Clamp(c.space->FromGains(c.gains));
  s.study.run = [problem, optimizers, settings, spread, base, base_start](const TrialContext& t) {
    const tuning::Space& space = problem->space();
    std::mt19937_64 rng(t.seed);
    std::vector<double> x0;
    const auto lo = space.LowerBounds(), hi = space.UpperBounds();
    for (size_t k = 0; k < lo.size(); ++k) {
      if (spread == 1.0) {  // the whole box (bit for bit the draws before start_spread existed)
        x0.push_back(std::uniform_real_distribution<double>(lo[k], hi[k])(rng));
      } else {
        const double a = base[k] - spread * (base[k] - lo[k]);
        const double b = base[k] + spread * (hi[k] - base[k]);
        x0.push_back(std::uniform_real_distribution<double>(a, b)(rng));
      }
    }
    if (base_start && t.index == 0) x0 = space.Clamp(space.FromGains(space.base()));
    const std::string optimizer = optimizers[static_cast<size_t>(t.index) % optimizers.size()];
    tuning::Tracker tracker;
    tuning::TuningProblem::Workspace ws;
    const tuning::Evaluation start = problem->Evaluate(x0, ws);
    tracker.Record(start);
    tuning::OptimizerSettings trial_settings = settings;
    trial_settings.seed = static_cast<unsigned>(t.seed);  // NLopt's; Ceres takes none
    tuning::MakeOptimizer(optimizer, trial_settings)->Run(*problem, x0, tracker);
    tuning::Evaluation best;
    tracker.Best(best);
    // Every evaluation's cost and feasibility, in order (the start first): convergence.csv.
    json history = json::array();
    for (const tuning::Evaluation& e : tracker.History()) history.push_back({e.cost, e.feasible});
    json result{{"optimizer", optimizer},
                {"start_cost", start.cost},
                {"cost", best.cost},
                {"objective", best.objective},
                {"feasible", best.feasible},
                {"evaluations", tracker.count()},
                {"parts", NamedJson(best.parts)},
                {"margins", MarginsJson(best.margins)},
                {"x", best.x},
                {"parameters", space.PointToJson(best.x)},
                {"history", history}};
    if (best.scenarios > 0) {  // a robust objective: the best point's scenario outcome
      result["yield"] = best.yield;
      result["failed_scenarios"] = best.failed_scenarios;
    } else {  // a nominal one: the best point's metrics over the objective's window (the report's)
      result["metrics"] = NamedJson(best.metrics);
    }
    return result;
  };
  // Feasible and infeasible trials apart: one infeasible trial (a huge penalised or diverged
  // cost) would otherwise dominate the mean and the upper quantiles of the feasible ones.
  s.study.summarize = [](const TrialRecords& trials) {
    std::vector<double> feasible_costs, infeasible_costs;
    int best = -1;
    double best_cost = INFINITY;
    for (const auto& t : trials) {
      if (!t || !t->ok) continue;
      const double cost = t->result["cost"].get<double>();
      if (!t->result["feasible"].get<bool>()) {
        infeasible_costs.push_back(cost);
        continue;
      }
      feasible_costs.push_back(cost);
      if (cost < best_cost) {
        best_cost = cost;
        best = t->trial;
      }
    }
    json out = {{"feasible_trials", feasible_costs.size()},
                {"infeasible_trials", infeasible_costs.size()},
                {"cost_of_feasible_trials", Spread(feasible_costs)},
                {"cost_of_infeasible_trials", Spread(infeasible_costs)}};
    out["best_trial"] = best >= 0 ? json(best) : json(nullptr);
    if (best >= 0) {
      out["best"] = trials[static_cast<size_t>(best)]->result;
      out["best"].erase("history");  // convergence.csv holds it
    }
    return out;
  };
  s.write_outputs = [problem, settings, case_file = c.case_file](
                        const fs::path& out, const json& summary, const TrialRecords& trials,
                        const json&) {
    std::vector<std::string> files;
    util::WriteFileAtomically(out / "convergence.csv", ConvergenceCsv(out, trials));
    files.push_back((out / "convergence.csv").string());
    const json& result = summary["result"];
    if (!result.contains("best") || result["best"].is_null()) return files;
    tuning::TuningProblem::Workspace ws;
    const tuning::Evaluation best =
        problem->Evaluate(result["best"]["x"].get<std::vector<double>>(), ws);
    const tuning::StepCheck step_check = tuning::CheckStep(*problem, best.x);
    // The best trial's own optimiser settings and seed (as its run had them) and its wall time.
    const TrialRecord& trial = *trials[result["best_trial"].get<size_t>()];
    const std::string optimizer = result["best"]["optimizer"].get<std::string>();
    tuning::OptimizerSettings trial_settings = settings;
    trial_settings.seed = static_cast<unsigned>(trial.seed);
    tuning::Provenance p{case_file,
                         "multistart: " + optimizer,
                         tuning::MakeOptimizer(optimizer, trial_settings)->SettingsJson(),
                         result["best"]["evaluations"].get<int>(),
                         trial.time_s,
                         trial_settings.seed,
                         tuning::VerdictWithStepCheck(
                             tuning::VerdictName(tuning::JudgeTuning(*problem, best)), step_check),
                         step_check.ToJson()};
    const json gains = tuning::BestGainsJson(*problem, best, p);
    util::WriteFileAtomically(out / "best_gains.json", gains.dump(2) + "\n");
    files.push_back((out / "best_gains.json").string());
    return files;
  };
  s.summary_lines = [](const json& result) {
    std::vector<std::string> lines;
    const int feasible = result.value("feasible_trials", 0);
    const int total = feasible + result.value("infeasible_trials", 0);
    if (result.contains("best_trial") && !result["best_trial"].is_null()) {
      const json& c = result["cost_of_feasible_trials"];
      lines.push_back(fmt::format(
          "best trial {} ({}): cost {:.6g}; {} feasible of {} trials, their costs: median {:.6g}, "
          "min {:.6g}, max {:.6g}",
          result["best_trial"].get<int>(), result["best"]["optimizer"].get<std::string>(),
          result["best"]["cost"].get<double>(), feasible, total, c["median"].get<double>(),
          c["min"].get<double>(), c["max"].get<double>()));
    } else {
      lines.push_back(fmt::format("0 feasible of {} trials", total));
    }
    return lines;
  };
  s.outcome_failure = [](const json& result) {
    return result.contains("best_trial") && !result["best_trial"].is_null()
               ? std::string()
               : std::string(
                     "no trial is feasible (every one diverged or violates a hard "
                     "constraint): no best_gains.json was written");
  };
  s.figures = [](const fs::path& out, const json&) {
    GnuplotFigures f{kStudyPlotPreamble, {}};
    AddTrialsHistogram(out, "cost", f, /*log_x=*/true, /*split_by=*/"feasible");
    if (fs::exists(out / "convergence.csv")) {
      AddConvergenceFigure({"convergence.csv", 2, 3, 4, "Convergence of every trial"}, f);
    }
    return f;
  };
  return s;
}

}  // namespace fotune::studies
