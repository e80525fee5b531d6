// `fotune study` as one of the ranks of an MPI job (mpirun, srun): docs/scaling.md is the user's
// view. Only the MPI calls live here: MPI init and finalize (MpiJob), the studies::Transport on
// MPI_COMM_WORLD (MakeMpiTransport) and a worker rank's entry (RunWorkerRank). The protocol
// between the ranks and its scheduling policy are studies/remote/protocol.h: rank 0 runs
// studies::RunStudy with a studies::TransportWorkers (studies/remote/serve.h) over the MPI
// transport, every other rank studies::RunWorker (studies/remote/worker.h).
//
// MPI use: point to point on MPI_COMM_WORLD, every message MPI_BYTE, sent with MPI_Isend (a
// message beyond the transport's eager limit, 4 kB in Open MPI's shared memory, would keep
// MPI_Send waiting until the other rank looks); all MPI calls on the thread that initialised MPI
// (MPI_THREAD_FUNNELED). Waiting is MPI_Iprobe between sleeps, since Open MPI's blocking calls
// spin; a look that finds nothing probes twice (Open MPI matches what has arrived before it moves
// the transport on).
//
// When a rank dies (kill -9), Open MPI ends the whole job (MPI_ERRORS_ARE_FATAL); the journal
// keeps every record rank 0 appended, and `--resume` with any number of ranks finishes the rest.
#pragma once

#include <memory>
#include <optional>

#include "studies/engine/engine.h"
#include "studies/remote/transport.h"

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

// The transport between the ranks of `job` (which must outlive it): MPI_COMM_WORLD. Abort is
// MPI_Abort. Only in an MPI build (throws std::logic_error otherwise).
std::unique_ptr<studies::Transport> MakeMpiTransport(const MpiJob& job);

// A worker rank (rank > 0): studies::RunWorker over MPI on `threads` threads (>= 1), with TBB's
// limit raised for them. Returns the trials (tasks) it ran, or nullopt when rank 0 cancelled (its
// error is reported there). Any error outside a trial or task aborts the job (MPI_Abort), since
// rank 0 would wait for this rank forever.
std::optional<int> RunWorkerRank(const MpiJob& job, const studies::Study& study, int threads);

}  // namespace fotune::cli
