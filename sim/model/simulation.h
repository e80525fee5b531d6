// One closed-loop run: the FDE solver over [0, T], the per-step series that metrics and
// objectives need, an optional sampled trace, and the metrics of the run.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "sim/fde/solver.h"
#include "sim/model/closed_loop.h"
#include "sim/model/metrics.h"

namespace fotune::model {

struct SimulationOptions {
  double sample_dt_s = 0.01;  // trace sampling; a multiple of h (rounded to the nearest one)
  bool record_trace = true;
};

struct SimulationResult {
  fde::SolveSummary solve;
  GridSeries series;
  Metrics metrics;
  std::vector<std::string> trace_columns;
  std::vector<std::vector<double>> trace;  // rows sampled every sample_dt_s
};

// Header of trace.csv for order n: t,x1..xn,xh1..xhn,y_d,u,S1..Sn,theta1..theta{n-1},
// Mh1..Mh{n-1},Dh1..Dhn,xi_norm1..xi_norm{n}.
std::vector<std::string> TraceColumns(int n);

// Runs the closed loop from plant state x0. `solver` (optional) is reused when its options and
// dimension match: tuning keeps one per thread. Throws std::invalid_argument on bad options.
SimulationResult Simulate(const ClosedLoop& loop, const Eigen::VectorXd& x0,
                          const fde::FdeOptions& solver_options, const SimulationOptions& options,
                          fde::FdeSolver* solver = nullptr);

// The plant alone, u = d = 0: trace columns t,x1..xn.
SimulationResult SimulateFree(const Plant& plant, const Eigen::VectorXd& x0,
                              const fde::FdeOptions& solver_options,
                              const SimulationOptions& options);

}  // namespace fotune::model
