#include "tuning/pareto.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "sim/model/metrics.h"
#include "tuning/internal/pagmo_module.h"

namespace fotune::tuning {

ParetoAxes::ParetoAxes(std::vector<std::string> metrics, std::vector<std::string> level_margins)
    : metrics_(std::move(metrics)), level_margins_(std::move(level_margins)) {
  if (metrics_.size() < 2 || metrics_.size() > 3) {
    throw std::invalid_argument(
        fmt::format("objectives: {} given, a front has 2 or 3 objectives", metrics_.size()));
  }
  for (size_t k = 0; k < metrics_.size(); ++k) {
    if (model::FindMetric(metrics_[k]) == nullptr) {
      throw std::invalid_argument(fmt::format("objectives[{}]: unknown metric '{}' (valid: {})", k,
                                              metrics_[k], fmt::join(model::MetricNames(), ", ")));
    }
    for (size_t j = 0; j < k; ++j) {
      if (metrics_[j] == metrics_[k]) {
        throw std::invalid_argument(
            fmt::format("objectives[{}]: '{}' is objectives[{}] already", k, metrics_[k], j));
      }
    }
  }
}

std::vector<double> ParetoAxes::Values(const Evaluation& e) const {
  std::vector<double> values(metrics_.size(), NAN);
  for (size_t k = 0; k < metrics_.size(); ++k) {
    for (const auto& [name, value] : e.metrics) {
      if (name == metrics_[k]) values[k] = value;
    }
  }
  return values;
}

bool ParetoAxes::IsLevel(const std::string& margin) const {
  return std::find(level_margins_.begin(), level_margins_.end(), margin) != level_margins_.end();
}

std::vector<std::pair<std::string, double>> ParetoAxes::FrontMargins(const Evaluation& e) const {
  std::vector<std::pair<std::string, double>> out;
  for (const auto& m : e.margins) {
    if (!IsLevel(m.first)) out.push_back(m);
  }
  return out;
}

double ParetoAxes::Violation(const Evaluation& e) const {
  double violation = 0.0;
  for (size_t k = 0; k < e.margins.size(); ++k) {
    if (!IsLevel(e.margins[k].first)) {
      violation += std::max(0.0, -(e.margins[k].second + e.Tolerance(k)));
    }
  }
  return violation;
}

bool ParetoAxes::IsPoint(const Evaluation& e) const {
  if (e.failed) return false;
  for (const double v : Values(e)) {
    if (!std::isfinite(v)) return false;
  }
  for (size_t k = 0; k < e.margins.size(); ++k) {
    if (!IsLevel(e.margins[k].first) && !e.Holds(k)) return false;
  }
  return true;
}

double FeasibilityFirstTier(double value, bool point, bool failed, double violation,
                            double objective, double divergence_penalty) {
  if (failed) {
    const double level = std::clamp(objective / divergence_penalty, 1.0, 2.0);
    return std::isfinite(level) ? 1e200 * level : 2e200;
  }
  if (!point) return std::isfinite(violation) ? std::min(1e100 * (1.0 + violation), 1e150) : 1e150;
  return std::min(value, 1e99);
}

std::vector<double> ParetoAxes::RankedFitness(const Evaluation& e,
                                              double divergence_penalty) const {
  std::vector<double> f = Values(e);
  bool finite = true;
  for (const double v : f) finite = finite && std::isfinite(v);
  const bool failed = e.failed || !finite;
  const bool point = !failed && IsPoint(e);
  const double violation = failed || point ? 0.0 : Violation(e);
  for (double& v : f) {
    v = FeasibilityFirstTier(v, point, failed, violation, e.objective, divergence_penalty);
  }
  return f;
}

double FeasibilityFirstCost(const Evaluation& e, double divergence_penalty) {
  double violation = 0.0;
  for (size_t k = 0; k < e.margins.size(); ++k) {
    violation += std::max(0.0, -(e.margins[k].second + e.Tolerance(k)));
  }
  const bool failed = e.failed || !std::isfinite(e.cost);
  return FeasibilityFirstTier(e.cost, !failed && e.feasible, failed, violation, e.objective,
                              divergence_penalty);
}

bool Dominates(const std::vector<double>& a, const std::vector<double>& b) {
  bool strictly = false;
  for (size_t k = 0; k < a.size(); ++k) {
    if (a[k] > b[k]) return false;
    if (a[k] < b[k]) strictly = true;
  }
  return strictly;
}

std::vector<size_t> NondominatedIndices(const std::vector<std::vector<double>>& points) {
  std::vector<size_t> out;
  for (size_t i = 0; i < points.size(); ++i) {
    bool keep = true;
    for (size_t j = 0; j < points.size() && keep; ++j) {
      if (j == i) continue;
      if (Dominates(points[j], points[i])) keep = false;
      if (j < i && points[j] == points[i]) keep = false;  // an equal one came first
    }
    if (keep) out.push_back(i);
  }
  return out;
}

HypervolumeResult Hypervolume(const std::vector<std::vector<double>>& points,
                              const std::vector<double>& reference) {
  HypervolumeResult r;
  for (const double v : reference) {
    if (!std::isfinite(v)) throw std::invalid_argument("hypervolume: reference not finite");
  }
  std::vector<std::vector<double>> counted;
  for (const auto& p : points) {
    if (p.size() != reference.size()) {
      throw std::invalid_argument(fmt::format(
          "hypervolume: a point has {} values, the reference {}", p.size(), reference.size()));
    }
    bool below = true;
    for (size_t k = 0; k < p.size(); ++k) {
      if (!std::isfinite(p[k])) throw std::invalid_argument("hypervolume: a value is not finite");
      below = below && p[k] < reference[k];
    }
    if (below) {
      counted.push_back(p);
    } else {
      ++r.excluded;
    }
  }
  r.counted = static_cast<int>(counted.size());
  if (!counted.empty()) r.value = internal::Pagmo().hypervolume(counted, reference);
  return r;
}

}  // namespace fotune::tuning
