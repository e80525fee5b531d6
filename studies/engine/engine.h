// The study engine: runs the trials of a study in parallel (oneTBB), deterministically, with a
// journal that survives kill -9, resume, shards and merge. A study kind (multistart, sweep,
// montecarlo, compare) is only a Study: a trial count, a function that runs trial i with its seed
// and returns JSON, and optionally a serial reduction of all results. docs/studies.md is the
// user's view.
//
//   Study study{.name = "ms", .definition = json, .seed = 7, .trial_count = 64,
//               .run = [](const TrialContext& c) { ...own optimiser, seeded with c.seed...; },
//               .summarize = [](const auto& trials) { ...best of trials...; }};
//   EngineOptions options{.out_dir = "results/ms", .threads = 2, .resume = true};
//   EngineResult result = RunStudy(study, options);  // DIR/trials.jsonl, summary.json, trials.csv
//
// Determinism: trial i gets seed TrialSeed(study.seed, i), never anything from the thread; each
// result goes into its own slot by index; reductions run serially in index order afterwards. So
// results, summary.json and trials.csv are byte-identical at any thread count, across resume and
// across shards + merge. The result a study sees is the one parsed back from its journal line (see
// FormatRecordLine), so a resumed trial and a fresh one look the same.
//
// Threads: a tbb::task_arena of options.threads (0: tbb::info::default_concurrency(); more than
// the cores raises TBB's limit with a global_control for the run); one task
// per trial (the trial function builds its own optimiser: nothing may be shared between trials
// unless thread-safe). Each trial runs inside this_task_arena::isolate, so a trial that uses TBB
// itself never picks up another trial while it waits. An exception out of a trial makes a failed
// record with its message (e.what()); the study goes on. Errors that are not a trial's (journal
// I/O) stop the study; finished trials stay in the journal.
//
// Other processes (the worker ranks of an MPI job, docs/scaling.md): with EngineOptions::remote
// the process that holds the journal hands trial indices to them on request, from the same queue
// its own threads take from, and appends the records they send back. Slots by index, journal and
// reductions are as above, so the bytes are the same as in one process. A sequential study's
// trials run here one at a time, but the batches they map (TrialContext::map: a generation's
// population) are shared between this process's threads and the workers the same way, task by
// task, each result into its slot by index.
//
// Errors: bad studies or options, an existing journal without resume, a journal of another study
// (fingerprint) or shard, are std::invalid_argument with a message naming the field or file.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "studies/engine/journal.h"
#include "util/cancel.h"
#include "util/validation.h"

namespace fotune::studies {

struct Study;

// Runs Study::evaluate on every task of a batch and returns the results, result k task k's,
// whoever ran it (TrialContext::map). Throws std::runtime_error with the message of the
// lowest-indexed task that threw, once every task has finished.
using TaskMap =
    std::function<std::vector<nlohmann::json>(const std::vector<nlohmann::json>& tasks)>;
// A pure function of its task (Study::evaluate): the same result in any process that loaded the
// same study, on any thread; thread-safe. Throw to fail the task. Task and result travel as JSON
// text, where a double prints as the shortest text that reads back to the same bits but a
// non-finite one becomes null: encode those (as tuning::EvaluationToJson does).
using TaskFunction = std::function<nlohmann::json(const nlohmann::json& task)>;

// What a trial knows about itself.
struct TrialContext {
  int index = 0;      // 0 <= index < trial_count
  uint64_t seed = 0;  // TrialSeed(study seed, index): seed std::mt19937_64, nlopt::srand, ...
  // A sequential study only (Study::sequential): the records of every trial, by index; the
  // trials before `index` are all finished (resumed or just run; a failed one is a record with
  // ok = false). Null for an ordinary study.
  const std::vector<std::optional<TrialRecord>>* earlier = nullptr;
  // A sequential study with Study::evaluate only (null otherwise): maps a batch of tasks over
  // this process's threads (tbb::parallel_for in the arena) and, with EngineOptions::remote,
  // over the remote workers' too, from one queue. Every task and result goes through its JSON
  // text (FormatTaskLine, RunTaskLine) wherever it runs, so the results are the same bytes
  // however the batch was shared out. Call it from the trial's own thread only.
  const TaskMap* map = nullptr;
};

// Runs one trial; must be safe to call from several threads at once. The result should be a JSON
// object (trials.csv flattens its scalar fields). Throw to report a failed trial.
using TrialFunction = std::function<nlohmann::json(const TrialContext&)>;
// Reduces the finished trials (slots by index, empty where not finished or not in this shard)
// to the "result" object of summary.json. Called once, serially.
using SummaryFunction =
    std::function<nlohmann::json(const std::vector<std::optional<TrialRecord>>& trials)>;

// The (index+1)-th output of splitmix64 started at study_seed (util::SplitMix64Seed; Steele, Lea,
// Flood 2014; the seeding generator of xoshiro): distinct for distinct indices of one study, well
// mixed even for study seeds 0, 1, 2. Requires index >= 0.
uint64_t TrialSeed(uint64_t study_seed, int index);

// Trials run by other processes for the one that holds the journal: the worker ranks of an MPI
// job (studies/remote/serve.h implements it over a transport, cli/mpi_job.h that transport on
// MPI; the engine knows nothing of MPI).
class RemoteWorkers {
 public:
  virtual ~RemoteWorkers() = default;
  // The trials not yet handed out, which the engine's own threads take from too.
  struct TrialQueue {
    std::function<std::optional<int>()> next;  // takes one; nullopt: none left
    std::function<int()> left;                 // how many are not yet taken
    int local_threads = 1;                     // the engine's threads that take from it
  };
  // Serves the workers until every one of them has finished: on request, hands out trial indices
  // taken from `queue` and passes each journal line a worker sends back (FormatRecordLine of its
  // TrialRecord) to `deliver`, which must not throw. Called once by RunTrials once the journal
  // is open, on the calling thread (the one that initialised MPI), while the engine's own
  // threads run trials on another thread.
  virtual void Serve(const TrialQueue& queue,
                     const std::function<void(std::string_view line)>& deliver) = 0;
  // For a sequential study, instead of Serve: serves the workers tasks until every one of them
  // has finished. On request, hands out task lines taken from `next` (FormatTaskLine; nullopt
  // with *finished false: none now, more may come, the worker waits; nullopt with *finished
  // true: none will come, the worker ends) and passes each result line a worker sends back
  // (RunTaskLine's) to `deliver`, which must not throw. Called once by RunTrials on the calling
  // thread while the trials run on another thread; `next` and `deliver` are thread-safe.
  virtual void ServeTasks(const std::function<std::optional<std::string>(bool* finished)>& next,
                          const std::function<void(std::string_view line)>& deliver) = 0;
  // Releases the workers without work when RunTrials fails before Serve (bad options, a locked
  // or foreign journal). Must not throw.
  virtual void Cancel() noexcept = 0;
  // A moment for Serve (ServeTasks) to look at the workers' requests now, so that its own timed
  // looks can be rare (each costs a context switch taken from the trials). Called by RunTrials's
  // threads, on any of them: each time one of them has finished a trial (a task), since that
  // core is switching anyway; when a batch starts; when the trials end; and every 200 us while a
  // batch waits only for the workers' results (this process's threads then have nothing else
  // to do). Thread-safe, cheap; the default does nothing.
  virtual void Nudge() noexcept {}
};

// The line a task travels as: [id, task] (compact JSON, no newline).
std::string FormatTaskLine(int64_t id, const nlohmann::json& task);
// Runs study.evaluate on a task line in an isolated TBB region and returns the result line:
// [id, true, result], or [id, false, "message"] when it threw (or the line is malformed: id -1
// then). Never throws but for std::bad_alloc. What a worker runs for each task, and this
// process's threads too.
std::string RunTaskLine(const Study& study, std::string_view line);

// What is computed: all of it but `name` and the functions enters the fingerprint.
struct Study {
  std::string name = "study";  // for progress lines and summary.json
  nlohmann::json definition;   // what defines the trials: for a study file, the file and the
                               // JSON of every file it refers to (study_file.h)
  uint64_t seed = 1;
  int trial_count = 0;
  TrialFunction run;
  SummaryFunction summarize;  // optional
  // Trials that continue each other (the generations of a genetic algorithm): they run one at a
  // time in index order, trial i seeing the records of trials 0..i-1 (TrialContext::earlier), and
  // may use the arena's threads inside (tbb::parallel_for). Journal, resume and retry are as for
  // any study; a sequential study cannot be sharded (EngineOptions::shard must be 0/1). Not part
  // of the fingerprint (a kind sets it from its definition).
  bool sequential = false;
  // A sequential study's unit of work inside a trial, if it has one (a generation's offspring:
  // one point each): TrialContext::map runs it on the tasks of a batch, in this process and in
  // the remote workers, which hold the same Study. Optional; not part of the fingerprint.
  TaskFunction evaluate;
  // A sequential study with `evaluate` only: work done once every trial has a record (the run is
  // complete), still inside RunTrials, so that `map` spreads its tasks over this process's
  // threads and the remote workers as a trial's batches are (pareto: every front point
  // re-evaluated and step-checked for its exported gain file). Its result is
  // EngineResult::finished, for the kind's outputs. What it throws fails RunTrials as a failed
  // batch's serving would (no summary is written; a resume finishes again), and a cancel
  // during it cancels the run as one during the last trial would. Optional; not part of the
  // fingerprint.
  std::function<nlohmann::json(const std::vector<std::optional<TrialRecord>>& trials,
                               const TaskMap& map)>
      finish;

  // Every problem ({"trial_count", "-1 must be >= 0"}, util/validation.h); empty when fine.
  util::Problems Validate() const;
};

// How it is computed: nothing here changes a result.
struct EngineOptions {
  std::string out_dir;           // the study directory: trials.jsonl, summary.json, trials.csv
  int threads = 0;               // 0: all cores (tbb::info::default_concurrency())
  bool resume = false;           // continue DIR's journal (else an existing journal is an error)
  bool retry_failed = false;     // with resume: run failed trials again (the new line wins)
  Shard shard;                   // run only the trials with index % count == index
  bool quiet = false;            // no progress on stderr
  bool sync = true;              // fdatasync the journal about once a second (JournalWriter)
  double log_interval_s = 30.0;  // plain progress lines (stderr not a terminal): at most this apart
  // Not owned; null (the default): this process runs every trial. Else these workers run trials
  // too (see RemoteWorkers); shard must be 0/1.
  RemoteWorkers* remote = nullptr;
  // Polled before each trial: once set, no further trial starts, the running ones finish (and
  // are journaled), and RunTrials (RunStudy) throws util::Cancelled; a resume runs the rest.
  // Null (the default): never. Not owned.
  const util::CancelFlag* cancel = nullptr;

  util::Problems Validate() const;
};

struct EngineResult {
  JournalHeader header;  // study name, fingerprint, seed, trial count, shard
  // Size trial_count, by index: the finished trials of this shard (resumed or run now).
  std::vector<std::optional<TrialRecord>> trials;
  int ran = 0;            // trials run by this call
  int ran_remote = 0;     // of which run by options.remote's workers
  long tasks = 0;         // tasks mapped by the trials run now (TrialContext::map)
  long tasks_remote = 0;  // of which run by options.remote's workers
  long tasks_local = 0;   // of which run by this process's threads (counted apart: with
                          // tasks_remote it adds up to tasks when every batch completed)
  int skipped = 0;        // trials of this shard already in the journal
  int failed = 0;         // failed records among `trials`
  int missing = 0;        // trials of this shard without a record (0 unless the study was stopped)
  int threads = 0;        // arena size used
  double wall_time_s = 0.0;
  nlohmann::ordered_json summary;  // what RunStudy wrote to summary.json (null after RunTrials)
  nlohmann::json finished;         // Study::finish's result; null when it did not run
};

// Runs trial `index` (0 <= index < trial_count) of a non-sequential study as RunTrials would, with
// seed TrialSeed(study.seed, index), in an isolated TBB region; an exception makes a failed
// record. What an MPI worker rank runs.
TrialRecord RunTrial(const Study& study, int index);

// Opens (or resumes) the journal, runs this shard's unfinished trials, returns all of its records.
// Writes only trials.jsonl. With options.remote, calls remote->Serve exactly once, or
// remote->Cancel when it fails before.
EngineResult RunTrials(const Study& study, const EngineOptions& options);

// summary.json: the study, its fingerprint, seed, trial count and shard, counts of finished, ok,
// failed and missing trials, every failure (trial and error), and `result` (omitted when null).
// Deterministic: no times, no thread counts.
nlohmann::ordered_json StudySummary(const JournalHeader& header,
                                    const std::vector<std::optional<TrialRecord>>& trials,
                                    const nlohmann::json& result);

// Writes DIR/summary.json and DIR/trials.csv (tables.h), each atomically.
void WriteStudyOutputs(const std::filesystem::path& out_dir, const nlohmann::ordered_json& summary,
                       const std::vector<std::optional<TrialRecord>>& trials);

// RunTrials, then study.summarize, then WriteStudyOutputs. A resumed trial whose result is not
// of the shape the study's kind writes (a hand-edited journal) is std::invalid_argument naming
// the journal (ResumedResultError).
EngineResult RunStudy(const Study& study, const EngineOptions& options);
// "OUT/trials.jsonl: a resumed trial's result does not hold what fotune writes (WHAT)".
std::string ResumedResultError(const std::filesystem::path& out_dir, const std::exception& e);

struct MergeReport {
  JournalHeader header;      // of the merged journal: shard 0/1
  int merged = 0;            // distinct finished trials
  int failed = 0;            // of which failed
  int duplicates = 0;        // identical records found in more than one input (ignored)
  std::vector<int> missing;  // trial indices in no input
};

// Joins the journals of `inputs` (study directories, typically one per shard) into
// out_dir/trials.jsonl (shard 0/1, lines by index) and writes summary.json (without "result")
// and trials.csv there. Checks that every journal has the same fingerprint, that a trial found
// twice has the same record, and that out_dir holds no journal unless it is one of the inputs;
// on any problem throws std::invalid_argument before writing anything. It holds the study lock
// of out_dir's journal (JournalLock, the one a running study holds) from before it reads until
// the journal is replaced, and refuses (std::invalid_argument) while a study runs in out_dir.
// Missing trials are not an
// error: `fotune study ... --resume --out DIR` runs them (and writes the kind's outputs).
MergeReport MergeShards(const std::vector<std::filesystem::path>& inputs,
                        const std::filesystem::path& out_dir);

}  // namespace fotune::studies
