#include "tuning/objective.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "sim/io/json_reader.h"
#include "util/validation.h"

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
  static const std::vector<std::string> names = [] {
    std::vector<std::string> out = model::MetricNames();
    out.emplace_back("tail_abs_s1");
    return out;
  }();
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

// The "limits" of an objective file: a list [{"metric", "max"}, ...] or an object {name: max}.
std::vector<ObjectiveLimit> ReadLimits(const nlohmann::json& limits, const std::string& path,
                                       bool robust) {
  std::vector<ObjectiveLimit> out;
  if (limits.is_object()) {
    const io::JsonReader l(limits, path);
    for (const auto& name : ObjectiveLimitNames()) {
      if (l.Has(name)) out.push_back({name, l.Positive(name), 0.0, std::nullopt});
    }
    l.Finish();
    return out;
  }
  if (!limits.is_array()) {
    throw std::invalid_argument(fmt::format(
        "{}: must be an array of {{\"metric\", \"max\"}} or an object {{metric: max}}", path));
  }
  for (size_t k = 0; k < limits.size(); ++k) {
    const io::JsonReader item(limits[k], fmt::format("{}[{}]", path, k));
    const std::string name = item.String("metric");
    const auto& valid = ObjectiveLimitNames();
    if (std::find(valid.begin(), valid.end(), name) == valid.end()) {
      throw std::invalid_argument(fmt::format("{}: unknown metric '{}' (valid: {})",
                                              item.PathOf("metric"), name, fmt::join(valid, ", ")));
    }
    for (size_t j = 0; j < out.size(); ++j) {
      if (out[j].name == name) {
        throw std::invalid_argument(fmt::format("{}: duplicate limit on '{}' (also {}[{}])",
                                                item.PathOf("metric"), name, path, j));
      }
    }
    ObjectiveLimit limit{name, item.Positive("max"), 0.0, std::nullopt};
    limit.tol = item.Number("tol", 0.0);
    if (!(limit.tol >= 0.0)) {
      throw std::invalid_argument(fmt::format(
          "{}: {} must be finite and >= 0 (in the metric's units)", item.PathOf("tol"), limit.tol));
    }
    if (item.Has("aggregate")) {
      if (!robust) {
        throw std::invalid_argument(item.PathOf("aggregate") +
                                    ": only in a robust objective (objective.robust)");
      }
      limit.aggregate = Aggregate::Parse(item.String("aggregate"), item.PathOf("aggregate"), false);
    }
    out.push_back(limit);
    item.Finish();
  }
  return out;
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
  if (in.Has("robust")) {
    o.robust_ = RobustSpec::FromJson(io::JsonReader(in.Raw("robust"), in.PathOf("robust")));
  }
  if (in.Has("limits")) {
    o.limits_ = ReadLimits(in.Raw("limits"), in.PathOf("limits"), o.robust_.has_value());
  }
  if (in.Has("metric_options")) {
    const io::JsonReader mo(in.Raw("metric_options"), in.PathOf("metric_options"));
    model::MetricOptions& opt = o.metric_options_;
    opt.settle_time_s = mo.Number("settle_time_s", opt.settle_time_s);
    opt.settle_band = mo.Number("settle_band", opt.settle_band);
    mo.Finish();
    util::Problems problems;
    problems.Append(opt.Validate(), mo.path());
    util::ThrowIfProblems(problems);
    o.metric_options_given_ = true;
  }
  o.divergence_penalty_ = in.Number("divergence_penalty", 1e6);
  // Costs reach 2 penalty (plus penalty terms): keep them far from double's overflow.
  if (!(o.divergence_penalty_ > 0 && o.divergence_penalty_ <= 1e100)) {
    throw std::invalid_argument(fmt::format("{}: {} is outside the allowed range (0, 1e100]",
                                            in.PathOf("divergence_penalty"),
                                            o.divergence_penalty_));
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

void Objective::CheckHorizon(double horizon_s) const {
  const double slack = 1e-9 * horizon_s;
  if (!(begin_s_ < horizon_s - slack)) {
    throw std::invalid_argument(
        fmt::format("objective.window.begin_s: {} must be < T = {} s (the case's horizon)",
                    begin_s_, horizon_s));
  }
  if (end_s_ > horizon_s + slack) {
    throw std::invalid_argument(fmt::format(
        "objective.window.end_s: {} must be <= T = {} s (the case's horizon; omit end_s for T)",
        end_s_, horizon_s));
  }
  const auto uses = [this](const std::string& metric) {
    return std::any_of(terms_.begin(), terms_.end(),
                       [&](const ObjectiveTerm& t) { return t.metric == metric; }) ||
           std::any_of(limits_.begin(), limits_.end(),
                       [&](const ObjectiveLimit& l) { return l.name == metric; });
  };
  const double end = WindowEnd(horizon_s);
  if (uses("max_abs_s1_after") && !(metric_options_.settle_time_s < end)) {
    throw std::invalid_argument(
        fmt::format("objective.metric_options.settle_time_s: {} must be < the window's end {} s "
                    "(max_abs_s1_after would be 0)",
                    metric_options_.settle_time_s, end));
  }
}

nlohmann::json Objective::ToJson() const {
  nlohmann::json j;
  j["description"] = description_;
  j["window"] = {{"begin_s", begin_s_}};
  if (end_s_ >= 0) j["window"]["end_s"] = end_s_;
  j["terms"] = nlohmann::json::array();
  for (const auto& t : terms_) j["terms"].push_back({{"metric", t.metric}, {"weight", t.weight}});
  // The list form when a limit has an aggregate or a tolerance (the object form has neither).
  const bool limit_aggregates =
      std::any_of(limits_.begin(), limits_.end(),
                  [](const ObjectiveLimit& l) { return l.aggregate || l.tol > 0; });
  if (limit_aggregates) {
    j["limits"] = nlohmann::json::array();
    for (const auto& l : limits_) {
      nlohmann::json item = {{"metric", l.name}, {"max", l.bound}};
      if (l.tol > 0) item["tol"] = l.tol;
      if (l.aggregate) item["aggregate"] = l.aggregate->Name();
      j["limits"].push_back(item);
    }
  } else if (!limits_.empty()) {
    j["limits"] = nlohmann::json::object();
    for (const auto& l : limits_) j["limits"][l.name] = l.bound;
  }
  if (metric_options_given_) {
    j["metric_options"] = {{"settle_time_s", metric_options_.settle_time_s},
                           {"settle_band", metric_options_.settle_band}};
  }
  j["divergence_penalty"] = divergence_penalty_;
  if (robust_) j["robust"] = robust_->ToJson();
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
    for (const auto& l : limits_) {
      v.limit_margins.emplace_back(l.name, -1.0);
      v.limit_values.push_back(NAN);
    }
    for (const model::MetricInfo& info : model::MetricTable())
      v.metrics.emplace_back(info.name, NAN);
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
    if (!s.y_d.empty()) w.y_d.push_back(s.y_d[k]);
    for (size_t i = 0; i < s.observer_error.size(); ++i) {
      w.observer_error[i].push_back(s.observer_error[i][k]);
    }
  }
  const model::Metrics m = model::ComputeMetrics(w, horizon_s, metric_options_);
  for (const model::MetricInfo& info : model::MetricTable()) {
    v.metrics.emplace_back(info.name, m.*(info.member));
  }
  for (const auto& t : terms_) {
    const double value = MetricValue(m, t.metric);
    v.parts.emplace_back(t.metric, value);
    v.cost += t.weight * value;
  }
  for (const auto& l : limits_) {
    const double value = l.name == "tail_abs_s1" ? tail_s1 : MetricValue(m, l.name);
    v.limit_margins.emplace_back(l.name, (l.bound - value) / l.bound);
    v.limit_values.push_back(value);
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
