#include "cli/check_command.h"

#include <fmt/format.h>

#include <filesystem>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "cli/output.h"
#include "sim/io/gain_file.h"
#include "tuning/conditions.h"
#include "tuning/feasibility.h"
#include "tuning/space.h"

namespace fotune::cli {

namespace {

struct CheckArgs {
  std::string gains_file, q, space_file, conditions = "all", out_dir;
  // Defaults are the search's own (FeasibilityOptions).
  static inline const tuning::FeasibilityOptions kDefaults{};
  std::string global_algorithm = kDefaults.global_algorithm,
              local_algorithm = kDefaults.local_algorithm;
  bool json = false, search = false, force = false;
  unsigned seed = kDefaults.seed;
  int max_evaluations = kDefaults.max_evaluations;
  // Options that only make sense with --search.
  std::vector<CLI::Option*> search_only;
};

void WriteJson(const std::filesystem::path& path, const nlohmann::json& json) {
  WriteFileAtomically(path, [&](std::ostream& out) { out << json.dump(2) << "\n"; });
}

int RunSearch(const CheckArgs& args, const model::GainSet& base) {
  if (args.space_file.empty()) throw UsageError("--space: is required with --search");
  tuning::FeasibilityOptions options;
  options.conditions = tuning::ParseConditionList(args.conditions, base.order());
  options.global_algorithm = args.global_algorithm;
  options.local_algorithm = args.local_algorithm;
  options.max_evaluations = args.max_evaluations;
  options.seed = args.seed;
  if (const util::Problems problems = options.Validate(); !problems.empty()) {
    throw UsageError(problems.Lines());
  }
  const tuning::Space space = tuning::Space::Load(args.space_file, base);
  const tuning::FeasibilityResult result = tuning::SearchFeasibility(space, options);

  if (args.json) {
    std::cout << result.ToJson().dump(2) << "\n";
  } else {
    std::cout << space.Describe() << result.FullReport() << result.BriefReport() << "\n";
  }
  if (!args.out_dir.empty()) {
    const std::filesystem::path out(args.out_dir);
    ClaimOutputDir(out, args.force);
    nlohmann::json search = result.ToJson();
    search["gains"] = args.gains_file;
    search["space"] = args.space_file;
    WriteJson(out / "search.json", search);
    nlohmann::json gains = io::GainSetToJson(result.gains);
    gains["provenance"] = {
        {"tool", "fotune check --search"},
        {"base_gains", args.gains_file},
        {"space", args.space_file},
        {"conditions", result.conditions},
        {"verdict", result.verdict()},
        {"objective", result.objective},
        {"seed", result.seed},
        {"note", result.feasible ? "every chosen condition holds"
                                 : "least-violating point found: the chosen conditions fail"}};
    WriteJson(out / "best_gains.json", gains);
    std::cerr << fmt::format("wrote {} and {}\n", (out / "search.json").string(),
                             (out / "best_gains.json").string());
  }
  return result.feasible ? kExitOk : kExitResultFail;
}

int RunCheck(const CheckArgs& args) {
  if (!args.search) {
    for (const CLI::Option* option : args.search_only) {
      if (option->count() > 0) {
        throw UsageError(fmt::format("{}: only with --search", option->get_name()));
      }
    }
  }
  model::GainSet base = io::LoadGainFile(args.gains_file);
  if (!args.q.empty()) base.Q = tuning::ParseQ(args.q, base.order());
  if (args.search) return RunSearch(args, base);

  const tuning::ConditionReport report = tuning::CheckConditions(base);
  if (args.json) {
    std::cout << tuning::ToJson(report).dump(2) << "\n";
  } else {
    std::cout << tuning::FormatReport(report);
  }
  return report.all_hold ? kExitOk : kExitResultFail;
}

}  // namespace

std::function<int()> AddCheckCommand(CLI::App& app) {
  auto args = std::make_shared<CheckArgs>();
  CLI::App* cmd = app.add_subcommand(
      "check",
      "Check the paper's stability conditions (docs/model.md section 7) for a gain file: A "
      "Hurwitz, "
      "the Lyapunov solution P, H, ab_i, bb_i with pass/fail and the bound on H. With --search, "
      "maximise the smallest normalised margin of the chosen conditions over a parameter space "
      "(NLopt, global then local) and give a feasible/infeasible verdict.\n"
      "Exit codes: 0 every condition holds (search: feasible), 1 a condition fails (search: "
      "infeasible), 2 bad input.");
  cmd->add_option("--gains", args->gains_file, "gain file (with --search: the base gain set)")
      ->required();
  cmd->add_option("--Q", args->q,
                  "Q of A^T P + P A = -Q: identity | diag:q1,...,qn | JSON file {\"Q\": [[...]]} "
                  "(default: the gain file's Q)");
  cmd->add_flag("--json", args->json, "print one JSON object instead of the table");
  cmd->add_flag("--search", args->search, "search the parameter space given by --space");
  args->search_only = {
      cmd->add_option("--space", args->space_file, "parameter space file (see tuning/space.h)"),
      cmd->add_option("--conditions", args->conditions,
                      "conditions to satisfy: all | H | ab | bb | abK | bbK, comma-separated")
          ->capture_default_str(),
      cmd->add_option("--out", args->out_dir, "write DIR/search.json and DIR/best_gains.json"),
      cmd->add_flag("--force", args->force,
                    "write into --out even if it holds files of another command line"),
      cmd->add_option("--seed", args->seed, "NLopt random seed")->capture_default_str(),
      cmd->add_option("--max-evals", args->max_evaluations,
                      "evaluation budget, both phases (>= 10)")
          ->capture_default_str(),
      cmd->add_option("--global", args->global_algorithm,
                      "GN_ISRES | GN_DIRECT_L | GN_DIRECT_L_RAND | GN_CRS2_LM | GN_ESCH")
          ->capture_default_str(),
      cmd->add_option("--local", args->local_algorithm,
                      "LN_SBPLX | LN_BOBYQA | LN_NELDERMEAD | LN_COBYLA | LN_NEWUOA_BOUND | none")
          ->capture_default_str(),
  };
  return [cmd, args]() { return cmd->parsed() ? RunCheck(*args) : -1; };
}

}  // namespace fotune::cli
