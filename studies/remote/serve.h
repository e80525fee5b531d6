// Rank 0's side of the remote-worker protocol (protocol.h): the engine's RemoteWorkers over a
// Transport. It hands out trial indices (a sequential study: task lines) on request and passes
// the records (results) the workers send back to the engine, with the scheduling policy of
// protocol.h.
#pragma once

#include <condition_variable>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "studies/engine/engine.h"
#include "studies/remote/protocol.h"
#include "studies/remote/transport.h"

namespace fotune::studies {

// Rank 0's view of the other ranks of `transport`; counts what each ran.
class TransportWorkers : public RemoteWorkers {
 public:
  // Not owned; rank 0 of its job.
  explicit TransportWorkers(Transport& transport);
  void Serve(const TrialQueue& queue,
             const std::function<void(std::string_view line)>& deliver) override;
  void ServeTasks(const std::function<std::optional<std::string>(bool* finished)>& next,
                  const std::function<void(std::string_view line)>& deliver) override;
  // Takes every worker's first request and answers it with "cancelled".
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
  // The next request of any worker, received and parsed (its lines passed to `line`), or nullopt
  // when none has come. A malformed request ends the job (Transport::Abort).
  struct Request {
    int source = 0;
    remote::RequestHead head;
  };
  std::optional<Request> NextRequest(const char* what,
                                     const std::function<void(int, std::string_view)>& line);
  // Until nudged, or 5 ms.
  void WaitForNudge();

  Transport& transport_;
  int size_;
  bool done_ = false;
  std::vector<int> records_by_rank_;
  std::vector<long> tasks_by_rank_;
  size_t largest_request_ = 0, largest_reply_ = 0;
  std::mutex nudge_mutex_;
  std::condition_variable nudge_cv_;
  bool nudged_ = false;
};

}  // namespace fotune::studies
