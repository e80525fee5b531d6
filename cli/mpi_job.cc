#include "cli/mpi_job.h"

#include <fmt/format.h>

#include <charconv>
#include <cstdlib>
#include <stdexcept>
#include <string_view>

#if FOTUNE_HAVE_MPI
#include <mpi.h>
#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <fstream>
#include <iostream>
#include <mutex>
#include <thread>
#endif

namespace fotune::cli {

namespace {

std::optional<int> EnvInt(const char* name) {
  const char* value = std::getenv(name);
  if (!value || !*value) return std::nullopt;
  int n = 0;
  const std::string_view text(value);
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), n);
  if (ec != std::errc() || end != text.data() + text.size()) return std::nullopt;
  return n;
}

}  // namespace

bool MpiBuilt() { return FOTUNE_HAVE_MPI != 0; }

std::optional<Launch> LaunchFromEnvironment() {
  const std::pair<const char*, const char*> launchers[] = {
      {"OMPI_COMM_WORLD_SIZE", "OMPI_COMM_WORLD_RANK"},
      {"PMI_SIZE", "PMI_RANK"},
      {"SLURM_STEP_NUM_TASKS", "SLURM_PROCID"}};
  for (const auto& [size, rank] : launchers) {
    const std::optional<int> s = EnvInt(size), r = EnvInt(rank);
    if (s && r && *s >= 1) return Launch{*s, *r};
  }
  return std::nullopt;
}

#if FOTUNE_HAVE_MPI

namespace {

constexpr int kTagRequest = 1, kTagReply = 2, kTagTasks = 3;
constexpr int kNoneLeft = 1, kCancelled = 2;

// Sleeps between looks while an answer is due at once: 20 us after activity, doubling up to
// 500 us.
class Backoff {
 public:
  void Reset() { us_ = 20; }
  void Wait() { std::this_thread::sleep_for(Take()); }
  // The next sleep, growing the one after.
  std::chrono::microseconds Take() {
    const int us = us_;
    us_ = std::min(us_ * 2, 500);
    return std::chrono::microseconds(us);
  }

 private:
  int us_ = 20;
};

// How long a worker waits between looks for an answer while every thread of it is busy with
// work of `mean_s` seconds: a quarter of it, 0.5 to 20 ms.
std::chrono::microseconds QuarterOf(double mean_s) {
  return std::chrono::microseconds(
      static_cast<int64_t>(std::clamp(mean_s / 4, 500e-6, 20e-3) * 1e6));
}

// Rank 0's look at the requests when no thread of its own has finished a trial meanwhile
// (mpi_job.h): the longest a request waits for its answer.
constexpr std::chrono::milliseconds kServeLook(5);

// A look for a message (MPI_Iprobe), as every loop here makes it. Open MPI's MPI_Iprobe matches
// what has arrived and, finding nothing, then moves the transport on, so that a message that
// came in since the last look is often matched only at the next call: with looks 5 ms apart
// each answer waited one more look (measured). A look that finds nothing therefore probes once
// more.
bool Probe(int source, int tag, MPI_Status* status) {
  int flag = 0;
  MPI_Iprobe(source, tag, MPI_COMM_WORLD, &flag, status);
  if (!flag) MPI_Iprobe(source, tag, MPI_COMM_WORLD, &flag, status);
  return flag != 0;
}

[[noreturn]] void Abort(const std::string& message) {
  std::cerr << "fotune: internal error: " << message << "\n" << std::flush;
  MPI_Abort(MPI_COMM_WORLD, 3);
  std::abort();
}

// What a worker rank's arena threads finish, handed to the loop's thread, the only one that
// calls MPI (MPI_THREAD_FUNNELED): journal or result lines, or an error that ends the job.
class FinishedLines {
 public:
  // An arena thread: `under_lock` (statistics the loop reads under mutex()) runs first, under
  // the same lock. Notified under the lock: once it is released, the task touches nothing of the
  // loop's, which may return as soon as it has the line.
  void Push(std::string line, const std::function<void()>& under_lock = {}) {
    const std::lock_guard<std::mutex> lock(mutex_);
    if (under_lock) under_lock();
    lines_.push_back(std::move(line));
    cv_.notify_one();
  }
  // An arena thread: the loop aborts the job with the first such message.
  void Fail(std::string message) {
    const std::lock_guard<std::mutex> lock(mutex_);
    if (fatal_.empty()) fatal_ = std::move(message);
    cv_.notify_one();
  }
  // The loop's thread: with nothing finished, waits up to `timeout` for a line (kForever: until
  // one comes); aborts on a failure; moves the finished lines to `pending` and returns how many.
  static constexpr std::chrono::microseconds kForever = std::chrono::microseconds::max();
  int Collect(std::chrono::microseconds timeout, std::vector<std::string>& pending) {
    std::unique_lock<std::mutex> lock(mutex_);
    const auto ready = [&] { return !lines_.empty() || !fatal_.empty(); };
    if (timeout == kForever) {
      cv_.wait(lock, ready);
    } else if (timeout.count() > 0) {
      cv_.wait_for(lock, timeout, ready);
    }
    if (!fatal_.empty()) {
      const std::string message = fatal_;
      lock.unlock();
      Abort(message);
    }
    const int count = static_cast<int>(lines_.size());
    for (std::string& line : lines_) pending.push_back(std::move(line));
    lines_.clear();
    return count;
  }
  std::mutex& mutex() { return mutex_; }

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  std::vector<std::string> lines_;
  std::string fatal_;
};

// "WANT FINAL THREADS\n" and the pending lines, each ending in '\n' (the request of mpi_job.h);
// clears `pending`.
std::string RequestMessage(int want, bool final, int threads, std::vector<std::string>& pending) {
  std::string message = fmt::format("{} {} {}\n", want, final ? 1 : 0, threads);
  for (const std::string& line : pending) {
    message += line;
    message += '\n';
  }
  pending.clear();
  return message;
}

// Rank 0's answers in flight, at most one per rank (a rank asks again only once it has the last
// one), sent with MPI_Isend: an answer beyond the transport's eager limit (4 kB in Open MPI's
// shared memory: 64 indices for 16 threads, or a few tasks) would keep MPI_Send waiting until
// that rank looks.
class Answers {
 public:
  explicit Answers(int ranks) : buffers_(ranks), sends_(ranks, MPI_REQUEST_NULL) {}
  Answers(const Answers&) = delete;
  Answers& operator=(const Answers&) = delete;

  // The buffer of `rank`'s next answer, once its last one has gone.
  std::string& Next(int rank) {
    MPI_Wait(&sends_[rank], MPI_STATUS_IGNORE);
    return buffers_[rank];
  }
  // Sends `rank`'s buffer as `count` items of `type` on `tag`.
  void Send(int rank, MPI_Datatype type, int count, int tag) {
    MPI_Isend(buffers_[rank].data(), count, type, rank, tag, MPI_COMM_WORLD, &sends_[rank]);
  }
  // At the end of serving: every answer has been received.
  void Complete() {
    MPI_Waitall(static_cast<int>(sends_.size()), sends_.data(), MPI_STATUSES_IGNORE);
  }

 private:
  std::vector<std::string> buffers_;
  std::vector<MPI_Request> sends_;
};

// A worker's request to rank 0, in flight (MPI_Isend): a message beyond the transport's eager
// limit (Open MPI's shared memory: 4 kB; a robustness_mc record is 9.4 kB) completes only once
// rank 0 receives it, and MPI_Send would spin this rank's core until then.
class RequestSender {
 public:
  RequestSender() = default;
  RequestSender(const RequestSender&) = delete;
  RequestSender& operator=(const RequestSender&) = delete;
  ~RequestSender() { Complete(); }

  void Send(std::string message) {
    Complete();
    message_ = std::move(message);
    MPI_Isend(message_.data(), static_cast<int>(message_.size()), MPI_CHAR, 0, kTagRequest,
              MPI_COMM_WORLD, &request_);
  }
  // Once rank 0 answered the request (so it has it): completes the send.
  void Complete() {
    if (request_ != MPI_REQUEST_NULL) MPI_Wait(&request_, MPI_STATUS_IGNORE);
  }
  // The last message (no answer comes): waits for rank 0 to take it without spinning.
  void Finish() {
    Backoff backoff;
    int done = 0;
    while (MPI_Test(&request_, &done, MPI_STATUS_IGNORE), !done) backoff.Wait();
  }

 private:
  std::string message_;
  MPI_Request request_ = MPI_REQUEST_NULL;
};

}  // namespace

namespace {

// Whether Open MPI's parameter files (the user's and the system's) choose the pml: a "pml = X"
// line, or an exclusion list that names ob1. Debian's own "pml = ^ucx" chooses none.
bool PmlConfigured() {
  std::vector<std::string> files = {"/etc/openmpi/openmpi-mca-params.conf"};
  if (const char* home = std::getenv("HOME"))
    files.push_back(std::string(home) + "/.openmpi/mca-params.conf");
  for (const std::string& file : files) {
    std::ifstream in(file);
    std::string line;
    while (std::getline(in, line)) {
      const size_t start = line.find_first_not_of(" \t");
      if (start == std::string::npos || line.compare(start, 3, "pml") != 0) continue;
      const size_t next = line.find_first_not_of(" \t", start + 3);
      if (next == std::string::npos || line[next] != '=') continue;
      const size_t value = line.find_first_not_of(" \t", next + 1);
      if (value == std::string::npos || line[value] != '^') return true;
      if (line.find("ob1", value) != std::string::npos) return true;
    }
  }
  return false;
}

}  // namespace

MpiJob::MpiJob() {
  // Letting Open MPI select its point-to-point layer takes half of MPI_Init + MPI_Finalize here
  // (380 ms against 175 ms with ob1 named, docs/scaling.md); fotune's messages are a few kB,
  // which ob1 (shared memory, TCP) carries as well as any. A choice made by
  // the user or the site (mpirun --mca pml X, OMPI_MCA_pml, a pml line in an MCA parameter
  // file) is kept.
  if (!PmlConfigured()) setenv("OMPI_MCA_pml", "ob1", /*overwrite=*/0);
  int provided = 0;
  MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided);
  MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &size_);
  if (provided < MPI_THREAD_FUNNELED) {
    Abort(fmt::format("MPI provides thread level {}, fotune needs MPI_THREAD_FUNNELED", provided));
  }
}

MpiJob::~MpiJob() { MPI_Finalize(); }

bool MpiJob::AllOk(bool ok) const {
  int mine = ok ? 1 : 0, all = 0;
  MPI_Allreduce(&mine, &all, 1, MPI_INT, MPI_MIN, MPI_COMM_WORLD);
  return all == 1;
}

bool MpiJob::RootOk(bool ok) const {
  int value = ok ? 1 : 0;
  MPI_Bcast(&value, 1, MPI_INT, 0, MPI_COMM_WORLD);
  return value == 1;
}

MpiWorkers::MpiWorkers(const MpiJob& job)
    : size_(job.size()), records_by_rank_(job.size(), 0), tasks_by_rank_(job.size(), 0) {}

namespace {

// A worker's request, as ReceiveRequest read it: "WANT FINAL THREADS", and its size in bytes.
struct RequestHead {
  int want = 0, final = 0, threads = 0;
  size_t bytes = 0;
};

// Receives the request Probe found (`status`) into `buffer` and passes each of its lines (what
// they are: "record", "result") to `line`, in order. A malformed request (a bug) aborts the job.
RequestHead ReceiveRequest(const MPI_Status& status, std::string& buffer, const char* what,
                           const std::function<void(std::string_view)>& line) {
  int bytes = 0;
  MPI_Get_count(&status, MPI_CHAR, &bytes);
  const int source = status.MPI_SOURCE;
  buffer.resize(bytes);
  MPI_Recv(buffer.data(), bytes, MPI_CHAR, source, kTagRequest, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
  const std::string_view text(buffer);
  RequestHead head;
  head.bytes = static_cast<size_t>(bytes);
  size_t eol = text.find('\n');
  if (eol == std::string_view::npos ||
      std::sscanf(std::string(text.substr(0, eol)).c_str(), "%d %d %d", &head.want, &head.final,
                  &head.threads) != 3 ||
      head.threads < 1) {
    Abort(fmt::format("rank {} sent a malformed request", source));
  }
  for (size_t begin = eol + 1; begin < text.size(); begin = eol + 1) {
    eol = text.find('\n', begin);
    if (eol == std::string_view::npos) Abort(fmt::format("rank {} sent a torn {}", source, what));
    line(text.substr(begin, eol - begin));
  }
  return head;
}

}  // namespace

void MpiWorkers::Serve(const TrialQueue& queue,
                       const std::function<void(std::string_view line)>& deliver) {
  if (done_) throw std::logic_error("MpiWorkers: served twice");
  done_ = true;
  int active = size_ - 1;
  std::string buffer;
  std::vector<int> reply;
  bool none_left = false;
  // Per rank: its threads (from its requests) and the indices it holds (handed out, record not
  // yet back). Once no more trials are left than the job has threads, a rank gets indices only
  // for its idle threads: a trial queued behind a busy one would keep the job waiting at the
  // end while another thread idles.
  std::vector<int> threads_of(size_, 0), holds(size_, 0);
  int job_threads = queue.local_threads;
  Answers answers(size_);
  // An exception here (std::bad_alloc) would free the answers in flight and leave the workers
  // waiting: it ends the job instead.
  try {
    while (active > 0) {
      MPI_Status status;
      const bool flag = Probe(MPI_ANY_SOURCE, kTagRequest, &status);
      if (!flag) {
        WaitForNudge();
        continue;
      }
      const int source = status.MPI_SOURCE;
      const RequestHead head = ReceiveRequest(status, buffer, "record", [&](std::string_view line) {
        deliver(line);
        ++records_by_rank_[source];
        --holds[source];
      });
      largest_request_ = std::max(largest_request_, head.bytes);
      if (threads_of[source] == 0) {
        threads_of[source] = head.threads;
        job_threads += head.threads;
      }
      if (head.final) {
        --active;
        continue;
      }
      reply.assign(1, 0);
      for (int k = 0; k < head.want && !none_left; ++k) {
        if (holds[source] >= threads_of[source] && queue.left() <= job_threads) break;
        if (const std::optional<int> index = queue.next()) {
          reply.push_back(*index);
          ++holds[source];
        } else {
          none_left = true;
        }
      }
      if (none_left) reply[0] = kNoneLeft;
      std::string& bytes_out = answers.Next(source);
      bytes_out.assign(reinterpret_cast<const char*>(reply.data()), reply.size() * sizeof(int));
      answers.Send(source, MPI_INT, static_cast<int>(reply.size()), kTagReply);
      largest_reply_ = std::max(largest_reply_, bytes_out.size());
    }
  } catch (const std::exception& e) {
    Abort(fmt::format("serving the worker ranks: {}", e.what()));
  }
  answers.Complete();
}

void MpiWorkers::ServeTasks(const std::function<std::optional<std::string>(bool* finished)>& next,
                            const std::function<void(std::string_view line)>& deliver) {
  if (done_) throw std::logic_error("MpiWorkers: served twice");
  done_ = true;
  int active = size_ - 1;
  // Per rank: tasks it holds (sent, result not yet received), and the WANT of its request that
  // waits for tasks (0: none waits).
  std::vector<int> holds(size_, 0), waiting(size_, 0);
  Answers answers(size_);
  std::string buffer;
  // An exception here (std::bad_alloc) would free the answers in flight and leave the workers
  // waiting: it ends the job instead.
  try {
    while (active > 0) {
      bool busy = false;
      MPI_Status status;
      const bool flag = Probe(MPI_ANY_SOURCE, kTagRequest, &status);
      if (flag) {
        busy = true;
        const int source = status.MPI_SOURCE;
        const RequestHead head =
            ReceiveRequest(status, buffer, "result", [&](std::string_view line) {
              deliver(line);
              ++tasks_by_rank_[source];
              --holds[source];
            });
        largest_request_ = std::max(largest_request_, head.bytes);
        if (head.final) {
          --active;
        } else {
          waiting[source] = std::max(head.want, 1);
        }
      }
      // Answer every waiting request that can be: with tasks; with none when the rank still holds
      // some (it sends their results next); with "none left" once the trials have ended. A rank
      // that holds nothing waits for the next batch.
      for (int rank = 1; rank < size_; ++rank) {
        if (waiting[rank] == 0) continue;
        bool finished = false;
        int got = 0;
        std::string& reply = answers.Next(rank);
        reply = "0\n";
        while (got < waiting[rank]) {
          const std::optional<std::string> line = next(&finished);
          if (!line) break;
          reply += *line;
          reply += '\n';
          ++got;
        }
        if (got == 0 && holds[rank] == 0) {
          if (!finished) continue;
          reply[0] = static_cast<char>('0' + kNoneLeft);
        }
        answers.Send(rank, MPI_CHAR, static_cast<int>(reply.size()), kTagTasks);
        largest_reply_ = std::max(largest_reply_, reply.size());
        holds[rank] += got;
        waiting[rank] = 0;
        busy = true;
      }
      if (!busy) WaitForNudge();
    }
  } catch (const std::exception& e) {
    Abort(fmt::format("serving the worker ranks: {}", e.what()));
  }
  answers.Complete();
}

void MpiWorkers::WaitForNudge() {
  std::unique_lock<std::mutex> lock(nudge_mutex_);
  nudge_cv_.wait_for(lock, kServeLook, [&] { return nudged_; });
  nudged_ = false;
}

void MpiWorkers::Nudge() noexcept {
  {
    const std::lock_guard<std::mutex> lock(nudge_mutex_);
    nudged_ = true;
  }
  nudge_cv_.notify_one();
}

void MpiWorkers::Cancel() noexcept {
  if (done_) return;
  done_ = true;
  // Every worker's first message is a request; take it, so that none is left unreceived.
  for (int rank = 1; rank < size_; ++rank) {
    MPI_Status status;
    MPI_Probe(rank, kTagRequest, MPI_COMM_WORLD, &status);
    int bytes = 0;
    MPI_Get_count(&status, MPI_CHAR, &bytes);
    std::string buffer(bytes, '\0');
    MPI_Recv(buffer.data(), bytes, MPI_CHAR, rank, kTagRequest, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
    const int flags = kCancelled;
    MPI_Send(&flags, 1, MPI_INT, rank, kTagReply, MPI_COMM_WORLD);
  }
}

namespace {

// A worker rank of a sequential study: takes tasks (rank 0's task lines), runs them with
// studies::RunTaskLine on `threads` threads, sends the result lines back, until rank 0 says none
// are left. Returns the tasks it ran, or nullopt when rank 0 cancelled.
std::optional<int> RunTaskWorker(const studies::Study& study, int threads) {
  oneapi::tbb::global_control allow(oneapi::tbb::global_control::max_allowed_parallelism,
                                    threads + 1);
  oneapi::tbb::task_arena arena(threads, 0);
  FinishedLines finished;            // result lines
  std::vector<std::string> pending;  // collected, not yet sent
  int in_flight = 0, ran = 0;
  bool none_left = false, awaiting = false;
  std::string buffer;
  RequestSender sender;
  Backoff backoff;
  double task_s = 0;  // running mean, under finished.mutex()
  int tasks_timed = 0;
  while (true) {
    // Holding tasks and nothing to send: wait for a result. Awaiting an answer: look again once
    // per quarter task while every thread is busy, else soon.
    std::chrono::microseconds timeout(0);
    if (awaiting && in_flight >= threads) {
      const std::lock_guard<std::mutex> lock(finished.mutex());
      timeout = tasks_timed > 0 ? QuarterOf(task_s) : backoff.Take();
    } else if (awaiting) {
      timeout = backoff.Take();
    } else if (in_flight > 0 && pending.empty()) {
      timeout = FinishedLines::kForever;
    }
    const int done = finished.Collect(timeout, pending);
    if (done > 0) backoff.Reset();
    in_flight -= done;
    ran += done;
    // Send when there are results, or when holding nothing (to ask for tasks, or to end).
    if (!awaiting && (!pending.empty() || in_flight == 0)) {
      const bool final = none_left && in_flight == 0;
      const int want = none_left ? 0 : std::max(0, 2 * threads - in_flight);
      sender.Send(RequestMessage(want, final, threads, pending));
      if (final) {
        sender.Finish();
        return ran;
      }
      awaiting = true;
    }
    if (!awaiting) continue;
    MPI_Status status;
    const bool flag = Probe(0, MPI_ANY_TAG, &status);
    if (!flag) continue;
    sender.Complete();
    if (status.MPI_TAG == kTagReply) {  // Cancel's [flags] before any work
      int flags = 0;
      MPI_Recv(&flags, 1, MPI_INT, 0, kTagReply, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
      if (flags & kCancelled) return std::nullopt;
      Abort("rank 0 sent trial indices for a sequential study");
    }
    int bytes = 0;
    MPI_Get_count(&status, MPI_CHAR, &bytes);
    buffer.resize(bytes);
    MPI_Recv(buffer.data(), bytes, MPI_CHAR, 0, kTagTasks, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
    awaiting = false;
    backoff.Reset();
    const std::string_view text(buffer);
    size_t eol = text.find('\n');
    if (eol == std::string_view::npos) Abort("rank 0 sent a malformed task message");
    if (text[0] - '0' == kNoneLeft) none_left = true;
    for (size_t begin = eol + 1; begin < text.size(); begin = eol + 1) {
      eol = text.find('\n', begin);
      if (eol == std::string_view::npos) Abort("rank 0 sent a torn task line");
      ++in_flight;
      arena.enqueue([&, line = std::string(text.substr(begin, eol - begin))] {
        try {
          const auto start = std::chrono::steady_clock::now();
          std::string result = studies::RunTaskLine(study, line);
          const double time_s =
              std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
          finished.Push(std::move(result), [&] { task_s += (time_s - task_s) / ++tasks_timed; });
        } catch (const std::exception& e) {
          finished.Fail(fmt::format("task {}: {}", line.substr(0, 40), e.what()));
        }
      });
    }
  }
}

}  // namespace

std::optional<int> RunWorkerRank(const MpiJob& /*job*/, const studies::Study& study,
                                 const std::string& fingerprint, int threads) {
  if (threads < 1) Abort("RunWorkerRank: threads must be >= 1");
  if (study.sequential) return RunTaskWorker(study, threads);
  // The arena's threads are all TBB workers (no slot for this thread, which polls MPI); allow
  // that many beyond a default limit set by the cores this rank is bound to.
  oneapi::tbb::global_control allow(oneapi::tbb::global_control::max_allowed_parallelism,
                                    threads + 1);
  oneapi::tbb::task_arena arena(threads, 0);
  FinishedLines finished;            // journal lines of finished trials
  std::vector<std::string> pending;  // collected, not yet sent
  int in_flight = 0, ran = 0;
  bool none_left = false, awaiting = false;
  // Indices held per thread: 1 until a trial has been timed and while a round trip to rank 0 is
  // negligible against a trial (long trials: holding a second index would keep it from an idle
  // rank, e.g. both starts of a two-start study on one rank), else 1 + 2 x round trip / trial
  // rounded up, 2 to 64, so that the threads of short trials never wait for work. Round trips
  // are timed only while a thread waits for work, when this loop looks for the answer often.
  int per_thread = 1;
  double trial_s = 0, round_trip_s = 0;  // running means
  int trials_timed = 0, trips = 0;
  // Awaiting an answer with every thread busy: how long between looks (a quarter trial).
  std::chrono::microseconds busy_look(0);
  std::chrono::steady_clock::time_point sent;
  bool timing_trip = false;
  // Rank 0 gave fewer indices than asked although trials are left (few are: it hands out only
  // for idle threads then): ask again once a trial has finished.
  bool held_off = false;
  int asked = 0;
  RequestSender sender;
  std::vector<int> reply;
  Backoff backoff;
  while (true) {
    std::chrono::microseconds timeout(0);
    if (awaiting) {
      timeout = in_flight >= threads && busy_look.count() > 0 ? busy_look : backoff.Take();
    } else if (in_flight > 0 && pending.empty() &&
               (none_left || held_off || per_thread * threads <= in_flight)) {
      timeout = FinishedLines::kForever;  // nothing to send until a trial finishes
    }
    const int done = finished.Collect(timeout, pending);
    in_flight -= done;
    ran += done;
    if (done > 0) held_off = false;
    if (!awaiting) {
      const int want = none_left ? 0 : std::max(0, per_thread * threads - in_flight);
      const bool final = none_left && in_flight == 0;
      if (final || (want > 0 && !held_off) || !pending.empty()) {
        asked = want;
        sender.Send(RequestMessage(want, final, threads, pending));
        if (final) {
          sender.Finish();
          return ran;
        }
        awaiting = true;
        timing_trip = in_flight < threads;
        sent = std::chrono::steady_clock::now();
      }
    }
    if (awaiting) {
      MPI_Status status;
      const bool flag = Probe(0, kTagReply, &status);
      if (!flag) continue;
      int count = 0;
      MPI_Get_count(&status, MPI_INT, &count);
      reply.resize(count);
      MPI_Recv(reply.data(), count, MPI_INT, 0, kTagReply, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
      sender.Complete();
      awaiting = false;
      backoff.Reset();
      if (timing_trip) {
        const double trip =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - sent).count();
        round_trip_s += (trip - round_trip_s) / ++trips;
      }
      {
        const std::lock_guard<std::mutex> lock(finished.mutex());
        if (trials_timed > 0) {
          const double ratio = 2.0 * round_trip_s / std::max(trial_s, 1e-7);
          per_thread =
              ratio < 0.01 ? 1 : static_cast<int>(std::clamp(std::ceil(1.0 + ratio), 2.0, 64.0));
          busy_look = QuarterOf(trial_s);
        }
      }
      if (count < 1) Abort("rank 0 sent an empty reply");
      if (reply[0] & kCancelled) return std::nullopt;
      if (reply[0] & kNoneLeft) none_left = true;
      held_off = !none_left && count - 1 < asked;
      for (int k = 1; k < count; ++k) {
        const int index = reply[k];
        ++in_flight;
        arena.enqueue([&, index] {
          std::string line;
          double time_s = 0;
          try {
            const studies::TrialRecord record = studies::RunTrial(study, index);
            time_s = record.time_s;
            line = studies::FormatRecordLine(record, fingerprint);
          } catch (const std::exception& e) {
            finished.Fail(fmt::format("trial {}: {}", index, e.what()));
            return;
          }
          finished.Push(std::move(line), [&] { trial_s += (time_s - trial_s) / ++trials_timed; });
        });
      }
    }
  }
}

#else  // !FOTUNE_HAVE_MPI

MpiJob::MpiJob() { throw std::logic_error("fotune was built without MPI"); }
MpiJob::~MpiJob() = default;
bool MpiJob::AllOk(bool ok) const { return ok; }
bool MpiJob::RootOk(bool ok) const { return ok; }
MpiWorkers::MpiWorkers(const MpiJob& job)
    : size_(job.size()), records_by_rank_(1, 0), tasks_by_rank_(1, 0) {}
void MpiWorkers::Serve(const TrialQueue&, const std::function<void(std::string_view)>&) {
  throw std::logic_error("fotune was built without MPI");
}
void MpiWorkers::ServeTasks(const std::function<std::optional<std::string>(bool*)>&,
                            const std::function<void(std::string_view)>&) {
  throw std::logic_error("fotune was built without MPI");
}
void MpiWorkers::Cancel() noexcept {}
void MpiWorkers::Nudge() noexcept {}
std::optional<int> RunWorkerRank(const MpiJob&, const studies::Study&, const std::string&, int) {
  throw std::logic_error("fotune was built without MPI");
}

#endif

}  // namespace fotune::cli
