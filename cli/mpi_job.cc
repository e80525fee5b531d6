#include "cli/mpi_job.h"

#include <fmt/format.h>

#include <charconv>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <string_view>

#if FOTUNE_HAVE_MPI
#include <mpi.h>
#include <oneapi/tbb/global_control.h>

#include <fstream>
#include <iostream>
#include <vector>

#include "studies/remote/protocol.h"
#include "studies/remote/worker.h"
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

[[noreturn]] void Abort(const std::string& message) {
  std::cerr << "fotune: internal error: " << message << "\n" << std::flush;
  MPI_Abort(MPI_COMM_WORLD, 3);
  std::abort();
}

// studies::Transport on MPI_COMM_WORLD (mpi_job.h): each message MPI_BYTE, sent with MPI_Isend
// from a buffer kept per destination until it completes.
class MpiTransport final : public studies::Transport {
 public:
  explicit MpiTransport(const MpiJob& job)
      : rank_(job.rank()),
        size_(job.size()),
        buffers_(job.size()),
        sends_(job.size(), MPI_REQUEST_NULL) {}
  ~MpiTransport() override {
    MPI_Waitall(static_cast<int>(sends_.size()), sends_.data(), MPI_STATUSES_IGNORE);
  }
  MpiTransport(const MpiTransport&) = delete;
  MpiTransport& operator=(const MpiTransport&) = delete;

  int Rank() const override { return rank_; }
  int Size() const override { return size_; }
  void Send(int rank, int tag, std::string bytes) override {
    MPI_Wait(&sends_[rank], MPI_STATUS_IGNORE);
    buffers_[rank] = std::move(bytes);
    MPI_Isend(buffers_[rank].data(), static_cast<int>(buffers_[rank].size()), MPI_BYTE, rank, tag,
              MPI_COMM_WORLD, &sends_[rank]);
  }
  // Open MPI's MPI_Iprobe matches what has arrived and, finding nothing, then moves the transport
  // on, so that a message that came in since the last look is often matched only at the next
  // call: with looks 5 ms apart each answer waited one more look (measured). A look that finds
  // nothing therefore probes once more.
  std::optional<studies::Message> Probe(int source, int tag) override {
    MPI_Status status;
    int flag = 0;
    MPI_Iprobe(Source(source), Tag(tag), MPI_COMM_WORLD, &flag, &status);
    if (!flag) MPI_Iprobe(Source(source), Tag(tag), MPI_COMM_WORLD, &flag, &status);
    if (!flag) return std::nullopt;
    return ReceiveProbed(status);
  }
  studies::Message Receive(int source, int tag) override {
    MPI_Status status;
    MPI_Probe(Source(source), Tag(tag), MPI_COMM_WORLD, &status);
    return ReceiveProbed(status);
  }
  // Without spinning: MPI_Wait would.
  void Flush() override {
    studies::remote::Backoff backoff;
    int done = 0;
    while (MPI_Testall(static_cast<int>(sends_.size()), sends_.data(), &done, MPI_STATUSES_IGNORE),
           !done) {
      backoff.Wait();
    }
  }
  [[noreturn]] void Abort(const std::string& message) override { cli::Abort(message); }

 private:
  static int Source(int source) { return source == kAnySource ? MPI_ANY_SOURCE : source; }
  static int Tag(int tag) { return tag == kAnyTag ? MPI_ANY_TAG : tag; }
  studies::Message ReceiveProbed(const MPI_Status& status) {
    int bytes = 0;
    MPI_Get_count(&status, MPI_BYTE, &bytes);
    studies::Message message;
    message.source = status.MPI_SOURCE;
    message.tag = status.MPI_TAG;
    message.bytes.resize(bytes);
    MPI_Recv(message.bytes.data(), bytes, MPI_BYTE, status.MPI_SOURCE, status.MPI_TAG,
             MPI_COMM_WORLD, MPI_STATUS_IGNORE);
    return message;
  }

  int rank_, size_;
  std::vector<std::string> buffers_;  // per destination: the message in flight
  std::vector<MPI_Request> sends_;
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

std::unique_ptr<studies::Transport> MakeMpiTransport(const MpiJob& job) {
  return std::make_unique<MpiTransport>(job);
}

std::optional<int> RunWorkerRank(const MpiJob& job, const studies::Study& study, int threads) {
  MpiTransport transport(job);
  if (threads < 1) transport.Abort("RunWorkerRank: threads must be >= 1");
  // The arena's threads are all TBB workers (no slot for this thread, which polls MPI); allow
  // that many beyond a default limit set by the cores this rank is bound to.
  oneapi::tbb::global_control allow(oneapi::tbb::global_control::max_allowed_parallelism,
                                    threads + 1);
  const std::string fingerprint =
      studies::Fingerprint(study.definition, study.seed, study.trial_count);
  try {
    return studies::RunWorker(transport, study, fingerprint, threads);
  } catch (const std::exception& e) {
    transport.Abort(e.what());
  }
}

#else  // !FOTUNE_HAVE_MPI

MpiJob::MpiJob() { throw std::logic_error("fotune was built without MPI"); }
MpiJob::~MpiJob() = default;
bool MpiJob::AllOk(bool ok) const { return ok; }
bool MpiJob::RootOk(bool ok) const { return ok; }
std::unique_ptr<studies::Transport> MakeMpiTransport(const MpiJob&) {
  throw std::logic_error("fotune was built without MPI");
}
std::optional<int> RunWorkerRank(const MpiJob&, const studies::Study&, int) {
  throw std::logic_error("fotune was built without MPI");
}

#endif

}  // namespace fotune::cli
