// Objectives: named metrics of a closed-loop run over a time window, with weights, plus optional
// hard limits. Shipped example: studies/objectives/ise.json.
//
//   {
//     "description": "ISE of S_1 over [0, T]",               optional
//     "window": {"begin_s": 0, "end_s": 20},                 optional; default [0, T]
//     "terms": [{"metric": "ise", "weight": 1}, ...],        at least one, weights >= 0
//     "limits": {"max_abs_u": 150, "tail_abs_s1": 0.2},      optional hard limits
//     "divergence_penalty": 1e6                              optional, > 0
//   }
//
// Metrics: every name of the metric table (sim/model/metrics.h: ise, iae, itae, itse,
// control_energy, observer_error_ise, max_abs_u, rms_s1_tail, max_abs_s1_tail, rms_u_tail, ...),
// computed by the trapezoidal rule on the solver grid over the window, S_1 = y - y_d; tail
// metrics on the part of the window inside [T/2, T].
// Limits: max_abs_u (|u| <= u_max over the window) and tail_abs_s1 (|S_1| <= eps on [T/2, T]).
// The cost is sum_k weight_k metric_k. A run that diverges or fails has cost
// divergence_penalty * (2 - t_fail / T): finite, larger the earlier it fails.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "sim/model/simulation.h"

namespace fotune::tuning {

// The metric names an objective may use, and the limit names.
const std::vector<std::string>& ObjectiveMetricNames();
const std::vector<std::string>& ObjectiveLimitNames();
// The metrics that are integrals of squares (a least-squares objective uses only these).
const std::vector<std::string>& LeastSquaresMetricNames();

struct ObjectiveTerm {
  std::string metric;
  double weight = 1.0;
};

struct ObjectiveLimit {
  std::string name;  // "max_abs_u" | "tail_abs_s1"
  double bound = 0;  // > 0
};

struct ObjectiveValue {
  double cost = 0.0;                                  // finite always
  std::vector<std::pair<std::string, double>> parts;  // metric -> value (unweighted), term order
  std::vector<std::pair<std::string, double>> limit_margins;  // (bound - value) / bound
  bool failed = false;
  std::string failure;  // "diverged at t = 3.2 s: ..."
};

class Objective {
 public:
  // The default objective: ISE of S_1 over [0, T].
  Objective();
  // Throws std::invalid_argument naming the JSON path ("objective.terms[1].metric: unknown
  // metric 'ise2' (valid: ...)").
  static Objective FromJson(const nlohmann::json& json, const std::string& path = "objective");
  static Objective Load(const std::string& file);

  ObjectiveValue Evaluate(const model::SimulationResult& run, double horizon_s) const;

  // The window clipped to [0, T].
  double WindowBegin() const { return begin_s_; }
  double WindowEnd(double horizon_s) const;
  const std::vector<ObjectiveTerm>& terms() const { return terms_; }
  const std::vector<ObjectiveLimit>& limits() const { return limits_; }
  double divergence_penalty() const { return divergence_penalty_; }
  const std::string& description() const { return description_; }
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
  double divergence_penalty_ = 1e6;
};

}  // namespace fotune::tuning
