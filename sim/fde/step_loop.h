// The one step loop of the solvers (Boost.Odeint's split: the loop owns stepping and the stop
// rule, a StepEngine owns one step). FdeSolver (solver.h) runs it on one system; the batched
// simulation (sim/model/batch_simulation.h) on a vector of lanes, each an independent system
// with its own stop. One lane or many, the loop is the same code:
//
//   f_0 = F(0, X0), pushed; observer(0, 0, X0)
//   for n = 1..N while a lane runs:
//     X_n = engine.Step(...)                       a failure stops every running lane
//     a running lane with a state non-finite or beyond the bound stops (kDiverged)
//     (no lane left: end)
//     f_n = F(t_n, X_n)
//     a running lane whose f_n is not finite stops (kDiverged)
//     the stopped lanes' f_n are zeros (their history stays finite and is ignored)
//     f_n pushed; observer(n, t_n, X_n)
//
// A lane that stops at step n keeps the summary of step n - 1 (steps, last time, the evaluation
// counts at the moment it stopped) with its status, failure time and message.
#pragma once

#include <Eigen/Dense>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "sim/fde/solver.h"

namespace fotune::fde {

// One step of a method and the memory it reads.
class StepEngine {
 public:
  virtual ~StepEngine() = default;
  // Forgets every pushed value (the start of a run).
  virtual void Begin() = 0;
  // Appends f_j, j = the number pushed so far.
  virtual void Push(const double* f) = 0;
  // X_n at t = n h from X_{n-1} in `x` (as Stepper::Step); counts evaluations in `summary`.
  // Returns why no X_n was found, else nullopt.
  virtual std::optional<std::string> Step(const RunInputs& run, int n, double t, Eigen::VectorXd& x,
                                          SolveSummary& summary) = 0;
};

// A Stepper over a History: the engine of FdeSolver and of a batch of one alpha.
class StepperEngine final : public StepEngine {
 public:
  StepperEngine(Stepper& stepper, History& history) : stepper_(stepper), history_(history) {}
  void Begin() override;
  void Push(const double* f) override { history_.Push(f); }
  std::optional<std::string> Step(const RunInputs& run, int n, double t, Eigen::VectorXd& x,
                                  SolveSummary& summary) override {
    return stepper_.Step(run, n, t, history_, x, summary);
  }

 private:
  Stepper& stepper_;
  History& history_;
};

// Where the lanes sit in the vector: component c of lane l is entry At(l, c). Lanes are
// interleaved `pack` at a time (blocks of pack entries per component); one run is one lane of
// pack 1 (At(0, c) = c).
struct LaneLayout {
  int lanes = 1;  // lanes in the vector, padding included
  int dim = 0;    // components per lane
  int pack = 1;
  size_t At(int lane, int c) const {
    return static_cast<size_t>(lane / pack * pack * dim + c * pack + lane % pack);
  }
};

struct StepLoopSettings {
  int num_steps = 1;
  double h = 0.0;
  double divergence_bound = 1e8;
};

// The lanes during and after a run: lane l runs while active[l] != 0; summary[l] is final once
// RunStepLoop returns (wall time not set).
struct LaneRuns {
  std::vector<char> active;
  std::vector<SolveSummary> summary;
  int remaining = 0;
};

// Called with the accepted vector at every grid point n (n = 0: X0) and which lanes run.
using LaneObserver =
    std::function<void(int n, double t, const Eigen::VectorXd& x, const std::vector<char>& active)>;

// Runs the loop above from X0 (layout.lanes * layout.dim entries, checked by the caller) and
// returns every lane's outcome.
LaneRuns RunStepLoop(StepEngine& engine, const FdeSystem& system, const Eigen::VectorXd& x0,
                     const LaneLayout& layout, const StepLoopSettings& settings,
                     const LaneObserver& observer);

}  // namespace fotune::fde
