#include "cli/tune_command.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <map>

#include "cli/output.h"
#include "cli/plots.h"
#include "sim/io/case_file.h"
#include "sim/io/gain_file.h"
#include "sim/model/metrics.h"
#include "studies/kinds/gnuplot_script.h"
#include "tuning/export.h"
#include "tuning/feasibility.h"
#include "tuning/optimizer.h"
#include "tuning/problem.h"
#include "tuning/step_check.h"
#include "tuning/tuning_run.h"
#include "util/validation.h"

namespace fotune::cli {

namespace {

// Defaults are the library's (OptimizerSettings, ConstraintOptions), not restated here.
struct TuneArgs {
  static inline const tuning::OptimizerSettings kSettings{};
  static inline const tuning::ConstraintOptions kConstraints{};
  static inline const tuning::StepCheckOptions kStepCheck{};
  std::string case_file, gains_file, space_file, objective_file, optimizer = "nlopt:LN_COBYLA";
  std::string conditions = "none", constraint_mode = tuning::ConstraintModeName(kConstraints.mode),
              filter = model::FilterKindName(model::FilterKind::kNonlinear), out_dir;
  std::string local = kSettings.local_algorithm;
  int max_evals = kSettings.max_evaluations, threads = kSettings.threads;
  int population = kSettings.population, generations = kSettings.generations;
  std::vector<std::string> algorithm_options;  // NAME=VALUE
  double max_time_s = kSettings.max_time_s, final_time_s = 0,
         penalty_weight = kConstraints.penalty_weight, step_check_tol = kStepCheck.tolerance;
  unsigned seed = kSettings.seed;
  bool force = false, plot = true;
  CLI::Option* T = nullptr;
  CLI::Option* penalty_weight_option = nullptr;
  // Flags of optimiser settings by OptimizerSettings field: refused when given to a backend
  // that does not use them.
  std::map<std::string, CLI::Option*> flags;
};

// The column of `name` in a trace header, 1-based (0: none).
int TraceColumn(const model::SimulationResult& run, const std::string& name) {
  for (size_t c = 0; c < run.trace_columns.size(); ++c) {
    if (run.trace_columns[c] == name) return static_cast<int>(c) + 1;
  }
  return 0;
}

// overlay.csv (t, S1 and u of the base gains and of the best point, every 0.01 s; nan where a
// run ended early) and the figures convergence.png (from history.csv) and overlay.png, drawn
// with gnuplot in `out` (plots.gp). Throws when a figure cannot be drawn (DrawFiguresOrWarn).
std::vector<std::string> PlotTuning(const std::filesystem::path& out,
                                    const tuning::TuningProblem& problem,
                                    const model::GainSet& base, const tuning::Evaluation& best,
                                    const std::string& optimizer) {
  tuning::TuningProblem::Workspace workspace;
  const model::SimulationResult before = problem.Simulate(base, workspace, true);
  const model::SimulationResult after =
      problem.Simulate(problem.space().ToGains(best.x), workspace, true);
  const std::array<const model::SimulationResult*, 2> runs = {&before, &after};
  WriteFileAtomically(out / "overlay.csv", [&](std::ostream& o) {
    o << "t,S1_base,u_base,S1_tuned,u_tuned\n";
    const size_t rows = std::max(before.trace.size(), after.trace.size());
    for (size_t k = 0; k < rows; ++k) {
      const auto& longer = k < before.trace.size() ? before.trace[k] : after.trace[k];
      o << fmt::format("{}", longer[0]);  // shortest round trip, as trace.csv
      for (const model::SimulationResult* run : runs) {
        for (const char* column : {"S1", "u"}) {
          const int c = TraceColumn(*run, column);
          const bool have = c > 0 && k < run->trace.size();
          o << (have ? fmt::format(",{}", run->trace[k][static_cast<size_t>(c - 1)]) : ",nan");
        }
      }
      o << "\n";
    }
  });
  studies::GnuplotFigures figures{studies::kStudyPlotPreamble, {}};
  studies::AddConvergenceFigure(
      {"history.csv", 1, 2, 4, fmt::format("Cost per evaluation of {} (history.csv)", optimizer)},
      figures);
  studies::AddOverlayFigure({{"overlay.csv", 2, 3,
                              fmt::format("base gains (ISE {:.4g}, max |u| {:.4g})",
                                          before.metrics.ise, before.metrics.max_abs_u)},
                             {"overlay.csv", 4, 5,
                              fmt::format("tuned gains (ISE {:.4g}, max |u| {:.4g})",
                                          after.metrics.ise, after.metrics.max_abs_u)}},
                            "Base against tuned gains", figures);
  std::vector<std::string> files = {(out / "overlay.csv").string()};
  for (const auto& f : RenderFigures(out, figures, "plots.gp")) files.push_back(f);
  return files;
}

// --conditions, --constraint-mode and --penalty-weight (refused in hard mode: no weight there).
tuning::ConstraintOptions ConstraintsOf(const TuneArgs& args, int order) {
  tuning::ConstraintOptions constraints;
  if (args.conditions != "none") {
    constraints.conditions = tuning::ParseConditionList(args.conditions, order);
  }
  constraints.mode = tuning::ConstraintModeFromName(args.constraint_mode);
  if (args.penalty_weight_option->count() > 0 &&
      constraints.mode != tuning::ConstraintMode::kPenalty) {
    throw UsageError(
        "--penalty-weight: only with --constraint-mode penalty (hard constraints have no weight)");
  }
  constraints.penalty_weight = args.penalty_weight;
  return constraints;
}

// --algorithm-option NAME=VALUE, repeatable: the knobs by name (checked by the optimiser).
std::map<std::string, double> AlgorithmOptions(const std::vector<std::string>& given) {
  std::map<std::string, double> out;
  for (const std::string& item : given) {
    const size_t eq = item.find('=');
    double value = 0.0;
    size_t used = 0;
    bool ok = eq != std::string::npos && eq > 0 && eq + 1 < item.size();
    if (ok) {
      try {
        value = std::stod(item.substr(eq + 1), &used);
      } catch (const std::exception&) {
        ok = false;
      }
    }
    if (!ok || used != item.size() - eq - 1 || !std::isfinite(value)) {
      throw UsageError(fmt::format(
          "--algorithm-option: '{}' must be NAME=NUMBER (a knob of a pagmo: optimizer)", item));
    }
    if (!out.emplace(item.substr(0, eq), value).second) {
      throw UsageError(fmt::format("--algorithm-option: '{}' is given twice", item.substr(0, eq)));
    }
  }
  return out;
}

// The optimiser of --optimizer with the settings of the flags; a flag it does not use is refused.
std::unique_ptr<tuning::Optimizer> MakeTuneOptimizer(const TuneArgs& args) {
  tuning::OptimizerSettings settings;
  settings.max_evaluations = args.max_evals;
  settings.max_time_s = args.max_time_s;
  settings.seed = args.seed;
  settings.local_algorithm = args.local;
  settings.threads = args.threads;
  settings.population = args.population;
  settings.generations = args.generations;
  settings.algorithm_options = AlgorithmOptions(args.algorithm_options);
  std::unique_ptr<tuning::Optimizer> optimizer;
  try {
    optimizer = tuning::MakeOptimizer(args.optimizer, settings);
  } catch (const std::invalid_argument& e) {
    // A knob's path names the flag that set it: "--algorithm-option sigma0: ...".
    std::string m = e.what();
    for (size_t at; (at = m.find("algorithm_options.")) != std::string::npos;) {
      m.replace(at, 18, "algorithm-option ");
    }
    throw UsageError("--" + m);
  }
  for (const auto& [setting, flag] : args.flags) {
    if (flag->count() > 0 && !optimizer->UsesSetting(setting)) {
      throw UsageError(fmt::format("{}: {} does not use it (remove the flag)", flag->get_name(),
                                   args.optimizer));
    }
  }
  return optimizer;
}

// What `tune` prints after the run: the optimiser's reports, start against best, the step check
// (and the choice of a resolved point) and the verdict's reason when it is not feasible.
void PrintTuning(const tuning::TuningRun& run, const TuneArgs& args,
                 const tuning::ConstraintOptions& constraints, int order) {
  const std::string &brief = run.optimizer.brief, &full = run.optimizer.full;
  const tuning::Evaluation &start = run.start, &best = run.best;
  const tuning::Verdict judged = run.judged;
  const std::vector<std::string>& failing = run.failing;
  fmt::print("{}\n{}", brief, full);
  fmt::print(
      "start cost {:.6g} -> best cost {:.6g} ({:+.1f}%), {} evaluations in all: the start and "
      "{} by the optimiser ({} failed)\n",
      start.cost, best.cost, -100.0 * (start.cost > 0 ? 1.0 - best.cost / start.cost : 0.0),
      run.evaluations, run.evaluations - 1, run.failures);
  fmt::print("{}\n", run.step_check.Summary());
  if (run.resolved_rank > 0) {
    fmt::print(
        "the optimum (cost {:.6g}) was step-unresolved: best_gains.json is the best resolved "
        "feasible point, candidate {} of {} step checks (cost {:.6g})\n",
        run.optimum_cost, run.resolved_rank, run.step_checks, best.cost);
  } else if (!run.step_check.resolved && run.step_checks > 1) {
    fmt::print("none of the {} best feasible points checked is resolved at this step\n",
               run.step_checks);
  }
  if (judged == tuning::Verdict::kFailed) {
    fmt::print(
        "FAILED: no evaluated point ran to T ({}); the written gains are the start's and "
        "must not be deployed.\n",
        best.failure);
  }
  if (judged == tuning::Verdict::kInfeasible) {
    fmt::print(
        "INFEASIBLE: no evaluated point satisfies every constraint; the written gains are the "
        "least-violating point, failing {} (normalised margins; all margins above).\n",
        fmt::join(failing, ", "));
    if (args.optimizer == "ceres") {  // no inequality constraints in Ceres
      fmt::print(
          "{} took the conditions and limits as penalty residuals (weight {:g}), not as hard "
          "constraints; the verdict judges them as hard.\n",
          args.optimizer, constraints.penalty_weight);
    }
    if (tuning::ProvablyInfeasible(constraints.conditions, order)) {
      fmt::print(
          "docs/model.md section 7 proves it: H > 0 together with ab_1..ab_{} > 0 is impossible "
          "(H < b02/n - 4(n-1) b02 < 0 for every gain set).\n",
          order - 1);
    }
  }
}

int RunTune(const TuneArgs& args) {
  io::CaseSpec spec = io::LoadCaseFile(args.case_file);
  if (args.T->count()) {
    spec.solver.final_time_s = args.final_time_s;
    if (const util::Problems p = spec.solver.Validate(); !p.empty()) throw UsageError(p.Lines());
  }
  const model::GainSet base = io::LoadGainFile(args.gains_file);
  if (base.order() != spec.order()) {
    throw UsageError(fmt::format("gain file '{}' is for n = {}, the case has n = {}",
                                 args.gains_file, base.order(), spec.order()));
  }
  tuning::Space space = tuning::Space::Load(args.space_file, base);
  tuning::Objective objective = args.objective_file.empty()
                                    ? tuning::Objective()
                                    : tuning::Objective::Load(args.objective_file);
  const tuning::ConstraintOptions constraints = ConstraintsOf(args, spec.order());
  const std::unique_ptr<tuning::Optimizer> optimizer = MakeTuneOptimizer(args);
  tuning::TuningRunOptions run_options;
  run_options.case_file = args.case_file;
  run_options.seed = args.seed;
  run_options.threads = args.threads;
  run_options.step_check.tolerance = args.step_check_tol;
  if (const util::Problems p = run_options.step_check.Validate(); !p.empty()) {
    throw UsageError("--step-check-tol: " + p.OneLine());
  }
  const tuning::TuningProblem problem(spec, space, objective, constraints,
                                      model::FilterKindFromName(args.filter));
  try {
    optimizer->CheckProblem(problem);
  } catch (const std::invalid_argument& e) {
    throw UsageError(fmt::format("--{}", e.what()));
  }

  // The start: the base gains' point of the space, clamped into its bounds, and said so.
  const tuning::TuningRun run =
      tuning::RunTuning(problem, *optimizer, base, run_options, [&](const tuning::TuningRun& r) {
        for (const tuning::Space::ClampedCoordinate& c : r.start_clamped) {
          fmt::print(
              "note: the base gains lie outside the space: {} = {:.6g} starts at its bound "
              "{:.6g}\n",
              c.label, c.given, c.used);
        }
        fmt::print("tuning {} over {} coordinates with {}; start cost {:.6g}{}\n", spec.name,
                   space.dimension(), args.optimizer, r.start.cost,
                   r.start.failed ? " (start run failed: " + r.start.failure + ")" : "");
      });
  const tuning::Evaluation& best = run.best;
  const tuning::Verdict judged = run.judged;

  const std::filesystem::path out(args.out_dir);
  ClaimOutputDir(out, args.force);
  WriteFileAtomically(out / "best_gains.json",
                      [&](std::ostream& o) { o << run.best_gains.dump(2) << "\n"; });
  WriteFileAtomically(out / "history.csv",
                      tuning::HistoryCsv(tuning::MakeHistoryTable(problem, run.history)));
  WriteFileAtomically(out / "summary.json",
                      [&](std::ostream& o) { o << run.summary.dump(2) << "\n"; });

  PrintTuning(run, args, constraints, spec.order());
  fmt::print("wrote {}/best_gains.json, history.csv, summary.json\n", out.string());
  if (args.plot) {
    for (const auto& f : DrawFiguresOrWarn(
             "tune", [&] { return PlotTuning(out, problem, base, best, args.optimizer); })) {
      fmt::print("wrote {}\n", f);
    }
  }
  const bool unresolved = !run.step_check.resolved && judged != tuning::Verdict::kFailed;
  return judged == tuning::Verdict::kInfeasible || judged == tuning::Verdict::kFailed || unresolved
             ? kExitResultFail
             : kExitOk;
}

}  // namespace

std::function<int()> AddTuneCommand(CLI::App& app) {
  auto args = std::make_shared<TuneArgs>();
  CLI::App* cmd = app.add_subcommand(
      "tune",
      "Tune gains over a space with NLopt, Ceres or pagmo2 (exit 1 when the verdict is "
      "infeasible, failed or step_unresolved)");
  cmd->add_option("--case", args->case_file, "case file (JSON)")->required();
  cmd->add_option("--gains", args->gains_file, "base gain file (JSON)")->required();
  cmd->add_option("--space", args->space_file, "parameter space file (JSON)")->required();
  cmd->add_option("--objective", args->objective_file, "objective file (default: ISE over [0, T])");
  cmd->add_option("--optimizer", args->optimizer,
                  fmt::format("{} (a wrong name lists every name)",
                              fmt::join(tuning::OptimizerNamePatterns(), ", ")))
      ->capture_default_str();
  args->flags["population"] =
      cmd->add_option("--population", args->population, "pagmo: points per generation")
          ->capture_default_str();
  args->flags["generations"] =
      cmd->add_option("--generations", args->generations,
                      "pagmo: generations (0: as many as --max-evals allows)")
          ->capture_default_str();
  args->flags["algorithm_options"] = cmd->add_option(
      "--algorithm-option", args->algorithm_options,
      "pagmo: a knob of the algorithm, NAME=VALUE (repeatable; docs/tuning.md lists them)");
  args->flags["local_algorithm"] =
      cmd->add_option("--local", args->local, "local NLopt algorithm for GN_MLSL and AUGLAG")
          ->capture_default_str();
  cmd->add_option("--conditions", args->conditions, "none, all, or a list of H, ab, bb, abK, bbK")
      ->capture_default_str();
  cmd->add_option("--constraint-mode", args->constraint_mode, "hard | penalty")
      ->check(CLI::IsMember({"hard", "penalty"}))
      ->capture_default_str();
  args->penalty_weight_option =
      cmd->add_option("--penalty-weight", args->penalty_weight, "penalty mode weight, > 0")
          ->capture_default_str();
  cmd->add_option("--filter", args->filter, "nonlinear | linear")
      ->check(CLI::IsMember({"nonlinear", "linear"}))
      ->capture_default_str();
  cmd->add_option("--max-evals", args->max_evals, "simulation budget")->capture_default_str();
  args->flags["max_time_s"] =
      cmd->add_option("--max-time", args->max_time_s, "time budget [s] (NLopt; 0: none)");
  cmd->add_option("--threads", args->threads,
                  "the most threads the tuning uses: a robust objective's scenarios, Ceres' "
                  "Jacobian columns (0: all cores)")
      ->check(CLI::Range(0, util::kMaxThreads))
      ->capture_default_str();
  args->flags["seed"] =
      cmd->add_option("--seed", args->seed,
                      "seed of NLopt's stochastic algorithms (GN_ISRES, GN_CRS2_LM) and of the "
                      "pagmo: ones; refused by the deterministic ones")
          ->capture_default_str();
  cmd->add_option("--step-check-tol", args->step_check_tol,
                  "step check of the best gains at h/2: largest relative change, > 0")
      ->capture_default_str();
  args->T = cmd->add_option("--T", args->final_time_s, "horizon [s] (overrides the case)");
  cmd->add_option("--out", args->out_dir, "output directory")->required();
  cmd->add_flag("--force", args->force,
                "write into --out even if it holds files of another command line");
  cmd->add_flag("!--no-plot", args->plot,
                "do not write overlay.csv nor draw convergence.png and overlay.png");
  return [cmd, args]() { return cmd->parsed() ? RunTune(*args) : -1; };
}

}  // namespace fotune::cli
