// `fotune study` as one of the ranks of an MPI job (mpirun, srun): docs/scaling.md is the user's
// view. Rank 0 owns the study directory and runs studies::RunStudy with an MpiWorkers (a
// studies::RemoteWorkers); every other rank runs RunWorkerRank, which asks rank 0 for trial
// indices (a sequential study: tasks), runs them on its own threads and sends each record
// (result) back.
//
// Protocol (MPI_COMM_WORLD, point to point, all MPI calls on the thread that initialised MPI:
// MPI_THREAD_FUNNELED):
//   worker -> 0, tag 1 (MPI_CHAR, MPI_Isend): "WANT FINAL THREADS\n" then zero or more journal
//       lines, each ending in '\n' (studies::FormatRecordLine of the trials finished since the
//       last message). WANT: how many more indices the worker can take (its threads x 1 while a
//       round trip to rank 0 is under 1/200 of a trial, else x 2 up to x 64 as round trips grow
//       against trials, less those it holds; round trips timed while a thread of it waits for
//       work); FINAL = 1: the worker has nothing left and ends (no reply); THREADS: its threads.
//   0 -> worker, tag 2 (MPI_INT): [flags, index...]: up to WANT indices, and once no more trials
//       are left than the job has threads, only as many as the worker has idle threads (it then
//       asks again when a trial of it finishes); flags bit 0: no trials are left (send the last
//       records, then FINAL), bit 1: cancelled (rank 0 failed before the study started; end
//       without work).
// Every message but FINAL gets exactly one reply, and a worker sends again only after it. A
// request is about 7 bytes plus its records (1.2 kB for a trivial montecarlo trial, 9.4 kB for
// a robustness_mc one), a reply 4 bytes per index plus 4 (docs/scaling.md); rank 0 answers with
// MPI_Isend, at most one answer in flight per rank.
//
// A sequential study (Study::sequential: pareto's NSGA-II generations) runs its trials on rank 0;
// what the workers run are the tasks of the batches those trials map (TrialContext::map: one
// point of a generation's population each). The same request on tag 1 carries task results
// instead of records, and the reply is text on tag 3:
//   worker -> 0, tag 1 (MPI_CHAR): "WANT FINAL THREADS\n" then zero or more result lines
//       (studies::RunTaskLine: [id, true, result] or [id, false, "message"], each ending in '\n').
//       A worker sends when it has results, or when it holds no task (to ask, or to end).
//   0 -> worker, tag 3 (MPI_CHAR, MPI_Isend): "FLAGS\n" then up to WANT task lines
//       (studies::FormatTaskLine: [id, task], each ending in '\n'); FLAGS "1": no task will come
//       (send FINAL). Rank 0 answers at once when it has tasks or the worker still holds some
//       (then possibly with none); a worker that holds nothing gets its answer when the next
//       batch starts: between batches (rank 0 choosing the next generation) it waits, polling
//       as below.
//   Cancel's reply is the same [flags] on tag 2 as above.
// A task that throws on a worker is a result line with its message: the batch then fails as it
// would in one process (the trial's record says why), nothing crashes.
// Waiting is polling (MPI_Iprobe) between sleeps, since Open MPI's blocking calls spin. Each
// sleep that ends is a context switch taken from the trials on that core (about 20 us on a
// virtual machine: sleeps of 500 us on both ranks cost them 4-6%, docs/scaling.md), so the
// loops look only as often as an answer can be due: rank 0 (Serve, ServeTasks) when nudged
// (RemoteWorkers::Nudge: one of its threads finished a trial or a task, a batch starts, the
// trials end, or every 200 us while a batch waits for the workers' results alone) and otherwise
// every 5 ms; a worker not at all while it has nothing to send and no answer due (it waits for
// its trials or tasks), once per quarter trial (task) while it awaits an answer with every
// thread busy, and with a sleep growing from 20 us to 500 us while a thread of it is idle. A
// look that finds nothing probes twice (Probe in mpi_job.cc: Open MPI matches before it moves
// the transport on).
//
// When a rank dies (kill -9), Open MPI ends the whole job (MPI_ERRORS_ARE_FATAL); the journal
// keeps every record rank 0 appended, and `--resume` with any number of ranks finishes the rest.
#pragma once

#include <condition_variable>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "studies/engine/engine.h"

namespace fotune::cli {

// Whether this fotune was built with MPI (CMake found it: FOTUNE_HAVE_MPI).
bool MpiBuilt();

// What the launcher's environment says about this process, read before any MPI call: the job's
// size and this process's rank (OMPI_COMM_WORLD_SIZE/RANK of Open MPI's mpirun, PMI_SIZE/RANK of
// MPICH's and Slurm's PMI, SLURM_STEP_NUM_TASKS/SLURM_PROCID of srun). Absent when not launched
// by one of them.
struct Launch {
  int size = 1;
  int rank = 0;
};
std::optional<Launch> LaunchFromEnvironment();

// MPI_Init_thread (MPI_THREAD_FUNNELED) on construction, MPI_Finalize on destruction; sets
// OMPI_MCA_pml=ob1 first unless the environment or an Open MPI parameter file (the user's, the
// system's) already chooses a pml (Open MPI's own selection doubles the fixed cost of a job;
// docs/scaling.md). One per process; only in an MPI build (the
// constructor throws std::logic_error otherwise).
class MpiJob {
 public:
  MpiJob();
  ~MpiJob();
  MpiJob(const MpiJob&) = delete;
  MpiJob& operator=(const MpiJob&) = delete;

  int rank() const { return rank_; }
  int size() const { return size_; }
  // Collective: true on every rank when `ok` is true on every rank.
  bool AllOk(bool ok) const;
  // Collective: rank 0's `ok`, on every rank.
  bool RootOk(bool ok) const;

 private:
  int rank_ = 0, size_ = 1;
};

// Rank 0's view of the other ranks; counts what each ran.
class MpiWorkers : public studies::RemoteWorkers {
 public:
  explicit MpiWorkers(const MpiJob& job);
  void Serve(const TrialQueue& queue,
             const std::function<void(std::string_view line)>& deliver) override;
  void ServeTasks(const std::function<std::optional<std::string>(bool* finished)>& next,
                  const std::function<void(std::string_view line)>& deliver) override;
  void Cancel() noexcept override;
  // Makes Serve (ServeTasks) look at the requests now rather than at its next timed look (every
  // 5 ms).
  void Nudge() noexcept override;

  // Records (task results, for a sequential study) received from each rank (index 0 unused),
  // and the largest message received and sent, in bytes.
  const std::vector<int>& records_by_rank() const { return records_by_rank_; }
  const std::vector<long>& tasks_by_rank() const { return tasks_by_rank_; }
  size_t largest_request_bytes() const { return largest_request_; }
  size_t largest_reply_bytes() const { return largest_reply_; }

 private:
  int size_;
  bool done_ = false;
  std::vector<int> records_by_rank_;
  std::vector<long> tasks_by_rank_;
  size_t largest_request_ = 0, largest_reply_ = 0;
  // Until nudged, or 5 ms.
  void WaitForNudge();
  std::mutex nudge_mutex_;
  std::condition_variable nudge_cv_;
  bool nudged_ = false;
};

// A worker rank (rank > 0): runs the trials rank 0 hands out (a sequential study: the tasks),
// on `threads` threads (>= 1), until none are left. Returns the trials (tasks) it ran, or
// nullopt when rank 0 cancelled (its error is reported there). Trial exceptions make failed
// records as in RunTrials, task exceptions failed results; any other error aborts the job
// (MPI_Abort), since rank 0 would wait for this rank forever.
std::optional<int> RunWorkerRank(const MpiJob& job, const studies::Study& study,
                                 const std::string& fingerprint, int threads);

}  // namespace fotune::cli
