// Tests of the study engine: determinism across thread counts, resume, kill -9 and resume,
// shards + merge, failing trials, torn journal lines, fingerprints, bad options, tables, progress.
#include "studies/engine/engine.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <memory>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>

#include "studies/engine/progress.h"
#include "studies/engine/tables.h"
#include "tests/studies/toy_study.h"

namespace fotune::studies {
namespace {

using testing::MakeToyStudy;
namespace fs = std::filesystem;

// A fresh directory per test, removed afterwards.
class EngineTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    root_ = fs::path(::testing::TempDir()) /
            ("fotune_engine_" + std::to_string(::getpid()) + "_" + info->name());
    fs::remove_all(root_);
    fs::create_directories(root_);
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(root_);
  }
  std::string Dir(const std::string& name) const { return (root_ / name).string(); }

  fs::path root_;
};

EngineOptions Options(const std::string& dir, int threads = 2) {
  EngineOptions options;
  options.out_dir = dir;
  options.threads = threads;
  options.quiet = true;
  options.sync = false;
  return options;
}

std::string ReadFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

std::vector<std::string> Lines(const fs::path& path) {
  std::vector<std::string> lines;
  std::istringstream in(ReadFile(path));
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

// What must be identical between two runs of a study: everything but time_s.
std::string Comparable(const std::vector<std::optional<TrialRecord>>& trials) {
  std::string out;
  for (const auto& record : trials) {
    if (!record) {
      out += "-\n";
      continue;
    }
    TrialRecord copy = *record;
    copy.time_s = 0;
    out += FormatRecordLine(copy, "") + "\n";
  }
  return out;
}

// Summary, table and records of two study directories are byte-identical.
void ExpectSameOutputs(const std::string& a, const std::string& b) {
  EXPECT_EQ(ReadFile(fs::path(a) / "summary.json"), ReadFile(fs::path(b) / "summary.json"));
  EXPECT_EQ(ReadFile(fs::path(a) / "trials.csv"), ReadFile(fs::path(b) / "trials.csv"));
  const JournalContents journal_a = ReadJournal(fs::path(a) / "trials.jsonl");
  const JournalContents journal_b = ReadJournal(fs::path(b) / "trials.jsonl");
  ASSERT_TRUE(journal_a.header && journal_b.header);
  EXPECT_EQ(journal_a.header->fingerprint, journal_b.header->fingerprint);
  EXPECT_EQ(Comparable(journal_a.Latest(journal_a.header->trial_count, a)),
            Comparable(journal_b.Latest(journal_b.header->trial_count, b)));
}

TEST(TrialSeed, IsSplitMix64) {
  // Reference outputs of splitmix64 seeded with 0 (Vigna's splitmix64.c).
  EXPECT_EQ(TrialSeed(0, 0), 0xe220a8397b1dcdafULL);
  EXPECT_EQ(TrialSeed(0, 1), 0x6e789e6aa1b965f4ULL);
  EXPECT_EQ(TrialSeed(0, 2), 0x06c45d188009454fULL);
  std::set<uint64_t> seeds;
  for (int i = 0; i < 10000; ++i) seeds.insert(TrialSeed(1, i));
  EXPECT_EQ(seeds.size(), 10000u);
  EXPECT_NE(TrialSeed(1, 5), TrialSeed(2, 5));
}

TEST_F(EngineTest, ResultsAreBitwiseEqualAtOneAndTwoThreads) {
  Study study = MakeToyStudy(48, 4000, 11);
  std::atomic<int> running{0}, max_running{0};
  const TrialFunction toy = study.run;
  study.run = [&](const TrialContext& context) {
    const int now = ++running;
    int seen = max_running.load();
    while (now > seen && !max_running.compare_exchange_weak(seen, now)) {
    }
    nlohmann::json result = toy(context);
    --running;
    return result;
  };
  const EngineResult one = RunStudy(study, Options(Dir("one"), 1));
  EXPECT_EQ(max_running.load(), 1);
  max_running = 0;
  const EngineResult two = RunStudy(study, Options(Dir("two"), 2));
  EXPECT_LE(max_running.load(), 2);
  EXPECT_EQ(one.ran, 48);
  EXPECT_EQ(two.ran, 48);
  EXPECT_EQ(two.threads, 2);
  ASSERT_EQ(one.trials.size(), 48u);
  for (int i = 0; i < 48; ++i) {
    ASSERT_TRUE(one.trials[i] && two.trials[i]) << i;
    EXPECT_EQ(one.trials[i]->seed, TrialSeed(11, i));
    EXPECT_EQ(one.trials[i]->result.dump(), two.trials[i]->result.dump()) << "trial " << i;
    // The engine's copy is the journal's: doubles survive the text round trip bit for bit.
    EXPECT_EQ(one.trials[i]->result["weighted_sum"].get<double>(),
              testing::ToyTrial({i, TrialSeed(11, i)}, 4000)["weighted_sum"].get<double>());
  }
  ExpectSameOutputs(Dir("one"), Dir("two"));
  // Different seeds give different results (the comparison above can fail).
  const EngineResult other = RunTrials(MakeToyStudy(48, 4000, 12), Options(Dir("other")));
  EXPECT_NE(other.trials[0]->result.dump(), one.trials[0]->result.dump());
}

// Set by a test that needs the remote to take part of a failing batch: a local thread that takes
// a failing task of MakeMappingStudy then waits (up to 20 s) until the remote has taken one
// too, so that a failure comes back from the remote whatever the scheduling.
std::atomic<bool> g_wait_for_remote_failure{false};
std::atomic<int> g_remote_failing_tasks{0};
// Set by a test that needs the remote to take part of finish's tasks (ids from 60 on): while
// g_finish_mapping is set, a local evaluation waits (up to 20 s) until the remote has taken one.
std::atomic<bool> g_finish_mapping{false};
std::atomic<int> g_remote_finish_tasks{0};

// Remote workers in this process (what an MPI worker rank does, without MPI): Serve takes
// indices from `next` and delivers each record's journal line, on the calling thread.
class FakeRemote : public RemoteWorkers {
 public:
  FakeRemote(const Study& study, std::string fingerprint)
      : study_(study), fingerprint_(std::move(fingerprint)) {}
  void Serve(const TrialQueue& queue,
             const std::function<void(std::string_view)>& deliver) override {
    ++served;
    local_threads = queue.local_threads;
    while (const std::optional<int> index = queue.next()) {
      ++handed_out;
      left_after_each.push_back(queue.left());
      TrialRecord record = RunTrial(study_, *index);
      if (corrupt_seed) ++record.seed;
      deliver(FormatRecordLine(record, fingerprint_));
    }
  }
  // Runs every task it gets, polling while the trials choose their next batch.
  void ServeTasks(const std::function<std::optional<std::string>(bool*)>& next,
                  const std::function<void(std::string_view)>& deliver) override {
    ++served;
    bool finished = false;
    while (true) {
      if (const std::optional<std::string> line = next(&finished)) {
        ++tasks;
        task_ids.push_back(std::stoll(line->substr(1)));  // [id,task]
        if (task_ids.back() >= 60) ++g_remote_finish_tasks;
        if (line->find(",-") != std::string::npos) ++g_remote_failing_tasks;  // [id,-x]
        std::string result = RunTaskLine(study_, *line);
        if (result.find(",false,") != std::string::npos) ++failed_results;
        if (corrupt_seed && tasks == 3) result = "[123456" + result.substr(result.find(','));
        deliver(result);
      } else if (finished) {
        return;
      } else {
        std::this_thread::sleep_for(std::chrono::microseconds(50));
      }
    }
  }
  void Cancel() noexcept override { ++cancelled; }
  void Nudge() noexcept override { ++nudges; }

  int served = 0, cancelled = 0, handed_out = 0, tasks = 0, failed_results = 0;
  int local_threads = 0;
  std::vector<int> left_after_each;  // queue.left() after each index Serve took
  std::vector<int64_t> task_ids;     // of the tasks ServeTasks ran
  std::atomic<int> nudges{0};
  bool corrupt_seed = false;

 private:
  const Study& study_;
  std::string fingerprint_;
};

TEST_F(EngineTest, RemoteWorkersShareTheTrialsAndTheBytesAreThoseOfOneProcess) {
  const Study study = MakeToyStudy(48, 4000, 11);
  RunStudy(study, Options(Dir("one"), 1));
  FakeRemote remote(study, Fingerprint(study.definition, study.seed, study.trial_count));
  EngineOptions options = Options(Dir("remote"), 1);
  options.remote = &remote;
  const EngineResult r = RunStudy(study, options);
  EXPECT_EQ(remote.served, 1);
  EXPECT_EQ(remote.cancelled, 0);
  EXPECT_EQ(r.ran, 48);
  EXPECT_EQ(r.ran_remote, remote.handed_out);
  // Both sides ran trials: the remote asks at once, and each trial takes a while.
  EXPECT_GT(r.ran_remote, 0);
  EXPECT_LT(r.ran_remote, 48);
  // Each trial the engine's own threads finished woke the serving loop once.
  EXPECT_EQ(remote.nudges, r.ran - r.ran_remote);
  // The queue says how many are left, falling to 0, and who else takes from it.
  EXPECT_EQ(remote.local_threads, 1);
  ASSERT_FALSE(remote.left_after_each.empty());
  EXPECT_TRUE(std::is_sorted(remote.left_after_each.rbegin(), remote.left_after_each.rend()));
  EXPECT_LT(remote.left_after_each.front(), 48);
  EXPECT_GE(remote.left_after_each.back(), 0);
  ExpectSameOutputs(Dir("one"), Dir("remote"));
  EXPECT_EQ(Lines(fs::path(Dir("remote")) / "trials.jsonl").size(), 49u);
}

TEST_F(EngineTest, ABadRemoteRecordStopsTheStudyAndKeepsTheGoodOnes) {
  const Study study = MakeToyStudy(24, 4000, 11);
  FakeRemote remote(study, Fingerprint(study.definition, study.seed, study.trial_count));
  remote.corrupt_seed = true;
  EngineOptions options = Options(Dir("bad"), 1);
  options.remote = &remote;
  try {
    RunTrials(study, options);
    ADD_FAILURE() << "a record with a wrong seed was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("was not handed out"), std::string::npos) << e.what();
  }
  // The remote's first record stopped the handing out; the journal holds only good records.
  const JournalContents journal = ReadJournal(fs::path(Dir("bad")) / "trials.jsonl");
  ASSERT_TRUE(journal.header);
  EXPECT_LT(journal.records.size(), 24u);
  for (const TrialRecord& record : journal.records) {
    EXPECT_EQ(record.seed, TrialSeed(11, record.trial));
  }
}

TEST_F(EngineTest, RemoteWorkersAreCancelledWhenTheStudyCannotStart) {
  const Study study = MakeToyStudy(4, 100, 1);
  RunTrials(study, Options(Dir("done")));
  FakeRemote remote(study, "");
  EngineOptions options = Options(Dir("done"));
  options.remote = &remote;  // a journal exists and there is no --resume
  EXPECT_THROW(RunTrials(study, options), std::invalid_argument);
  EXPECT_EQ(remote.served, 0);
  EXPECT_EQ(remote.cancelled, 1);
  options.resume = true;
  options.shard = Shard{0, 2};  // remote workers and shards do not mix
  EXPECT_THROW(RunTrials(study, options), std::invalid_argument);
  EXPECT_EQ(remote.cancelled, 2);
}

// A sequential study whose trials map batches of tasks: trial i maps 12 tasks derived from
// trial i-1's result (a chain, as NSGA-II's generations); a task of value < 0 throws, which
// fails the trial of trial_to_fail: every one of its tasks throws (task k has the value -(k + 1),
// after the same work as the others), so that whichever side takes a task of that batch
// returns a failure, and the message the trial records tells which failure was kept.
Study MakeMappingStudy(int trial_to_fail) {
  Study study;
  study.name = "mapping";
  study.definition = {{"toy", "mapping"}, {"fail", trial_to_fail}};
  study.seed = 3;
  study.trial_count = 5;
  study.sequential = true;
  study.evaluate = [](const nlohmann::json& task) {
    const double x = task.get<double>();
    double y = x;
    for (int k = 0; k < 20000; ++k) y = std::sin(y + 0.1 * k) * 1.0001 + x * 1e-3;
    if (x < 0 && g_wait_for_remote_failure) {
      const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(20);
      while (g_remote_failing_tasks == 0 && std::chrono::steady_clock::now() < until) {
        std::this_thread::sleep_for(std::chrono::microseconds(100));
      }
    }
    if (g_finish_mapping) {
      const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(20);
      while (g_remote_finish_tasks == 0 && std::chrono::steady_clock::now() < until) {
        std::this_thread::sleep_for(std::chrono::microseconds(100));
      }
    }
    if (x < 0) throw std::runtime_error("task " + task.dump() + " refused");
    return nlohmann::json{{"y", y}};
  };
  study.run = [trial_to_fail](const TrialContext& t) {
    double start = 0.5;
    if (t.index > 0) start = (*t.earlier)[t.index - 1]->result.value("sum", 0.25);
    std::vector<nlohmann::json> tasks;
    for (int k = 0; k < 12; ++k)
      tasks.push_back(start + 0.01 * k + static_cast<double>(t.seed % 7));
    if (t.index == trial_to_fail) {
      for (int k = 0; k < 12; ++k) tasks[k] = -static_cast<double>(k + 1);
    }
    const std::vector<nlohmann::json> results = (*t.map)(tasks);
    double sum = 0;
    nlohmann::json ys = nlohmann::json::array();
    for (const nlohmann::json& r : results) {
      sum += r["y"].get<double>();
      ys.push_back(r["y"]);
    }
    return nlohmann::json{{"sum", sum}, {"ys", ys}};
  };
  return study;
}

// Study::finish runs once the run is complete, maps its tasks like a trial's batches (over the
// remote workers too) and its result is EngineResult::finished, the same however it was shared.
TEST_F(EngineTest, FinishMapsItsTasksOnceEveryTrialHasARecord) {
  Study study = MakeMappingStudy(-1);
  const auto calls = std::make_shared<std::atomic<int>>(0);
  const auto wait_for_remote = std::make_shared<bool>(false);
  study.finish = [calls, wait_for_remote](const std::vector<std::optional<TrialRecord>>& trials,
                                          const TaskMap& map) {
    ++*calls;
    std::vector<nlohmann::json> tasks;  // 12, as a trial's batches
    for (const auto& t : trials) {
      for (int k = 0; k < 12 / 5 + 1 && tasks.size() < 12; ++k) {
        tasks.push_back(t->result["sum"].get<double>() + 0.5 * k);
      }
    }
    // With the remote: the local side waits for it to take one, whatever the scheduling.
    g_finish_mapping = *wait_for_remote;
    g_remote_finish_tasks = 0;
    std::vector<nlohmann::json> results = map(tasks);
    g_finish_mapping = false;
    return nlohmann::json(results);
  };
  const EngineResult one = RunTrials(study, Options(Dir("one"), 1));
  ASSERT_TRUE(one.finished.is_array());
  ASSERT_EQ(one.finished.size(), 12u);
  EXPECT_EQ(one.tasks, 60 + 12);
  // Task k's result is evaluate(its task), computed here again.
  for (size_t k = 0; k < 12; ++k) {
    const double task = one.trials[k / 3]->result["sum"].get<double>() + 0.5 * (k % 3);
    EXPECT_EQ(one.finished[k], study.evaluate(task)) << k;
  }
  FakeRemote remote(study, "");
  EngineOptions options = Options(Dir("remote"), 1);
  options.remote = &remote;
  *wait_for_remote = true;
  const EngineResult r = RunTrials(study, options);
  *wait_for_remote = false;
  EXPECT_EQ(r.finished, one.finished);
  EXPECT_EQ(r.tasks, 72);
  // The remote took some of finish's tasks (ids 60 to 71), as it does of each batch of 12.
  EXPECT_TRUE(std::any_of(remote.task_ids.begin(), remote.task_ids.end(),
                          [](int64_t id) { return id >= 60; }));
  // A resumed complete run finishes again, with no trial to run.
  EngineOptions resume = Options(Dir("one"), 2);
  resume.resume = true;
  const EngineResult again = RunTrials(study, resume);
  EXPECT_EQ(again.ran, 0);
  EXPECT_EQ(again.finished, one.finished);
  EXPECT_EQ(*calls, 3);
  // An incomplete run (cancelled before its first trial) does not finish.
  util::CancelFlag cancel;
  cancel.Cancel();
  EngineOptions cancelled = Options(Dir("cancelled"), 1);
  cancelled.cancel = &cancel;
  EXPECT_THROW(RunTrials(study, cancelled), util::Cancelled);
  EXPECT_EQ(*calls, 3);
  // Only a sequential study with a task function may have one.
  Study plain = MakeToyStudy(4, 100, 1);
  plain.finish = study.finish;
  EXPECT_NE(plain.Validate().Lines().find("finish"), std::string::npos);
}

TEST_F(EngineTest, ASequentialStudyMapsItsBatchesOverTheRemoteWorkersWithTheBytesOfOneProcess) {
  const Study study = MakeMappingStudy(-1);
  const EngineResult one = RunStudy(study, Options(Dir("one"), 1));
  EXPECT_EQ(one.tasks, 60);
  EXPECT_EQ(one.tasks_remote, 0);
  RunStudy(study, Options(Dir("two"), 2));
  ExpectSameOutputs(Dir("one"), Dir("two"));
  FakeRemote remote(study, "");
  EngineOptions options = Options(Dir("remote"), 1);
  options.remote = &remote;
  const EngineResult r = RunStudy(study, options);
  EXPECT_EQ(remote.served, 1);
  EXPECT_EQ(remote.handed_out, 0);  // no trial: tasks
  EXPECT_EQ(r.ran, 5);
  EXPECT_EQ(r.ran_remote, 0);
  EXPECT_EQ(r.tasks, 60);
  EXPECT_EQ(r.tasks_remote, remote.tasks);
  EXPECT_GT(r.tasks_remote, 0);
  EXPECT_LT(r.tasks_remote, 60);
  EXPECT_EQ(r.failed, 0);
  ExpectSameOutputs(Dir("one"), Dir("remote"));
}

TEST_F(EngineTest, AThrowingTaskFailsItsTrialLocallyOrRemotely) {
  const Study study = MakeMappingStudy(2);
  const EngineResult one = RunStudy(study, Options(Dir("one"), 2));
  ASSERT_TRUE(one.trials[2] && !one.trials[2]->ok);
  // The lowest-indexed failure's message, whichever thread failed first.
  EXPECT_EQ(one.trials[2]->error, "task -1.0 refused");
  EXPECT_EQ(one.failed, 3);  // trial 2, and 3 and 4, which continue it
  FakeRemote remote(study, "");
  EngineOptions options = Options(Dir("remote"), 1);
  options.remote = &remote;
  g_remote_failing_tasks = 0;
  g_wait_for_remote_failure = true;
  const EngineResult r = RunStudy(study, options);
  g_wait_for_remote_failure = false;
  EXPECT_GT(r.tasks_remote, 0);
  // Every task of trial 2 fails: the remote took some (the local thread waited for it to), sent
  // failures back, and the trial keeps task 0's message all the same.
  EXPECT_GT(remote.failed_results, 0);
  ASSERT_TRUE(r.trials[2] && !r.trials[2]->ok);
  EXPECT_EQ(r.trials[2]->error, "task -1.0 refused");
  ExpectSameOutputs(Dir("one"), Dir("remote"));
}

TEST_F(EngineTest, ABadRemoteTaskResultStopsTheStudyAndJournalsNoFailure) {
  const Study study = MakeMappingStudy(-1);
  FakeRemote remote(study, "");
  remote.corrupt_seed = true;  // its 3rd result has another task's id
  EngineOptions options = Options(Dir("bad"), 1);
  options.remote = &remote;
  try {
    RunTrials(study, options);
    ADD_FAILURE() << "a result of a task not handed out was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("task 123456 was not handed out"), std::string::npos)
        << e.what();
  }
  // The trials before the bad result are journaled; the one it broke is not a failed record.
  const JournalContents journal = ReadJournal(fs::path(Dir("bad")) / "trials.jsonl");
  ASSERT_TRUE(journal.header);
  EXPECT_LT(journal.records.size(), 5u);
  for (const TrialRecord& record : journal.records) EXPECT_TRUE(record.ok) << record.error;
  options.resume = true;
  options.remote = nullptr;
  const EngineResult resumed = RunStudy(study, options);
  EXPECT_EQ(resumed.failed, 0);
  RunStudy(study, Options(Dir("one"), 1));
  ExpectSameOutputs(Dir("one"), Dir("bad"));
}

// N threads run N trials at once, also beyond the cores (2 here): each trial waits for the others.
TEST_F(EngineTest, NThreadsRunNTrialsAtOnce) {
  for (const int threads : {2, 4}) {
    std::mutex mutex;
    std::condition_variable arrived;
    int count = 0;
    Study study;
    study.trial_count = threads;
    study.run = [&](const TrialContext&) {
      std::unique_lock lock(mutex);
      ++count;
      arrived.notify_all();
      const bool met =
          arrived.wait_for(lock, std::chrono::seconds(10), [&] { return count == threads; });
      return nlohmann::json{{"met", met}};
    };
    const std::string dir = Dir(std::to_string(threads) + "-threads");
    const EngineResult result = RunTrials(study, Options(dir, threads));
    for (int i = 0; i < threads; ++i) {
      EXPECT_TRUE(result.trials[i]->result["met"].get<bool>()) << threads << " threads";
    }
  }
}

TEST_F(EngineTest, ResumeSkipsFinishedTrialsAndGivesTheSameResults) {
  const Study study = MakeToyStudy(30, 2000, 5);
  RunStudy(study, Options(Dir("full")));

  // A journal with a scattered third of the trials, as a killed parallel run leaves it.
  const std::vector<std::string> lines = Lines(fs::path(Dir("full")) / "trials.jsonl");
  ASSERT_EQ(lines.size(), 31u);
  fs::create_directories(Dir("part"));
  std::set<int> kept;
  {
    std::ofstream out(fs::path(Dir("part")) / "trials.jsonl");
    out << lines[0] << "\n";
    for (size_t k = 1; k < lines.size(); k += 3) {
      out << lines[k] << "\n";
      kept.insert(nlohmann::json::parse(lines[k])["trial"].get<int>());
    }
  }
  ASSERT_EQ(kept.size(), 10u);

  Study counting = study;
  std::mutex mutex;
  std::set<int> called;
  counting.run = [&](const TrialContext& context) {
    {
      std::lock_guard lock(mutex);
      called.insert(context.index);
    }
    return study.run(context);
  };
  // Without --resume an existing journal is an error, and nothing runs.
  try {
    RunStudy(counting, Options(Dir("part")));
    ADD_FAILURE() << "expected an error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("--resume"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(called.empty());

  EngineOptions options = Options(Dir("part"));
  options.resume = true;
  const EngineResult resumed = RunStudy(counting, options);
  EXPECT_EQ(resumed.skipped, 10);
  EXPECT_EQ(resumed.ran, 20);
  EXPECT_EQ(called.size(), 20u);
  for (int i : kept) EXPECT_EQ(called.count(i), 0u) << "finished trial " << i << " ran again";
  ExpectSameOutputs(Dir("full"), Dir("part"));
  EXPECT_EQ(Lines(fs::path(Dir("part")) / "trials.jsonl").size(), 31u);

  // Resuming a finished study runs nothing.
  called.clear();
  EXPECT_EQ(RunStudy(counting, options).ran, 0);
  EXPECT_TRUE(called.empty());
}

// A cancel flag set during a run (a front end's Ctrl-C): no trial starts after it, the running
// ones finish into the journal, RunStudy throws util::Cancelled and writes no summary, and a
// resume finishes the study with the bits of an uninterrupted run.
TEST_F(EngineTest, CancelStopsStartingTrialsAndResumeFinishesTheStudy) {
  const Study study = MakeToyStudy(30, 2000, 5);
  RunStudy(study, Options(Dir("full")));
  for (const bool sequential : {false, true}) {
    const std::string dir = Dir(sequential ? "cancelled-sequential" : "cancelled");
    util::CancelFlag cancel;
    Study cancelling = study;
    cancelling.sequential = sequential;
    std::atomic<int> started{0};
    cancelling.run = [&](const TrialContext& context) {
      if (++started == 5) cancel.Cancel();  // trial 5 (and any running) still finishes
      return study.run(context);
    };
    EngineOptions options = Options(dir, 2);
    options.cancel = &cancel;
    EXPECT_THROW(RunStudy(cancelling, options), util::Cancelled);
    EXPECT_FALSE(fs::exists(fs::path(dir) / "summary.json"));
    const std::vector<std::string> lines = Lines(fs::path(dir) / "trials.jsonl");
    EXPECT_GE(lines.size(), 1u + 5u);
    EXPECT_LE(lines.size(), 1u + 5u + 2u) << "trials started after the flag was set";
    for (size_t k = 1; k < lines.size(); ++k) {
      EXPECT_TRUE(nlohmann::json::parse(lines[k])["ok"].get<bool>()) << lines[k];
    }
    EngineOptions resume = Options(dir, 2);
    resume.resume = true;
    const EngineResult resumed = RunStudy(study, resume);
    EXPECT_EQ(resumed.skipped, static_cast<int>(lines.size()) - 1);
    EXPECT_EQ(resumed.ran + resumed.skipped, 30);
    ExpectSameOutputs(Dir("full"), dir);
  }
}

// Spawns study_kill_helper; returns its pid.
pid_t SpawnHelper(const std::vector<std::string>& args) {
  std::vector<std::string> all = {FOTUNE_STUDY_KILL_HELPER};
  all.insert(all.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& arg : all) argv.push_back(arg.data());
  argv.push_back(nullptr);
  pid_t pid = -1;
  const int error = ::posix_spawn(&pid, argv[0], nullptr, nullptr, argv.data(), ::environ);
  EXPECT_EQ(error, 0) << "cannot start " << argv[0];
  return pid;
}

TEST_F(EngineTest, KillMinus9MidRunThenResumeLosesNothing) {
  constexpr int kTrials = 40, kWork = 3000;
  constexpr uint64_t kSeed = 21;
  RunStudy(MakeToyStudy(kTrials, kWork, kSeed), Options(Dir("reference")));

  // 40 trials of >= 50 ms on 2 threads: >= 1 s; kill it once 8 are in the journal.
  const fs::path journal = fs::path(Dir("killed")) / "trials.jsonl";
  const pid_t pid = SpawnHelper(
      {Dir("killed"), std::to_string(kTrials), std::to_string(kWork), std::to_string(kSeed), "50"});
  ASSERT_GT(pid, 0);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (std::chrono::steady_clock::now() < deadline) {
    const std::string text = fs::exists(journal) ? ReadFile(journal) : "";
    if (std::count(text.begin(), text.end(), '\n') >= 1 + 8) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  ASSERT_EQ(::kill(pid, SIGKILL), 0);
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL)
      << "the helper ended before it was killed (status " << status << ")";

  const JournalContents before = ReadJournal(journal);
  const int finished = static_cast<int>(before.records.size());
  ASSERT_GE(finished, 8);
  ASSERT_LT(finished, kTrials) << "the helper finished everything before the kill";
  EXPECT_FALSE(fs::exists(fs::path(Dir("killed")) / "summary.json"));
  {  // and a torn write, as a kill in the middle of write(2) would leave it
    std::ofstream out(journal, std::ios::app);
    out << R"({"trial":39,"seed":12345,"ok":tr)";
  }

  Study counting = MakeToyStudy(kTrials, kWork, kSeed);
  std::atomic<int> calls{0};
  const TrialFunction toy = counting.run;
  counting.run = [&](const TrialContext& context) {
    ++calls;
    return toy(context);
  };
  EngineOptions options = Options(Dir("killed"));
  options.resume = true;
  const EngineResult resumed = RunStudy(counting, options);
  EXPECT_EQ(resumed.skipped, finished);
  EXPECT_EQ(calls.load(), kTrials - finished);
  ExpectSameOutputs(Dir("reference"), Dir("killed"));
  const std::vector<std::string> lines = Lines(journal);
  EXPECT_EQ(lines.size(), 1u + kTrials);
  EXPECT_FALSE(ReadJournal(journal).torn_tail);

  // The helper itself resumes too (a finished study: nothing to run, exit 0).
  const pid_t again = SpawnHelper({Dir("killed"), std::to_string(kTrials), std::to_string(kWork),
                                   std::to_string(kSeed), "0", "--resume"});
  ASSERT_EQ(::waitpid(again, &status, 0), again);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << status;
  ExpectSameOutputs(Dir("reference"), Dir("killed"));
}

TEST_F(EngineTest, ShardsMergedEqualASingleRun) {
  Study study = MakeToyStudy(25, 1500, 3);
  study.summarize = nullptr;  // merge writes the engine's summary only
  RunStudy(study, Options(Dir("single")));

  for (int i = 0; i < 2; ++i) {
    EngineOptions options = Options(Dir("shard" + std::to_string(i)));
    options.shard = {i, 2};
    const EngineResult shard = RunStudy(study, options);
    EXPECT_EQ(shard.ran, i == 0 ? 13 : 12);
    for (int t = 0; t < 25; ++t) EXPECT_EQ(shard.trials[t].has_value(), t % 2 == i) << t;
  }
  // Resuming a shard directory as another shard is an error.
  EngineOptions wrong = Options(Dir("shard0"));
  wrong.resume = true;
  wrong.shard = {1, 2};
  EXPECT_THROW(RunTrials(study, wrong), std::invalid_argument);

  const MergeReport report = MergeShards({Dir("shard1"), Dir("shard0")}, Dir("merged"));
  EXPECT_EQ(report.merged, 25);
  EXPECT_TRUE(report.missing.empty());
  EXPECT_EQ(report.header.shard, (Shard{0, 1}));
  ExpectSameOutputs(Dir("single"), Dir("merged"));

  // The merged directory is a finished study: resume runs nothing.
  EngineOptions resume = Options(Dir("merged"));
  resume.resume = true;
  EXPECT_EQ(RunStudy(study, resume).ran, 0);
  ExpectSameOutputs(Dir("single"), Dir("merged"));

  // One shard only: the rest is missing, and resume fills it in.
  const MergeReport half = MergeShards({Dir("shard0")}, Dir("half"));
  EXPECT_EQ(half.merged, 13);
  ASSERT_EQ(half.missing.size(), 12u);
  EXPECT_EQ(half.missing[0], 1);
  resume.out_dir = Dir("half");
  EXPECT_EQ(RunStudy(study, resume).ran, 12);
  ExpectSameOutputs(Dir("single"), Dir("half"));

  // An existing journal that is not an input is never overwritten.
  try {
    MergeShards({Dir("shard0")}, Dir("single"));
    ADD_FAILURE() << "expected an error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("not one of the inputs"), std::string::npos);
  }
}

TEST_F(EngineTest, MergeIntoTheDirectoryOfARunningStudyIsRefusedAndLosesNothing) {
  constexpr int kTrials = 40, kWork = 3000;
  constexpr uint64_t kSeed = 23;
  RunStudy(MakeToyStudy(kTrials, kWork, kSeed), Options(Dir("reference")));
  EngineOptions odd = Options(Dir("odd"));
  odd.shard = {1, 2};
  RunStudy(MakeToyStudy(kTrials, kWork, kSeed), odd);

  // A study runs in "running" (40 trials of >= 50 ms on 2 threads: >= 1 s); once a few trials
  // are in its journal, merge the other shard into that directory, with it as an input.
  const fs::path journal = fs::path(Dir("running")) / "trials.jsonl";
  const pid_t pid = SpawnHelper({Dir("running"), std::to_string(kTrials), std::to_string(kWork),
                                 std::to_string(kSeed), "50"});
  ASSERT_GT(pid, 0);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (std::chrono::steady_clock::now() < deadline) {
    const std::string text = fs::exists(journal) ? ReadFile(journal) : "";
    if (std::count(text.begin(), text.end(), '\n') >= 1 + 4) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  bool refused = false;
  try {
    MergeShards({Dir("running"), Dir("odd")}, Dir("running"));
  } catch (const std::invalid_argument& e) {
    refused = true;
    EXPECT_NE(std::string(e.what()).find("a study is running in"), std::string::npos) << e.what();
  }
  const size_t lines_at_merge = Lines(journal).size();
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << status;
  ASSERT_LT(lines_at_merge, 1u + kTrials) << "the study ended before the merge: nothing tested";
  EXPECT_TRUE(refused) << "merge replaced the journal of a running study";

  // Every trial of the study is in the journal that its directory holds.
  ExpectSameOutputs(Dir("reference"), Dir("running"));
  EXPECT_EQ(Lines(journal).size(), 1u + kTrials);
  // Once the study has ended, the same merge goes through (a finished study: nothing missing).
  const MergeReport report = MergeShards({Dir("running"), Dir("odd")}, Dir("running"));
  EXPECT_EQ(report.merged, kTrials);
  EXPECT_TRUE(report.missing.empty());
}

TEST_F(EngineTest, AFailingTrialIsRecordedAndTheOthersFinish) {
  Study study = MakeToyStudy(12, 500, 9);
  const TrialFunction toy = study.run;
  std::atomic<int> calls{0};
  study.run = [&](const TrialContext& context) -> nlohmann::json {
    ++calls;
    if (context.index == 3)
      throw std::runtime_error("boom at 3, seed " + std::to_string(context.seed));
    if (context.index == 5) throw 42;
    return toy(context);
  };
  const EngineResult result = RunStudy(study, Options(Dir("s")));
  EXPECT_EQ(result.ran, 12);
  EXPECT_EQ(result.failed, 2);
  EXPECT_EQ(result.missing, 0);
  ASSERT_TRUE(result.trials[3] && result.trials[5]);
  EXPECT_FALSE(result.trials[3]->ok);
  EXPECT_EQ(result.trials[3]->error, "boom at 3, seed " + std::to_string(TrialSeed(9, 3)));
  EXPECT_NE(result.trials[5]->error.find("unknown exception"), std::string::npos);
  for (int i = 0; i < 12; ++i) {
    if (i != 3 && i != 5) {
      EXPECT_TRUE(result.trials[i]->ok) << i;
    }
  }
  EXPECT_EQ(result.summary["trials"]["failed"], 2);
  EXPECT_EQ(result.summary["failures"][0]["trial"], 3);
  EXPECT_EQ(result.summary["failures"][1]["trial"], 5);
  const std::string csv = ReadFile(fs::path(Dir("s")) / "trials.csv");
  EXPECT_NE(csv.find(",false,\"boom at 3, seed "), std::string::npos) << csv;

  // Failed trials are finished trials: resume runs nothing, unless asked to retry them.
  EngineOptions options = Options(Dir("s"));
  options.resume = true;
  calls = 0;
  EXPECT_EQ(RunStudy(study, options).ran, 0);
  options.retry_failed = true;
  study.run = toy;
  const EngineResult retried = RunStudy(study, options);
  EXPECT_EQ(retried.ran, 2);
  EXPECT_EQ(retried.failed, 0);
  EXPECT_TRUE(retried.trials[3]->ok);
  EXPECT_EQ(RunStudy(study, options).ran, 0);
}

TEST_F(EngineTest, JournalWithATornLastLineReadsItsCompleteLines) {
  const Study study = MakeToyStudy(4, 100, 1);
  RunTrials(study, Options(Dir("s")));
  const fs::path journal = fs::path(Dir("s")) / "trials.jsonl";
  std::vector<std::string> lines = Lines(journal);
  ASSERT_EQ(lines.size(), 5u);
  const std::string complete = lines[0] + "\n" + lines[1] + "\n" + lines[2] + "\n";
  {
    std::ofstream out(journal, std::ios::trunc | std::ios::binary);
    out << complete << lines[3].substr(0, lines[3].size() / 2);
  }
  const JournalContents contents = ReadJournal(journal);
  ASSERT_TRUE(contents.header);
  EXPECT_EQ(contents.header->trial_count, 4);
  EXPECT_EQ(contents.records.size(), 2u);
  EXPECT_TRUE(contents.torn_tail);
  EXPECT_EQ(contents.valid_bytes, complete.size());

  // Resume cuts the torn tail before appending: every line parses afterwards.
  EngineOptions options = Options(Dir("s"));
  options.resume = true;
  EXPECT_EQ(RunTrials(study, options).ran, 2);
  const JournalContents after = ReadJournal(journal);
  EXPECT_FALSE(after.torn_tail);
  EXPECT_EQ(after.records.size(), 4u);

  // A malformed line that is not the last is an error naming the file and line.
  {
    std::ofstream out(journal, std::ios::trunc | std::ios::binary);
    out << lines[0] << "\n" << lines[1] << "\n{\"trial\": oops\n" << lines[2] << "\n";
  }
  try {
    ReadJournal(journal);
    ADD_FAILURE() << "expected an error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("trials.jsonl:3"), std::string::npos) << e.what();
  }
}

TEST_F(EngineTest, FingerprintMismatchOnResumeAndMergeIsAnError) {
  const Study a = MakeToyStudy(6, 100, 1);
  Study b = MakeToyStudy(6, 101, 1);  // another definition
  RunTrials(a, Options(Dir("a")));
  RunTrials(b, Options(Dir("b")));
  const std::string fa = Fingerprint(a.definition, a.seed, a.trial_count);
  const std::string fb = Fingerprint(b.definition, b.seed, b.trial_count);
  EXPECT_NE(fa, fb);
  EXPECT_EQ(fa.size(), 16u);
  EXPECT_NE(fa, Fingerprint(a.definition, a.seed + 1, a.trial_count));
  EXPECT_NE(fa, Fingerprint(a.definition, a.seed, a.trial_count + 1));
  // Key order in the definition does not matter.
  EXPECT_EQ(fa, Fingerprint(nlohmann::json::parse(R"({"work":100,"kind":"toy"})"), 1, 6));

  EngineOptions options = Options(Dir("a"));
  options.resume = true;
  try {
    RunTrials(b, options);
    ADD_FAILURE() << "expected an error";
  } catch (const std::invalid_argument& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("fingerprint mismatch"), std::string::npos) << message;
    EXPECT_NE(message.find(fa), std::string::npos) << message;
    EXPECT_NE(message.find(fb), std::string::npos) << message;
  }
  try {
    MergeShards({Dir("a"), Dir("b")}, Dir("m"));
    ADD_FAILURE() << "expected an error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("fingerprint mismatch"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(fs::path(Dir("m")) / "trials.jsonl"));

  // A line of study b pasted into a's journal is caught by its own fingerprint.
  const std::vector<std::string> lines_b = Lines(fs::path(Dir("b")) / "trials.jsonl");
  {
    std::ofstream out(fs::path(Dir("a")) / "trials.jsonl", std::ios::app);
    out << lines_b[1] << "\n";
  }
  EXPECT_THROW(ReadJournal(fs::path(Dir("a")) / "trials.jsonl"), std::invalid_argument);
}

TEST_F(EngineTest, BadOptionsGiveClearErrors) {
  EngineOptions options = Options(Dir("s"));
  options.threads = -1;
  EXPECT_NE(options.Validate().Lines().find("threads: -1"), std::string::npos);
  options.threads = 0;
  options.shard = {2, 2};
  EXPECT_NE(options.Validate().Lines().find("shard: 2/2"), std::string::npos);
  options.shard = {0, 0};
  EXPECT_NE(options.Validate().Lines().find("shard"), std::string::npos);
  options.shard = {};
  EXPECT_TRUE(options.Validate().empty());
  options.out_dir = "";
  EXPECT_NE(options.Validate().Lines().find("out_dir"), std::string::npos);

  Study study = MakeToyStudy(3, 10, 1);
  study.trial_count = -2;
  EXPECT_NE(study.Validate().Lines().find("trial_count: -2"), std::string::npos);

  options = Options(Dir("s"));
  options.threads = -3;
  try {
    RunTrials(MakeToyStudy(3, 10, 1), options);
    ADD_FAILURE() << "expected an error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("threads: -3"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(Dir("s")));

  EXPECT_EQ(ParseShard("1/4"), (Shard{1, 4}));
  EXPECT_EQ(ParseShard("0/1"), (Shard{0, 1}));
  for (const char* bad : {"", "1", "a/b", "1/0", "2/2", "5/2", "-1/2", "1/2x", " 1/2", "1//2", "1/",
                          "/2", "99999999999/2"}) {
    try {
      ParseShard(bad);
      ADD_FAILURE() << "accepted '" << bad << "'";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("--shard"), std::string::npos) << e.what();
    }
  }

  // Two processes (here: two writers) on one study directory.
  fs::create_directories(Dir("locked"));
  JournalWriter first(fs::path(Dir("locked")) / "trials.jsonl", false);
  EXPECT_THROW(RunTrials(MakeToyStudy(3, 10, 1), Options(Dir("locked"))), std::invalid_argument);
}

TEST_F(EngineTest, TrialsCsvFlattensScalarsSortedByIndex) {
  std::vector<std::optional<TrialRecord>> trials(4);
  trials[2] = TrialRecord{
      2,
      22,
      true,
      "",
      nlohmann::json::parse(
          R"({"cost": 0.1, "best": {"x": [1, 2.5], "name": "a,b"}, "big": [1,2,3,4,5,6,7,8,9,10,
          11,12,13,14,15,16,17,18,19,20,21,22,23,24,25,26,27,28,29,30,31,32,33], "flag": true,
          "trial": 7, "none": null})"),
      0.5};
  trials[0] = TrialRecord{0, 11, true, "", nlohmann::json::parse(R"({"extra": "q\"uote"})"), 0.1};
  trials[3] = TrialRecord{3, 33, false, "bad\nthing", nullptr, 0.2};
  std::ostringstream csv;
  WriteTrialsCsv(csv, trials);
  EXPECT_EQ(csv.str(),
            "trial,seed,ok,error,extra,best.name,best.x[0],best.x[1],cost,flag,none,result.trial\n"
            "0,11,true,,\"q\"\"uote\",,,,,,,\n"
            "2,22,true,,,\"a,b\",1,2.5,0.1,true,,7\n"
            "3,33,false,\"bad\nthing\",,,,,,,,\n");

  // Non-finite numbers become null at once, as a resumed run would read them.
  Study study;
  study.trial_count = 1;
  study.run = [](const TrialContext&) { return nlohmann::json{{"x", std::nan("")}}; };
  const EngineResult result = RunTrials(study, Options(Dir("nan")));
  EXPECT_TRUE(result.trials[0]->ok);
  EXPECT_TRUE(result.trials[0]->result["x"].is_null());
}

TEST(Progress, PlainLinesEveryTenthAndAtTheEnd) {
  std::ostringstream out;
  Progress progress("demo", 20, 0, &out, /*terminal=*/false, /*interval_s=*/1e9);
  for (int i = 0; i < 20; ++i) progress.Tick(i == 4);
  progress.Finish();
  progress.Finish();
  const std::string text = out.str();
  EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 10) << text;
  EXPECT_NE(text.find("demo: 2/20 trials (10%)"), std::string::npos) << text;
  EXPECT_NE(text.find("demo: 20/20 trials (100%)"), std::string::npos) << text;
  EXPECT_NE(text.find("1 failed"), std::string::npos) << text;

  std::ostringstream bar;
  Progress tty("demo", 4, 2, &bar, /*terminal=*/true);
  tty.Tick(false);
  tty.Tick(false);
  tty.Finish();
  EXPECT_NE(bar.str().find("demo [####################] 4/4 100%"), std::string::npos) << bar.str();
  EXPECT_EQ(bar.str().back(), '\n');
  EXPECT_EQ(FormatDuration(3723), "1:02:03");
  EXPECT_EQ(FormatDuration(75), "1:15");
}

// Manual: ./studies_engine_test --gtest_also_run_disabled_tests --gtest_filter='*Speedup*'
TEST_F(EngineTest, DISABLED_SpeedupOfTwoThreads) {
  const Study study = MakeToyStudy(64, 400000, 2);
  EngineOptions one = Options(Dir("one"), 1);
  EngineOptions two = Options(Dir("two"), 2);
  one.sync = two.sync = true;
  const std::clock_t c0 = std::clock();
  const double t1 = RunStudy(study, one).wall_time_s;
  const std::clock_t c1 = std::clock();
  const double t2 = RunStudy(study, two).wall_time_s;
  const std::clock_t c2 = std::clock();
  std::printf(
      "64 CPU-bound trials: 1 thread %.3f s (cpu %.3f s), 2 threads %.3f s (cpu %.3f s), "
      "speedup %.2f\n",
      t1, double(c1 - c0) / CLOCKS_PER_SEC, t2, double(c2 - c1) / CLOCKS_PER_SEC, t1 / t2);
  ExpectSameOutputs(Dir("one"), Dir("two"));
  EXPECT_GE(t1 / t2, 1.8);
}

}  // namespace
}  // namespace fotune::studies
