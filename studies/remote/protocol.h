// The remote-worker protocol: how the ranks of a job other than rank 0 (the workers) run a
// study's trials for rank 0, which holds the journal. docs/scaling.md is the user's view. Rank 0
// runs studies::RunStudy with a TransportWorkers (serve.h, a RemoteWorkers); every other rank
// runs RunWorker (worker.h), which asks rank 0 for trial indices (a sequential study: tasks),
// runs them on its own threads and sends each record (result) back. Both speak through a
// Transport (transport.h): MPI in `fotune study` (cli/mpi_job.h), memory in the tests.
//
// Messages (point to point, bytes):
//   worker -> 0, tag 1: "WANT FINAL THREADS\n" then zero or more journal lines, each ending in
//       '\n' (studies::FormatRecordLine of the trials finished since the last message). WANT: how
//       many more indices the worker can take (its threads x 1 while a round trip to rank 0 is
//       under 1/200 of a trial, else x 2 up to x 64 as round trips grow against trials, less
//       those it holds; round trips timed while a thread of it waits for work); FINAL = 1: the
//       worker has nothing left and ends (no reply); THREADS: its threads.
//   0 -> worker, tag 2: [flags, index...] as native 32-bit ints (4 bytes each): up to WANT
//       indices, and once no more trials are left than the job has threads, only as many as the
//       worker has idle threads (it then asks again when a trial of it finishes); flags bit 0: no
//       trials are left (send the last records, then FINAL), bit 1: cancelled (rank 0 failed
//       before the study started; end without work).
// Every message but FINAL gets exactly one reply, and a worker sends again only after it. A
// request is about 7 bytes plus its records (1.2 kB for a trivial montecarlo trial, 9.4 kB for
// a robustness_mc one), a reply 4 bytes per index plus 4 (docs/scaling.md); every send is
// Transport::Send (MPI_Isend), at most one in flight per rank.
//
// A sequential study (Study::sequential: pareto's NSGA-II generations) runs its trials on rank 0;
// what the workers run are the tasks of the batches those trials map (TrialContext::map: one
// point of a generation's population each). The same request on tag 1 carries task results
// instead of records, and the reply is text on tag 3:
//   worker -> 0, tag 1: "WANT FINAL THREADS\n" then zero or more result lines
//       (studies::RunTaskLine: [id, true, result] or [id, false, "message"], each ending in '\n').
//       WANT is 2 per thread, less the tasks it holds.
//   0 -> worker, tag 3: "FLAGS\n" then up to WANT task lines (studies::FormatTaskLine: [id,
//       task], each ending in '\n'); FLAGS "1": no task will come (send FINAL). Rank 0 answers at
//       once when it has tasks or the worker still holds some (then possibly with none); a worker
//       that holds nothing gets its answer when the next batch starts: between batches (rank 0
//       choosing the next generation) it waits, polling as below.
//   Cancel's reply is the same [flags] on tag 2 as above.
// One worker loop serves both: it asks while it can hold more work than it has (unless rank 0
// gave it less than it asked: then once a trial or task of it has finished) or has lines to send.
// A task that throws on a worker is a result line with its message: the batch then fails as it
// would in one process (the trial's record says why), nothing crashes.
//
// Waiting is polling (Transport::Probe) between sleeps, since Open MPI's blocking calls spin.
// Each sleep that ends is a context switch taken from the trials on that core (about 20 us on a
// virtual machine: sleeps of 500 us on both ranks cost them 4-6%, docs/scaling.md), so the
// loops look only as often as an answer can be due: rank 0 (Serve, ServeTasks) when nudged
// (RemoteWorkers::Nudge: one of its threads finished a trial or a task, a batch starts, the
// trials end, or every 200 us while a batch waits for the workers' results alone) and otherwise
// every 5 ms (kServeLook); a worker not at all while it has nothing to send and no answer due
// (it waits for its trials or tasks), once per quarter trial (task) while it awaits an answer
// with every thread busy (QuarterOf), and with a sleep growing from 20 us to 500 us while a
// thread of it is idle (Backoff). A look that finds nothing probes twice (MpiTransport::Probe in
// cli/mpi_job.cc: Open MPI matches before it moves the transport on).
//
// Errors: a malformed message (a bug) and an error outside a trial on a worker end the job
// (Transport::Abort). When a rank dies (kill -9), Open MPI ends the whole job
// (MPI_ERRORS_ARE_FATAL); in memory, the transport closes and rank 0's RunStudy throws. Either
// way the journal keeps every record rank 0 appended, and `--resume` with any number of ranks
// finishes the rest.
#pragma once

#include <algorithm>
#include <chrono>
#include <cstddef>
#include <functional>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

namespace fotune::studies::remote {

constexpr int kTagRequest = 1, kTagReply = 2, kTagTasks = 3;
// Flags of a reply.
constexpr int kNoneLeft = 1, kCancelled = 2;

// A worker's request: "WANT FINAL THREADS", and its size in bytes.
struct RequestHead {
  int want = 0, final = 0, threads = 0;
  size_t bytes = 0;
};

// "WANT FINAL THREADS\n" and the pending lines, each ending in '\n'; clears `pending`.
std::string FormatRequest(int want, bool final, int threads, std::vector<std::string>& pending);
// Parses a request of rank `source` and passes each of its lines (what they are: "record",
// "result") to `line`, in order. Throws std::invalid_argument for a malformed request.
RequestHead ParseRequest(std::string_view bytes, int source, const char* what,
                         const std::function<void(std::string_view)>& line);

// The reply of tag 2: [flags, index...] as native ints, and back. ParseIndexReply throws
// std::invalid_argument for an empty or torn reply.
std::string FormatIndexReply(const std::vector<int>& reply);
std::vector<int> ParseIndexReply(std::string_view bytes);

// The reply of tag 3: "FLAGS\n" and task lines. Throws std::invalid_argument for a malformed one.
struct TaskReply {
  int flags = 0;
  std::vector<std::string> lines;
};
TaskReply ParseTaskReply(std::string_view bytes);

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
std::chrono::microseconds QuarterOf(double mean_s);

// Rank 0's look at the requests when no thread of its own has finished a trial meanwhile: the
// longest a request waits for its answer.
constexpr std::chrono::milliseconds kServeLook(5);

}  // namespace fotune::studies::remote
