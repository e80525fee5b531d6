// What the remote-worker protocol (studies/remote/protocol.h) needs of a message layer, so that
// the protocol, rank 0's serving (serve.h) and the worker loop (worker.h) compile and are tested
// without MPI: cli/mpi_job.h implements it on MPI (MpiTransport), the tests in memory (one thread
// per rank).
//
// Ranks 0..Size()-1; rank 0 holds the journal. Messages between a pair of ranks on one tag arrive
// in the order they were sent (MPI's non-overtaking rule). Every call is made from one thread per
// rank (MPI_THREAD_FUNNELED).
#pragma once

#include <optional>
#include <string>

namespace fotune::studies {

// A message received: its sender, its tag and its bytes.
struct Message {
  int source = 0;
  int tag = 0;
  std::string bytes;
};

class Transport {
 public:
  // For Probe and Receive: from any rank, on any tag.
  static constexpr int kAnySource = -1, kAnyTag = -1;

  virtual ~Transport() = default;
  virtual int Rank() const = 0;
  virtual int Size() const = 0;
  // Sends `bytes` to `rank` on `tag` without waiting for it to be received (MPI_Isend: a message
  // beyond the eager limit would otherwise keep this rank waiting until the other looks); the
  // transport keeps the bytes until then. A send to a rank whose last message has not been
  // received yet waits for that one first (the protocol has at most one in flight per rank).
  virtual void Send(int rank, int tag, std::string bytes) = 0;
  // A look: the next message from `source` on `tag` (either may be kAny...), received, or nullopt
  // when none has arrived. Does not wait.
  virtual std::optional<Message> Probe(int source, int tag) = 0;
  // Waits for the next message from `source` on `tag` and receives it.
  virtual Message Receive(int source, int tag) = 0;
  // Waits, without spinning a core, until every message this rank sent has been received.
  virtual void Flush() = 0;
  // Ends the whole job with `message` after an error that would otherwise leave a rank waiting
  // forever (a malformed message, an error outside a trial on a worker): MPI_Abort. An in-process
  // transport closes (every later call of any rank throws) and throws std::runtime_error.
  [[noreturn]] virtual void Abort(const std::string& message) = 0;
};

}  // namespace fotune::studies
