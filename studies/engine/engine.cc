#include "studies/engine/engine.h"

#include <fmt/format.h>
#include <oneapi/tbb/blocked_range.h>
#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/info.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/partitioner.h>
#include <oneapi/tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <exception>
#include <iostream>
#include <optional>
#include <stdexcept>

#include "studies/engine/progress.h"
#include "studies/engine/remote_run.h"
#include "studies/engine/task_board.h"
#include "util/seed.h"
#include "util/validation.h"

namespace fotune::studies {

namespace {

constexpr const char* kJournalName = "trials.jsonl";

TrialRecord RunOne(const TrialFunction& run, int index, uint64_t seed,
                   const std::vector<std::optional<TrialRecord>>* earlier,
                   const TaskMap* map = nullptr) {
  const auto start = std::chrono::steady_clock::now();
  TrialRecord record;
  record.trial = index;
  record.seed = seed;
  try {
    const TrialContext context{index, seed, earlier, map};
    record.result = oneapi::tbb::this_task_arena::isolate([&] { return run(context); });
    record.ok = true;
  } catch (const std::exception& e) {
    record.error = e.what();
    if (record.error.empty()) record.error = "exception with an empty message";
  } catch (...) {
    record.error = "unknown exception (not derived from std::exception)";
  }
  if (!record.ok) record.result = nullptr;
  record.time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return record;
}

// Every record must be one this study and shard would have written.
void CheckRecords(const std::vector<std::optional<TrialRecord>>& slots, const JournalHeader& header,
                  const std::string& where) {
  for (const std::optional<TrialRecord>& record : slots) {
    if (!record) continue;
    if (!header.shard.Owns(record->trial)) {
      throw std::invalid_argument(fmt::format("{}: trial {} does not belong to shard {}", where,
                                              record->trial, header.shard.ToString()));
    }
    if (record->seed != TrialSeed(header.seed, record->trial)) {
      throw std::invalid_argument(fmt::format(
          "{}: trial {} has seed {}, expected {} from study seed {}", where, record->trial,
          record->seed, TrialSeed(header.seed, record->trial), header.seed));
    }
  }
}

bool SameRecord(const TrialRecord& a, const TrialRecord& b) {
  return a.trial == b.trial && a.seed == b.seed && a.ok == b.ok && a.error == b.error &&
         a.result == b.result;
}

}  // namespace

uint64_t TrialSeed(uint64_t study_seed, int index) {
  return util::SplitMix64Seed(study_seed, index);
}

util::Problems Study::Validate() const {
  util::Problems out;
  if (trial_count < 0) out.Add("trial_count", fmt::format("{} must be >= 0", trial_count));
  if (!run) out.Add("run", "the study has no trial function");
  if (finish && !(sequential && evaluate)) {
    out.Add("finish", "only for a sequential study with a task function (evaluate)");
  }
  return out;
}

util::Problems EngineOptions::Validate() const {
  util::Problems out;
  if (out_dir.empty()) out.Add("out_dir", "is required (the study directory)");
  util::CheckThreads(out, "threads", threads);
  if (shard.count < 1 || shard.index < 0 || shard.index >= shard.count) {
    out.Add("shard", fmt::format("{} must be i/N with N >= 1 and 0 <= i < N", shard.ToString()));
  }
  if (retry_failed && !resume) out.Add("retry_failed", "only with resume");
  if (remote && shard.count != 1) {
    out.Add("shard", fmt::format("{}: the trials of a study run by remote workers (MPI ranks) are "
                                 "shared out dynamically and cannot be sharded",
                                 shard.ToString()));
  }
  if (!(log_interval_s > 0)) {
    out.Add("log_interval_s", fmt::format("{} must be > 0", log_interval_s));
  }
  return out;
}

TrialRecord RunTrial(const Study& study, int index) {
  return RunOne(study.run, index, TrialSeed(study.seed, index), nullptr);
}

std::string FormatTaskLine(int64_t id, const nlohmann::json& task) {
  return nlohmann::json::array({id, task})
      .dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

std::string RunTaskLine(const Study& study, std::string_view line) {
  int64_t id = -1;
  std::string error;
  try {
    const nlohmann::json j = nlohmann::json::parse(line);
    if (!j.is_array() || j.size() != 2 || !j[0].is_number_integer()) {
      throw std::invalid_argument("a task line must be [id, task]");
    }
    id = j[0].get<int64_t>();
    if (!study.evaluate) throw std::logic_error("the study has no evaluate function");
    nlohmann::json result =
        oneapi::tbb::this_task_arena::isolate([&] { return study.evaluate(j[1]); });
    return nlohmann::json::array({id, true, std::move(result)})
        .dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  } catch (const std::bad_alloc&) {
    throw;
  } catch (const std::exception& e) {
    error = e.what();
    if (error.empty()) error = "exception with an empty message";
  } catch (...) {
    error = "unknown exception (not derived from std::exception)";
  }
  return nlohmann::json::array({id, false, error})
      .dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

namespace {

// Reads the journal `writer` holds (at `path`) into `trials`, checks that it is `header`'s study
// and shard and that resuming is asked for, drops a torn tail, or starts the journal.
void ReadOrStartJournal(const std::filesystem::path& path, const EngineOptions& options,
                        const JournalHeader& header, JournalWriter& writer,
                        std::vector<std::optional<TrialRecord>>& trials) {
  const std::string where = path.string();
  const JournalContents contents = ReadJournal(path);
  if (contents.header) {
    const JournalHeader& old = *contents.header;
    if (!options.resume) {
      throw std::invalid_argument(fmt::format(
          "{}: a journal exists (study '{}'): resume it (--resume) or remove the directory", where,
          old.study));
    }
    if (old.fingerprint != header.fingerprint) {
      throw std::invalid_argument(fmt::format(
          "{}: fingerprint mismatch: the journal is study '{}' with fingerprint {}, this study has "
          "fingerprint {} (its definition, seed or trial count differ); use another directory",
          where, old.study, old.fingerprint, header.fingerprint));
    }
    if (old.shard != header.shard) {
      throw std::invalid_argument(fmt::format("{}: the journal is shard {}, this run is shard {}",
                                              where, old.shard.ToString(),
                                              header.shard.ToString()));
    }
  }
  trials = contents.Latest(header.trial_count, where);
  CheckRecords(trials, header, where);
  writer.Truncate(contents.header ? contents.valid_bytes : 0);  // drop a torn tail
  if (!contents.header) writer.WriteHeader(header);
}

// A sequential study's trials of `todo`, one at a time in index order; each may use the arena's
// threads inside, and map batches over them and options.remote's workers.
void RunSequential(const Study& study, const EngineOptions& options, const std::vector<int>& todo,
                   oneapi::tbb::task_arena& arena, JournalWriter& writer, Progress& progress,
                   EngineResult& result) {
  TaskBoard board(study, result.threads, options.remote);
  const TaskMap map = [&](const std::vector<nlohmann::json>& tasks) { return board.Map(tasks); };
  const auto loop = [&] {
    arena.execute([&] {
      for (const int index : todo) {
        if (util::IsCancelled(options.cancel) || board.broken()) break;
        const TrialRecord record = RunOne(study.run, index, TrialSeed(study.seed, index),
                                          &result.trials, study.evaluate ? &map : nullptr);
        if (board.broken()) break;  // the serving failed, not the trial: journal nothing
        result.trials[index] = writer.Append(record, result.header.fingerprint);
        progress.Tick(!result.trials[index]->ok);
      }
      const bool complete =
          std::all_of(result.trials.begin(), result.trials.end(),
                      [](const std::optional<TrialRecord>& t) { return t.has_value(); });
      if (study.finish && complete && !board.broken() && !util::IsCancelled(options.cancel)) {
        result.finished = study.finish(result.trials, map);
      }
    });
  };
  if (options.remote) {
    RunSequentialWithRemote(*options.remote, board, loop);
  } else {
    loop();
  }
  result.tasks = board.tasks();
  result.tasks_remote = board.remote();
  result.tasks_local = board.local();
}

// The trials of `todo` on the arena's threads alone.
void RunLocal(const Study& study, const EngineOptions& options, const std::vector<int>& todo,
              oneapi::tbb::task_arena& arena, JournalWriter& writer, Progress& progress,
              EngineResult& result) {
  arena.execute([&] {
    oneapi::tbb::parallel_for(
        oneapi::tbb::blocked_range<size_t>(0, todo.size(), 1),
        [&](const oneapi::tbb::blocked_range<size_t>& range) {
          for (size_t k = range.begin(); k != range.end(); ++k) {
            const int index = todo[k];
            if (util::IsCancelled(options.cancel)) continue;
            const TrialRecord record = RunTrial(study, index);
            // Distinct tasks write distinct slots: no lock needed.
            result.trials[index] = writer.Append(record, result.header.fingerprint);
            progress.Tick(!result.trials[index]->ok);
          }
        },
        oneapi::tbb::simple_partitioner());
  });
}

}  // namespace

EngineResult RunTrials(const Study& study, const EngineOptions& options) {
  // The remote workers wait for work until Serve or Cancel: cancel them on any early error.
  struct CancelUnlessServed {
    RemoteWorkers* remote;
    bool served = false;
    ~CancelUnlessServed() {
      if (remote && !served) remote->Cancel();
    }
  } guard{options.remote};
  util::Problems problems = study.Validate();
  problems.Append(options.Validate());
  util::ThrowIfProblems(problems, "study engine");
  if (study.sequential && options.shard.count != 1) {
    throw std::invalid_argument(fmt::format(
        "--shard {}: this study's trials continue each other (a sequential study, such as "
        "pareto's nsga2 generations) and cannot be sharded; run it whole",
        options.shard.ToString()));
  }
  const auto start = std::chrono::steady_clock::now();
  EngineResult result;
  JournalHeader& header = result.header;
  header.study = study.name;
  header.fingerprint = Fingerprint(study.definition, study.seed, study.trial_count);
  header.seed = study.seed;
  header.trial_count = study.trial_count;
  header.shard = options.shard;
  header.definition = study.definition;

  const std::filesystem::path dir(options.out_dir);
  std::filesystem::create_directories(dir);
  const std::filesystem::path path = dir / kJournalName;
  JournalWriter writer(path, options.sync);  // locks first, then reads
  ReadOrStartJournal(path, options, header, writer, result.trials);

  std::vector<int> todo;
  int owned = 0;
  for (int i = options.shard.index; i < study.trial_count; i += options.shard.count) {
    ++owned;
    const std::optional<TrialRecord>& record = result.trials[i];
    if (!record || (options.retry_failed && !record->ok)) todo.push_back(i);
  }
  result.skipped = owned - static_cast<int>(todo.size());
  result.threads = options.threads > 0 ? options.threads : oneapi::tbb::info::default_concurrency();

  Progress progress(study.name, owned, result.skipped, options.quiet ? nullptr : &std::cerr,
                    StderrIsTerminal(), options.log_interval_s);
  try {
    // Beyond the cores TBB has no workers for the arena unless the global limit is raised.
    std::optional<oneapi::tbb::global_control> allow;
    if (result.threads > oneapi::tbb::info::default_concurrency()) {
      allow.emplace(oneapi::tbb::global_control::max_allowed_parallelism, result.threads);
    }
    oneapi::tbb::task_arena arena(result.threads);
    guard.served = options.remote != nullptr;  // served from here on
    if (options.remote && !study.sequential) {
      result.ran_remote = RunWithRemote(study, options, header, todo, arena, result.threads, writer,
                                        progress, result.trials);
    } else if (study.sequential) {
      RunSequential(study, options, todo, arena, writer, progress, result);
    } else {
      RunLocal(study, options, todo, arena, writer, progress, result);
    }
  } catch (...) {
    progress.Finish();
    throw;
  }
  progress.Finish();
  // Cancelled: the trials that finished are in the journal (a resume runs the rest).
  util::ThrowIfCancelled(options.cancel);

  result.ran = static_cast<int>(todo.size());
  for (int i = options.shard.index; i < study.trial_count; i += options.shard.count) {
    if (!result.trials[i]) {
      ++result.missing;
    } else if (!result.trials[i]->ok) {
      ++result.failed;
    }
  }
  result.wall_time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

std::string ResumedResultError(const std::filesystem::path& out_dir, const std::exception& e) {
  return fmt::format("{}: a resumed trial's result does not hold what fotune writes ({})",
                     (out_dir / kJournalName).string(), e.what());
}

EngineResult RunStudy(const Study& study, const EngineOptions& options) {
  EngineResult result = RunTrials(study, options);
  nlohmann::json kind;
  try {
    if (study.summarize) kind = study.summarize(result.trials);
  } catch (const nlohmann::json::exception& e) {
    if (result.skipped == 0) throw;  // no resumed trial: not the journal's doing
    throw std::invalid_argument(ResumedResultError(options.out_dir, e));
  }
  result.summary = StudySummary(result.header, result.trials, kind);
  WriteStudyOutputs(options.out_dir, result.summary, result.trials);
  return result;
}

MergeReport MergeShards(const std::vector<std::filesystem::path>& inputs,
                        const std::filesystem::path& out_dir) {
  if (inputs.empty()) throw std::invalid_argument("merge: no study directories given");
  // The study lock of the output journal, held until it is replaced: a study running there
  // would otherwise append its remaining trials to the replaced (unlinked) file.
  const std::filesystem::path out_journal = out_dir / kJournalName;
  std::optional<JournalLock> out_lock;
  const auto lock_out = [&](bool create) {
    try {
      out_lock.emplace(out_journal, create);
    } catch (const std::invalid_argument&) {
      throw std::invalid_argument(fmt::format(
          "merge: a study is running in '{}' (it holds the lock of {}): wait for it to end or "
          "stop it, then merge",
          out_dir.string(), out_journal.string()));
    }
  };
  if (std::filesystem::is_regular_file(out_journal)) lock_out(false);
  MergeReport report;
  std::vector<std::optional<TrialRecord>> merged;
  std::vector<size_t> source;  // input that gave each merged record
  bool out_is_input = false;
  for (size_t k = 0; k < inputs.size(); ++k) {
    const std::filesystem::path path = inputs[k] / kJournalName;
    const std::string where = path.string();
    if (!std::filesystem::is_regular_file(path)) {
      throw std::invalid_argument(fmt::format("merge: '{}' has no {} (not a study directory)",
                                              inputs[k].string(), kJournalName));
    }
    const JournalContents contents = ReadJournal(path);
    if (!contents.header) throw std::invalid_argument(where + ": empty journal");
    const JournalHeader& header = *contents.header;
    if (k == 0) {
      report.header = header;
      report.header.shard = Shard{};
      merged.resize(header.trial_count);
      source.resize(header.trial_count);
    } else if (header.fingerprint != report.header.fingerprint) {
      throw std::invalid_argument(fmt::format(
          "merge: fingerprint mismatch: '{}' is study '{}' with fingerprint {}, '{}' is study "
          "'{}' with fingerprint {}: they are different studies",
          inputs[k].string(), header.study, header.fingerprint, inputs[0].string(),
          report.header.study, report.header.fingerprint));
    }
    std::vector<std::optional<TrialRecord>> slots = contents.Latest(header.trial_count, where);
    CheckRecords(slots, header, where);
    for (int i = 0; i < header.trial_count; ++i) {
      if (!slots[i]) continue;
      if (!merged[i]) {
        merged[i] = std::move(slots[i]);
        source[i] = k;
      } else if (SameRecord(*merged[i], *slots[i])) {
        ++report.duplicates;
      } else {
        throw std::invalid_argument(fmt::format(
            "merge: trial {} differs between '{}' and '{}' (same study, different results: "
            "nondeterministic trials?)",
            i, inputs[source[i]].string(), inputs[k].string()));
      }
    }
    std::error_code error;
    if (std::filesystem::equivalent(inputs[k], out_dir, error)) out_is_input = true;
  }
  if (!out_is_input && std::filesystem::exists(out_journal)) {
    throw std::invalid_argument(fmt::format(
        "merge: '{}' exists and is not one of the inputs: remove it, or list '{}' as an input",
        out_journal.string(), out_dir.string()));
  }

  std::vector<TrialRecord> lines;
  for (int i = 0; i < report.header.trial_count; ++i) {
    if (!merged[i]) {
      report.missing.push_back(i);
      continue;
    }
    ++report.merged;
    if (!merged[i]->ok) ++report.failed;
    lines.push_back(*merged[i]);
  }
  std::filesystem::create_directories(out_dir);
  if (!out_lock) {
    lock_out(true);
    if (out_lock->SizeBytes() != 0) {
      throw std::invalid_argument(fmt::format(
          "merge: '{}' appeared while merging (a study started in '{}'?): nothing merged",
          out_journal.string(), out_dir.string()));
    }
  }
  WriteJournalFile(out_journal, report.header, lines);
  WriteStudyOutputs(out_dir, StudySummary(report.header, merged, nullptr), merged);
  return report;
}

}  // namespace fotune::studies
