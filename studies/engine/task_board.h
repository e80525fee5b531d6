// The engine's board of mapped tasks (TrialContext::map) for a sequential study: internal to
// studies/engine (engine.cc and remote_run.cc use it).
#pragma once

#include <fmt/format.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/partitioner.h>

#include <chrono>
#include <condition_variable>
#include <exception>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "studies/engine/engine.h"

namespace fotune::studies {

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

}  // namespace fotune::studies
