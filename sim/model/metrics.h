// What a closed-loop run is judged by: one table of metrics (name, meaning, unit, how it may be
// used) that drives metrics.json, objective terms, study pass bounds, tables and docs, and the
// function that computes them from the per-step series of a run.
//
// Every metric is computed on the solver grid t_k (the accepted steps), integrals by the
// trapezoidal rule. S_1 = y - y_d is the tracking error. "Tail" metrics are measured on
// [T/2, T], T the horizon of the run. The settling metrics (max_abs_s1_after, settling_time_s)
// depend on MetricOptions; every other metric depends on the series alone.
//
// Adding a metric: a member of Metrics, its row in MetricTable() (metrics.cc) and its
// computation in ComputeMetrics. Everything that lists metrics reads the table.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "util/validation.h"

namespace fotune::model {

// Signals at every accepted grid point t_n (the corrected state), for integrals and objectives.
struct GridSeries {
  std::vector<double> t, s1, u;
  // The reference y_d(t_n), so that y = s1 + y_d (overshoot). Empty is read as y_d = 0.
  std::vector<double> y_d;
  std::vector<std::vector<double>> observer_error;  // per block i: x_i - xh_i
  // The applied input clamp(u) (actuator.h), recorded when the loop's actuator saturates.
  bool records_applied = false;
  std::vector<double> u_applied;

  // Empties the series and reserves `points` grid points in each, with `blocks` observer-error
  // series (the plant's order) and, with `applied`, the applied-input series.
  void Reserve(int blocks, size_t points, bool applied = false);
};

// What the settling metrics measure against. Plain value type; defaults are the ones of
// metrics.json (fotune simulate) and of objectives without "metric_options".
struct MetricOptions {
  // max_abs_s1_after is the peak |S_1| over t >= settle_time_s (absolute time, s; >= 0).
  double settle_time_s = 5.0;
  // settling_time_s is the first grid time after which |S_1| <= settle_band (units of y; > 0).
  double settle_band = 0.05;
  // Every problem (util/validation.h: field, value and allowed range); empty when valid.
  util::Problems Validate() const;
  bool operator==(const MetricOptions&) const = default;
};

// The actuator's side of a run (a saturating actuator only): the applied input u_a = clamp(u).
struct ActuatorMetrics {
  double max_abs_u_applied = 0, tv_u_applied = 0, control_energy_applied = 0;
  // Fraction of grid points at which u_a differs from u (the actuator saturated).
  double saturated_fraction = 0;
};

struct Metrics {
  // Over [0, t_end] (trapezoidal rule on the solver grid); t_end = T unless the run diverged.
  double ise = 0, iae = 0, itae = 0, itse = 0;  // of S_1 = y - y_d
  double control_energy = 0;                    // integral of u^2
  double observer_error_ise = 0;                // integral of sum_i (x_i - xh_i)^2
  double max_abs_u = 0;
  // Total variation of u, sum_k |u_k - u_{k-1}| (chatter), and max_k |u_k - u_{k-1}| / dt_k.
  double tv_u = 0, max_abs_du_dt = 0;
  // (max_k y_k - max_k y_d,k) / max_k |y_d,k|, at least 0 (y = S_1 + y_d); the absolute excess
  // max(0, max_k y_k) when y_d = 0 throughout.
  double overshoot = 0;
  // Settling (MetricOptions): peak |S_1| over t_k >= settle_time_s (0 when no grid point is
  // there), and the first t_k from which |S_1| <= settle_band to the end of the series (the
  // horizon T when the last point is outside the band; 0 for an empty series).
  double max_abs_s1_after = 0, settling_time_s = 0;
  // Over the tail [T/2, T].
  double rms_s1_tail = 0, max_abs_s1_tail = 0, rms_u_tail = 0;
  std::vector<double> max_obs_err_tail;  // per block, max |x_i - xh_i|
  // Set when the series records the applied input (GridSeries::records_applied). The table's
  // u metrics above are of the commanded u.
  std::optional<ActuatorMetrics> actuator;
  // The run's status (set by Simulate, not by ComputeMetrics).
  bool diverged = false;
  double diverged_at = 0;  // s; 0 when not diverged
  std::string status = "ok";
  std::string message;
  double wall_time_s = 0;
  int steps = 0;
  long rhs_evals = 0;

  // Every metric of the table, max_obs_err_tail, "actuator" (when set: its fields by name) and
  // the status fields.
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
// `options` must be valid (Validate() empty; throws std::invalid_argument otherwise).
Metrics ComputeMetrics(const GridSeries& series, double horizon_s,
                       const MetricOptions& options = {});

}  // namespace fotune::model
