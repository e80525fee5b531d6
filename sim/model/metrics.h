// What a closed-loop run is judged by: one table of metrics (name, meaning, unit, how it may be
// used) that drives metrics.json, objective terms, study pass bounds, tables and docs, and the
// function that computes them from the per-step series of a run.
//
// Every metric is computed on the solver grid t_k (the accepted steps), integrals by the
// trapezoidal rule. S_1 = y - y_d is the tracking error. "Tail" metrics are measured on
// [T/2, T], T the horizon of the run.
//
// Adding a metric: a member of Metrics, its row in MetricTable() (metrics.cc) and its
// computation in ComputeMetrics. Everything that lists metrics reads the table.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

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
  // The run's status (set by Simulate, not by ComputeMetrics).
  bool diverged = false;
  double diverged_at = 0;  // s; 0 when not diverged
  std::string status = "ok";
  std::string message;
  double wall_time_s = 0;
  int steps = 0;
  long rhs_evals = 0;

  // Every metric of the table, max_obs_err_tail and the status fields.
  nlohmann::json ToJson() const;
};

// One row of the metric table.
struct MetricInfo {
  const char* name;     // the key in metrics.json, objectives and pass bounds
  const char* meaning;  // one line, for tables and docs
  const char* unit;     // in units of y (the output), u (the control) and s
  double Metrics::*member;
  // An integral of squares of grid signals: the cost is then a sum of squared residuals and
  // the Ceres backend can take it (tuning/objective.h builds the residuals).
  bool least_squares;
  bool tail;  // measured on [T/2, T] only
};

// Every scalar metric, in the order of tables and docs.
const std::vector<MetricInfo>& MetricTable();
// The row of `name`, or nullptr.
const MetricInfo* FindMetric(const std::string& name);
// The names of the table, in order.
std::vector<std::string> MetricNames();

// Metrics of `series` for a run of horizon T (tail = [T/2, T]); status fields are left default.
Metrics ComputeMetrics(const GridSeries& series, double horizon_s);

}  // namespace fotune::model
