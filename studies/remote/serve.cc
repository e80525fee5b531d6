#include "studies/remote/serve.h"

#include <fmt/format.h>

#include <algorithm>
#include <stdexcept>

namespace fotune::studies {

using remote::kCancelled;
using remote::kNoneLeft;
using remote::kTagReply;
using remote::kTagRequest;
using remote::kTagTasks;

TransportWorkers::TransportWorkers(Transport& transport)
    : transport_(transport),
      size_(transport.Size()),
      records_by_rank_(transport.Size(), 0),
      tasks_by_rank_(transport.Size(), 0) {}

std::optional<TransportWorkers::Request> TransportWorkers::NextRequest(
    const char* what, const std::function<void(int, std::string_view)>& line) {
  std::optional<Message> message = transport_.Probe(Transport::kAnySource, kTagRequest);
  if (!message) return std::nullopt;
  Request request;
  request.source = message->source;
  request.head = remote::ParseRequest(message->bytes, message->source, what,
                                      [&](std::string_view text) { line(request.source, text); });
  largest_request_ = std::max(largest_request_, request.head.bytes);
  return request;
}

void TransportWorkers::Serve(const TrialQueue& queue,
                             const std::function<void(std::string_view line)>& deliver) {
  if (done_) throw std::logic_error("TransportWorkers: served twice");
  done_ = true;
  int active = size_ - 1;
  std::vector<int> reply;
  bool none_left = false;
  // Per rank: its threads (from its requests) and the indices it holds (handed out, record not
  // yet back). Once no more trials are left than the job has threads, a rank gets indices only
  // for its idle threads: a trial queued behind a busy one would keep the job waiting at the
  // end while another thread idles.
  std::vector<int> threads_of(size_, 0), holds(size_, 0);
  int job_threads = queue.local_threads;
  // An error here (a malformed request, std::bad_alloc, the transport closed) would leave the
  // workers waiting: it ends the job instead.
  try {
    while (active > 0) {
      const std::optional<Request> request =
          NextRequest("record", [&](int source, std::string_view line) {
            deliver(line);
            ++records_by_rank_[source];
            --holds[source];
          });
      if (!request) {
        WaitForNudge();
        continue;
      }
      const int source = request->source;
      const remote::RequestHead& head = request->head;
      if (threads_of[source] == 0) {
        threads_of[source] = head.threads;
        job_threads += head.threads;
      }
      if (head.final) {
        --active;
        continue;
      }
      reply.assign(1, 0);
      for (int k = 0; k < head.want && !none_left; ++k) {
        if (holds[source] >= threads_of[source] && queue.left() <= job_threads) break;
        if (const std::optional<int> index = queue.next()) {
          reply.push_back(*index);
          ++holds[source];
        } else {
          none_left = true;
        }
      }
      if (none_left) reply[0] = kNoneLeft;
      std::string bytes = remote::FormatIndexReply(reply);
      largest_reply_ = std::max(largest_reply_, bytes.size());
      transport_.Send(source, kTagReply, std::move(bytes));
    }
    transport_.Flush();
  } catch (const std::exception& e) {
    transport_.Abort(fmt::format("serving the worker ranks: {}", e.what()));
  }
}

void TransportWorkers::ServeTasks(
    const std::function<std::optional<std::string>(bool* finished)>& next,
    const std::function<void(std::string_view line)>& deliver) {
  if (done_) throw std::logic_error("TransportWorkers: served twice");
  done_ = true;
  int active = size_ - 1;
  // Per rank: tasks it holds (sent, result not yet received), and the WANT of its request that
  // waits for tasks (0: none waits).
  std::vector<int> holds(size_, 0), waiting(size_, 0);
  // An error here would leave the workers waiting: it ends the job instead.
  try {
    while (active > 0) {
      bool busy = false;
      const std::optional<Request> request =
          NextRequest("result", [&](int source, std::string_view line) {
            deliver(line);
            ++tasks_by_rank_[source];
            --holds[source];
          });
      if (request) {
        busy = true;
        if (request->head.final) {
          --active;
        } else {
          waiting[request->source] = std::max(request->head.want, 1);
        }
      }
      // Answer every waiting request that can be: with tasks; with none when the rank still holds
      // some (it sends their results next); with "none left" once the trials have ended. A rank
      // that holds nothing waits for the next batch.
      for (int rank = 1; rank < size_; ++rank) {
        if (waiting[rank] == 0) continue;
        bool finished = false;
        int got = 0;
        std::string reply = "0\n";
        while (got < waiting[rank]) {
          const std::optional<std::string> line = next(&finished);
          if (!line) break;
          reply += *line;
          reply += '\n';
          ++got;
        }
        if (got == 0 && holds[rank] == 0) {
          if (!finished) continue;
          reply[0] = static_cast<char>('0' + kNoneLeft);
        }
        largest_reply_ = std::max(largest_reply_, reply.size());
        transport_.Send(rank, kTagTasks, std::move(reply));
        holds[rank] += got;
        waiting[rank] = 0;
        busy = true;
      }
      if (!busy) WaitForNudge();
    }
    transport_.Flush();
  } catch (const std::exception& e) {
    transport_.Abort(fmt::format("serving the worker ranks: {}", e.what()));
  }
}

void TransportWorkers::WaitForNudge() {
  std::unique_lock<std::mutex> lock(nudge_mutex_);
  nudge_cv_.wait_for(lock, remote::kServeLook, [&] { return nudged_; });
  nudged_ = false;
}

void TransportWorkers::Nudge() noexcept {
  {
    const std::lock_guard<std::mutex> lock(nudge_mutex_);
    nudged_ = true;
  }
  nudge_cv_.notify_one();
}

void TransportWorkers::Cancel() noexcept {
  if (done_) return;
  done_ = true;
  // Every worker's first message is a request; take it, so that none is left unreceived.
  try {
    for (int rank = 1; rank < size_; ++rank) {
      transport_.Receive(rank, kTagRequest);
      transport_.Send(rank, kTagReply, remote::FormatIndexReply({kCancelled}));
    }
    transport_.Flush();
  } catch (...) {
    // The transport closed (an in-process job whose worker died): nobody waits for the answer.
  }
}

}  // namespace fotune::studies
