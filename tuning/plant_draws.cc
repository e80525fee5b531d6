#include "tuning/plant_draws.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "sim/io/json_reader.h"

namespace fotune::tuning {

using nlohmann::json;

namespace {

constexpr const char* kKinds = "pct, range, normal, log_uniform";
constexpr double kTruncation = 3.0;  // the normal draw is cut at +- this many sd

// Reads one parameter's object at `path` ("....plant_parameters.k1").
ParameterDraw ReadOne(const std::string& name, const json& value, const std::string& path) {
  if (!value.is_object()) {
    throw std::invalid_argument(
        fmt::format("{}: must be an object with one of {} (e.g. {{\"pct\": 10}}), got {}", path,
                    kKinds, value.dump()));
  }
  const io::JsonReader r(value, path);
  std::vector<std::string> given;
  for (const char* key : {"pct", "range", "normal", "log_uniform"}) {
    if (r.Has(key)) given.emplace_back(key);
  }
  if (given.empty()) r.Finish();  // an unknown key is named as such
  if (given.size() != 1) {
    throw std::invalid_argument(
        fmt::format("{}: must have exactly one distribution ({}), got {}", path, kKinds,
                    given.empty() ? "none" : fmt::format("{}", fmt::join(given, ", "))));
  }
  ParameterDraw d;
  d.name = name;
  const std::string& key = given[0];
  if (key == "pct") {
    d.kind = DrawKind::kPct;
    d.a = r.Number("pct");
    if (d.a < 0) {
      throw std::invalid_argument(fmt::format("{}: must be >= 0, got {}", r.PathOf("pct"), d.a));
    }
  } else if (key == "normal") {
    d.kind = DrawKind::kNormal;
    const io::JsonReader n(r.Raw("normal"), r.PathOf("normal"));
    d.a = n.Number("sd_pct");
    if (!(d.a > 0)) {
      throw std::invalid_argument(
          fmt::format("{}: must be > 0 (% of the nominal value), got {}", n.PathOf("sd_pct"), d.a));
    }
    n.Finish();
  } else {
    const bool log = key == "log_uniform";
    d.kind = log ? DrawKind::kLogUniform : DrawKind::kRange;
    const std::vector<double> v = r.Numbers(key, 2);
    d.a = v[0];
    d.b = v[1];
    if (!(d.a <= d.b) || (log && !(d.a > 0))) {
      throw std::invalid_argument(fmt::format("{}: must be [lo, hi] with {}lo <= hi, got [{}, {}]",
                                              r.PathOf(key), log ? "0 < " : "", d.a, d.b));
    }
  }
  r.Finish();
  return d;
}

// Throws `path`: `shown` would change nothing: `why`.
[[noreturn]] void NoOp(const std::string& path, const std::string& shown, const std::string& why) {
  throw std::invalid_argument(fmt::format("{}: {} would change nothing: {}", path, shown, why));
}

// The lower-tail quantile of the standard normal for p in (0, 1/2]: Acklam's rational
// approximation (relative error 1.2e-9) and one Halley step on erfc (near double precision).
double NormalQuantileLow(double p) {
  static constexpr double a[] = {-3.969683028665376e+01, 2.209460984245205e+02,
                                 -2.759285104469687e+02, 1.383577518672690e+02,
                                 -3.066479806614716e+01, 2.506628277459239e+00};
  static constexpr double b[] = {-5.447609879822406e+01, 1.615858368580409e+02,
                                 -1.556989798598866e+02, 6.680131188771972e+01,
                                 -1.328068155288572e+01};
  static constexpr double c[] = {-7.784894002430293e-03, -3.223964580411365e-01,
                                 -2.400758277161838e+00, -2.549732539343734e+00,
                                 4.374664141464968e+00,  2.938163982698783e+00};
  static constexpr double d[] = {7.784695709041462e-03, 3.224671290700398e-01,
                                 2.445134137142996e+00, 3.754408661907416e+00};
  double x;
  if (p < 0.02425) {
    const double q = std::sqrt(-2 * std::log(p));
    x = (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
        ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1);
  } else {
    const double q = p - 0.5, r = q * q;
    x = (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
        (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1);
  }
  const double e = 0.5 * std::erfc(-x / std::sqrt(2.0)) - p;
  const double u = e * std::sqrt(2 * M_PI) * std::exp(x * x / 2);
  return x - u / (1 + x * u / 2);
}

}  // namespace

std::vector<ParameterDraw> ReadParameterDraws(const json& value, const std::string& path) {
  if (!value.is_object()) {
    throw std::invalid_argument(fmt::format(
        "{}: must be an object of parameter names (e.g. {{\"p0\": {{\"pct\": 10}}}}), got {}", path,
        value.dump()));
  }
  if (value.empty()) {
    throw std::invalid_argument(fmt::format(
        "{}: names no parameter (remove it, or give e.g. {{\"p0\": {{\"pct\": 10}}}})", path));
  }
  std::vector<ParameterDraw> out;
  for (const auto& [name, entry] : value.items()) {
    out.push_back(ReadOne(name, entry, path + "." + name));
  }
  return out;
}

json ParameterDrawsToJson(const std::vector<ParameterDraw>& draws) {
  json j = json::object();
  for (const ParameterDraw& d : draws) {
    switch (d.kind) {
      case DrawKind::kPct:
        j[d.name] = {{"pct", d.a}};
        break;
      case DrawKind::kRange:
        j[d.name] = {{"range", {d.a, d.b}}};
        break;
      case DrawKind::kNormal:
        j[d.name] = {{"normal", {{"sd_pct", d.a}}}};
        break;
      case DrawKind::kLogUniform:
        j[d.name] = {{"log_uniform", {d.a, d.b}}};
        break;
    }
  }
  return j;
}

std::vector<std::string> PlantParameterNames(const model::Plant& plant) {
  if (!plant.is_builtin()) return plant.parameter_names();
  std::vector<std::string> names;
  for (size_t k = 0; k < plant.parameters().size(); ++k) names.push_back(fmt::format("p{}", k));
  return names;
}

std::vector<const ParameterDraw*> DrawsByParameter(const std::vector<ParameterDraw>& draws,
                                                   const model::Plant& plant,
                                                   const std::string& path) {
  const std::vector<std::string> names = PlantParameterNames(plant);
  std::vector<const ParameterDraw*> out(names.size(), nullptr);
  for (const ParameterDraw& d : draws) {
    const auto it = std::find(names.begin(), names.end(), d.name);
    if (it == names.end()) {
      throw std::invalid_argument(
          names.empty()
              ? fmt::format("{}.{}: unknown plant parameter: the expression plant declares no "
                            "parameters (case.plant.parameters: {{\"k\": 0.5}}, used as k in f "
                            "or d)",
                            path, d.name)
              : fmt::format("{}.{}: unknown plant parameter (allowed: {})", path, d.name,
                            fmt::join(names, ", ")));
    }
    out[static_cast<size_t>(it - names.begin())] = &d;
  }
  return out;
}

void CheckParameterDraws(const std::vector<ParameterDraw>& draws, const model::Plant& plant,
                         const std::string& path) {
  const std::vector<const ParameterDraw*> by = DrawsByParameter(draws, plant, path);
  for (size_t k = 0; k < by.size(); ++k) {
    const ParameterDraw* d = by[k];
    if (!d) continue;
    const double v = plant.parameters()[k];
    const std::string at = path + "." + d->name;
    const char* relative = "its nominal value is 0 (a relative draw; an absolute one is range)";
    if (d->kind == DrawKind::kPct && d->a == 0) {
      NoOp(at + ".pct", "0", "a 0% draw is the nominal value (remove the entry)");
    } else if (d->kind == DrawKind::kPct && v == 0) {
      NoOp(at + ".pct", fmt::format("{}", d->a), relative);
    } else if (d->kind == DrawKind::kNormal && v == 0) {
      NoOp(at + ".normal.sd_pct", fmt::format("{}", d->a), relative);
    } else if ((d->kind == DrawKind::kRange || d->kind == DrawKind::kLogUniform) && d->a == d->b &&
               d->a == v) {
      NoOp(at + (d->kind == DrawKind::kRange ? ".range" : ".log_uniform"),
           fmt::format("[{}, {}]", d->a, d->b), "it is the nominal value");
    }
  }
}

double TruncatedNormalQuantile(double q) {
  const double tail = 0.5 * std::erfc(kTruncation / std::sqrt(2.0));  // Phi(-3)
  const double low = std::clamp(std::min(q, 1 - q), 0.0, 0.5);
  const double z = std::clamp(NormalQuantileLow(tail + low * (1 - 2 * tail)), -kTruncation, 0.0);
  return q < 0.5 ? z : -z;
}

double DrawParameter(const ParameterDraw& d, double nominal, double u) {
  const double q = 0.5 * (u + 1);
  switch (d.kind) {
    case DrawKind::kPct:
      return nominal * (1 + d.a / 100 * u);
    case DrawKind::kRange:
      return std::clamp(d.a * (1 - q) + d.b * q, d.a, d.b);  // no overflow of hi - lo
    case DrawKind::kLogUniform: {
      const double la = std::log(d.a), lb = std::log(d.b);
      return std::clamp(d.a * std::exp((lb - la) * q), d.a, d.b);  // q = 0: lo exactly
    }
    case DrawKind::kNormal:
      return nominal * (1 + d.a / 100 * TruncatedNormalQuantile(q));
  }
  return nominal;
}

}  // namespace fotune::tuning
