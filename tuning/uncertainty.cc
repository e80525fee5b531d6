#include "tuning/uncertainty.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <random>
#include <stdexcept>

#include "sim/model/metrics.h"

namespace fotune::tuning {

using nlohmann::json;

namespace {

// Throws naming path.key when it is set (> 0) but there is nothing in the case it could change.
void RequireTarget(const std::string& path, const char* key, double value, bool has_target,
                   const std::string& why) {
  if (value > 0 && !has_target) {
    throw std::invalid_argument(
        fmt::format("{}.{}: {} would change nothing: {}", path, key, value, why));
  }
}

// Whether an expression's text is a literal zero ("0", " 0.0 "): a term that a drawn amplitude
// cannot change.
bool IsZeroText(const std::string& text) {
  if (text.empty()) return false;
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  while (end && *end == ' ') ++end;
  return end && *end == '\0' && v == 0.0;
}

}  // namespace

void CheckUncertaintyApplies(const Uncertainty& u, const io::CaseSpec& base,
                             const std::string& path) {
  if (u.has_alpha && !base.plant.orders().empty()) {
    throw std::invalid_argument(
        fmt::format("{}.alpha: a multi-order case (case.alpha is a list, one order per state) "
                    "has no one alpha to draw; remove the entry or give the case one alpha",
                    path));
  }
  const auto& p = base.plant.parameters();
  if (!u.plant_parameters.empty()) {
    CheckParameterDraws(u.plant_parameters, base.plant, path + ".plant_parameters");
  }
  RequireTarget(path, "plant_parameters_pct", u.plant_pct,
                std::any_of(p.begin(), p.end(), [](double v) { return v != 0; }),
                p.empty() ? "the expression plant declares no parameters (case.plant.parameters: "
                            "{\"k\": 0.5}, used as k in f or d)"
                          : "every plant parameter is 0");
  bool any_amplitude = false, any_sinusoid = false;
  for (const auto& term : base.plant.disturbances()) {
    if (term.amplitude == 0 || IsZeroText(term.expression)) continue;
    any_amplitude = true;
    any_sinusoid = any_sinusoid || !term.is_expression();
  }
  RequireTarget(path, "disturbance_amplitude_pct", u.amplitude_pct, any_amplitude,
                "every disturbance amplitude is 0");
  const char* no_sinusoid =
      "no disturbance is a sinusoid of nonzero amplitude (expression terms have no frequency or "
      "phase; their amplitude is drawn by disturbance_amplitude_pct)";
  RequireTarget(path, "disturbance_frequency_pct", u.frequency_pct, any_sinusoid, no_sinusoid);
  RequireTarget(path, "disturbance_phase_rad", u.phase_rad, any_sinusoid, no_sinusoid);
  const bool reference = base.reference.amplitude != 0 && !base.reference.expression;
  const char* no_cosine =
      base.reference.expression
          ? "the reference is an expression (it has no amplitude or frequency to draw)"
          : "the reference amplitude is 0";
  RequireTarget(path, "reference_amplitude_pct", u.reference_amplitude_pct, reference, no_cosine);
  RequireTarget(path, "reference_frequency_pct", u.reference_frequency_pct, reference, no_cosine);
}

Uncertainty ReadUncertainty(const io::JsonReader& parent) {
  Uncertainty u;
  if (!parent.Has("uncertainty")) return u;
  const io::JsonReader r(parent.Raw("uncertainty"), parent.PathOf("uncertainty"));
  auto nonneg = [&](const char* key) {
    const double v = r.Number(key, 0.0);
    if (v < 0)
      throw std::invalid_argument(fmt::format("{}: must be >= 0, got {}", r.PathOf(key), v));
    return v;
  };
  u.plant_pct = nonneg("plant_parameters_pct");
  if (r.Has("plant_parameters")) {
    if (r.Has("plant_parameters_pct")) {
      throw std::invalid_argument(fmt::format(
          "{}: give either plant_parameters_pct (every parameter alike) or plant_parameters (per "
          "parameter), not both",
          r.PathOf("plant_parameters")));
    }
    u.plant_parameters =
        ReadParameterDraws(r.Raw("plant_parameters"), r.PathOf("plant_parameters"));
  }
  u.amplitude_pct = nonneg("disturbance_amplitude_pct");
  u.frequency_pct = nonneg("disturbance_frequency_pct");
  u.phase_rad = nonneg("disturbance_phase_rad");
  u.x0_abs = nonneg("x0_abs");
  u.reference_amplitude_pct = nonneg("reference_amplitude_pct");
  u.reference_frequency_pct = nonneg("reference_frequency_pct");
  if (r.Has("alpha")) {
    const std::vector<double> a = r.Numbers("alpha", 2);
    if (!(a[0] > 0 && a[0] <= a[1] && a[1] <= 1)) {
      throw std::invalid_argument(
          fmt::format("{}: must be [lo, hi] with 0 < lo <= hi <= 1, got [{}, {}]",
                      r.PathOf("alpha"), a[0], a[1]));
    }
    u.has_alpha = true;
    u.alpha_lo = a[0];
    u.alpha_hi = a[1];
  }
  r.Finish();
  return u;
}

PassSpec ReadPass(const io::JsonReader& parent) {
  PassSpec pass;
  if (!parent.Has("pass")) return pass;
  const io::JsonReader r(parent.Raw("pass"), parent.PathOf("pass"));
  for (const auto& m : model::MetricNames()) {
    if (r.Has(m)) pass.emplace_back(m, r.Positive(m));
  }
  r.Finish();
  return pass;
}

double PassMargin(const PassSpec& pass,
                  const std::vector<std::pair<std::string, double>>& metrics) {
  double margin = std::numeric_limits<double>::infinity();
  for (const auto& [name, bound] : pass) {
    const auto it = std::find_if(metrics.begin(), metrics.end(),
                                 [&](const auto& m) { return m.first == name; });
    if (it == metrics.end()) throw std::logic_error("PassMargin: no metric " + name);
    const double m = (bound - it->second) / bound;
    margin =
        std::isfinite(it->second) ? std::min(margin, m) : -std::numeric_limits<double>::infinity();
  }
  return margin;
}

io::CaseSpec Perturb(const io::CaseSpec& base, const Uncertainty& u, uint64_t seed, json& desc) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  io::CaseSpec s = base;
  std::vector<model::DisturbanceTerm> d = base.plant.disturbances();
  for (auto& term : d) {
    term.amplitude *= 1 + u.amplitude_pct / 100 * unit(rng);
    if (term.is_expression()) continue;
    term.frequency_rad_s *= 1 + u.frequency_pct / 100 * unit(rng);
    term.phase_rad += u.phase_rad * unit(rng);
  }
  std::vector<double> p = base.plant.parameters();
  if (u.plant_parameters.empty()) {
    for (double& v : p) v *= 1 + u.plant_pct / 100 * unit(rng);
  } else {
    const std::vector<const ParameterDraw*> by =
        DrawsByParameter(u.plant_parameters, base.plant, "uncertainty.plant_parameters");
    for (size_t k = 0; k < p.size(); ++k) {
      const double x = unit(rng);  // drawn for every parameter: the later draws do not move
      if (by[k]) p[k] = DrawParameter(*by[k], p[k], x);
    }
  }
  s.plant.SetParameters(p);
  s.plant.mutable_disturbances() = d;
  for (int i = 0; i < s.x0.size(); ++i) s.x0[i] += u.x0_abs * unit(rng);
  if (u.has_alpha) {
    if (!base.plant.orders().empty()) {
      throw std::invalid_argument("uncertainty.alpha: a multi-order case has no one alpha to draw");
    }
    s.alpha = u.alpha_lo + (u.alpha_hi - u.alpha_lo) * 0.5 * (unit(rng) + 1);
    s.solver.alpha = s.alpha;
  }
  s.reference.amplitude *= 1 + u.reference_amplitude_pct / 100 * unit(rng);
  s.reference.frequency_rad_s *= 1 + u.reference_frequency_pct / 100 * unit(rng);

  if (base.plant.is_builtin()) {
    desc["plant_parameters"] = p;
  } else if (!p.empty()) {
    for (size_t k = 0; k < p.size(); ++k)
      desc["plant_parameters"][base.plant.parameter_names()[k]] = p[k];
  }
  json amplitude = json::array(), frequency = json::array(), phase = json::array();
  for (const auto& term : d) {
    amplitude.push_back(term.amplitude);
    frequency.push_back(term.is_expression() ? json(nullptr) : json(term.frequency_rad_s));
    phase.push_back(term.is_expression() ? json(nullptr) : json(term.phase_rad));
  }
  desc["disturbances"] = {
      {"amplitude", amplitude}, {"frequency_rad_s", frequency}, {"phase_rad", phase}};
  desc["reference"] = {{"amplitude", s.reference.amplitude},
                       {"frequency_rad_s", s.reference.frequency_rad_s}};
  desc["x0"] = std::vector<double>(s.x0.data(), s.x0.data() + s.x0.size());
  desc["alpha"] = s.plant.orders().empty() ? json(s.alpha) : json(s.plant.orders());
  return s;
}

}  // namespace fotune::tuning
