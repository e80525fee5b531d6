// Objectives: named metrics of a closed-loop run over a time window, with weights, plus optional
// hard limits on any metric. Shipped: studies/objectives/ise.json (ISE alone) and
// studies/objectives/ise_effort.json (ISE with max_abs_u <= 85 and tv_u <= 3000, the main job's).
//
//   {
//     "description": "ISE of S_1 over [0, T]",               optional
//     "window": {"begin_s": 0, "end_s": 20},                 optional; default [0, T]
//     "terms": [{"metric": "ise", "weight": 1}, ...],        at least one, weights >= 0
//     "limits": [{"metric": "max_abs_u", "max": 85}, ...],   optional hard limits, max > 0
//     "metric_options": {"settle_time_s": 5, "settle_band": 0.05},   optional (MetricOptions)
//     "divergence_penalty": 1e6,                             optional, > 0
//     "robust": {"samples": 32, "uncertainty": {...}, ...}   optional: robust.h
//   }
//
// Metrics: every name of the metric table (sim/model/metrics.h: ise, iae, itae, itse,
// control_energy, observer_error_ise, max_abs_u, tv_u, max_abs_du_dt, overshoot,
// max_abs_s1_after, settling_time_s, rms_s1_tail, max_abs_s1_tail, rms_u_tail), computed by the
// trapezoidal rule on the solver grid over the window, S_1 = y - y_d; tail metrics on the part of
// the window inside [T/2, T]. The window must lie in [0, T] (TuningProblem refuses it otherwise).
// Limits: metric <= max, for any metric of the table, each metric at most once. The object form
// {"max_abs_u": 150, "tail_abs_s1": 0.2} is read too. tail_abs_s1 (either form) is the older
// limit max |S_1| on [T/2, T] of the whole run, whatever the window (max_abs_s1_tail is the same
// on the window). A limit's margin is (max - value) / max.
// With "robust" the objective is evaluated over a scenario set and aggregated (robust.h, where
// the cost of a robust objective is defined); a list-form limit may then name its own
// "aggregate" ("mean", "worst", "cvar:BETA"). Objective::Evaluate scores one run, always.
// The cost is sum_k weight_k metric_k. A run that diverges or fails has cost
// divergence_penalty * (2 - t_fail / T): finite, larger the earlier it fails.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "sim/model/simulation.h"
#include "tuning/robust.h"

namespace fotune::tuning {

// The metric names an objective may use, and the limit names (the metrics and tail_abs_s1).
const std::vector<std::string>& ObjectiveMetricNames();
const std::vector<std::string>& ObjectiveLimitNames();
// The metrics that are integrals of squares (a least-squares objective uses only these).
const std::vector<std::string>& LeastSquaresMetricNames();

struct ObjectiveTerm {
  std::string metric;
  double weight = 1.0;
};

struct ObjectiveLimit {
  std::string name;  // a metric of the table, or "tail_abs_s1"
  double bound = 0;  // > 0: the limit is value <= bound
  // In the metric's units, >= 0: value <= bound + tol counts as feasible (the margin printed is
  // still (bound - value) / bound; list form of "limits" only).
  double tol = 0;
  // Robust objectives: how the limit aggregates its values over the scenarios (unset: the
  // objective's metric aggregate, RobustSpec::MetricAggregate). Never yield.
  std::optional<Aggregate> aggregate;
};

struct ObjectiveValue {
  double cost = 0.0;                                  // finite always
  std::vector<std::pair<std::string, double>> parts;  // metric -> value (unweighted), term order
  std::vector<std::pair<std::string, double>> limit_margins;  // (bound - value) / bound
  std::vector<double> limit_values;  // the limited values, limit order; NaN when the run failed
  // Every metric of the table over the window, in table order; NaN when the run failed.
  std::vector<std::pair<std::string, double>> metrics;
  bool failed = false;
  std::string failure;  // "diverged at t = 3.2 s: ..."
};

class Objective {
 public:
  // The default objective: ISE of S_1 over [0, T].
  Objective();
  // Throws std::invalid_argument naming the JSON path ("objective.terms[1].metric: unknown
  // value 'ise2' (valid: ...)", "objective.limits[0].max: must be > 0").
  static Objective FromJson(const nlohmann::json& json, const std::string& path = "objective");
  static Objective Load(const std::string& file);

  ObjectiveValue Evaluate(const model::SimulationResult& run, double horizon_s) const;
  // Throws std::invalid_argument naming the JSON path when the window does not lie in [0, T]
  // (begin_s >= T or end_s > T) or a max_abs_s1_after term or limit has settle_time_s at or
  // beyond the window's end (the metric would be 0). TuningProblem calls it with the case's T.
  void CheckHorizon(double horizon_s) const;

  // The window clipped to [0, T].
  double WindowBegin() const { return begin_s_; }
  double WindowEnd(double horizon_s) const;
  const std::vector<ObjectiveTerm>& terms() const { return terms_; }
  const std::vector<ObjectiveLimit>& limits() const { return limits_; }
  double divergence_penalty() const { return divergence_penalty_; }
  const model::MetricOptions& metric_options() const { return metric_options_; }
  const std::string& description() const { return description_; }
  // The scenario set and aggregation of a robust objective (robust.h); unset: nominal.
  const std::optional<RobustSpec>& robust() const { return robust_; }
  nlohmann::json ToJson() const;

  // Whether every term is an integral of squares (MetricInfo::least_squares: ise, itse,
  // control_energy, observer_error_ise), so that the cost is a sum of squared residuals (Ceres).
  bool IsLeastSquares() const;
  // The residuals r with sum r^2 = cost (trapezoidal weights), for a least-squares objective:
  // sqrt(w dt_k) S_1(t_k), sqrt(w t_k dt_k) S_1(t_k), sqrt(w dt_k) u(t_k),
  // sqrt(w dt_k) (x_i - xh_i)(t_k), term by term over the grid points in the window.
  // Count for a run of N steps (the same whatever the run does).
  int ResidualCount(int num_steps, double step_s, int order) const;
  // Fills `residuals` (ResidualCount entries); returns false if the run did not reach T.
  bool Residuals(const model::SimulationResult& run, double step_s, double* residuals) const;

 private:
  std::string description_ = "ISE of S_1 over [0, T]";
  double begin_s_ = 0.0;
  double end_s_ = -1.0;  // < 0: T
  std::vector<ObjectiveTerm> terms_;
  std::vector<ObjectiveLimit> limits_;
  model::MetricOptions metric_options_;
  bool metric_options_given_ = false;  // ToJson writes them only then
  double divergence_penalty_ = 1e6;
  std::optional<RobustSpec> robust_;
};

}  // namespace fotune::tuning
