// The engine's runs shared with remote workers (EngineOptions::remote, RemoteWorkers): internal
// to studies/engine. RunTrials calls them on the thread that serves the workers (the one that
// initialised MPI, in `fotune study`); this process's own threads run on a thread of their own.
#pragma once

#include <oneapi/tbb/task_arena.h>

#include <functional>
#include <optional>
#include <vector>

#include "studies/engine/engine.h"
#include "studies/engine/journal.h"
#include "studies/engine/progress.h"
#include "studies/engine/task_board.h"

namespace fotune::studies {

// The trials of `todo` shared between this process's `threads` (on a thread of their own) and
// options.remote's workers (served on the calling thread), from one queue. Returns how many the
// workers ran. The first error (journal I/O, a bad record from a worker) stops handing out
// trials; it is rethrown once the workers and the threads have finished.
int RunWithRemote(const Study& study, const EngineOptions& options, const JournalHeader& header,
                  const std::vector<int>& todo, oneapi::tbb::task_arena& arena, int threads,
                  JournalWriter& writer, Progress& progress,
                  std::vector<std::optional<TrialRecord>>& trials);

// A sequential study's trials (`loop`) on a thread of their own while `remote` is served their
// batches' tasks on the calling thread. The first error (the trials', a bad result line) is
// rethrown once both have finished.
void RunSequentialWithRemote(RemoteWorkers& remote, TaskBoard& board,
                             const std::function<void()>& loop);

}  // namespace fotune::studies
