#include "studies/remote/worker.h"

#include <fmt/format.h>
#include <oneapi/tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <stdexcept>
#include <vector>

#include "studies/remote/protocol.h"

namespace fotune::studies {

namespace {

using remote::kCancelled;
using remote::kNoneLeft;
using remote::kTagReply;
using remote::kTagRequest;
using remote::kTagTasks;

// What the arena's threads finish, handed to the loop's thread, the only one that talks to rank
// 0: journal or result lines, or an error that ends the job.
class FinishedLines {
 public:
  // An arena thread: `under_lock` (statistics the loop reads under mutex()) runs first, under
  // the same lock. Notified under the lock: once it is released, the task touches nothing of the
  // loop's, which may return as soon as it has the line.
  void Push(std::string line, const std::function<void()>& under_lock) {
    const std::lock_guard<std::mutex> lock(mutex_);
    under_lock();
    lines_.push_back(std::move(line));
    ++ended_;
    cv_.notify_all();
  }
  // An arena thread: the loop ends the job with the first such message.
  void Fail(std::string message) {
    const std::lock_guard<std::mutex> lock(mutex_);
    if (fatal_.empty()) fatal_ = std::move(message);
    ++ended_;
    cv_.notify_all();
  }
  // The loop's thread: with nothing finished, waits up to `timeout` for a line (kForever: until
  // one comes); moves the finished lines to `pending` and returns how many, or sets `fatal` to a
  // failure's message.
  static constexpr std::chrono::microseconds kForever = std::chrono::microseconds::max();
  int Collect(std::chrono::microseconds timeout, std::vector<std::string>& pending,
              std::string& fatal) {
    std::unique_lock<std::mutex> lock(mutex_);
    const auto ready = [&] { return !lines_.empty() || !fatal_.empty(); };
    if (timeout == kForever) {
      cv_.wait(lock, ready);
    } else if (timeout.count() > 0) {
      cv_.wait_for(lock, timeout, ready);
    }
    fatal = fatal_;
    const int count = static_cast<int>(lines_.size());
    for (std::string& line : lines_) pending.push_back(std::move(line));
    lines_.clear();
    return count;
  }
  // Until `count` tasks have pushed or failed.
  void WaitForEnded(int count) {
    std::unique_lock<std::mutex> lock(mutex_);
    cv_.wait(lock, [&] { return ended_ >= count; });
  }
  std::mutex& mutex() { return mutex_; }

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  std::vector<std::string> lines_;
  std::string fatal_;
  int ended_ = 0;
};

// The loop of RunWorker: asks rank 0 for work while it can hold more than it has (unless rank 0
// gave it less than it asked: then once a trial or task has finished) or has lines to send, and
// runs what it gets on the arena.
class WorkerLoop {
 public:
  WorkerLoop(Transport& transport, const Study& study, const std::string& fingerprint, int threads)
      : transport_(transport),
        study_(study),
        fingerprint_(fingerprint),
        threads_(threads),
        tasks_(study.sequential),
        per_thread_(study.sequential ? 2 : 1),
        arena_(threads, 0) {}
  WorkerLoop(const WorkerLoop&) = delete;
  WorkerLoop& operator=(const WorkerLoop&) = delete;
  // However the loop ends, the arena's threads are done with it first.
  ~WorkerLoop() { finished_.WaitForEnded(enqueued_); }

  std::optional<int> Run() {
    while (true) {
      std::string fatal;
      const int done = finished_.Collect(Timeout(), pending_, fatal);
      if (!fatal.empty()) transport_.Abort(fatal);
      in_flight_ -= done;
      ran_ += done;
      if (done > 0) held_off_ = false;
      if (!awaiting_) {
        const int want = none_left_ ? 0 : std::max(0, per_thread_ * threads_ - in_flight_);
        const bool final = none_left_ && in_flight_ == 0;
        if (final || (want > 0 && !held_off_) || !pending_.empty()) {
          asked_ = want;
          transport_.Send(0, kTagRequest, remote::FormatRequest(want, final, threads_, pending_));
          if (final) {
            transport_.Flush();
            return ran_;
          }
          awaiting_ = true;
          timing_trip_ = in_flight_ < threads_;
          sent_ = std::chrono::steady_clock::now();
        }
      }
      if (!awaiting_) continue;
      const std::optional<Message> reply = transport_.Probe(0, Transport::kAnyTag);
      if (reply && !TakeReply(*reply)) return std::nullopt;
    }
  }

 private:
  // How long to wait for a finished trial (task) before looking again. Awaiting an answer: once
  // per quarter trial (task) while every thread is busy, else soon. Else not at all while there
  // is nothing to send.
  std::chrono::microseconds Timeout() {
    if (awaiting_) {
      if (in_flight_ >= threads_) {
        const std::lock_guard<std::mutex> lock(finished_.mutex());
        if (timed_ > 0) return remote::QuarterOf(work_s_);
      }
      return backoff_.Take();
    }
    if (in_flight_ > 0 && pending_.empty() &&
        (none_left_ || held_off_ || per_thread_ * threads_ <= in_flight_)) {
      return FinishedLines::kForever;  // nothing to send until a trial finishes
    }
    return std::chrono::microseconds(0);
  }

  // Rank 0's answer: starts its work; false when rank 0 cancelled.
  bool TakeReply(const Message& reply) {
    awaiting_ = false;
    backoff_.Reset();
    if (timing_trip_) {
      const double trip =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - sent_).count();
      round_trip_s_ += (trip - round_trip_s_) / ++trips_;
    }
    if (!tasks_) AdaptPerThread();
    int flags = 0;
    std::vector<int> indices;
    std::vector<std::string> lines;
    try {
      if (reply.tag == kTagReply) {
        indices = remote::ParseIndexReply(reply.bytes);
        flags = indices[0];
        indices.erase(indices.begin());
      } else if (reply.tag == kTagTasks) {
        remote::TaskReply parsed = remote::ParseTaskReply(reply.bytes);
        flags = parsed.flags;
        lines = std::move(parsed.lines);
      } else {
        throw std::invalid_argument(fmt::format("rank 0 sent a message on tag {}", reply.tag));
      }
    } catch (const std::invalid_argument& e) {
      transport_.Abort(e.what());
    }
    if (flags & kCancelled) return false;
    if (tasks_ != (reply.tag == kTagTasks)) {
      transport_.Abort(tasks_ ? "rank 0 sent trial indices for a sequential study"
                              : "rank 0 sent tasks for a study that is not sequential");
    }
    if (flags & kNoneLeft) none_left_ = true;
    for (const int index : indices) EnqueueTrial(index);
    for (std::string& line : lines) EnqueueTask(std::move(line));
    const int got = static_cast<int>(indices.size() + lines.size());
    held_off_ = !none_left_ && got < asked_ && in_flight_ > 0;
    return true;
  }

  // Indices held per thread: 1 until a trial has been timed and while a round trip to rank 0 is
  // negligible against a trial (long trials: holding a second index would keep it from an idle
  // rank, e.g. both starts of a two-start study on one rank), else 1 + 2 x round trip / trial
  // rounded up, 2 to 64, so that the threads of short trials never wait for work. Round trips
  // are timed only while a thread waits for work, when this loop looks for the answer often.
  void AdaptPerThread() {
    const std::lock_guard<std::mutex> lock(finished_.mutex());
    if (timed_ == 0) return;
    const double ratio = 2.0 * round_trip_s_ / std::max(work_s_, 1e-7);
    per_thread_ =
        ratio < 0.01 ? 1 : static_cast<int>(std::clamp(std::ceil(1.0 + ratio), 2.0, 64.0));
  }

  void EnqueueTrial(int index) {
    ++in_flight_;
    ++enqueued_;
    arena_.enqueue([this, index] {
      std::string line;
      double time_s = 0;
      try {
        const TrialRecord record = RunTrial(study_, index);
        time_s = record.time_s;
        line = FormatRecordLine(record, fingerprint_);
      } catch (const std::exception& e) {
        finished_.Fail(fmt::format("trial {}: {}", index, e.what()));
        return;
      }
      finished_.Push(std::move(line), [&] { Time(time_s); });
    });
  }

  void EnqueueTask(std::string task) {
    ++in_flight_;
    ++enqueued_;
    arena_.enqueue([this, line = std::move(task)] {
      try {
        const auto start = std::chrono::steady_clock::now();
        std::string result = RunTaskLine(study_, line);
        const double time_s =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        finished_.Push(std::move(result), [&] { Time(time_s); });
      } catch (const std::exception& e) {
        finished_.Fail(fmt::format("task {}: {}", line.substr(0, 40), e.what()));
      }
    });
  }

  // Under finished_.mutex(): a trial (task) took `time_s`.
  void Time(double time_s) { work_s_ += (time_s - work_s_) / ++timed_; }

  Transport& transport_;
  const Study& study_;
  const std::string& fingerprint_;
  const int threads_;
  const bool tasks_;  // a sequential study: tasks, not trials
  int per_thread_;    // how many trials (tasks) it holds per thread
  FinishedLines finished_;
  oneapi::tbb::task_arena arena_;     // destroyed before finished_
  std::vector<std::string> pending_;  // collected, not yet sent
  int in_flight_ = 0, ran_ = 0, enqueued_ = 0, asked_ = 0;
  bool none_left_ = false, awaiting_ = false;
  // Rank 0 gave fewer than asked although work is left (few trials are: it hands out only for
  // idle threads then; or the batch ran out): ask again once a trial (task) has finished.
  bool held_off_ = false;
  double work_s_ = 0, round_trip_s_ = 0;  // running means; work_s_ under finished_.mutex()
  int timed_ = 0, trips_ = 0;
  std::chrono::steady_clock::time_point sent_;
  bool timing_trip_ = false;
  remote::Backoff backoff_;
};

}  // namespace

std::optional<int> RunWorker(Transport& transport, const Study& study,
                             const std::string& fingerprint, int threads) {
  if (threads < 1) transport.Abort("RunWorker: threads must be >= 1");
  WorkerLoop loop(transport, study, fingerprint, threads);
  return loop.Run();
}

}  // namespace fotune::studies
