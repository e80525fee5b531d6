// Cooperative cancellation of long runs: a front end (the Python module on Ctrl-C) sets a
// CancelFlag from another thread; the loops that run long poll it and stop by throwing
// Cancelled. Who polls:
//   model::Simulate            every kCancelPollSteps solver steps (SimulationOptions::cancel)
//   tuning::TuningProblem      every simulation of an evaluation (TuningProblem::set_cancel)
//   studies::RunTrials         before each trial (EngineOptions::cancel); trials already running
//                              finish, so the journal holds only whole trials and resume works
// A null flag (the default everywhere) is never cancelled. Thread-safe: Cancel() and
// cancelled() may be called from any thread.
#pragma once

#include <atomic>
#include <stdexcept>

namespace fotune::util {

class CancelFlag {
 public:
  void Cancel() { cancelled_.store(true, std::memory_order_relaxed); }
  bool cancelled() const { return cancelled_.load(std::memory_order_relaxed); }

 private:
  std::atomic<bool> cancelled_{false};
};

// What a polling loop throws once its flag is set. Not a result: nothing of the run is kept.
class Cancelled : public std::runtime_error {
 public:
  Cancelled() : std::runtime_error("cancelled") {}
};

// Whether `flag` is set (a null flag never is).
inline bool IsCancelled(const CancelFlag* flag) { return flag != nullptr && flag->cancelled(); }

// Throws Cancelled when `flag` is set.
inline void ThrowIfCancelled(const CancelFlag* flag) {
  if (IsCancelled(flag)) throw Cancelled();
}

// Solver steps between two polls of a simulation (about a millisecond of work).
inline constexpr int kCancelPollSteps = 256;

}  // namespace fotune::util
