#include "cli/study_command.h"

#include <fmt/format.h>

#include <algorithm>
#include <filesystem>
#include <iostream>

#include "cli/output.h"
#include "cli/plots.h"
#include "studies/engine/engine.h"
#include "studies/kinds/study_file.h"

namespace fotune::cli {

namespace {

struct StudyArgs {
  std::string file, out_dir, shard = "0/1";
  int threads = 0;
  bool resume = false, retry_failed = false, quiet = false, plot = true;
  CLI::Option* out_option = nullptr;
};

// Renders the kind's figures (if any) in `out`: writes its script as plots.gp and runs gnuplot
// there. Returns the figure paths.
std::vector<std::string> PlotStudy(const std::filesystem::path& out,
                                   const studies::LoadedStudy& loaded,
                                   const nlohmann::json& summary) {
  const studies::GnuplotFigures figures = loaded.figures(out, summary);
  if (figures.files.empty()) return {};
  WriteFileAtomically(out / "plots.gp", [&](std::ostream& o) { o << figures.script; });
  RunGnuplot(out, "plots.gp");
  std::vector<std::string> files;
  for (const auto& f : figures.files) files.push_back((out / f).string());
  return files;
}

int RunStudy(const StudyArgs& args) {
  studies::LoadedStudy loaded = studies::LoadStudy(args.file);
  studies::EngineOptions options;
  options.out_dir = args.out_dir.empty() ? "results/" + loaded.study.name : args.out_dir;
  options.threads = args.threads;
  options.resume = args.resume;
  options.retry_failed = args.retry_failed;
  options.shard = studies::ParseShard(args.shard);
  options.quiet = args.quiet;
  if (const util::Problems p = options.Validate(); !p.empty()) throw UsageError(p.Lines());
  if (args.out_option->count() > 0 && args.out_dir.empty())
    throw UsageError("--out: must not be empty");
  CreateOutputDir(options.out_dir);
  const studies::LoadedStudyRun run = studies::RunLoadedStudy(loaded, options);
  const studies::EngineResult& r = run.engine;
  const std::filesystem::path out(options.out_dir);
  // This shard's finished trials (all of them when unsharded).
  const auto finished =
      std::count_if(r.trials.begin(), r.trials.end(), [](const auto& t) { return t.has_value(); });
  fmt::print(
      "study {} ({}): {} trials finished ({} run now, {} resumed, {} failed, {} missing) "
      "in {:.1f} s on {} threads\n",
      loaded.study.name, loaded.kind, finished, r.ran, r.skipped, r.failed, r.missing,
      r.wall_time_s, r.threads);
  const nlohmann::json summary = r.summary;
  if (run.complete) {
    for (const auto& f : run.files) fmt::print("wrote {}\n", f);
    if (args.plot) {
      const std::vector<std::string> figures =
          DrawFiguresOrWarn("study", [&] { return PlotStudy(out, loaded, summary); });
      for (const auto& f : figures) fmt::print("wrote {}\n", f);
    }
  } else {
    fmt::print(
        "shard {}: merge the shards (fotune merge) and resume the merged directory to "
        "write the study's outputs\n",
        options.shard.ToString());
  }
  for (const auto& line : run.lines) fmt::print("{}\n", line);
  fmt::print("wrote {}/summary.json, trials.csv, trials.jsonl\n", out.string());
  const std::string& failure = run.failure;
  if (!failure.empty()) fmt::print("FAILED: {}\n", failure);
  return r.failed > 0 || r.missing > 0 || !failure.empty() ? kExitResultFail : kExitOk;
}

}  // namespace

std::function<int()> AddStudyCommand(CLI::App& app) {
  auto args = std::make_shared<StudyArgs>();
  CLI::App* cmd =
      app.add_subcommand("study", fmt::format("Run a study file ({}); see docs/studies.md",
                                              fmt::join(studies::StudyKindNames(), ", ")));
  cmd->add_option("file", args->file, "study file (JSON)")->required();
  cmd->add_option("--threads", args->threads, "worker threads (0: all cores)")
      ->capture_default_str();
  cmd->add_flag("--resume", args->resume, "continue the journal in the output directory");
  cmd->add_flag("--retry-failed", args->retry_failed, "with --resume: run failed trials again");
  cmd->add_option("--shard", args->shard, "run the slice i/N (trials with index % N == i)")
      ->capture_default_str();
  args->out_option =
      cmd->add_option("--out", args->out_dir, "output directory (default results/<study name>)");
  cmd->add_flag("--quiet", args->quiet, "no progress on stderr");
  cmd->add_flag("!--no-plot", args->plot, "do not render the figures");
  return [cmd, args]() { return cmd->parsed() ? RunStudy(*args) : -1; };
}

}  // namespace fotune::cli
