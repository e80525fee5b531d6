#include "studies/kinds/sampling.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <random>
#include <stdexcept>

#include "sim/model/metrics.h"
#include "sim/model/simulation.h"
#include "studies/kinds/stats.h"
#include "util/atomic_file.h"

namespace fotune::studies {

using nlohmann::json;

namespace {

// Throws naming `key` when it is set (> 0) but there is nothing in the case it could change.
void RequireTarget(const io::JsonReader& r, const char* key, double value, bool has_target,
                   const std::string& why) {
  if (value > 0 && !has_target) {
    throw std::invalid_argument(
        fmt::format("{}: {} would change nothing: {}", r.PathOf(key), value, why));
  }
}

void CheckUncertaintyApplies(const io::JsonReader& r, const Uncertainty& u,
                             const io::CaseSpec& base) {
  const auto& p = base.plant.parameters();
  RequireTarget(r, "plant_parameters_pct", u.plant_pct,
                std::any_of(p.begin(), p.end(), [](double v) { return v != 0; }),
                p.empty() ? "the expression plant declares no parameters (case.plant.parameters: "
                            "{\"k\": 0.5}, used as k in f or d)"
                          : "every plant parameter is 0");
  bool any_amplitude = false, any_sinusoid = false;
  for (const auto& term : base.plant.disturbances()) {
    if (term.amplitude == 0) continue;
    any_amplitude = true;
    any_sinusoid = any_sinusoid || !term.is_expression();
  }
  RequireTarget(r, "disturbance_amplitude_pct", u.amplitude_pct, any_amplitude,
                "every disturbance amplitude is 0");
  const char* no_sinusoid =
      "no disturbance is a sinusoid of nonzero amplitude (expression terms have no frequency or "
      "phase; their amplitude is drawn by disturbance_amplitude_pct)";
  RequireTarget(r, "disturbance_frequency_pct", u.frequency_pct, any_sinusoid, no_sinusoid);
  RequireTarget(r, "disturbance_phase_rad", u.phase_rad, any_sinusoid, no_sinusoid);
  const bool reference = base.reference.amplitude != 0;
  RequireTarget(r, "reference_amplitude_pct", u.reference_amplitude_pct, reference,
                "the reference amplitude is 0");
  RequireTarget(r, "reference_frequency_pct", u.reference_frequency_pct, reference,
                "the reference amplitude is 0");
}

Uncertainty ReadUncertainty(const io::JsonReader& parent, const io::CaseSpec& base) {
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
  CheckUncertaintyApplies(r, u, base);
  return u;
}

// The scalar metrics a pass spec may bound and the summary spreads: the metric table's.
const std::vector<std::string> kPassMetrics = model::MetricNames();

PassSpec ReadPass(const io::JsonReader& parent) {
  PassSpec pass;
  if (!parent.Has("pass")) return pass;
  const io::JsonReader r(parent.Raw("pass"), parent.PathOf("pass"));
  for (const auto& m : kPassMetrics) {
    if (r.Has(m)) pass.emplace_back(m, r.Positive(m));
  }
  r.Finish();
  return pass;
}

}  // namespace

SamplingSpec ReadSamplingSpec(const io::JsonReader& section, int default_samples,
                              const io::CaseSpec& base) {
  SamplingSpec spec;
  spec.samples = section.Integer("samples", default_samples, 1, 10000000);
  spec.uncertainty = ReadUncertainty(section, base);
  spec.pass = ReadPass(section);
  spec.envelope_dt_s = section.Number("envelope_dt_s", 0.1);
  if (!(spec.envelope_dt_s > 0)) {
    throw std::invalid_argument(section.PathOf("envelope_dt_s") + ": must be > 0");
  }
  return spec;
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
  for (double& v : p) v *= 1 + u.plant_pct / 100 * unit(rng);
  s.plant.SetParameters(p);
  s.plant.mutable_disturbances() = d;
  for (int i = 0; i < s.x0.size(); ++i) s.x0[i] += u.x0_abs * unit(rng);
  if (u.has_alpha) {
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
  desc["alpha"] = s.alpha;
  return s;
}

json RunSample(const io::CaseSpec& spec, const model::GainSet& gains, model::FilterKind filter,
               const PassSpec& pass, double envelope_dt) {
  const model::ClosedLoop loop(spec.plant, gains, spec.reference, spec.alpha, filter);
  model::SimulationOptions so;
  so.record_trace = false;
  const model::SimulationResult r = model::Simulate(loop, spec.x0, spec.solver, so);
  json metrics = r.metrics.ToJson();
  for (const char* drop : {"wall_time_s", "message", "max_obs_err_tail"}) metrics.erase(drop);
  bool ok = !r.metrics.diverged;
  json failed = json::array();
  for (const auto& [name, bound] : pass) {
    if (!(metrics[name].get<double>() <= bound)) {
      ok = false;
      failed.push_back(name);
    }
  }
  if (r.metrics.diverged) failed.push_back("diverged");
  const int stride = std::max(1, static_cast<int>(std::lround(envelope_dt / spec.solver.step_s)));
  std::vector<double> envelope;
  for (size_t k = 0; k < r.series.s1.size(); k += static_cast<size_t>(stride)) {
    envelope.push_back(r.series.s1[k]);
  }
  return {{"metrics", metrics}, {"pass", ok}, {"failed_checks", failed}, {"s1", envelope}};
}

std::vector<const json*> OkResults(const TrialRecords& trials) {
  std::vector<const json*> out;
  for (const auto& t : trials) {
    if (t && t->ok) out.push_back(&t->result);
  }
  return out;
}

json SampleSummary(const std::vector<const json*>& samples, double envelope_dt) {
  int passed = 0;
  std::map<std::string, std::vector<double>> values;
  std::vector<std::vector<double>> s1;
  for (const json* s : samples) {
    if ((*s)["pass"].get<bool>()) ++passed;
    for (const auto& m : kPassMetrics) {
      if (!(*s)["metrics"]["diverged"].get<bool>())
        values[m].push_back((*s)["metrics"][m].get<double>());
    }
    s1.push_back((*s)["s1"].get<std::vector<double>>());
  }
  json out;
  const int total = static_cast<int>(samples.size());
  out["samples"] = total;
  out["passed"] = passed;
  if (total > 0) {
    const auto [lo, hi] = WilsonInterval(passed, total);
    out["yield"] = static_cast<double>(passed) / total;
    out["yield_ci95"] = {lo, hi};
  }
  for (const auto& [name, v] : values) out["metrics"][name] = Spread(v);
  // Envelope over the samples that reached T (same length).
  size_t length = 0;
  for (const auto& v : s1) length = std::max(length, v.size());
  json env = json::array();
  for (size_t k = 0; k < length; ++k) {
    std::vector<double> at;
    for (const auto& v : s1) {
      if (v.size() == length) at.push_back(v[k]);
    }
    env.push_back({k * envelope_dt, Quantile(at, 0), Quantile(at, 0.05), Quantile(at, 0.5),
                   Quantile(at, 0.95), Quantile(at, 1)});
  }
  out["envelope_columns"] = {"t", "min", "q05", "median", "q95", "max"};
  out["envelope"] = env;
  return out;
}

std::string YieldText(const json& summary) {
  return fmt::format("yield {:.4f} (95% CI [{:.4f}, {:.4f}])", summary["yield"].get<double>(),
                     summary["yield_ci95"][0].get<double>(),
                     summary["yield_ci95"][1].get<double>());
}

void WriteEnvelope(const std::filesystem::path& path, const json& summary) {
  std::string csv = "t,min,q05,median,q95,max\n";
  for (const auto& row : summary["envelope"]) {
    for (size_t c = 0; c < row.size(); ++c)
      csv += fmt::format("{}{:.10g}", c ? "," : "", row[c].get<double>());
    csv += "\n";
  }
  util::WriteFileAtomically(path, csv);
}

}  // namespace fotune::studies
