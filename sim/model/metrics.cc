#include "sim/model/metrics.h"

#include <algorithm>
#include <cmath>

namespace fotune::model {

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

nlohmann::json Metrics::ToJson() const {
  nlohmann::json j;
  for (const MetricInfo& m : MetricTable()) j[m.name] = this->*m.member;
  j["max_obs_err_tail"] = max_obs_err_tail;
  j["diverged"] = diverged;
  j["diverged_at"] = diverged ? nlohmann::json(diverged_at) : nlohmann::json(nullptr);
  j["status"] = status;
  j["message"] = message;
  j["wall_time_s"] = wall_time_s;
  j["steps"] = steps;
  j["rhs_evals"] = rhs_evals;
  return j;
}

Metrics ComputeMetrics(const GridSeries& s, double horizon_s) {
  Metrics m;
  const size_t count = s.t.size();
  const size_t n = s.observer_error.size();
  m.max_obs_err_tail.assign(n, 0.0);
  const double tail_start = horizon_s / 2.0 - 1e-9 * horizon_s;
  double tail_s1 = 0, tail_u = 0, tail_length = 0;
  for (size_t k = 0; k < count; ++k) {
    const double e = s.s1[k], u = s.u[k];
    m.max_abs_u = std::max(m.max_abs_u, std::abs(u));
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
  if (tail_length > 0) {
    m.rms_s1_tail = std::sqrt(tail_s1 / tail_length);
    m.rms_u_tail = std::sqrt(tail_u / tail_length);
  }
  return m;
}

}  // namespace fotune::model
