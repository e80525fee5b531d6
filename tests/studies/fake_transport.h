// An in-memory studies::Transport for the tests: one FakeNetwork per job, one endpoint per rank,
// each used by one thread (the rank). A message is delivered when sent; per pair of ranks and tag
// in order. Kill(k) is rank k dying (kill -9 under MPI): its own calls throw from then on, and a
// look of another rank that finds nothing it could still receive from k throws "rank k has gone".
// Abort (any rank's) closes the whole network, as MPI_Abort ends the job: every later call of any
// rank throws.
#pragma once

#include <chrono>
#include <condition_variable>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "studies/remote/transport.h"

namespace fotune::studies::testing {

class FakeNetwork {
 public:
  explicit FakeNetwork(int size) : inbox_(size), dead_(size, false) {
    for (int k = 0; k < size; ++k) endpoints_.push_back(std::make_unique<Endpoint>(*this, k));
  }
  Transport& rank(int k) { return *endpoints_[k]; }
  void Kill(int k) {
    const std::lock_guard<std::mutex> lock(mutex_);
    dead_[k] = true;
    cv_.notify_all();
  }

 private:
  class Endpoint : public Transport {
   public:
    Endpoint(FakeNetwork& net, int self) : net_(net), self_(self) {}
    int Rank() const override { return self_; }
    int Size() const override { return static_cast<int>(net_.inbox_.size()); }
    void Send(int rank, int tag, std::string bytes) override {
      const std::lock_guard<std::mutex> lock(net_.mutex_);
      net_.CheckOpen(self_);
      if (net_.dead_[rank]) throw std::runtime_error("rank " + std::to_string(rank) + " has gone");
      net_.inbox_[rank].push_back(Message{self_, tag, std::move(bytes)});
      net_.cv_.notify_all();
    }
    std::optional<Message> Probe(int source, int tag) override {
      const std::lock_guard<std::mutex> lock(net_.mutex_);
      net_.CheckOpen(self_);
      if (std::optional<Message> message = net_.Take(self_, source, tag)) return message;
      net_.CheckPeers(self_, source);
      return std::nullopt;
    }
    Message Receive(int source, int tag) override {
      std::unique_lock<std::mutex> lock(net_.mutex_);
      while (true) {
        net_.CheckOpen(self_);
        if (std::optional<Message> message = net_.Take(self_, source, tag)) return *message;
        net_.CheckPeers(self_, source);
        net_.cv_.wait_for(lock, std::chrono::milliseconds(100));
      }
    }
    void Flush() override {
      const std::lock_guard<std::mutex> lock(net_.mutex_);
      net_.CheckOpen(self_);
    }
    [[noreturn]] void Abort(const std::string& message) override {
      {
        const std::lock_guard<std::mutex> lock(net_.mutex_);
        if (net_.aborted_.empty()) net_.aborted_ = message;
        net_.cv_.notify_all();
      }
      throw std::runtime_error(message);
    }

   private:
    FakeNetwork& net_;
    const int self_;
  };

  // Under mutex_.
  void CheckOpen(int self) const {
    if (!aborted_.empty()) throw std::runtime_error("the job was aborted: " + aborted_);
    if (dead_[self]) throw std::runtime_error("rank " + std::to_string(self) + " is dead");
  }
  void CheckPeers(int self, int source) const {
    for (int k = 0; k < static_cast<int>(dead_.size()); ++k) {
      if (k != self && dead_[k] && (source == Transport::kAnySource || source == k)) {
        throw std::runtime_error("rank " + std::to_string(k) + " has gone");
      }
    }
  }
  std::optional<Message> Take(int self, int source, int tag) {
    std::deque<Message>& box = inbox_[self];
    for (auto it = box.begin(); it != box.end(); ++it) {
      if ((source == Transport::kAnySource || it->source == source) &&
          (tag == Transport::kAnyTag || it->tag == tag)) {
        Message message = std::move(*it);
        box.erase(it);
        return message;
      }
    }
    return std::nullopt;
  }

  std::mutex mutex_;
  std::condition_variable cv_;
  std::vector<std::deque<Message>> inbox_;  // per receiver, in arrival order
  std::vector<bool> dead_;
  std::string aborted_;  // the first Abort's message
  std::vector<std::unique_ptr<Endpoint>> endpoints_;
};

}  // namespace fotune::studies::testing
