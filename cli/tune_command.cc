#include "cli/tune_command.h"

#include <fmt/format.h>

#include <filesystem>
#include <iostream>

#include "cli/output.h"
#include "sim/io/case_file.h"
#include "sim/io/gain_file.h"
#include "tuning/ceres_backend.h"
#include "tuning/export.h"
#include "tuning/feasibility.h"
#include "tuning/nlopt_backend.h"
#include "tuning/problem.h"

namespace fotune::cli {

namespace {

struct TuneArgs {
  std::string case_file, gains_file, space_file, objective_file, optimizer = "nlopt:LN_COBYLA";
  std::string conditions = "none", constraint_mode = "hard", filter = "nonlinear", out_dir;
  std::string local = "LN_BOBYQA";
  int max_evals = 200, threads = 0;
  double max_time_s = 0, final_time_s = 0, penalty_weight = 1e3;
  unsigned seed = 1;
  CLI::Option* T = nullptr;
};

void WriteHistory(const std::filesystem::path& path, const tuning::TuningProblem& problem,
                  const std::vector<tuning::Evaluation>& history) {
  WriteFileAtomically(path, [&](std::ostream& out) {
    out << "evaluation,cost,objective,feasible,failed";
    if (!history.empty()) {
      for (const auto& [name, v] : history.front().margins) out << ",margin_" << name;
    }
    for (const auto& c : problem.space().coordinates()) out << "," << c.label;
    out << "\n";
    for (size_t k = 0; k < history.size(); ++k) {
      const auto& e = history[k];
      out << fmt::format("{},{:.17g},{:.17g},{},{}", k + 1, e.cost, e.objective, e.feasible ? 1 : 0,
                         e.failed ? 1 : 0);
      for (const auto& [name, v] : e.margins) out << fmt::format(",{:.10g}", v);
      for (double v : problem.space().NaturalValues(e.x)) out << fmt::format(",{:.17g}", v);
      out << "\n";
    }
  });
}

int RunTune(const TuneArgs& args) {
  io::CaseSpec spec = io::LoadCaseFile(args.case_file);
  if (args.T->count()) {
    spec.solver.final_time_s = args.final_time_s;
    if (const std::string p = spec.solver.Validate(); !p.empty()) throw UsageError(p);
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
  tuning::ConstraintOptions constraints;
  if (args.conditions != "none") {
    constraints.conditions = tuning::ParseConditionList(args.conditions, spec.order());
  }
  constraints.mode = tuning::ConstraintModeFromName(args.constraint_mode);
  constraints.penalty_weight = args.penalty_weight;
  const bool use_ceres = args.optimizer == "ceres";
  if (!use_ceres && !args.optimizer.starts_with("nlopt:")) {
    throw UsageError(fmt::format("--optimizer: '{}' must be nlopt:NAME or ceres", args.optimizer));
  }
  tuning::NloptOptions nlopt_options;
  tuning::CeresOptions ceres_options;
  nlohmann::json settings;
  if (use_ceres) {
    ceres_options.max_evaluations = args.max_evals;
    ceres_options.threads = args.threads;
    if (const std::string p = ceres_options.Validate(); !p.empty()) throw UsageError(p);
    if (!objective.IsLeastSquares()) {
      throw UsageError(
          "--optimizer ceres: the objective must be a sum of squares (terms among "
          "ise, itse, control_energy, observer_error_ise)");
    }
    settings = {{"max_evaluations", ceres_options.max_evaluations},
                {"max_iterations", ceres_options.max_iterations},
                {"relative_step", ceres_options.relative_step},
                {"derivatives", "central differences, columns in parallel"},
                {"constraints", "penalty residuals"}};
  } else {
    nlopt_options.algorithm = args.optimizer.substr(6);
    nlopt_options.local_algorithm = args.local;
    nlopt_options.max_evaluations = args.max_evals;
    nlopt_options.max_time_s = args.max_time_s;
    nlopt_options.seed = args.seed;
    if (const std::string p = nlopt_options.Validate(); !p.empty()) throw UsageError(p);
    settings = {{"algorithm", nlopt_options.algorithm},
                {"local_algorithm", nlopt_options.local_algorithm},
                {"max_evaluations", nlopt_options.max_evaluations},
                {"max_time_s", nlopt_options.max_time_s},
                {"xtol_rel", nlopt_options.xtol_rel},
                {"ftol_rel", nlopt_options.ftol_rel}};
  }
  const tuning::TuningProblem problem(spec, space, objective, constraints,
                                      model::FilterKindFromName(args.filter));
  if (!use_ceres && problem.num_hard_constraints() > 0 &&
      !tuning::NloptTakesConstraints(nlopt_options.algorithm)) {
    throw UsageError(
        fmt::format("--optimizer: nlopt:{} does not take hard constraints; use nlopt:GN_ISRES, "
                    "nlopt:LN_COBYLA or nlopt:AUGLAG, or --constraint-mode penalty",
                    nlopt_options.algorithm));
  }

  // The start: the base gains' point of the space, clamped into its bounds.
  std::vector<double> x0 = space.Clamp(space.FromGains(base));
  tuning::Tracker tracker;
  tuning::TuningProblem::Workspace workspace;
  const tuning::Evaluation start = problem.Evaluate(x0, workspace);
  tracker.Record(start);
  fmt::print("tuning {} over {} coordinates with {}; start cost {:.6g}{}\n", spec.name,
             space.dimension(), args.optimizer, start.cost,
             start.failed ? " (start run failed: " + start.failure + ")" : "");

  std::string brief, full, termination;
  double wall = 0;
  if (use_ceres) {
    const tuning::CeresSummary s = tuning::RunCeres(problem, x0, ceres_options, tracker);
    brief = s.BriefReport();
    full = s.FullReport();
    termination = s.termination;
    wall = s.wall_time_s;
  } else {
    const tuning::NloptSummary s = tuning::RunNlopt(problem, x0, nlopt_options, tracker);
    brief = s.BriefReport();
    full = s.FullReport();
    termination = s.result;
    wall = s.wall_time_s;
  }
  tuning::Evaluation best;
  tracker.Best(best);
  const bool constrained = !constraints.conditions.empty() || !objective.limits().empty();
  const std::string verdict = !constrained    ? "unconstrained"
                              : best.feasible ? "feasible"
                                              : "infeasible";

  const std::filesystem::path out(args.out_dir);
  std::filesystem::create_directories(out);
  tuning::Provenance provenance{args.case_file, args.optimizer, settings, tracker.count(),
                                wall,           args.seed,      verdict};
  const nlohmann::json gains_json = tuning::BestGainsJson(problem, best, provenance);
  WriteFileAtomically(out / "best_gains.json",
                      [&](std::ostream& o) { o << gains_json.dump(2) << "\n"; });
  WriteHistory(out / "history.csv", problem, tracker.History());
  nlohmann::json summary = {{"case", spec.name},
                            {"optimizer", args.optimizer},
                            {"termination", termination},
                            {"verdict", verdict},
                            {"start_cost", start.cost},
                            {"best_cost", best.cost},
                            {"best_objective", best.objective},
                            {"improvement", start.cost > 0 ? 1.0 - best.cost / start.cost : 0.0},
                            {"evaluations", tracker.count()},
                            {"failed_evaluations", tracker.failures()},
                            {"wall_time_s", wall},
                            {"brief", brief},
                            {"report", full},
                            {"provenance", gains_json["provenance"]}};
  if (!constraints.conditions.empty()) {
    summary["proved_infeasible"] = tuning::ProvablyInfeasible(constraints.conditions, spec.order());
  }
  WriteFileAtomically(out / "summary.json", [&](std::ostream& o) { o << summary.dump(2) << "\n"; });

  fmt::print("{}\n{}", brief, full);
  fmt::print("start cost {:.6g} -> best cost {:.6g} ({:+.1f}%), {} evaluations ({} failed)\n",
             start.cost, best.cost, -100.0 * (start.cost > 0 ? 1.0 - best.cost / start.cost : 0.0),
             tracker.count(), tracker.failures());
  if (verdict == "infeasible") {
    fmt::print(
        "INFEASIBLE: no evaluated point satisfies every hard constraint; the written gains "
        "are the least-violating point (margins above).\n");
    if (tuning::ProvablyInfeasible(constraints.conditions, spec.order())) {
      fmt::print(
          "MODEL.md section 6 proves it: H > 0 together with ab_1..ab_{} > 0 is impossible "
          "(H < b02/n - 4(n-1) b02 < 0 for every gain set).\n",
          spec.order() - 1);
    }
  }
  fmt::print("wrote {}/best_gains.json, history.csv, summary.json\n", out.string());
  return verdict == "infeasible" ? kExitResultFail : kExitOk;
}

}  // namespace

std::function<int()> AddTuneCommand(CLI::App& app) {
  auto args = std::make_shared<TuneArgs>();
  CLI::App* cmd = app.add_subcommand(
      "tune",
      "Tune gains over a space with NLopt or Ceres (exit 1 when the verdict is infeasible)");
  cmd->add_option("--case", args->case_file, "case file (JSON)")->required();
  cmd->add_option("--gains", args->gains_file, "base gain file (JSON)")->required();
  cmd->add_option("--space", args->space_file, "parameter space file (JSON)")->required();
  cmd->add_option("--objective", args->objective_file, "objective file (default: ISE over [0, T])");
  cmd->add_option("--optimizer", args->optimizer, "nlopt:NAME or ceres")->capture_default_str();
  cmd->add_option("--local", args->local, "local NLopt algorithm for GN_MLSL and AUGLAG")
      ->capture_default_str();
  cmd->add_option("--conditions", args->conditions, "none, all, or a list of H, ab, bb, abK, bbK")
      ->capture_default_str();
  cmd->add_option("--constraint-mode", args->constraint_mode, "hard | penalty")
      ->check(CLI::IsMember({"hard", "penalty"}))
      ->capture_default_str();
  cmd->add_option("--penalty-weight", args->penalty_weight, "penalty mode weight, > 0")
      ->capture_default_str();
  cmd->add_option("--filter", args->filter, "nonlinear | linear")
      ->check(CLI::IsMember({"nonlinear", "linear"}))
      ->capture_default_str();
  cmd->add_option("--max-evals", args->max_evals, "simulation budget")->capture_default_str();
  cmd->add_option("--max-time", args->max_time_s, "time budget [s] (NLopt; 0: none)");
  cmd->add_option("--threads", args->threads, "threads for Ceres' Jacobian columns (0: all)");
  cmd->add_option("--seed", args->seed, "NLopt's random seed")->capture_default_str();
  args->T = cmd->add_option("--T", args->final_time_s, "horizon [s] (overrides the case)");
  cmd->add_option("--out", args->out_dir, "output directory")->required();
  return [cmd, args]() { return cmd->parsed() ? RunTune(*args) : -1; };
}

}  // namespace fotune::cli
