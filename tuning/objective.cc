#include "tuning/objective.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "sim/io/json_reader.h"

namespace fotune::tuning {

const std::vector<std::string>& ObjectiveMetricNames() {
  static const std::vector<std::string> names = model::MetricNames();
  return names;
}

const std::vector<std::string>& LeastSquaresMetricNames() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> out;
    for (const model::MetricInfo& m : model::MetricTable()) {
      if (m.least_squares) out.emplace_back(m.name);
    }
    return out;
  }();
  return names;
}

const std::vector<std::string>& ObjectiveLimitNames() {
  static const std::vector<std::string> names = {"max_abs_u", "tail_abs_s1"};
  return names;
}

namespace {

bool IsLeastSquaresMetric(const std::string& name) {
  const model::MetricInfo* m = model::FindMetric(name);
  return m != nullptr && m->least_squares;
}

double MetricValue(const model::Metrics& m, const std::string& name) {
  const model::MetricInfo* info = model::FindMetric(name);
  if (info == nullptr) throw std::logic_error("unknown metric " + name);
  return m.*(info->member);
}

// Grid indices k with t_k = k h in [begin, end].
std::pair<int, int> WindowIndices(double begin, double end, double h) {
  const int first = static_cast<int>(std::ceil(begin / h - 1e-9));
  const int last = static_cast<int>(std::floor(end / h + 1e-9));
  return {std::max(first, 0), last};
}

}  // namespace

Objective::Objective() { terms_.push_back({"ise", 1.0}); }

Objective Objective::FromJson(const nlohmann::json& json, const std::string& path) {
  const io::JsonReader in(json, path);
  Objective o;
  o.terms_.clear();
  o.description_ = in.String("description", "");
  if (in.Has("window")) {
    const io::JsonReader w(in.Raw("window"), in.PathOf("window"));
    o.begin_s_ = w.Number("begin_s", 0.0);
    o.end_s_ = w.Has("end_s") ? w.Number("end_s") : -1.0;
    if (o.begin_s_ < 0) {
      throw std::invalid_argument(
          fmt::format("{}: must be >= 0, got {}", w.PathOf("begin_s"), o.begin_s_));
    }
    if (o.end_s_ >= 0 && !(o.end_s_ > o.begin_s_)) {
      throw std::invalid_argument(fmt::format("{}: must be > begin_s = {}, got {}",
                                              w.PathOf("end_s"), o.begin_s_, o.end_s_));
    }
    w.Finish();
  }
  const nlohmann::json& terms = in.Raw("terms");
  if (!terms.is_array() || terms.empty()) {
    throw std::invalid_argument(fmt::format(
        "{}: must be a non-empty array of {{\"metric\", \"weight\"}}", in.PathOf("terms")));
  }
  for (size_t k = 0; k < terms.size(); ++k) {
    const io::JsonReader t(terms[k], fmt::format("{}[{}]", in.PathOf("terms"), k));
    ObjectiveTerm term;
    term.metric = t.Choice("metric", ObjectiveMetricNames(), "");
    term.weight = t.Number("weight", 1.0);
    if (!(term.weight >= 0.0)) {
      throw std::invalid_argument(
          fmt::format("{}: must be >= 0, got {}", t.PathOf("weight"), term.weight));
    }
    t.Finish();
    o.terms_.push_back(term);
  }
  if (in.Has("limits")) {
    const nlohmann::json& limits = in.Raw("limits");
    const io::JsonReader l(limits, in.PathOf("limits"));
    for (const auto& name : ObjectiveLimitNames()) {
      if (l.Has(name)) o.limits_.push_back({name, l.Positive(name)});
    }
    l.Finish();
  }
  o.divergence_penalty_ = in.Number("divergence_penalty", 1e6);
  if (!(o.divergence_penalty_ > 0)) {
    throw std::invalid_argument(fmt::format("{}: must be > 0", in.PathOf("divergence_penalty")));
  }
  in.Finish();
  return o;
}

Objective Objective::Load(const std::string& file) {
  const nlohmann::json json = io::ReadJsonFile(file, "objective file");
  try {
    return FromJson(json);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(fmt::format("objective file '{}': {}", file, e.what()));
  }
}

double Objective::WindowEnd(double horizon_s) const {
  return end_s_ < 0 ? horizon_s : std::min(end_s_, horizon_s);
}

nlohmann::json Objective::ToJson() const {
  nlohmann::json j;
  j["description"] = description_;
  j["window"] = {{"begin_s", begin_s_}};
  if (end_s_ >= 0) j["window"]["end_s"] = end_s_;
  j["terms"] = nlohmann::json::array();
  for (const auto& t : terms_) j["terms"].push_back({{"metric", t.metric}, {"weight", t.weight}});
  if (!limits_.empty()) {
    j["limits"] = nlohmann::json::object();
    for (const auto& l : limits_) j["limits"][l.name] = l.bound;
  }
  j["divergence_penalty"] = divergence_penalty_;
  return j;
}

ObjectiveValue Objective::Evaluate(const model::SimulationResult& run, double horizon_s) const {
  ObjectiveValue v;
  const double end = WindowEnd(horizon_s);
  if (!run.solve.ok()) {
    v.failed = true;
    v.failure = run.solve.BriefReport();
    const double reached = std::clamp(run.solve.failure_time_s / horizon_s, 0.0, 1.0);
    v.cost = divergence_penalty_ * (2.0 - reached);
    for (const auto& t : terms_) v.parts.emplace_back(t.metric, NAN);
    for (const auto& l : limits_) v.limit_margins.emplace_back(l.name, -1.0);
    return v;
  }
  // The window's slice of the grid series.
  const model::GridSeries& s = run.series;
  model::GridSeries w;
  w.observer_error.resize(s.observer_error.size());
  double tail_s1 = 0.0;
  for (size_t k = 0; k < s.t.size(); ++k) {
    const double t = s.t[k];
    if (t >= horizon_s / 2.0 - 1e-9 * horizon_s) tail_s1 = std::max(tail_s1, std::abs(s.s1[k]));
    if (t < begin_s_ - 1e-9 || t > end + 1e-9) continue;
    w.t.push_back(t);
    w.s1.push_back(s.s1[k]);
    w.u.push_back(s.u[k]);
    for (size_t i = 0; i < s.observer_error.size(); ++i) {
      w.observer_error[i].push_back(s.observer_error[i][k]);
    }
  }
  const model::Metrics m = model::ComputeMetrics(w, horizon_s);
  for (const auto& t : terms_) {
    const double value = MetricValue(m, t.metric);
    v.parts.emplace_back(t.metric, value);
    v.cost += t.weight * value;
  }
  for (const auto& l : limits_) {
    const double value = l.name == "max_abs_u" ? m.max_abs_u : tail_s1;
    v.limit_margins.emplace_back(l.name, (l.bound - value) / l.bound);
  }
  if (!std::isfinite(v.cost)) {
    v.failed = true;
    v.failure = "non-finite cost";
    v.cost = 2.0 * divergence_penalty_;
  }
  return v;
}

bool Objective::IsLeastSquares() const {
  return std::all_of(terms_.begin(), terms_.end(),
                     [](const ObjectiveTerm& t) { return IsLeastSquaresMetric(t.metric); });
}

int Objective::ResidualCount(int num_steps, double step_s, int order) const {
  const auto [first, last] = WindowIndices(begin_s_, WindowEnd(num_steps * step_s), step_s);
  const int points = std::max(0, std::min(last, num_steps) - first + 1);
  int count = 0;
  for (const auto& t : terms_) count += points * (t.metric == "observer_error_ise" ? order : 1);
  return count;
}

bool Objective::Residuals(const model::SimulationResult& run, double step_s,
                          double* residuals) const {
  const int num_steps = static_cast<int>(run.series.t.size()) - 1;
  if (!run.solve.ok() || num_steps < 1) return false;
  const auto [first, raw_last] = WindowIndices(begin_s_, WindowEnd(num_steps * step_s), step_s);
  const int last = std::min(raw_last, num_steps);
  const model::GridSeries& s = run.series;
  int at = 0;
  for (const auto& term : terms_) {
    for (int k = first; k <= last; ++k) {
      const double dt = (k == first || k == last) ? 0.5 * step_s : step_s;
      const double t = s.t[static_cast<size_t>(k)];
      const double base = std::sqrt(term.weight * dt);
      if (term.metric == "ise") {
        residuals[at++] = base * s.s1[k];
      } else if (term.metric == "itse") {
        residuals[at++] = base * std::sqrt(t) * s.s1[k];
      } else if (term.metric == "control_energy") {
        residuals[at++] = base * s.u[k];
      } else if (term.metric == "observer_error_ise") {
        for (const auto& e : s.observer_error) residuals[at++] = base * e[static_cast<size_t>(k)];
      } else {
        throw std::logic_error("no residuals for metric " + term.metric);
      }
    }
  }
  return true;
}

}  // namespace fotune::tuning
