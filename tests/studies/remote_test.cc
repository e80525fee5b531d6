// The remote-worker protocol (studies/remote) without MPI: rank 0's serving (TransportWorkers)
// and the worker loop (RunWorker) of every other rank, each on a thread of its own, over an
// in-memory transport (fake_transport.h). What `fotune study` does under mpirun, checked in one
// process: the bytes of a one-process run for a plain and a sequential study, a cancelled start,
// and a worker that dies mid-trial.
#include <gtest/gtest.h>
#include <oneapi/tbb/global_control.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <mutex>
#include <sstream>
#include <thread>

#include "studies/engine/engine.h"
#include "studies/remote/serve.h"
#include "studies/remote/worker.h"
#include "tests/studies/fake_transport.h"
#include "tests/studies/toy_study.h"

namespace fotune::studies {
namespace {

namespace fs = std::filesystem;
using testing::FakeNetwork;
using testing::MakeToyStudy;

class RemoteEngineTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    root_ = fs::path(::testing::TempDir()) /
            ("fotune_remote_" + std::to_string(::getpid()) + "_" + info->name());
    fs::remove_all(root_);
    fs::create_directories(root_);
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(root_);
  }
  std::string Dir(const std::string& name) const { return (root_ / name).string(); }

  fs::path root_;
};

EngineOptions Options(const std::string& dir, int threads = 1) {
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

// A record as two runs must both have written it: all but time_s.
std::string Comparable(const TrialRecord& record) {
  TrialRecord copy = record;
  copy.time_s = 0;
  return FormatRecordLine(copy, "");
}

// Summary, table and records (but their times) of two study directories are byte-identical.
void ExpectSameOutputs(const std::string& a, const std::string& b) {
  EXPECT_EQ(ReadFile(fs::path(a) / "summary.json"), ReadFile(fs::path(b) / "summary.json"));
  EXPECT_EQ(ReadFile(fs::path(a) / "trials.csv"), ReadFile(fs::path(b) / "trials.csv"));
  const JournalContents journal_a = ReadJournal(fs::path(a) / "trials.jsonl");
  const JournalContents journal_b = ReadJournal(fs::path(b) / "trials.jsonl");
  ASSERT_TRUE(journal_a.header && journal_b.header);
  const int n = journal_a.header->trial_count;
  const auto slots_a = journal_a.Latest(n, a), slots_b = journal_b.Latest(n, b);
  ASSERT_EQ(slots_a.size(), slots_b.size());
  for (size_t i = 0; i < slots_a.size(); ++i) {
    ASSERT_TRUE(slots_a[i] && slots_b[i]) << "trial " << i;
    EXPECT_EQ(Comparable(*slots_a[i]), Comparable(*slots_b[i]));
  }
}

// One in-memory job: rank 0 runs RunStudy(studies[0], options) with a TransportWorkers, rank k > 0
// RunWorker(studies[k]) on one thread. The studies are the same but for what their functions do
// besides computing (waiting, killing a rank), so that every rank sees the same fingerprint.
struct Job {
  std::optional<EngineResult> result;   // rank 0's, unless it threw
  std::string error;                    // what rank 0 threw
  std::vector<std::optional<int>> ran;  // by rank > 0: what RunWorker returned
  std::vector<std::string> worker_errors;
  std::vector<int> records_by_rank;
  std::vector<long> tasks_by_rank;
};

Job RunJob(FakeNetwork& net, const std::vector<Study>& studies, EngineOptions options) {
  const int size = static_cast<int>(studies.size());
  // Each worker's arena wants a TBB thread of its own, beside rank 0's: more than the cores.
  oneapi::tbb::global_control allow(oneapi::tbb::global_control::max_allowed_parallelism, 16);
  Job job;
  job.ran.resize(size);
  job.worker_errors.resize(size);
  std::mutex mutex;
  std::condition_variable cv;
  int ended = 0;
  const auto end = [&] {
    const std::lock_guard<std::mutex> lock(mutex);
    ++ended;
    cv.notify_all();
  };
  const Study& study = studies[0];
  const std::string fingerprint = Fingerprint(study.definition, study.seed, study.trial_count);
  std::vector<std::thread> ranks;
  for (int k = 1; k < size; ++k) {
    ranks.emplace_back([&, k] {
      try {
        job.ran[k] = RunWorker(net.rank(k), studies[k], fingerprint, 1);
      } catch (const std::exception& e) {
        job.worker_errors[k] = e.what();
      }
      end();
    });
  }
  ranks.emplace_back([&] {
    TransportWorkers workers(net.rank(0));
    options.remote = &workers;
    try {
      job.result = RunStudy(study, options);
    } catch (const std::exception& e) {
      job.error = e.what();
    }
    job.records_by_rank = workers.records_by_rank();
    job.tasks_by_rank = workers.tasks_by_rank();
    end();
  });
  {
    // A safety net only: a job that hangs (a bug) fails here instead of at ctest's timeout.
    std::unique_lock<std::mutex> lock(mutex);
    if (!cv.wait_for(lock, std::chrono::seconds(120), [&] { return ended == size; })) {
      std::cerr << "RunJob: the in-memory job hangs (" << ended << " of " << size
                << " ranks ended)\n";
      std::abort();
    }
  }
  for (std::thread& rank : ranks) rank.join();
  return job;
}

int Sum(const std::vector<std::optional<int>>& ran) {
  int sum = 0;
  for (const std::optional<int>& n : ran) sum += n.value_or(0);
  return sum;
}

TEST_F(RemoteEngineTest, APlainStudyOnThreeRanksHasTheBytesOfOneProcess) {
  const Study study = MakeToyStudy(48, 4000, 11);
  RunStudy(study, Options(Dir("one")));
  FakeNetwork net(3);
  const Job job = RunJob(net, {study, study, study}, Options(Dir("ranks")));
  ASSERT_TRUE(job.result) << job.error;
  EXPECT_EQ(job.result->ran, 48);
  // Every rank ended normally, and what the workers say they ran is what rank 0 received.
  for (int k = 1; k < 3; ++k) {
    ASSERT_TRUE(job.ran[k]) << job.worker_errors[k];
    EXPECT_EQ(*job.ran[k], job.records_by_rank[k]);
  }
  EXPECT_EQ(Sum(job.ran), job.result->ran_remote);
  ExpectSameOutputs(Dir("one"), Dir("ranks"));
  // One header and one line per trial: nothing ran twice.
  const JournalContents journal = ReadJournal(fs::path(Dir("ranks")) / "trials.jsonl");
  EXPECT_EQ(journal.records.size(), 48u);
}

// A sequential study whose 5 trials each map a batch of 12 tasks derived from the previous
// trial's result (a chain, as NSGA-II's generations).
Study MakeChainStudy() {
  Study study;
  study.name = "chain";
  study.definition = {{"toy", "chain"}};
  study.seed = 3;
  study.trial_count = 5;
  study.sequential = true;
  study.evaluate = [](const nlohmann::json& task) {
    const double x = task.get<double>();
    double y = x;
    for (int k = 0; k < 20000; ++k) y = std::sin(y + 0.1 * k) * 1.0001 + x * 1e-3;
    return nlohmann::json{{"y", y}};
  };
  study.run = [](const TrialContext& t) {
    double start = 0.5;
    if (t.index > 0) start = (*t.earlier)[t.index - 1]->result.value("sum", 0.25);
    std::vector<nlohmann::json> tasks;
    for (int k = 0; k < 12; ++k)
      tasks.push_back(start + 0.01 * k + static_cast<double>(t.seed % 7));
    double sum = 0;
    nlohmann::json ys = nlohmann::json::array();
    for (const nlohmann::json& r : (*t.map)(tasks)) {
      sum += r["y"].get<double>();
      ys.push_back(r["y"]);
    }
    return nlohmann::json{{"sum", sum}, {"ys", ys}};
  };
  return study;
}

TEST_F(RemoteEngineTest, ASequentialStudyOnThreeRanksHasTheBytesOfOneProcess) {
  const Study study = MakeChainStudy();
  RunStudy(study, Options(Dir("one")));
  FakeNetwork net(3);
  const Job job = RunJob(net, {study, study, study}, Options(Dir("ranks")));
  ASSERT_TRUE(job.result) << job.error;
  EXPECT_EQ(job.result->ran, 5);
  EXPECT_EQ(job.result->tasks, 60);
  EXPECT_EQ(job.result->tasks_local + job.result->tasks_remote, 60);
  for (int k = 1; k < 3; ++k) {
    ASSERT_TRUE(job.ran[k]) << job.worker_errors[k];
    EXPECT_EQ(*job.ran[k], job.tasks_by_rank[k]);
  }
  EXPECT_EQ(Sum(job.ran), job.result->tasks_remote);
  ExpectSameOutputs(Dir("one"), Dir("ranks"));
}

TEST_F(RemoteEngineTest, WorkersAreCancelledWhenRankZeroCannotStart) {
  const Study study = MakeToyStudy(4, 100, 1);
  RunStudy(study, Options(Dir("done")));
  FakeNetwork net(3);
  // A journal exists and there is no --resume: rank 0 refuses, the workers end without work.
  const Job job = RunJob(net, {study, study, study}, Options(Dir("done")));
  EXPECT_FALSE(job.result);
  EXPECT_NE(job.error.find("a journal exists"), std::string::npos) << job.error;
  for (int k = 1; k < 3; ++k) {
    EXPECT_EQ(job.worker_errors[k], "");
    EXPECT_FALSE(job.ran[k]);  // nullopt: cancelled
  }
}

// Rank 2 dies in its first trial (kill -9 under MPI, where Open MPI then ends the job). Expected
// in memory: no rank hangs; rank 0's RunStudy throws an error naming rank 2; the journal keeps
// every record rank 0 appended, each the one a single process writes, and lacks rank 2's trial;
// a resume in one process then completes the study with the bytes of a one-process run.
TEST_F(RemoteEngineTest, AWorkerThatDiesMidTrialEndsTheJobAndAResumeFinishesIt) {
  const Study study = MakeToyStudy(24, 4000, 11);
  RunStudy(study, Options(Dir("one")));
  FakeNetwork net(3);
  std::atomic<bool> killed{false};
  // Rank 0 and rank 1 start their first trial only once rank 2 has died, so that rank 2 gets an
  // index whatever the scheduling (bounded: a safety net).
  const auto after_kill = [&](const TrialFunction& run) {
    return [&killed, run](const TrialContext& context) {
      const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(30);
      while (!killed && std::chrono::steady_clock::now() < until) {
        std::this_thread::sleep_for(std::chrono::microseconds(200));
      }
      return run(context);
    };
  };
  Study waiting = study, dying = study;
  waiting.run = after_kill(study.run);
  dying.run = [&](const TrialContext& context) {
    net.Kill(2);
    killed = true;
    return study.run(context);
  };
  const Job job = RunJob(net, {waiting, waiting, dying}, Options(Dir("dead")));
  EXPECT_FALSE(job.result);
  EXPECT_NE(job.error.find("rank 2 has gone"), std::string::npos) << job.error;
  EXPECT_FALSE(job.ran[2]);
  EXPECT_NE(job.worker_errors[2], "");

  const JournalContents journal = ReadJournal(fs::path(Dir("dead")) / "trials.jsonl");
  const JournalContents full = ReadJournal(fs::path(Dir("one")) / "trials.jsonl");
  ASSERT_TRUE(journal.header && full.header);
  const auto expected = full.Latest(24, Dir("one"));
  EXPECT_GE(journal.records.size(), 1u);   // rank 0's own first trial
  EXPECT_LT(journal.records.size(), 24u);  // not rank 2's
  for (const TrialRecord& record : journal.records) {
    ASSERT_TRUE(expected[record.trial]);
    EXPECT_EQ(Comparable(record), Comparable(*expected[record.trial]));
  }

  EngineOptions resume = Options(Dir("dead"));
  resume.resume = true;
  const EngineResult rest = RunStudy(study, resume);
  EXPECT_EQ(rest.ran + rest.skipped, 24);
  EXPECT_EQ(rest.missing, 0);
  ExpectSameOutputs(Dir("one"), Dir("dead"));
}

}  // namespace
}  // namespace fotune::studies
