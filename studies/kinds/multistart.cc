// The multistart kind: every trial is one tuning (NLopt or Ceres, optimizers[i % k]) from a
// random start drawn with the trial's seed (trial 0 from the base gains with base_start); the
// summary is the best feasible trial, the spread
// of the feasible trials' costs with the infeasible trials counted (and spread) apart, and
// best_gains.json the best trial's gain set.
#include <fmt/format.h>
#include <fmt/ranges.h>

#include <cmath>
#include <random>
#include <stdexcept>

#include "studies/kinds/kind.h"
#include "studies/kinds/stats.h"
#include "tuning/export.h"
#include "tuning/feasibility.h"
#include "tuning/optimizer.h"
#include "tuning/step_check.h"
#include "util/atomic_file.h"

namespace fotune::studies {

namespace fs = std::filesystem;
using nlohmann::json;

LoadedStudy LoadMultistart(const StudyInputs& c, const io::JsonReader& in) {
  if (!c.space) throw std::invalid_argument("study.space: is required for kind multistart");
  const io::JsonReader m(in.Raw("multistart"), in.PathOf("multistart"));
  const int starts = m.Integer("starts", 8, 1, 100000);
  std::vector<std::string> optimizers = {"nlopt:LN_COBYLA"};
  if (m.Has("optimizers")) {
    const json& o = m.Raw("optimizers");
    if (!o.is_array() || o.empty()) {
      throw std::invalid_argument(
          fmt::format("{}: must be a non-empty array", m.PathOf("optimizers")));
    }
    optimizers.clear();
    for (size_t k = 0; k < o.size(); ++k) {
      const std::string path = fmt::format("{}[{}]", m.PathOf("optimizers"), k);
      if (!o[k].is_string()) throw std::invalid_argument(path + ": must be a string");
      const std::string name = o[k].get<std::string>();
      if (const std::string problem = tuning::OptimizerNameProblem(name); !problem.empty()) {
        throw std::invalid_argument(fmt::format("{}: {}", path, problem));
      }
      optimizers.push_back(name);
    }
  }
  const int max_evals = m.Integer("max_evals", 100, 1, 10000000);
  const bool base_start = m.Boolean("base_start", false);
  tuning::ConstraintOptions constraints;
  const std::string conditions = m.String("conditions", "none");
  if (conditions != "none")
    constraints.conditions = tuning::ParseConditionList(conditions, c.spec().order());
  constraints.mode =
      tuning::ConstraintModeFromName(m.Choice("constraint_mode", {"hard", "penalty"}, "hard"));
  m.Finish();
  auto problem = std::make_shared<tuning::TuningProblem>(MakeProblem(c, c.spec(), constraints));
  // Every optimiser can run this problem (hard constraints, a least-squares objective), checked
  // before any trial. Trials run in parallel already: Ceres' Jacobian uses one thread.
  tuning::OptimizerSettings settings;
  settings.max_evaluations = max_evals;
  settings.threads = 1;
  for (size_t k = 0; k < optimizers.size(); ++k) {
    try {
      tuning::MakeOptimizer(optimizers[k], settings)->CheckProblem(*problem);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(fmt::format("{}[{}]: {}", m.PathOf("optimizers"), k, e.what()));
    }
  }

  LoadedStudy s;
  s.study.trial_count = starts;
  s.study.run = [problem, optimizers, settings, base_start](const TrialContext& t) {
    const tuning::Space& space = problem->space();
    std::mt19937_64 rng(t.seed);
    std::vector<double> x0;
    const auto lo = space.LowerBounds(), hi = space.UpperBounds();
    for (size_t k = 0; k < lo.size(); ++k) {
      x0.push_back(std::uniform_real_distribution<double>(lo[k], hi[k])(rng));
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
    json parts = json::object();
    for (const auto& [k, v] : best.parts) parts[k] = v;
    json result{{"optimizer", optimizer},
                {"start_cost", start.cost},
                {"cost", best.cost},
                {"objective", best.objective},
                {"feasible", best.feasible},
                {"evaluations", tracker.count()},
                {"parts", parts},
                {"margins", MarginsJson(best.margins)},
                {"x", best.x},
                {"parameters", space.PointToJson(best.x)}};
    if (best.scenarios > 0) {  // a robust objective: the best point's scenario outcome
      result["yield"] = best.yield;
      result["failed_scenarios"] = best.failed_scenarios;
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
    if (best >= 0) out["best"] = trials[static_cast<size_t>(best)]->result;
    return out;
  };
  s.write_outputs = [problem, case_file = c.case_file](const fs::path& out, const json& summary,
                                                       const TrialRecords&) {
    std::vector<std::string> files;
    const json& result = summary["result"];
    if (!result.contains("best") || result["best"].is_null()) return files;
    tuning::TuningProblem::Workspace ws;
    const tuning::Evaluation best =
        problem->Evaluate(result["best"]["x"].get<std::vector<double>>(), ws);
    const tuning::StepCheck step_check = tuning::CheckStep(*problem, best.x);
    tuning::Provenance p{case_file,
                         "multistart: " + result["best"]["optimizer"].get<std::string>(),
                         json::object(),
                         result["best"]["evaluations"].get<int>(),
                         0.0,
                         0,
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
    AddTrialsHistogram(out, "cost", f);
    return f;
  };
  return s;
}

}  // namespace fotune::studies
