#include "studies/kinds/sampling.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <stdexcept>

#include "sim/model/metrics.h"
#include "sim/model/simulation.h"
#include "studies/kinds/stats.h"
#include "util/atomic_file.h"

namespace fotune::studies {

using nlohmann::json;

namespace {

// The scalar metrics the summary spreads: the metric table's.
const std::vector<std::string> kPassMetrics = model::MetricNames();

}  // namespace

SamplingSpec ReadSamplingSpec(const io::JsonReader& section, int default_samples,
                              const io::CaseSpec& base, int max_samples) {
  SamplingSpec spec;
  spec.samples = section.Integer("samples", default_samples, 1, max_samples);
  spec.uncertainty = tuning::ReadUncertainty(section);
  tuning::CheckUncertaintyApplies(spec.uncertainty, base, section.PathOf("uncertainty"));
  spec.pass = tuning::ReadPass(section);
  spec.envelope_dt_s = section.Number("envelope_dt_s", 0.1);
  if (!(spec.envelope_dt_s > 0)) {
    throw std::invalid_argument(section.PathOf("envelope_dt_s") + ": must be > 0");
  }
  return spec;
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
