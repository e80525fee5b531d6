#include "studies/engine/engine.h"

#include <fmt/format.h>
#include <oneapi/tbb/blocked_range.h>
#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/info.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/partitioner.h>
#include <oneapi/tbb/task_arena.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <exception>
#include <iostream>
#include <mutex>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "studies/engine/progress.h"
#include "studies/engine/tables.h"
#include "util/atomic_file.h"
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

// The batches a sequential study's trials map (TrialContext::map), one at a time: this
// process's threads and the remote workers (through ServeTasks, on another thread) take tasks
// from one cursor; each result line is parsed into its slot by index. Task k of a batch has id
// base + k, ids growing across batches, so that a result is matched to its task exactly.
class TaskBoard {
 public:
  // `remote`: the workers served the board's tasks (nudged as RemoteWorkers::Nudge says), or
  // null.
  TaskBoard(const Study& study, int threads, RemoteWorkers* remote)
      : study_(study), threads_(threads), remote_workers_(remote) {}

  // The trial's thread, inside the arena.
  std::vector<nlohmann::json> Map(const std::vector<nlohmann::json>& tasks) {
    const size_t n = tasks.size();
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      if (broken_) std::rethrow_exception(broken_);
      // Fresh ids even when the last batch was cut short: a late result of it cannot pass for
      // one of this batch.
      base_ = next_id_;
      next_id_ += static_cast<int64_t>(n);
      lines_.clear();
      for (size_t k = 0; k < n; ++k) lines_.push_back(FormatTaskLine(base_ + k, tasks[k]));
      results_.assign(n, nlohmann::json());
      out_.assign(n, 0);
      cursor_ = done_ = 0;
    }
    Nudge();  // workers waiting for this batch get their tasks now
    // However Map ends (a task that throws out of RunTaskLine, such as std::bad_alloc, a broken
    // board), its batch is retired: nothing more of it is handed out, and results of it that
    // come back later are dropped (Deliver) instead of being taken for a bug.
    struct Retire {
      TaskBoard& board;
      ~Retire() {
        const std::lock_guard<std::mutex> lock(board.mutex_);
        board.cursor_ = board.lines_.size();
        board.retired_below_ = board.next_id_;
      }
    } retire{*this};
    oneapi::tbb::parallel_for(
        0, threads_,
        [&](int) {
          while (const std::optional<size_t> k = TakeLocal()) {
            nlohmann::json result = nlohmann::json::parse(RunTaskLine(study_, lines_[*k]));
            {
              const std::lock_guard<std::mutex> lock(mutex_);
              results_[*k] = std::move(result);
              ++done_;
              ++local_;
            }
            Nudge();
          }
        },
        oneapi::tbb::simple_partitioner());
    std::unique_lock<std::mutex> lock(mutex_);
    // Only the workers' results are missing, and this process's threads are idle: look at the
    // requests often (a look here takes nothing from a trial).
    const auto all_in = [&] { return done_ == n || broken_; };
    while (remote_workers_ && !done_cv_.wait_for(lock, std::chrono::microseconds(200), all_in)) {
      lock.unlock();
      Nudge();
      lock.lock();
    }
    done_cv_.wait(lock, all_in);
    if (broken_) std::rethrow_exception(broken_);
    tasks_ += static_cast<long>(n);
    lines_.clear();
    std::vector<nlohmann::json> out(n);
    for (size_t k = 0; k < n; ++k) {
      nlohmann::json& r = results_[k];
      if (!r[1].get<bool>()) {
        throw std::runtime_error(r[2].get<std::string>());  // the first failed task's message
      }
      out[k] = std::move(r[2]);
    }
    return out;
  }

  // The serving thread: a task for a remote worker.
  std::optional<std::string> Next(bool* finished) {
    const std::lock_guard<std::mutex> lock(mutex_);
    *finished = finished_;
    if (broken_ || cursor_ >= lines_.size()) return std::nullopt;
    out_[cursor_] = 1;
    return lines_[cursor_++];
  }

  // The serving thread: a remote worker's result line. Throws std::invalid_argument for a line
  // that is not the result of a task handed out and not yet returned.
  void Deliver(std::string_view line) {
    const std::string where = "a worker rank's task result";
    nlohmann::json r;
    try {
      r = nlohmann::json::parse(line);
    } catch (const nlohmann::json::exception& e) {
      throw std::invalid_argument(fmt::format("{}: not JSON: {}", where, e.what()));
    }
    if (!r.is_array() || r.size() != 3 || !r[0].is_number_integer() || !r[1].is_boolean() ||
        (!r[1].get<bool>() && !r[2].is_string())) {
      throw std::invalid_argument(where + ": must be [id, true, result] or [id, false, message]");
    }
    const int64_t id = r[0].get<int64_t>();
    const std::lock_guard<std::mutex> lock(mutex_);
    if (id >= 0 && id < retired_below_ && (id < base_ || cursor_ >= lines_.size())) {
      // A task of a batch that Map has left (retired): nobody waits for it.
      if (id >= base_ && id - base_ < static_cast<int64_t>(out_.size())) out_[id - base_] = 0;
      return;
    }
    if (id < base_ || id - base_ >= static_cast<int64_t>(lines_.size()) || !out_[id - base_]) {
      throw std::invalid_argument(
          fmt::format("{}: task {} was not handed out (a bug in fotune){}", where, id,
                      r[1].get<bool>() ? "" : ": " + r[2].get<std::string>()));
    }
    const size_t k = static_cast<size_t>(id - base_);
    out_[k] = 0;
    results_[k] = std::move(r);
    ++done_;
    ++remote_;
    done_cv_.notify_all();
  }

  // No batch will come (the trials ended): Next says finished.
  void Finish() {
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      finished_ = true;
    }
    Nudge();
  }
  // The serving failed: Map throws `error` instead of waiting for results that will not come.
  void Break(std::exception_ptr error) {
    const std::lock_guard<std::mutex> lock(mutex_);
    if (!broken_) broken_ = error;
    finished_ = true;
    done_cv_.notify_all();
  }  // not nudged: Break runs on the serving thread, or before Finish on the trials' thread
  bool broken() {
    const std::lock_guard<std::mutex> lock(mutex_);
    return broken_ != nullptr;
  }
  long tasks() const { return tasks_; }
  long remote() const { return remote_; }
  long local() const { return local_; }

 private:
  void Nudge() {
    if (remote_workers_) remote_workers_->Nudge();
  }
  std::optional<size_t> TakeLocal() {
    const std::lock_guard<std::mutex> lock(mutex_);
    if (broken_ || cursor_ >= lines_.size()) return std::nullopt;
    return cursor_++;
  }

  const Study& study_;
  const int threads_;
  RemoteWorkers* const remote_workers_;
  std::mutex mutex_;
  std::condition_variable done_cv_;
  std::vector<std::string> lines_;       // the batch's task lines
  std::vector<nlohmann::json> results_;  // parsed result lines, by index
  std::vector<char> out_;                // handed to a remote worker, not yet returned
  size_t cursor_ = 0, done_ = 0;
  int64_t base_ = 0, next_id_ = 0;  // id of the batch's task 0; of the next batch's
  int64_t retired_below_ = 0;       // every id below belongs to a batch Map has left
  bool finished_ = false;
  std::exception_ptr broken_;
  long tasks_ = 0, remote_ = 0, local_ = 0;
};

// The trials of `todo` shared between this process's `threads` (on a thread of their own) and
// options.remote's workers (served on the calling thread), from one queue. Returns how many the
// workers ran. The first error (journal I/O, a bad record from a worker) stops handing out
// trials; it is rethrown once the workers and the threads have finished.
int RunWithRemote(const Study& study, const EngineOptions& options, const JournalHeader& header,
                  const std::vector<int>& todo, oneapi::tbb::task_arena& arena, int threads,
                  JournalWriter& writer, Progress& progress,
                  std::vector<std::optional<TrialRecord>>& trials) {
  std::atomic<size_t> cursor{0};
  std::atomic<bool> stop{false};
  std::mutex error_mutex;
  std::exception_ptr error;
  const auto fail = [&](std::exception_ptr e) {
    const std::lock_guard<std::mutex> lock(error_mutex);
    if (!error) error = e;
    stop = true;
  };
  const auto next = [&]() -> std::optional<int> {
    if (stop || (util::IsCancelled(options.cancel))) return std::nullopt;
    const size_t k = cursor.fetch_add(1);
    if (k >= todo.size()) return std::nullopt;
    return todo[k];
  };
  std::thread local([&] {
    try {
      arena.execute([&] {
        oneapi::tbb::parallel_for(
            0, threads,
            [&](int) {
              while (const std::optional<int> index = next()) {
                const TrialRecord record = RunTrial(study, *index);
                trials[*index] = writer.Append(record, header.fingerprint);
                progress.Tick(!trials[*index]->ok);
                options.remote->Nudge();
              }
            },
            oneapi::tbb::simple_partitioner());
      });
    } catch (...) {
      fail(std::current_exception());
    }
  });
  // Handed to a worker and not yet returned; touched only on this thread.
  std::vector<char> out(study.trial_count, 0);
  int remote = 0;
  const std::string where = "a worker rank's record";
  try {
    RemoteWorkers::TrialQueue queue;
    queue.next = [&]() -> std::optional<int> {
      const std::optional<int> index = next();
      if (index) out[*index] = 1;
      return index;
    };
    queue.left = [&] {
      const size_t taken = cursor.load();
      return taken >= todo.size() ? 0 : static_cast<int>(todo.size() - taken);
    };
    queue.local_threads = threads;
    options.remote->Serve(queue, [&](std::string_view line) {
      if (stop) return;
      try {
        std::string fingerprint;
        TrialRecord record = ParseRecordLine(line, where, &fingerprint);
        if (fingerprint != header.fingerprint) {
          throw std::invalid_argument(fmt::format(
              "{}: fingerprint {} differs from the study's {}: the ranks did not load the "
              "same study (files differ between the nodes?)",
              where, fingerprint, header.fingerprint));
        }
        if (record.trial < 0 || record.trial >= study.trial_count || !out[record.trial] ||
            record.seed != TrialSeed(header.seed, record.trial)) {
          throw std::invalid_argument(
              fmt::format("{}: trial {} with seed {} was not handed out (a bug in fotune)", where,
                          record.trial, record.seed));
        }
        out[record.trial] = 0;
        writer.AppendLine(line);
        const int index = record.trial;
        trials[index] = std::move(record);
        progress.Tick(!trials[index]->ok);
        ++remote;
      } catch (...) {
        fail(std::current_exception());
      }
    });
  } catch (...) {
    fail(std::current_exception());
  }
  local.join();
  if (error) std::rethrow_exception(error);
  return remote;
}

// A sequential study's trials (`loop`) on a thread of their own while `remote` is served their
// batches' tasks on the calling thread. The first error (the trials', a bad result line) is
// rethrown once both have finished.
void RunSequentialWithRemote(RemoteWorkers& remote, TaskBoard& board,
                             const std::function<void()>& loop) {
  std::mutex error_mutex;
  std::exception_ptr error;
  const auto fail = [&](std::exception_ptr e) {
    {
      const std::lock_guard<std::mutex> lock(error_mutex);
      if (!error) error = e;
    }
    board.Break(e);
  };
  std::thread local([&] {
    try {
      loop();
    } catch (...) {
      fail(std::current_exception());
    }
    board.Finish();
  });
  try {
    remote.ServeTasks([&](bool* finished) { return board.Next(finished); },
                      [&](std::string_view line) {
                        if (board.broken()) return;
                        try {
                          board.Deliver(line);
                        } catch (...) {
                          fail(std::current_exception());
                        }
                      });
  } catch (...) {
    fail(std::current_exception());
  }
  local.join();
  if (error) std::rethrow_exception(error);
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
  if (threads < 0) out.Add("threads", fmt::format("{} must be >= 0 (0 = all cores)", threads));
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
  const std::string where = path.string();
  JournalWriter writer(path, options.sync);  // locks first, then reads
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
  result.trials = contents.Latest(study.trial_count, where);
  CheckRecords(result.trials, header, where);
  writer.Truncate(contents.header ? contents.valid_bytes : 0);  // drop a torn tail
  if (!contents.header) writer.WriteHeader(header);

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
    if (options.remote && !study.sequential) {
      guard.served = true;
      result.ran_remote = RunWithRemote(study, options, header, todo, arena, result.threads, writer,
                                        progress, result.trials);
    } else if (study.sequential) {
      // One trial at a time, in index order; each may use the arena's threads inside, and map
      // batches over them and the remote workers.
      TaskBoard board(study, result.threads, options.remote);
      const TaskMap map = [&](const std::vector<nlohmann::json>& tasks) {
        return board.Map(tasks);
      };
      const auto loop = [&] {
        arena.execute([&] {
          for (const int index : todo) {
            if (util::IsCancelled(options.cancel) || board.broken()) break;
            const TrialRecord record = RunOne(study.run, index, TrialSeed(study.seed, index),
                                              &result.trials, study.evaluate ? &map : nullptr);
            if (board.broken()) break;  // the serving failed, not the trial: journal nothing
            result.trials[index] = writer.Append(record, header.fingerprint);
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
        guard.served = true;
        RunSequentialWithRemote(*options.remote, board, loop);
      } else {
        loop();
      }
      result.tasks = board.tasks();
      result.tasks_remote = board.remote();
      result.tasks_local = board.local();
    } else {
      arena.execute([&] {
        oneapi::tbb::parallel_for(
            oneapi::tbb::blocked_range<size_t>(0, todo.size(), 1),
            [&](const oneapi::tbb::blocked_range<size_t>& range) {
              for (size_t k = range.begin(); k != range.end(); ++k) {
                const int index = todo[k];
                if (util::IsCancelled(options.cancel)) continue;
                const TrialRecord record = RunTrial(study, index);
                // Distinct tasks write distinct slots: no lock needed.
                result.trials[index] = writer.Append(record, header.fingerprint);
                progress.Tick(!result.trials[index]->ok);
              }
            },
            oneapi::tbb::simple_partitioner());
      });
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

nlohmann::ordered_json StudySummary(const JournalHeader& header,
                                    const std::vector<std::optional<TrialRecord>>& trials,
                                    const nlohmann::json& result) {
  int in_shard = 0, finished = 0, failed = 0;
  nlohmann::ordered_json failures = nlohmann::ordered_json::array();
  for (int i = 0; i < header.trial_count; ++i) {
    if (!header.shard.Owns(i)) continue;
    ++in_shard;
    if (i >= static_cast<int>(trials.size()) || !trials[i]) continue;
    ++finished;
    if (!trials[i]->ok) {
      ++failed;
      failures.push_back({{"trial", i}, {"error", trials[i]->error}});
    }
  }
  nlohmann::ordered_json summary;
  summary["study"] = header.study;
  summary["fingerprint"] = header.fingerprint;
  summary["seed"] = header.seed;
  summary["trial_count"] = header.trial_count;
  summary["shard"] = header.shard.ToString();
  summary["trials"] = {{"in_shard", in_shard},
                       {"finished", finished},
                       {"ok", finished - failed},
                       {"failed", failed},
                       {"missing", in_shard - finished}};
  summary["failures"] = std::move(failures);
  if (!result.is_null()) summary["result"] = result;
  return summary;
}

void WriteStudyOutputs(const std::filesystem::path& out_dir, const nlohmann::ordered_json& summary,
                       const std::vector<std::optional<TrialRecord>>& trials) {
  util::WriteFileAtomically(
      out_dir / "summary.json",
      summary.dump(2, ' ', false, nlohmann::ordered_json::error_handler_t::replace) + "\n");
  std::ostringstream csv;
  WriteTrialsCsv(csv, trials);
  util::WriteFileAtomically(out_dir / "trials.csv", csv.str());
}

EngineResult RunStudy(const Study& study, const EngineOptions& options) {
  EngineResult result = RunTrials(study, options);
  const nlohmann::json kind = study.summarize ? study.summarize(result.trials) : nlohmann::json();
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
