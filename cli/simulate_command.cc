#include "cli/simulate_command.h"

#include <fmt/format.h>

#include <algorithm>
#include <filesystem>
#include <iostream>
#include <optional>

#include "cli/output.h"
#include "cli/plots.h"
#include "sim/io/case_file.h"
#include "sim/io/gain_file.h"
#include "sim/io/trace_file.h"
#include "sim/model/simulation.h"
#include "studies/kinds/gnuplot_script.h"

namespace fotune::cli {

namespace {

struct SimulateArgs {
  std::string case_file, gains_file, out_dir, filter = "nonlinear", method, history, compare_with;
  bool free = false, plot = false, force = false, no_trace = false;
  double final_time_s = 0, step_s = 0, sample_dt_s = 0.01;
  CLI::Option* T = nullptr;
  CLI::Option* h = nullptr;
};

void WriteTrace(const std::filesystem::path& path, const model::SimulationResult& r) {
  WriteFileAtomically(path, io::TraceCsv(r.trace_columns, r.trace));
}

// The overlay of the run in trace.csv against the --compare-with run in compare_trace.csv (S_1
// and u; the columns of TraceColumns(n)), drawn as overlay.png with overlay.gp.
std::vector<std::string> PlotOverlay(const std::filesystem::path& out, int n,
                                     const std::string& gains_file,
                                     const std::string& compare_file) {
  const std::vector<std::string> columns = model::TraceColumns(n);
  const auto column = [&](const std::string& name) {
    return static_cast<int>(std::find(columns.begin(), columns.end(), name) - columns.begin()) + 1;
  };
  const int s1 = column("S1"), u = column("u");
  studies::GnuplotFigures figures{studies::kStudyPlotPreamble, {}};
  studies::AddOverlayFigure({{"trace.csv", s1, u, "--gains " + gains_file},
                             {"compare_trace.csv", s1, u, "--compare-with " + compare_file}},
                            "S_1 and u of two gain sets", figures);
  return RenderFigures(out, figures, "overlay.gp");
}

// One run into `out`; returns the metrics written. With `compare` (--compare-with), the same
// case is run with those gains too: compare_trace.csv, compare_metrics.json and, with --plot,
// overlay.png.
nlohmann::json RunOne(const SimulateArgs& args, const io::CaseSpec& spec, const std::string& filter,
                      const std::filesystem::path& out, bool& ok,
                      const model::GainSet* compare = nullptr) {
  model::SimulationOptions options;
  options.sample_dt_s = args.sample_dt_s;
  options.record_trace = !args.no_trace;
  model::SimulationResult result;
  if (args.free) {
    result = model::SimulateFree(spec.plant, spec.x0, spec.solver, options);
  } else {
    if (args.gains_file.empty()) throw UsageError("--gains: is required (unless --free)");
    const model::GainSet gains = io::LoadGainFile(args.gains_file);
    if (gains.order() != spec.order()) {
      throw UsageError(fmt::format("gain file '{}' is for n = {}, the case has n = {}",
                                   args.gains_file, gains.order(), spec.order()));
    }
    const model::ClosedLoop loop(spec.plant, gains, spec.reference, spec.alpha,
                                 model::FilterKindFromName(filter));
    result = model::Simulate(loop, spec.x0, spec.solver, options);
  }
  const nlohmann::json metrics =
      model::RunMetricsJson(result, spec.name, filter, spec.solver, args.free);
  model::SimulationResult compared;
  if (compare != nullptr) {
    const model::ClosedLoop loop(spec.plant, *compare, spec.reference, spec.alpha,
                                 model::FilterKindFromName(filter));
    compared = model::Simulate(loop, spec.x0, spec.solver, options);
  }
  ClaimOutputDir(out, args.force);
  if (!args.no_trace) WriteTrace(out / "trace.csv", result);
  WriteFileAtomically(out / "metrics.json", [&](std::ostream& o) { o << metrics.dump(2) << "\n"; });
  if (compare != nullptr) {
    nlohmann::json c = compared.metrics.ToJson();
    c["gains"] = args.compare_with;
    WriteTrace(out / "compare_trace.csv", compared);
    WriteFileAtomically(out / "compare_metrics.json",
                        [&](std::ostream& o) { o << c.dump(2) << "\n"; });
    fmt::print("--compare-with {}: ISE {:.6g}  max |u| {:.4g}  tv_u {:.4g}{}\n", args.compare_with,
               compared.metrics.ise, compared.metrics.max_abs_u, compared.metrics.tv_u,
               compared.solve.ok() ? "" : " (" + compared.solve.BriefReport() + ")");
    fmt::print("wrote {}/compare_trace.csv and compare_metrics.json\n", out.string());
  }
  fmt::print("{} ({} filter): {}\n", spec.name, args.free ? "free plant, no" : filter,
             result.solve.BriefReport());
  if (!args.free) {
    fmt::print("ISE {:.6g}  IAE {:.6g}  ITAE {:.6g}  tail rms |S1| {:.4g}  max |u| {:.4g}\n",
               result.metrics.ise, result.metrics.iae, result.metrics.itae,
               result.metrics.rms_s1_tail, result.metrics.max_abs_u);
  }
  if (args.no_trace) {
    fmt::print("wrote {}/metrics.json (no trace)\n", out.string());
  } else {
    fmt::print("wrote {}/trace.csv ({} rows) and {}/metrics.json\n", out.string(),
               result.trace.size(), out.string());
  }
  if (args.plot) {
    const std::vector<std::string> figures = DrawFiguresOrWarn("simulate", [&] {
      if (args.free) return PlotFreeAttractor(out, spec.name, spec.order());
      std::vector<std::string> files = PlotClosedLoop(out, spec.order());
      if (compare != nullptr) {
        for (auto& f : PlotOverlay(out, spec.order(), args.gains_file, args.compare_with))
          files.push_back(f);
      }
      return files;
    });
    for (const auto& f : figures) fmt::print("wrote {}\n", f);
  }
  if (!result.solve.ok()) {
    std::cerr << "fotune simulate: " << result.solve.BriefReport() << "\n";
    ok = false;
  }
  return metrics;
}

// comparison.md and comparison.json of the nonlinear and the linear filter.
void WriteComparison(const std::filesystem::path& out, const nlohmann::json& nonlinear,
                     const nlohmann::json& linear) {
  nlohmann::json j = {{"nonlinear", nonlinear}, {"linear", linear}};
  std::string md = fmt::format(
      "# Nonlinear against linear filter: {}\n\nSame case, gains, solver ({}, h = {}, T = {} s); "
      "only the filter differs (docs/model.md 3.5).\n\n| metric | nonlinear | linear | linear / "
      "nonlinear |\n|---|---|---|---|\n",
      nonlinear["case"].get<std::string>(), nonlinear["method"].get<std::string>(),
      nonlinear["h"].get<double>(), nonlinear["T"].get<double>());
  for (const model::MetricInfo& metric : model::MetricTable()) {
    const char *key = metric.name, *label = metric.meaning;
    const double a = nonlinear[key].get<double>(), b = linear[key].get<double>();
    md += fmt::format("| {} | {:.6g} | {:.6g} | {:.3f} |\n", label, a, b, a != 0 ? b / a : 0.0);
    j["ratio_linear_over_nonlinear"][key] = a != 0 ? b / a : 0.0;
  }
  md += fmt::format("\nDiverged: nonlinear {}, linear {}.\n", nonlinear["diverged"].dump(),
                    linear["diverged"].dump());
  WriteFileAtomically(out / "comparison.md", [&](std::ostream& o) { o << md; });
  WriteFileAtomically(out / "comparison.json", [&](std::ostream& o) { o << j.dump(2) << "\n"; });
  fmt::print("wrote {}/comparison.md and comparison.json\n", out.string());
}

int RunSimulate(const SimulateArgs& args) {
  io::CaseSpec spec = io::LoadCaseFile(args.case_file);
  if (args.T->count()) spec.solver.final_time_s = args.final_time_s;
  if (args.h->count()) spec.solver.step_s = args.step_s;
  if (!args.method.empty()) spec.solver.method = fde::MethodFromName(args.method);
  if (!args.history.empty()) spec.solver.history = fde::HistoryAlgorithmFromName(args.history);
  if (const util::Problems problems = spec.solver.Validate(); !problems.empty()) {
    throw UsageError(problems.Lines());
  }
  const std::filesystem::path out(args.out_dir);
  // --compare-with: checked and loaded before anything runs or is written.
  std::optional<model::GainSet> compare;
  if (!args.compare_with.empty()) {
    if (args.free) throw UsageError("--compare-with: not with --free (there are no gains to run)");
    if (args.filter == "both") {
      throw UsageError("--compare-with: needs one filter (--filter nonlinear or linear), not both");
    }
    try {
      compare = io::LoadGainFile(args.compare_with);
    } catch (const std::invalid_argument& e) {
      throw UsageError(fmt::format("--compare-with: {}", e.what()));
    }
    if (compare->order() != spec.order()) {
      throw UsageError(
          fmt::format("--compare-with: gain file '{}' is for n = {}, the case has n = {}",
                      args.compare_with, compare->order(), spec.order()));
    }
  }
  bool ok = true;
  if (args.filter == "both" && !args.free) {
    const nlohmann::json a = RunOne(args, spec, "nonlinear", out / "nonlinear", ok);
    const nlohmann::json b = RunOne(args, spec, "linear", out / "linear", ok);
    ClaimOutputDir(out, args.force);
    WriteComparison(out, a, b);
  } else {
    RunOne(args, spec, args.filter == "both" ? "nonlinear" : args.filter, out, ok,
           compare ? &*compare : nullptr);
  }
  return ok ? kExitOk : kExitResultFail;
}

}  // namespace

std::function<int()> AddSimulateCommand(CLI::App& app) {
  auto args = std::make_shared<SimulateArgs>();
  CLI::App* cmd =
      app.add_subcommand("simulate", "Simulate the closed loop of a case with a gain set");
  cmd->add_option("--case", args->case_file, "case file (JSON)")->required();
  cmd->add_option("--gains", args->gains_file, "gain file (JSON); not needed with --free");
  cmd->add_option("--out", args->out_dir, "output directory")->required();
  cmd->add_option("--filter", args->filter,
                  "nonlinear | linear | both (DIR/nonlinear, DIR/linear and DIR/comparison.md)")
      ->check(CLI::IsMember({"nonlinear", "linear", "both"}))
      ->capture_default_str();
  cmd->add_flag("--free", args->free, "the plant alone with u = d = 0 (the paper's Figure 1)");
  args->T = cmd->add_option("--T", args->final_time_s, "horizon [s] (overrides the case)");
  args->h = cmd->add_option("--h", args->step_s, "step [s] (overrides the case)");
  cmd->add_option("--method", args->method,
                  fmt::format("{} (overrides)", fmt::join(fde::MethodNames(), " | ")))
      ->check(CLI::IsMember(fde::MethodNames()));
  cmd->add_option(
         "--history", args->history,
         fmt::format("{} (overrides the case)", fmt::join(fde::HistoryAlgorithmNames(), " | ")))
      ->check(CLI::IsMember(fde::HistoryAlgorithmNames()));
  cmd->add_option("--sample-dt", args->sample_dt_s, "trace sampling [s], a multiple of h")
      ->capture_default_str();
  cmd->add_option("--compare-with", args->compare_with,
                  "a second gain file run on the same case (compare_trace.csv, "
                  "compare_metrics.json; with --plot overlay.png of S1 and u)");
  cmd->add_flag("--plot", args->plot, "render the paper's figures as PNG with gnuplot");
  cmd->add_flag("--no-trace", args->no_trace,
                "record and write no trace.csv (metrics.json only; the fastest run)")
      ->excludes("--plot")
      ->excludes("--compare-with");
  cmd->add_flag("--force", args->force,
                "write into --out even if it holds files of another command line");
  return [cmd, args]() { return cmd->parsed() ? RunSimulate(*args) : -1; };
}

}  // namespace fotune::cli
