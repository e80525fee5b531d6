// `fotune study` under mpirun (FOTUNE_MPIEXEC): the bytes of a one-process run on 2 and 3 ranks,
// kill -9 of a worker rank then --resume on one rank, for a montecarlo study and a sequential
// one (pareto's NSGA-II, its populations spread over the ranks), and bad input. Registered only
// when CMake found MPI (tests/CMakeLists.txt). Ranks are oversubscribed: the machine may have fewer
// cores.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "tests/cli/fotune_runner.h"

#ifndef FOTUNE_MPIEXEC
#error "FOTUNE_MPIEXEC must name mpirun"
#endif

namespace fotune {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing_cli::Outcome;
using testing_cli::Quote;
using testing_cli::ReadFile;

class MpiStudyTest : public testing_cli::FotuneTest {
 protected:
  // studies/robustness_mc.json with `samples` samples, in tmp_/mc.json (paths made absolute).
  std::string WriteRobustnessMc(int samples) const {
    std::ifstream in(source_ / "studies/robustness_mc.json");
    json study = json::parse(in);
    study["case"] = (source_ / "studies" / study["case"].get<std::string>()).string();
    study["gains"] = (source_ / "studies" / study["gains"].get<std::string>()).string();
    study["montecarlo"]["samples"] = samples;
    std::ofstream(tmp_ / "mc.json") << study.dump(2);
    return Quote(tmp_ / "mc.json");
  }
  // studies/paper_pareto.json reduced (the paper's case with T = horizon_s, paper_core, ISE
  // against max|u| with ab and bb): NSGA-II with `population` members over `generations`
  // generations, in tmp_/pareto.json; `simulation` the pareto section's (empty: not given).
  std::string WritePareto(double horizon_s, int population, int generations,
                          const std::string& simulation = "") const {
    std::ifstream in(source_ / "studies/paper_pareto.json");
    json study = json::parse(in);
    for (const char* file : {"case", "gains", "space"}) {
      study[file] = (source_ / "studies" / study[file].get<std::string>()).string();
    }
    study["seed"] = 5;
    study["horizon_s"] = horizon_s;
    study["pareto"]["nsga2"] = {{"population", population}, {"generations", generations}};
    if (!simulation.empty()) study["pareto"]["simulation"] = simulation;
    std::ofstream(tmp_ / "pareto.json") << study.dump(2);
    return Quote(tmp_ / "pareto.json");
  }
  // The counts of "tasks by rank: rank 0: N, rank 1: M, ..." in a run's summary line, by rank.
  static std::vector<int> TasksByRank(const std::string& out) {
    std::vector<int> counts;
    const size_t at = out.find("tasks by rank: ");
    if (at == std::string::npos) return counts;
    const std::string line = out.substr(at, out.find(';', at) - at);
    const std::regex rank(R"(rank ([0-9]+): ([0-9]+))");
    for (std::sregex_iterator it(line.begin(), line.end(), rank), end; it != end; ++it) {
      if (std::stoi((*it)[1]) != static_cast<int>(counts.size())) return {};
      counts.push_back(std::stoi((*it)[2]));
    }
    return counts;
  }
  std::string Mpirun(int ranks) const {
    return std::string(FOTUNE_MPIEXEC) + " --allow-run-as-root --oversubscribe -np " +
           std::to_string(ranks) + " " + Quote(FOTUNE_BINARY);
  }
  // Runs `mpirun -np ranks fotune <args>` in tmp_.
  Outcome MpiFotune(int ranks, const std::string& args) const { return Run(Mpirun(ranks), args); }
  static int JournalRecords(const fs::path& journal) {
    std::ifstream in(journal);
    int lines = 0;
    std::string line;
    while (std::getline(in, line)) ++lines;
    return lines > 0 ? lines - 1 : 0;  // less the header
  }
  // The sum of "rank k: N" for k >= 1 in a run's summary line: trials the workers ran.
  static int WorkerTrials(const std::string& out) {
    int sum = 0;
    const std::regex rank(R"(rank ([0-9]+): ([0-9]+))");
    for (std::sregex_iterator it(out.begin(), out.end(), rank), end; it != end; ++it) {
      if (std::stoi((*it)[1]) > 0) sum += std::stoi((*it)[2]);
    }
    return sum;
  }
  // `text` without its "created_utc" lines: an exported gain file's provenance says when it was
  // written (to the second), the one byte difference between two runs, with or without MPI.
  static std::string WithoutCreationTime(const std::string& text) {
    std::string out, line;
    std::istringstream in(text);
    while (std::getline(in, line)) {
      if (line.find("\"created_utc\": ") == std::string::npos) out += line + "\n";
    }
    return out;
  }
  // Every file `a` holds but the journal (whose lines are in finishing order, with wall times)
  // is in `b` with the same bytes, and `b` has no other; summary.json and trials.csv are there.
  void ExpectSameOutputs(const fs::path& a, const fs::path& b) const {
    ASSERT_TRUE(fs::exists(a / "summary.json") && fs::exists(a / "trials.csv")) << a;
    const auto files = [](const fs::path& dir) {
      std::vector<fs::path> out;
      for (const auto& entry : fs::recursive_directory_iterator(dir)) {
        if (entry.is_regular_file() && entry.path().filename() != "trials.jsonl") {
          out.push_back(fs::relative(entry.path(), dir));
        }
      }
      std::sort(out.begin(), out.end());
      return out;
    };
    const std::vector<fs::path> in_a = files(a);
    EXPECT_EQ(in_a, files(b));
    for (const fs::path& file : in_a) {
      EXPECT_TRUE(WithoutCreationTime(ReadFile(a / file)) ==
                  WithoutCreationTime(ReadFile(b / file)))
          << file << " differs: " << a << " vs " << b;
    }
  }
};

TEST_F(MpiStudyTest, TwoAndThreeRanksWriteTheBytesOfOneProcess) {
  const std::string file = WriteRobustnessMc(32);
  for (const char* threads : {"1", "2"}) {
    const Outcome r = Fotune("study " + file + " --quiet --no-plot --threads " + threads +
                             " --out one_" + threads);
    ASSERT_EQ(r.code, 0) << r.out << r.err;
  }
  ExpectSameOutputs(tmp_ / "one_1", tmp_ / "one_2");
  for (const int ranks : {2, 3}) {
    const std::string dir = "mpi_" + std::to_string(ranks);
    const Outcome r = MpiFotune(ranks, "study " + file + " --quiet --no-plot --out " + dir);
    ASSERT_EQ(r.code, 0) << r.out << r.err;
    EXPECT_NE(r.out.find("on " + std::to_string(ranks) + " ranks x 1 threads"), std::string::npos)
        << r.out;
    // Each trial takes tens of ms and a worker asks for two at once: the workers got some.
    EXPECT_GT(WorkerTrials(r.out), 0) << r.out;
    ExpectSameOutputs(tmp_ / "one_1", tmp_ / dir);
    // The journal is one study's: the header and 32 records.
    EXPECT_EQ(JournalRecords(tmp_ / dir / "trials.jsonl"), 32);
  }
}

// Process ids of the children of `parent` (from /proc/*/stat).
// Whether `pid` still runs: /proc/PID/stat exists and its state is not Z (a zombie has ended).
bool Alive(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  std::string stat;
  if (!std::getline(in, stat)) return false;
  const size_t close = stat.rfind(')');
  return close != std::string::npos && close + 2 < stat.size() && stat[close + 2] != 'Z';
}

std::vector<pid_t> Children(pid_t parent) {
  std::vector<pid_t> out;
  for (const auto& entry : fs::directory_iterator("/proc")) {
    const std::string name = entry.path().filename().string();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::ifstream stat(entry.path() / "stat");
    std::string text((std::istreambuf_iterator<char>(stat)), std::istreambuf_iterator<char>());
    const size_t paren = text.rfind(')');
    if (paren == std::string::npos) continue;
    char state = 0;
    int ppid = 0;
    if (std::sscanf(text.c_str() + paren + 1, " %c %d", &state, &ppid) == 2 && ppid == parent) {
      out.push_back(std::stoi(name));
    }
  }
  return out;
}

bool IsRank(pid_t pid, int rank) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/environ");
  const std::string env((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string want = "OMPI_COMM_WORLD_RANK=" + std::to_string(rank);
  return env.find(std::string(1, '\0') + want + '\0') != std::string::npos ||
         env.rfind(want + '\0', 0) == 0;
}

TEST_F(MpiStudyTest, KillingAWorkerEndsTheJobAndResumeOnOneRankGivesTheSameBytes) {
  constexpr int kSamples = 64;
  const std::string file = WriteRobustnessMc(kSamples);
  const Outcome ref = Fotune("study " + file + " --quiet --no-plot --threads 2 --out ref");
  ASSERT_EQ(ref.code, 0) << ref.out << ref.err;

  const fs::path journal = tmp_ / "killed" / "trials.jsonl";
  const std::string command = "cd " + Quote(tmp_) + " && exec " + Mpirun(2) + " study " + file +
                              " --quiet --no-plot --out killed >killed.out 2>killed.err";
  const pid_t mpirun = fork();
  ASSERT_GE(mpirun, 0);
  if (mpirun == 0) {
    execl("/bin/sh", "sh", "-c", command.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  // Wait for a few records, then kill -9 rank 1.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (JournalRecords(journal) < 4 && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  int killed = 0;
  const std::vector<pid_t> ranks = Children(mpirun);
  for (const pid_t child : ranks) {
    if (IsRank(child, 1) && kill(child, SIGKILL) == 0) ++killed;
  }
  const int at_kill = JournalRecords(journal);
  int status = 0;
  ASSERT_EQ(waitpid(mpirun, &status, 0), mpirun);
  // mpirun can return while rank 0 is still being torn down (on a loaded machine it appended one
  // more record after mpirun ended): count the journal once every rank is gone (bounded wait).
  const auto gone_by = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  for (const pid_t rank : ranks) {
    while (Alive(rank) && std::chrono::steady_clock::now() < gone_by) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  }
  ASSERT_EQ(killed, 1) << "rank 1 not found among mpirun's children";
  EXPECT_FALSE(WIFEXITED(status) && WEXITSTATUS(status) == 0)
      << "mpirun ended normally after a rank was killed";
  const int after = JournalRecords(journal);
  ASSERT_GE(at_kill, 4);
  // Mid-study: Open MPI ended rank 0 before it could finish alone.
  ASSERT_LT(after, kSamples) << "the study finished before the kill took effect";
  EXPECT_FALSE(fs::exists(tmp_ / "killed" / "summary.json"));

  const Outcome resumed =
      Fotune("study " + file + " --quiet --no-plot --threads 1 --resume --out killed");
  ASSERT_EQ(resumed.code, 0) << resumed.out << resumed.err;
  EXPECT_NE(resumed.out.find(std::to_string(kSamples - after) + " run now, " +
                             std::to_string(after) + " resumed"),
            std::string::npos)
      << resumed.out;
  ExpectSameOutputs(tmp_ / "ref", tmp_ / "killed");
}

// A sequential study (pareto's NSGA-II generations): the generations run on rank 0, their
// populations are spread over every rank, and every output has the bytes of one process.
TEST_F(MpiStudyTest, AParetoStudySpreadsItsGenerationsOverTheRanksWithTheBytesOfOneProcess) {
  constexpr int kPopulation = 16, kGenerations = 3;
  const std::string file = WritePareto(2.0, kPopulation, kGenerations);
  for (const char* threads : {"1", "2"}) {
    const Outcome r = Fotune("study " + file + " --quiet --no-plot --threads " + threads +
                             " --out one_" + threads);
    ASSERT_EQ(r.code, 0) << r.out << r.err;
  }
  // The front has points, so that the exported gain files are compared too.
  ASSERT_TRUE(fs::exists(tmp_ / "one_1" / "front" / "point_0.json"));
  ExpectSameOutputs(tmp_ / "one_1", tmp_ / "one_2");
  for (const int ranks : {2, 3}) {
    const std::string dir = "mpi_" + std::to_string(ranks);
    const Outcome r = MpiFotune(ranks, "study " + file + " --quiet --no-plot --out " + dir);
    ASSERT_EQ(r.code, 0) << r.out << r.err;
    EXPECT_EQ(r.err.find("no work"), std::string::npos) << r.err;
    const std::vector<int> tasks = TasksByRank(r.out);
    ASSERT_EQ(tasks.size(), static_cast<size_t>(ranks)) << r.out;
    // Every point of every population evaluated once, by some rank, and every front point
    // exported once (Study::finish); each worker rank asks at once for two of each batch of 16:
    // every one got some.
    int sum = 0;
    for (int rank = 0; rank < ranks; ++rank) {
      sum += tasks[rank];
      if (rank > 0) EXPECT_GT(tasks[rank], 0) << "rank " << rank << ": " << r.out;
    }
    const json summary = json::parse(std::ifstream(tmp_ / dir / "summary.json"));
    EXPECT_EQ(sum, kPopulation * (kGenerations + 1) + summary["result"]["front_size"].get<int>())
        << r.out;
    ExpectSameOutputs(tmp_ / "one_1", tmp_ / dir);
    EXPECT_EQ(JournalRecords(tmp_ / dir / "trials.jsonl"), kGenerations + 1);
  }
}

// "simulation": "batch": a task is a pack of up to 8 points, the packs are spread over the
// ranks, and the outputs have the bytes of one process.
TEST_F(MpiStudyTest, AParetoStudyInBatchesSpreadsItsPacksOverTheRanksWithTheBytesOfOneProcess) {
  constexpr int kPopulation = 48, kGenerations = 2;  // 6 packs of 8 a generation
  const std::string file = WritePareto(1.0, kPopulation, kGenerations, "batch");
  const Outcome one = Fotune("study " + file + " --quiet --no-plot --threads 2 --out one");
  ASSERT_EQ(one.code, 0) << one.out << one.err;
  const Outcome r = MpiFotune(2, "study " + file + " --quiet --no-plot --out mpi");
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  const std::vector<int> tasks = TasksByRank(r.out);
  ASSERT_EQ(tasks.size(), 2u) << r.out;
  const json summary = json::parse(std::ifstream(tmp_ / "mpi" / "summary.json"));
  // The packs, and one export task per front point.
  EXPECT_EQ(tasks[0] + tasks[1],
            kPopulation / 8 * (kGenerations + 1) + summary["result"]["front_size"].get<int>())
      << r.out;
  EXPECT_GT(tasks[1], 0) << r.out;
  ExpectSameOutputs(tmp_ / "one", tmp_ / "mpi");
  EXPECT_EQ(summary["result"]["batched_evaluations"], kPopulation * (kGenerations + 1));
}

TEST_F(MpiStudyTest, KillingAWorkerMidParetoEndsTheJobAndResumeKeepsTheGenerations) {
  constexpr int kGenerations = 8;
  const std::string file = WritePareto(10.0, 16, kGenerations);
  const Outcome ref = Fotune("study " + file + " --quiet --no-plot --threads 2 --out ref");
  ASSERT_EQ(ref.code, 0) << ref.out << ref.err;

  const fs::path journal = tmp_ / "killed" / "trials.jsonl";
  const std::string command = "cd " + Quote(tmp_) + " && exec " + Mpirun(2) + " study " + file +
                              " --quiet --no-plot --out killed >killed.out 2>killed.err";
  const pid_t mpirun = fork();
  ASSERT_GE(mpirun, 0);
  if (mpirun == 0) {
    execl("/bin/sh", "sh", "-c", command.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  // Wait for two generations, then kill -9 rank 1 (it evaluates points of the third).
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (JournalRecords(journal) < 2 && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  int killed = 0;
  const std::vector<pid_t> ranks = Children(mpirun);
  for (const pid_t child : ranks) {
    if (IsRank(child, 1) && kill(child, SIGKILL) == 0) ++killed;
  }
  const int at_kill = JournalRecords(journal);
  int status = 0;
  ASSERT_EQ(waitpid(mpirun, &status, 0), mpirun);
  // mpirun can return while rank 0 is still being torn down (on a loaded machine it appended one
  // more record after mpirun ended): count the journal once every rank is gone (bounded wait).
  const auto gone_by = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  for (const pid_t rank : ranks) {
    while (Alive(rank) && std::chrono::steady_clock::now() < gone_by) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  }
  ASSERT_EQ(killed, 1) << "rank 1 not found among mpirun's children";
  EXPECT_FALSE(WIFEXITED(status) && WEXITSTATUS(status) == 0)
      << "mpirun ended normally after a rank was killed";
  const int after = JournalRecords(journal);
  ASSERT_GE(at_kill, 2);
  ASSERT_LT(after, kGenerations + 1) << "the study finished before the kill took effect";
  EXPECT_FALSE(fs::exists(tmp_ / "killed" / "summary.json"));

  const Outcome resumed =
      Fotune("study " + file + " --quiet --no-plot --threads 2 --resume --out killed");
  ASSERT_EQ(resumed.code, 0) << resumed.out << resumed.err;
  EXPECT_NE(resumed.out.find(std::to_string(kGenerations + 1 - after) + " run now, " +
                             std::to_string(after) + " resumed"),
            std::string::npos)
      << resumed.out;
  ExpectSameOutputs(tmp_ / "ref", tmp_ / "killed");
}

TEST_F(MpiStudyTest, ShardAndZeroThreadsAndALockedDirectoryAreRefusedWithNothingWritten) {
  const std::string file = WriteRobustnessMc(4);
  const Outcome shard = MpiFotune(2, "study " + file + " --quiet --shard 0/2 --out shard");
  EXPECT_EQ(shard.code, 2) << shard.err;
  EXPECT_NE(shard.err.find("--shard 0/2: not under MPI (2 ranks)"), std::string::npos) << shard.err;
  EXPECT_FALSE(fs::exists(tmp_ / "shard"));

  const Outcome zero = MpiFotune(2, "study " + file + " --quiet --threads 0 --out zero");
  EXPECT_EQ(zero.code, 2) << zero.err;
  EXPECT_NE(zero.err.find("--threads 0 (all cores) is not allowed under MPI (2 ranks)"),
            std::string::npos)
      << zero.err;
  EXPECT_FALSE(fs::exists(tmp_ / "zero"));

  // Another process holds the study lock of the directory's journal.
  fs::create_directories(tmp_ / "locked");
  const int fd = open((tmp_ / "locked" / "trials.jsonl").c_str(), O_RDWR | O_CREAT, 0644);
  ASSERT_GE(fd, 0);
  ASSERT_EQ(flock(fd, LOCK_EX | LOCK_NB), 0);
  const Outcome locked = MpiFotune(3, "study " + file + " --quiet --out locked");
  close(fd);
  EXPECT_EQ(locked.code, 2) << locked.err;
  EXPECT_NE(locked.err.find("in use by another process"), std::string::npos) << locked.err;
  // One message, from rank 0, not one per rank.
  EXPECT_EQ(locked.err.find("fotune: error"), locked.err.rfind("fotune: error")) << locked.err;
  EXPECT_EQ(fs::file_size(tmp_ / "locked" / "trials.jsonl"), 0u);
  EXPECT_EQ(std::distance(fs::directory_iterator(tmp_ / "locked"), fs::directory_iterator()), 1);
}

}  // namespace
}  // namespace fotune
