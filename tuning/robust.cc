#include "tuning/robust.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <stdexcept>

#include "util/seed.h"

namespace fotune::tuning {

Aggregate Aggregate::Parse(const std::string& text, const std::string& path, bool allow_yield) {
  const std::string valid = allow_yield ? "mean, worst, cvar:BETA with 0 < BETA < 1, yield"
                                        : "mean, worst, cvar:BETA with 0 < BETA < 1";
  Aggregate a;
  if (text == "mean") return a;
  if (text == "worst") {
    a.kind = AggregateKind::kWorst;
    return a;
  }
  if (text == "yield" && allow_yield) {
    a.kind = AggregateKind::kYield;
    return a;
  }
  if (text.starts_with("cvar:")) {
    const std::string number = text.substr(5);
    size_t used = 0;
    double beta = NAN;
    try {
      beta = std::stod(number, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != number.size() || !(beta > 0 && beta < 1)) {
      throw std::invalid_argument(fmt::format(
          "{}: '{}': BETA of cvar:BETA must be a number in (0, 1) (cvar:0.9 is the mean of the "
          "worst 10% of the scenarios)",
          path, text));
    }
    a.kind = AggregateKind::kCvar;
    a.beta = beta;
    return a;
  }
  throw std::invalid_argument(
      fmt::format("{}: unknown aggregate '{}' (valid: {})", path, text, valid));
}

std::string Aggregate::Name() const {
  switch (kind) {
    case AggregateKind::kMean:
      return "mean";
    case AggregateKind::kWorst:
      return "worst";
    case AggregateKind::kCvar:
      return fmt::format("cvar:{}", beta);
    case AggregateKind::kYield:
      return "yield";
  }
  return "?";
}

double Aggregate::Of(std::vector<double> values) const {
  if (values.empty()) throw std::logic_error("Aggregate::Of: no values");
  const auto mean = [](const double* begin, const double* end) {
    double sum = 0.0;
    for (const double* v = begin; v != end; ++v) sum += *v;
    return sum / static_cast<double>(end - begin);
  };
  switch (kind) {
    case AggregateKind::kWorst:
      return *std::max_element(values.begin(), values.end());
    case AggregateKind::kCvar: {
      const size_t n = values.size();
      const size_t tail = std::clamp<size_t>(
          static_cast<size_t>(std::ceil((1.0 - beta) * static_cast<double>(n) - 1e-9)), 1, n);
      std::sort(values.begin(), values.end(), std::greater<double>());
      return mean(values.data(), values.data() + tail);
    }
    case AggregateKind::kMean:
    case AggregateKind::kYield:
      break;
  }
  return mean(values.data(), values.data() + values.size());
}

const char* RobustSimulationName(RobustSimulation simulation) {
  return simulation == RobustSimulation::kBatch ? "batch" : "single";
}

RobustSpec RobustSpec::FromJson(const io::JsonReader& r) {
  RobustSpec s;
  s.samples = r.Integer("samples", 32, 1, 100000);
  const double seed = r.Number("seed", 1);
  if (!(seed >= 0) || seed != std::floor(seed) || seed > 9.0e15) {
    throw std::invalid_argument(
        fmt::format("{}: must be an integer >= 0, got {}", r.PathOf("seed"), seed));
  }
  s.seed = static_cast<uint64_t>(seed);
  if (!r.Has("uncertainty")) {
    throw std::invalid_argument(r.PathOf("uncertainty") +
                                ": is required (the montecarlo schema: plant_parameters_pct, "
                                "x0_abs, alpha, ...)");
  }
  s.uncertainty = ReadUncertainty(r);
  s.uncertainty_path = r.PathOf("uncertainty");
  s.include_nominal = r.Boolean("include_nominal", true);
  s.aggregate = Aggregate::Parse(r.String("aggregate", "mean"), r.PathOf("aggregate"), true);
  s.pass = ReadPass(r);
  const bool yield = s.aggregate.kind == AggregateKind::kYield;
  if (yield && s.pass.empty()) {
    throw std::invalid_argument(r.PathOf("pass") +
                                ": aggregate yield needs pass bounds (\"pass\": {\"max_abs_u\": "
                                "150, ...}): the yield is the fraction of scenarios meeting them");
  }
  for (const char* key : {"yield_temperature", "tie_break"}) {
    if (r.Has(key) && !yield) {
      throw std::invalid_argument(fmt::format("{}: only with aggregate yield (it is '{}')",
                                              r.PathOf(key), s.aggregate.Name()));
    }
  }
  s.yield_temperature = r.Number("yield_temperature", s.yield_temperature);
  if (!(s.yield_temperature > 0 && s.yield_temperature <= 1e3)) {
    throw std::invalid_argument(fmt::format("{}: {} is outside (0, 1000]",
                                            r.PathOf("yield_temperature"), s.yield_temperature));
  }
  s.tie_break = r.Number("tie_break", s.tie_break);
  if (!(s.tie_break >= 0 && s.tie_break <= 1e6)) {
    throw std::invalid_argument(
        fmt::format("{}: {} is outside [0, 1e6]", r.PathOf("tie_break"), s.tie_break));
  }
  const std::string simulation = r.String("simulation", "single");
  if (simulation == "batch") {
    s.simulation = RobustSimulation::kBatch;
  } else if (simulation != "single") {
    throw std::invalid_argument(fmt::format("{}: unknown simulation '{}' (valid: single, batch)",
                                            r.PathOf("simulation"), simulation));
  }
  r.Finish();
  return s;
}

nlohmann::json RobustSpec::ToJson() const {
  const Uncertainty& u = uncertainty;
  nlohmann::json unc = {{"plant_parameters_pct", u.plant_pct},
                        {"disturbance_amplitude_pct", u.amplitude_pct},
                        {"disturbance_frequency_pct", u.frequency_pct},
                        {"disturbance_phase_rad", u.phase_rad},
                        {"x0_abs", u.x0_abs},
                        {"reference_amplitude_pct", u.reference_amplitude_pct},
                        {"reference_frequency_pct", u.reference_frequency_pct}};
  if (u.has_alpha) unc["alpha"] = {u.alpha_lo, u.alpha_hi};
  if (!u.plant_parameters.empty()) {  // the form it was read from (both keys are refused)
    unc.erase("plant_parameters_pct");
    unc["plant_parameters"] = ParameterDrawsToJson(u.plant_parameters);
  }
  nlohmann::json pass_json = nlohmann::json::object();
  for (const auto& [name, bound] : pass) pass_json[name] = bound;
  nlohmann::json j = {{"samples", samples},
                      {"seed", seed},
                      {"uncertainty", unc},
                      {"include_nominal", include_nominal},
                      {"aggregate", aggregate.Name()},
                      {"pass", pass_json}};
  if (aggregate.kind == AggregateKind::kYield) {
    j["yield_temperature"] = yield_temperature;
    j["tie_break"] = tie_break;
  }
  if (simulation == RobustSimulation::kBatch) j["simulation"] = RobustSimulationName(simulation);
  return j;
}

Aggregate RobustSpec::MetricAggregate() const {
  return aggregate.kind == AggregateKind::kYield ? Aggregate{} : aggregate;
}

std::vector<io::CaseSpec> MakeScenarios(const RobustSpec& spec, const io::CaseSpec& nominal) {
  CheckUncertaintyApplies(spec.uncertainty, nominal, spec.uncertainty_path);
  std::vector<io::CaseSpec> out;
  out.reserve(static_cast<size_t>(spec.scenario_count()));
  if (spec.include_nominal) out.push_back(nominal);
  for (int i = 0; i < spec.samples; ++i) {
    nlohmann::json desc;
    out.push_back(Perturb(nominal, spec.uncertainty, util::SplitMix64Seed(spec.seed, i), desc));
  }
  return out;
}

double YieldSurrogate(double pass_margin, double temperature) {
  if (std::isnan(pass_margin)) return 0.0;
  return 1.0 / (1.0 + std::exp(-pass_margin / temperature));
}

}  // namespace fotune::tuning
