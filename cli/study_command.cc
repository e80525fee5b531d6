#include "cli/study_command.h"

#include <fmt/format.h>

#include <algorithm>
#include <exception>
#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>

#include "cli/mpi_job.h"
#include "cli/output.h"
#include "cli/plots.h"
#include "studies/engine/engine.h"
#include "studies/kinds/study_file.h"
#include "studies/remote/serve.h"
#include "util/validation.h"

namespace fotune::cli {

namespace {

struct StudyArgs {
  std::string file, out_dir, shard = "0/1";
  int threads = 0;
  bool resume = false, retry_failed = false, quiet = false, plot = true;
  CLI::Option *out_option = nullptr, *shard_option = nullptr, *threads_option = nullptr;
};

// Renders the kind's figures (if any) in `out`: writes its script as plots.gp and runs gnuplot
// there. Returns the figure paths.
std::vector<std::string> PlotStudy(const std::filesystem::path& out,
                                   const studies::LoadedStudy& loaded,
                                   const nlohmann::json& summary) {
  const studies::GnuplotFigures figures = loaded.figures(out, summary);
  return RenderFigures(out, figures, "plots.gp");
}

// The ranks of this run: none outside an MPI job (or in one of one rank).
struct Ranks {
  std::optional<MpiJob> job;
  int rank = 0, size = 1;
  bool many() const { return size > 1; }
};

// How a rank other than 0 of an MPI job ends when the job cannot run (bad input, a locked
// directory): with 0, quietly, since rank 0 reports the error and its exit code (2) is the
// job's (mpirun returns the first non-zero one). A worker's non-zero exit would make mpirun kill
// rank 0 at once, possibly before its message is out (seen: "fotune: error: " cut short).
constexpr int kWorkerRankRefused = kExitOk;

// Bad input found alike on every rank (the same command line): rank 0 reports it.
[[noreturn]] void Refuse(const Ranks& ranks, const std::string& message) {
  if (ranks.rank > 0) throw QuietExit(kWorkerRankRefused);
  throw UsageError(message);
}

// "rank 0: 10, rank 1: 11" (the trials each rank ran; a sequential study's: "tasks by rank:"
// and the tasks each ran), or a range for many ranks.
std::string RankCounts(const studies::EngineResult& r, const studies::TransportWorkers& workers,
                       bool sequential) {
  std::vector<long> counts;
  if (sequential) {
    counts = workers.tasks_by_rank();
    counts[0] = r.tasks_local;
  } else {
    counts.assign(workers.records_by_rank().begin(), workers.records_by_rank().end());
    counts[0] = r.ran - r.ran_remote;
  }
  const std::string what = sequential ? "tasks by rank: " : "";
  if (counts.size() <= 8) {
    std::vector<std::string> parts;
    for (size_t k = 0; k < counts.size(); ++k)
      parts.push_back(fmt::format("rank {}: {}", k, counts[k]));
    return fmt::format("{}{}; largest message {} B", what, fmt::join(parts, ", "),
                       std::max(workers.largest_request_bytes(), workers.largest_reply_bytes()));
  }
  const auto [lo, hi] = std::minmax_element(counts.begin() + 1, counts.end());
  return fmt::format("{}rank 0: {}, ranks 1-{}: {} to {} each; largest message {} B", what,
                     counts[0], counts.size() - 1, *lo, *hi,
                     std::max(workers.largest_request_bytes(), workers.largest_reply_bytes()));
}

int RunStudy(const StudyArgs& args) {
  Ranks ranks;
  const std::optional<Launch> launch = LaunchFromEnvironment();
  if (launch && launch->size > 1 && !MpiBuilt()) {
    if (launch->rank > 0) throw QuietExit(kExitBadInput);
    throw UsageError(fmt::format(
        "this fotune was built without MPI, but runs as rank {} of {} (mpirun, srun): each "
        "process would run the whole study in one directory. Rebuild fotune with MPI "
        "(libopenmpi-dev, scripts/install-deps.sh; CMake says 'MPI: found'), or run one process "
        "(docs/scaling.md)",
        launch->rank, launch->size));
  }
  if (launch && MpiBuilt()) {
    ranks.job.emplace();
    ranks.rank = ranks.job->rank();
    ranks.size = ranks.job->size();
  }

  studies::LoadedStudy loaded;
  studies::EngineOptions options;
  std::exception_ptr error;
  try {
    loaded = studies::LoadStudy(args.file);
    options.out_dir = args.out_dir.empty() ? "results/" + loaded.study.name : args.out_dir;
    options.threads = args.threads;
    if (ranks.many()) {
      if (args.shard_option->count() > 0) {
        Refuse(
            ranks,
            fmt::format("--shard {}: not under MPI ({} ranks): the ranks share the study's trials "
                        "dynamically; run without --shard (or run shards as separate one-process "
                        "jobs and `fotune merge` them)",
                        args.shard, ranks.size));
      }
      if (args.threads_option->count() > 0 && args.threads == 0) {
        Refuse(ranks,
               fmt::format("--threads 0 (all cores) is not allowed under MPI ({} ranks): ranks "
                           "sharing a node would each take all of its cores; give the threads per "
                           "rank, >= 1 (default under MPI: 1)",
                           ranks.size));
      }
      if (args.threads_option->count() == 0) options.threads = 1;
    }
    options.resume = args.resume;
    options.retry_failed = args.retry_failed;
    options.shard = studies::ParseShard(args.shard);
    options.quiet = args.quiet;
    if (const util::Problems p = options.Validate(); !p.empty()) Refuse(ranks, p.Lines());
    if (args.out_option->count() > 0 && args.out_dir.empty())
      Refuse(ranks, "--out: must not be empty");
  } catch (...) {
    error = std::current_exception();
  }
  if (ranks.many()) {
    // Every rank loads the study itself (the files must be the same on every node).
    if (!ranks.job->AllOk(!error)) {
      const bool root_ok = ranks.job->RootOk(!error);
      if (ranks.rank > 0) {
        if (error && root_ok) {
          try {
            std::rethrow_exception(error);
          } catch (const QuietExit&) {
          } catch (const std::exception& e) {
            std::cerr << fmt::format("fotune: error: rank {}: {}\n", ranks.rank, e.what());
          }
        }
        throw QuietExit(kWorkerRankRefused);
      }
      if (!error) {
        throw UsageError(
            "another rank could not load the study (its error is above): the files "
            "must be the same on every node");
      }
    }
  }
  if (error) std::rethrow_exception(error);

  if (ranks.rank > 0) {
    if (!RunWorkerRank(*ranks.job, loaded.study, options.threads)) {
      throw QuietExit(kWorkerRankRefused);  // rank 0 failed to start the study and says why
    }
    return kExitOk;
  }

  std::unique_ptr<studies::Transport> transport;  // outlives the workers
  std::optional<studies::TransportWorkers> workers;
  if (ranks.many()) {
    transport = MakeMpiTransport(*ranks.job);
    workers.emplace(*transport);
    options.remote = &*workers;
  }
  studies::LoadedStudyRun run;
  try {
    CreateOutputDir(options.out_dir);
    run = studies::RunLoadedStudy(loaded, options);
  } catch (...) {
    if (workers) workers->Cancel();  // a no-op once served
    throw;
  }
  const studies::EngineResult& r = run.engine;
  const std::filesystem::path out(options.out_dir);
  // This shard's finished trials (all of them when unsharded).
  const auto finished =
      std::count_if(r.trials.begin(), r.trials.end(), [](const auto& t) { return t.has_value(); });
  fmt::print(
      "study {} ({}): {} trials finished ({} run now, {} resumed, {} failed, {} missing) "
      "in {:.2f} s on {}\n",
      loaded.study.name, loaded.kind, finished, r.ran, r.skipped, r.failed, r.missing,
      r.wall_time_s,
      workers ? fmt::format("{} ranks x {} threads ({})", ranks.size, r.threads,
                            RankCounts(r, *workers, loaded.study.sequential))
              : fmt::format("{} threads", r.threads));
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
  args->threads_option =
      cmd->add_option("--threads", args->threads,
                      "worker threads (0: all cores); under MPI per rank, >= 1, default 1")
          ->check(CLI::Range(0, util::kMaxThreads))
          ->capture_default_str();
  cmd->add_flag("--resume", args->resume, "continue the journal in the output directory");
  cmd->add_flag("--retry-failed", args->retry_failed, "with --resume: run failed trials again");
  args->shard_option =
      cmd->add_option("--shard", args->shard,
                      "run the slice i/N (trials with index % N == i); not under MPI")
          ->capture_default_str();
  args->out_option =
      cmd->add_option("--out", args->out_dir, "output directory (default results/<study name>)");
  cmd->add_flag("--quiet", args->quiet, "no progress on stderr");
  cmd->add_flag("!--no-plot", args->plot, "do not render the figures");
  return [cmd, args]() { return cmd->parsed() ? RunStudy(*args) : -1; };
}

}  // namespace fotune::cli
