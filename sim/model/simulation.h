// One closed-loop run: the FDE solver over [0, T], the per-step series that metrics and
// objectives need, an optional sampled trace, and the metrics of the run.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "sim/fde/solver.h"
#include "sim/model/closed_loop.h"
#include "sim/model/metrics.h"
#include "util/cancel.h"

namespace fotune::model {

struct SimulationOptions {
  double sample_dt_s = 0.01;  // trace sampling; a multiple of h (rounded to the nearest one)
  bool record_trace = true;
  // Polled every util::kCancelPollSteps steps: once set, Simulate throws util::Cancelled.
  // Null (the default): never. Not owned.
  const util::CancelFlag* cancel = nullptr;
};

struct SimulationResult {
  fde::SolveSummary solve;
  GridSeries series;
  Metrics metrics;
  std::vector<std::string> trace_columns;
  std::vector<std::vector<double>> trace;  // rows sampled every sample_dt_s
};

// Header of trace.csv for order n: t,x1..xn,xh1..xhn,y_d,u,S1..Sn,theta1..theta{n-1},
// Mh1..Mh{n-1},Dh1..Dhn,xi_norm1..xi_norm{n}, then u_applied with `applied` (a saturating
// actuator, actuator.h).
std::vector<std::string> TraceColumns(int n, bool applied = false);

// Runs the closed loop from plant state x0. `solver` (optional) is reused when its options and
// dimension match: tuning keeps one per thread. Throws std::invalid_argument on bad options.
SimulationResult Simulate(const ClosedLoop& loop, const Eigen::VectorXd& x0,
                          const fde::FdeOptions& solver_options, const SimulationOptions& options,
                          fde::FdeSolver* solver = nullptr);

namespace internal {
// Fills r.metrics from r.series (ComputeMetrics over [0, horizon]) and r.solve (the status
// fields): the end of every run, one at a time or batched (batch_simulation.h).
void FinishRun(SimulationResult& r, double horizon_s);
}  // namespace internal

// metrics.json of `fotune simulate` (and the Python module's simulate): the run's metrics
// (Metrics::ToJson), then "case", "filter", "method", "history", "h" and "T". With `free`
// (the plant alone) the filter reads "none (free plant)" and the closed-loop metrics are left
// out.
nlohmann::json RunMetricsJson(const SimulationResult& result, const std::string& case_name,
                              const std::string& filter, const fde::FdeOptions& solver_options,
                              bool free = false);

// The plant alone, u = d = 0: trace columns t,x1..xn.
SimulationResult SimulateFree(const Plant& plant, const Eigen::VectorXd& x0,
                              const fde::FdeOptions& solver_options,
                              const SimulationOptions& options);

}  // namespace fotune::model
