#include "sim/fde/step_loop.h"

#include <fmt/format.h>

#include <cmath>
#include <limits>
#include <utility>

namespace fotune::fde {

void StepperEngine::Begin() {
  history_.Reset();
  stepper_.Begin();
}

namespace {

// Whether any of v[0..size) is not finite or has |v| > bound (a NaN compares false): one scan
// of the whole vector before any lane is looked at.
bool AnyOutside(const double* v, Eigen::Index size, double bound) {
  bool outside = false;
  for (Eigen::Index i = 0; i < size; ++i) outside |= !(std::abs(v[i]) <= bound);
  return outside;
}

class Loop {
 public:
  Loop(const LaneLayout& layout, const StepLoopSettings& settings)
      : layout_(layout), settings_(settings) {
    runs_.active.assign(static_cast<size_t>(layout.lanes), 1);
    runs_.summary.resize(static_cast<size_t>(layout.lanes));
    runs_.remaining = layout.lanes;
  }

  // Lane `lane` stops at step n (time t): the shared counts so far, the previous step's time.
  void Stop(int lane, SolveStatus status, int n, double t, std::string message) {
    runs_.active[static_cast<size_t>(lane)] = 0;
    --runs_.remaining;
    SolveSummary& s = runs_.summary[static_cast<size_t>(lane)];
    s = shared_;
    s.status = status;
    s.failure_time_s = t;
    s.message = std::move(message);
    s.steps = n - 1;
    s.last_time_s = (n - 1) * settings_.h;
  }
  void StopAll(SolveStatus status, int n, double t, const std::string& message) {
    for (int lane = 0; lane < layout_.lanes; ++lane) {
      if (runs_.active[static_cast<size_t>(lane)]) Stop(lane, status, n, t, message);
    }
  }
  // The running lanes with a state component outside the bound stop.
  void CheckStates(const Eigen::VectorXd& x, int n, double t) {
    const double bound = settings_.divergence_bound;
    if (!AnyOutside(x.data(), x.size(), std::min(bound, std::numeric_limits<double>::max()))) {
      return;
    }
    for (int lane = 0; lane < layout_.lanes; ++lane) {
      if (!runs_.active[static_cast<size_t>(lane)]) continue;
      for (int c = 0; c < layout_.dim; ++c) {
        const double v = x[static_cast<Eigen::Index>(layout_.At(lane, c))];
        if (!std::isfinite(v) || std::abs(v) > bound) {
          Stop(lane, SolveStatus::kDiverged, n, t,
               fmt::format("diverged at t = {:.6g} s: state {} = {} (bound {:g})", t, c, v, bound));
          break;
        }
      }
    }
  }
  // The running lanes whose right-hand side is not finite stop; the stopped lanes' values are
  // zeroed.
  void CheckRhs(Eigen::VectorXd& f, int n, double t) {
    if (AnyOutside(f.data(), f.size(), std::numeric_limits<double>::max())) {
      for (int lane = 0; lane < layout_.lanes; ++lane) {
        if (!runs_.active[static_cast<size_t>(lane)]) continue;
        for (int c = 0; c < layout_.dim; ++c) {
          if (!std::isfinite(f[static_cast<Eigen::Index>(layout_.At(lane, c))])) {
            Stop(lane, SolveStatus::kDiverged, n, t,
                 fmt::format("diverged at t = {:.6g} s: the right-hand side is not finite", t));
            break;
          }
        }
      }
    }
    if (runs_.remaining == layout_.lanes) return;
    for (int lane = 0; lane < layout_.lanes; ++lane) {
      if (runs_.active[static_cast<size_t>(lane)]) continue;
      for (int c = 0; c < layout_.dim; ++c) f[static_cast<Eigen::Index>(layout_.At(lane, c))] = 0;
    }
  }
  void Finish() {
    for (int lane = 0; lane < layout_.lanes; ++lane) {
      if (runs_.active[static_cast<size_t>(lane)])
        runs_.summary[static_cast<size_t>(lane)] = shared_;
    }
  }

  SolveSummary shared_;  // the counts of the pass: steps, times, evaluations
  LaneRuns runs_;

 private:
  const LaneLayout& layout_;
  const StepLoopSettings& settings_;
};

}  // namespace

LaneRuns RunStepLoop(StepEngine& engine, const FdeSystem& system, const Eigen::VectorXd& x0,
                     const LaneLayout& layout, const StepLoopSettings& settings,
                     const LaneObserver& observer) {
  Loop loop(layout, settings);
  SolveSummary& shared = loop.shared_;
  const auto& rhs = system.rhs;
  const Eigen::Index size = x0.size();
  Eigen::VectorXd f0(size), f(size), x(size);

  engine.Begin();
  rhs(0.0, x0, f0);
  ++shared.rhs_evaluations;
  engine.Push(f0.data());
  if (observer) observer(0, 0.0, x0, loop.runs_.active);
  x = x0;
  const RunInputs run{system, x0, f0};
  for (int n = 1; n <= settings.num_steps && loop.runs_.remaining > 0; ++n) {
    const double t = n * settings.h;
    if (std::optional<std::string> failure = engine.Step(run, n, t, x, shared)) {
      loop.StopAll(SolveStatus::kSolverFailed, n, t, *failure);
      break;
    }
    loop.CheckStates(x, n, t);
    if (loop.runs_.remaining == 0) break;
    rhs(t, x, f);
    ++shared.rhs_evaluations;
    loop.CheckRhs(f, n, t);
    if (loop.runs_.remaining == 0) break;
    engine.Push(f.data());
    ++shared.steps;
    shared.last_time_s = t;
    if (observer) observer(n, t, x, loop.runs_.active);
  }
  loop.Finish();
  return std::move(loop.runs_);
}

}  // namespace fotune::fde
