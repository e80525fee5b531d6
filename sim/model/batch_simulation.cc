#include "sim/model/batch_simulation.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <numbers>
#include <stdexcept>

#include "sim/fde/lane_pece.h"
#include "sim/fde/multi_order.h"
#include "sim/fde/step_loop.h"
#include "sim/fde/steppers.h"
#include "sim/model/batch_packs.h"
#include "sim/model/loop_kernel.h"
#include "util/cancel.h"

namespace fotune::model {

using internal::kLanePack;
using internal::LanePack;

std::string BatchRefusal(const std::vector<const ClosedLoop*>& loops,
                         const fde::FdeOptions& solver_options) {
  if (loops.empty()) return "batch: no loops to simulate";
  if (solver_options.method != fde::Method::kPece) {
    return fmt::format("solver.method: '{}' is not batched (only pece)",
                       fde::MethodName(solver_options.method));
  }
  if (solver_options.history != fde::HistoryAlgorithm::kSumOfExponentials) {
    return fmt::format("solver.history: '{}' is not batched (only soe)",
                       fde::HistoryAlgorithmName(solver_options.history));
  }
  if (!solver_options.component_alpha.empty()) {
    return "solver.component_alpha: a multi-order system is not batched";
  }
  const ClosedLoop& first = *loops.front();
  if (first.alpha() != solver_options.alpha) {
    return fmt::format(
        "batch lane 0: alpha {} differs from the solver's {} (the solver options are lane 0's; "
        "every lane runs at its own loop's alpha)",
        first.alpha(), solver_options.alpha);
  }
  for (size_t k = 0; k < loops.size(); ++k) {
    const ClosedLoop& loop = *loops[k];
    if (!loop.plant().is_builtin()) {
      return fmt::format(
          "batch lane {}: an expression plant is not batched (only the built-in "
          "Chua-Hartley plant)",
          k);
    }
    const std::vector<double>& orders = loop.plant().orders();
    if (std::any_of(orders.begin(), orders.end(), [&](double a) { return a != loop.alpha(); })) {
      return fmt::format(
          "batch lane {}: a multi-order plant (alpha per state) is not batched (a lane has one "
          "order)",
          k);
    }
    if (loop.order() != first.order() || loop.layout().rules != first.layout().rules) {
      return fmt::format("batch lane {}: order {} with {} rules differs from lane 0's {} with {}",
                         k, loop.order(), loop.layout().rules, first.order(), first.layout().rules);
    }
    if (loop.reference().expression) {
      return fmt::format("batch lane {}: an expression reference is not batched", k);
    }
    if (loop.filter() != first.filter()) {
      return fmt::format("batch lane {}: filter '{}' differs from lane 0's '{}'", k,
                         FilterKindName(loop.filter()), FilterKindName(first.filter()));
    }
  }
  return "";
}

struct BatchSimulator::Workspace {
  fde::FdeOptions options;
  int dim = 0;  // of the whole batch vector
  std::unique_ptr<fde::History> history;
  std::unique_ptr<fde::Stepper> stepper;
  // Lanes of more than one alpha: the per-lane pece and history (lane_pece.h) instead.
  std::unique_ptr<fde::LanePece> lanes;
  std::unique_ptr<fde::StepperEngine> one_alpha;  // over stepper and history
  fde::StepEngine& engine() const {
    return lanes ? static_cast<fde::StepEngine&>(*lanes) : *one_alpha;
  }
};

BatchSimulator::BatchSimulator(BatchOptions options) : options_(options) {}
BatchSimulator::~BatchSimulator() = default;

namespace {

void CheckBatch(const std::vector<const ClosedLoop*>& loops, const std::vector<Eigen::VectorXd>& x0,
                const fde::FdeOptions& solver_options, const SimulationOptions& options) {
  if (const std::string refusal = BatchRefusal(loops, solver_options); !refusal.empty()) {
    throw std::invalid_argument(refusal);
  }
  if (x0.size() != loops.size()) {
    throw std::invalid_argument(
        fmt::format("batch: {} initial states for {} loops", x0.size(), loops.size()));
  }
  if (options.record_trace) {
    throw std::invalid_argument("batch: records no trace (SimulationOptions::record_trace)");
  }
  if (const util::Problems problems = solver_options.Validate(); !problems.empty()) {
    throw std::invalid_argument(problems.Lines());
  }
}

// Each lane's alpha (the padding lanes' their source's); *one_alpha: all equal lane 0's.
std::vector<double> LaneAlphas(const internal::BatchLanes& lanes, bool* one_alpha) {
  std::vector<double> alphas(static_cast<size_t>(lanes.lanes));
  *one_alpha = true;
  for (int lane = 0; lane < lanes.lanes; ++lane) {
    alphas[static_cast<size_t>(lane)] = lanes.loop(lane).alpha();
    *one_alpha = *one_alpha && alphas[static_cast<size_t>(lane)] == lanes.loop(0).alpha();
  }
  return alphas;
}

}  // namespace

// One alpha: the pece stepper and soe history of FdeSolver on the whole vector; several: the
// per-lane variant, with each lane's alpha. Kept while the options, size and alphas stay.
fde::StepEngine& BatchSimulator::Engine(const fde::FdeOptions& solver_options, int total,
                                        int lane_dim, const std::vector<double>& alphas,
                                        bool one_alpha) {
  Workspace* w = workspace_.get();
  if (w && w->dim == total && w->options == solver_options &&
      (one_alpha ? w->one_alpha != nullptr : w->lanes != nullptr && w->lanes->alphas() == alphas)) {
    return w->engine();
  }
  auto made = std::make_unique<Workspace>();
  made->options = solver_options;
  made->dim = total;
  if (one_alpha) {
    fde::MethodParts parts = fde::MakeMethodParts(solver_options, total);
    made->stepper = std::move(parts.stepper);
    made->history = std::move(parts.history);
    made->one_alpha = std::make_unique<fde::StepperEngine>(*made->stepper, *made->history);
  } else {
    made->lanes = std::make_unique<fde::LanePece>(solver_options, alphas, lane_dim);
  }
  workspace_ = std::move(made);
  return workspace_->engine();
}

std::vector<SimulationResult> BatchSimulator::Simulate(const std::vector<const ClosedLoop*>& loops,
                                                       const std::vector<Eigen::VectorXd>& x0,
                                                       const fde::FdeOptions& solver_options,
                                                       const SimulationOptions& options) {
  CheckBatch(loops, x0, solver_options, options);
  const auto start = std::chrono::steady_clock::now();
  const int K = static_cast<int>(loops.size());
  const int packs = (K + kLanePack - 1) / kLanePack;
  const internal::BatchLanes lanes{loops, K, packs, packs * kLanePack};
  const Layout& L = loops.front()->layout();
  const int D = L.dim, n = L.n, total = lanes.lanes * D;
  bool one_alpha = true;
  const std::vector<double> alphas = LaneAlphas(lanes, &one_alpha);
  fde::StepEngine& engine = Engine(solver_options, total, D, alphas, one_alpha);

  Eigen::VectorXd X0;
  internal::Packs pack = internal::MakePacks(lanes, x0, X0);
  internal::TimeTerms time_terms(lanes, options_.vector_trig);
  const FilterKind filter = loops.front()->filter();
  fde::FdeSystem system;
  system.dim = total;
  system.rhs = [&](double t, const Eigen::VectorXd& X, Eigen::VectorXd& dX) {
    time_terms.At(t, pack);
    for (int p = 0; p < packs; ++p) {
      internal::Pack& k = pack[static_cast<size_t>(p)];
      const size_t offset = static_cast<size_t>(p) * kLanePack * D;
      std::memcpy(k.X.data(), X.data() + offset, sizeof(LanePack) * static_cast<size_t>(D));
      internal::PackRhs(L, filter, options_.vector_exp, k);
      std::memcpy(dX.data() + offset, k.dX.data(), sizeof(LanePack) * static_cast<size_t>(D));
    }
  };

  // fde's one step loop over the lanes; the series of each running lane recorded per step.
  const int N = solver_options.NumSteps();
  const fde::LaneLayout layout{lanes.lanes, D, kLanePack};
  std::vector<SimulationResult> results(static_cast<size_t>(K));
  for (int lane = 0; lane < K; ++lane) {
    GridSeries& s = results[static_cast<size_t>(lane)].series;
    s.Reserve(n, static_cast<size_t>(N) + 1,
              loops[static_cast<size_t>(lane)]->plant().actuator().saturates());
  }
  auto observe = [&](int step, double t, const Eigen::VectorXd& X,
                     const std::vector<char>& active) {
    if (step % util::kCancelPollSteps == 0) util::ThrowIfCancelled(options.cancel);
    for (int lane = 0; lane < K; ++lane) {
      if (!active[static_cast<size_t>(lane)]) continue;
      const internal::Pack& k = pack[static_cast<size_t>(lane / kLanePack)];
      const int q = lane % kLanePack;
      GridSeries& s = results[static_cast<size_t>(lane)].series;
      s.t.push_back(t);
      s.s1.push_back(k.s1[q]);
      s.u.push_back(k.u[q]);
      if (s.records_applied) s.u_applied.push_back(k.u_applied[q]);
      s.y_d.push_back(k.y_d[q]);
      for (int i = 0; i < n; ++i) {
        s.observer_error[static_cast<size_t>(i)].push_back(X[layout.At(lane, L.x + i)] -
                                                           X[layout.At(lane, L.xh + i)]);
      }
    }
  };
  const fde::StepLoopSettings settings{N, solver_options.step_s, solver_options.divergence_bound};
  fde::LaneRuns runs = fde::RunStepLoop(engine, system, X0, layout, settings, observe);
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  for (int lane = 0; lane < K; ++lane) {
    SimulationResult& r = results[static_cast<size_t>(lane)];
    r.solve = std::move(runs.summary[static_cast<size_t>(lane)]);
    r.solve.wall_time_s = wall / K;
    internal::FinishRun(r, solver_options.final_time_s);
  }
  return results;
}

}  // namespace fotune::model
