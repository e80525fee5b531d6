#include "sim/model/metrics.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "util/validation.h"

namespace fotune::model {

void GridSeries::Reserve(int blocks, size_t points, bool applied) {
  for (std::vector<double>* v : {&t, &s1, &u, &y_d, &u_applied}) v->clear();
  for (std::vector<double>* v : {&t, &s1, &u, &y_d}) v->reserve(points);
  records_applied = applied;
  if (applied) u_applied.reserve(points);
  observer_error.assign(static_cast<size_t>(blocks), {});
  for (auto& v : observer_error) v.reserve(points);
}

const std::vector<MetricInfo>& MetricTable() {
  static const std::vector<MetricInfo> table = {
      {"ise", "ISE of S1 over [0, T]", "y^2 s", &Metrics::ise, true, false},
      {"iae", "IAE of S1", "y s", &Metrics::iae, false, false},
      {"itae", "ITAE of S1", "y s^2", &Metrics::itae, false, false},
      {"itse", "ITSE of S1", "y^2 s^2", &Metrics::itse, true, false},
      {"control_energy", "integral of u^2", "u^2 s", &Metrics::control_energy, true, false},
      {"observer_error_ise", "integral of sum_i (x_i - xh_i)^2", "x^2 s",
       &Metrics::observer_error_ise, true, false},
      {"max_abs_u", "max abs u", "u", &Metrics::max_abs_u, false, false},
      {"tv_u", "total variation of u, sum abs(u_k - u_{k-1}) (chatter)", "u", &Metrics::tv_u, false,
       false},
      {"max_abs_du_dt", "max abs (u_k - u_{k-1}) / dt", "u/s", &Metrics::max_abs_du_dt, false,
       false},
      {"overshoot", "(max y - max y_d) / max abs y_d, at least 0", "1", &Metrics::overshoot, false,
       false},
      {"max_abs_s1_after", "max abs S1 over t >= settle_time_s", "y", &Metrics::max_abs_s1_after,
       false, false},
      {"settling_time_s", "first t after which abs S1 <= settle_band (T if never)", "s",
       &Metrics::settling_time_s, false, false},
      {"rms_s1_tail", "RMS of S1 on [T/2, T]", "y", &Metrics::rms_s1_tail, false, true},
      {"max_abs_s1_tail", "max abs S1 on [T/2, T]", "y", &Metrics::max_abs_s1_tail, false, true},
      {"rms_u_tail", "RMS of u on [T/2, T]", "u", &Metrics::rms_u_tail, false, true},
  };
  return table;
}

const MetricInfo* FindMetric(const std::string& name) {
  for (const MetricInfo& m : MetricTable()) {
    if (name == m.name) return &m;
  }
  return nullptr;
}

std::vector<std::string> MetricNames() {
  std::vector<std::string> names;
  for (const MetricInfo& m : MetricTable()) names.emplace_back(m.name);
  return names;
}

util::Problems MetricOptions::Validate() const {
  util::Problems problems;
  if (!(settle_time_s >= 0.0) || !std::isfinite(settle_time_s)) {
    problems.Add("settle_time_s", fmt::format("{} must be finite and >= 0", settle_time_s));
  }
  if (!(settle_band > 0.0) || !std::isfinite(settle_band)) {
    problems.Add("settle_band", fmt::format("{} must be finite and > 0", settle_band));
  }
  return problems;
}

nlohmann::json Metrics::ToJson() const {
  nlohmann::json j;
  for (const MetricInfo& m : MetricTable()) j[m.name] = this->*m.member;
  j["max_obs_err_tail"] = max_obs_err_tail;
  if (actuator) {
    j["actuator"] = {{"max_abs_u_applied", actuator->max_abs_u_applied},
                     {"tv_u_applied", actuator->tv_u_applied},
                     {"control_energy_applied", actuator->control_energy_applied},
                     {"saturated_fraction", actuator->saturated_fraction}};
  }
  j["diverged"] = diverged;
  j["diverged_at"] = diverged ? nlohmann::json(diverged_at) : nlohmann::json(nullptr);
  j["status"] = status;
  j["message"] = message;
  j["wall_time_s"] = wall_time_s;
  j["steps"] = steps;
  j["rhs_evals"] = rhs_evals;
  return j;
}

namespace {

ActuatorMetrics ComputeActuatorMetrics(const GridSeries& s) {
  if (s.u_applied.size() != s.t.size()) {
    throw std::invalid_argument(fmt::format("GridSeries: u_applied has {} points, t has {}",
                                            s.u_applied.size(), s.t.size()));
  }
  ActuatorMetrics a;
  size_t saturated = 0;
  for (size_t k = 0; k < s.t.size(); ++k) {
    const double ua = s.u_applied[k];
    a.max_abs_u_applied = std::max(a.max_abs_u_applied, std::abs(ua));
    if (ua != s.u[k]) ++saturated;
    if (k == 0) continue;
    const double ua0 = s.u_applied[k - 1];
    a.control_energy_applied += 0.5 * (s.t[k] - s.t[k - 1]) * (ua0 * ua0 + ua * ua);
    a.tv_u_applied += std::abs(ua - ua0);
  }
  if (!s.t.empty()) a.saturated_fraction = static_cast<double>(saturated) / s.t.size();
  return a;
}

}  // namespace

Metrics ComputeMetrics(const GridSeries& s, double horizon_s, const MetricOptions& options) {
  util::ThrowIfProblems(options.Validate(), "metric options");
  Metrics m;
  const size_t count = s.t.size();
  if (!s.y_d.empty() && s.y_d.size() != count) {
    throw std::invalid_argument(
        fmt::format("GridSeries: y_d has {} points, t has {}", s.y_d.size(), count));
  }
  double max_y = -INFINITY, max_y_d = -INFINITY, max_abs_y_d = 0;
  size_t settled_from = 0;  // first index of the final run of points inside the band
  const size_t n = s.observer_error.size();
  m.max_obs_err_tail.assign(n, 0.0);
  const double tail_start = horizon_s / 2.0 - 1e-9 * horizon_s;
  double tail_s1 = 0, tail_u = 0, tail_length = 0;
  for (size_t k = 0; k < count; ++k) {
    const double e = s.s1[k], u = s.u[k];
    const double y_d = s.y_d.empty() ? 0.0 : s.y_d[k];
    m.max_abs_u = std::max(m.max_abs_u, std::abs(u));
    max_y = std::max(max_y, e + y_d);
    max_y_d = std::max(max_y_d, y_d);
    max_abs_y_d = std::max(max_abs_y_d, std::abs(y_d));
    if (s.t[k] >= options.settle_time_s) {
      m.max_abs_s1_after = std::max(m.max_abs_s1_after, std::abs(e));
    }
    if (!(std::abs(e) <= options.settle_band)) settled_from = k + 1;
    if (s.t[k] >= tail_start) {
      m.max_abs_s1_tail = std::max(m.max_abs_s1_tail, std::abs(e));
      for (size_t i = 0; i < n; ++i) {
        m.max_obs_err_tail[i] = std::max(m.max_obs_err_tail[i], std::abs(s.observer_error[i][k]));
      }
    }
    if (k == 0) continue;
    const double dt = s.t[k] - s.t[k - 1];
    const double e0 = s.s1[k - 1], u0 = s.u[k - 1], t0 = s.t[k - 1], t1 = s.t[k];
    auto trap = [dt](double a, double b) { return 0.5 * dt * (a + b); };
    m.ise += trap(e0 * e0, e * e);
    m.iae += trap(std::abs(e0), std::abs(e));
    m.itae += trap(t0 * std::abs(e0), t1 * std::abs(e));
    m.itse += trap(t0 * e0 * e0, t1 * e * e);
    m.control_energy += trap(u0 * u0, u * u);
    m.tv_u += std::abs(u - u0);
    if (dt > 0) m.max_abs_du_dt = std::max(m.max_abs_du_dt, std::abs(u - u0) / dt);
    double o0 = 0, o1 = 0;
    for (size_t i = 0; i < n; ++i) {
      o0 += s.observer_error[i][k - 1] * s.observer_error[i][k - 1];
      o1 += s.observer_error[i][k] * s.observer_error[i][k];
    }
    m.observer_error_ise += trap(o0, o1);
    if (t0 >= tail_start) {
      tail_s1 += trap(e0 * e0, e * e);
      tail_u += trap(u0 * u0, u * u);
      tail_length += dt;
    }
  }
  if (count > 0) {
    m.overshoot =
        max_abs_y_d > 0 ? std::max(0.0, (max_y - max_y_d) / max_abs_y_d) : std::max(0.0, max_y);
    m.settling_time_s = settled_from < count ? s.t[settled_from] : horizon_s;
  }
  if (tail_length > 0) {
    m.rms_s1_tail = std::sqrt(tail_s1 / tail_length);
    m.rms_u_tail = std::sqrt(tail_u / tail_length);
  }
  if (s.records_applied) m.actuator = ComputeActuatorMetrics(s);
  return m;
}

}  // namespace fotune::model
