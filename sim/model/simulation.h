// One closed-loop run: the FDE solver over [0, T], the per-step series that metrics and
// objectives need, an optional sampled trace, and the metrics of the run.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "sim/fde/solver.h"
#include "sim/model/closed_loop.h"

namespace fotune::model {

// Signals at every accepted grid point t_n (the corrected state), for integrals and objectives.
struct GridSeries {
  std::vector<double> t, s1, u;
  std::vector<std::vector<double>> observer_error;  // per block i: x_i - xh_i
};

struct Metrics {
  // Over [0, t_end] (trapezoidal rule on the solver grid); t_end = T unless the run diverged.
  double ise = 0, iae = 0, itae = 0, itse = 0;  // of S_1 = y - y_d
  double control_energy = 0;                    // integral of u^2
  double observer_error_ise = 0;                // integral of sum_i (x_i - xh_i)^2
  double max_abs_u = 0;
  // Over the tail [T/2, T].
  double rms_s1_tail = 0, max_abs_s1_tail = 0, rms_u_tail = 0;
  std::vector<double> max_obs_err_tail;  // per block, max |x_i - xh_i|
  bool diverged = false;
  double diverged_at = 0;  // s; 0 when not diverged
  std::string status = "ok";
  std::string message;
  double wall_time_s = 0;
  int steps = 0;
  long rhs_evals = 0;

  nlohmann::json ToJson() const;
};

// Metrics of `series` for a run of horizon T (tail = [T/2, T]); status fields are left default.
Metrics ComputeMetrics(const GridSeries& series, double horizon_s);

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
