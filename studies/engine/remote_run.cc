#include "studies/engine/remote_run.h"

#include <fmt/format.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/partitioner.h>

#include <atomic>
#include <exception>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>

namespace fotune::studies {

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

}  // namespace fotune::studies
