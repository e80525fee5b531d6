// Sampling an uncertain case, shared by the montecarlo and compare kinds: the uncertainty and
// pass spec of a study section, one seeded draw of the case, one run and its verdict, and the
// yield / quantile / envelope summary of many runs. All functions are pure (no globals) and safe
// from several threads at once.
#pragma once

#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "sim/io/case_file.h"
#include "sim/io/json_reader.h"
#include "sim/model/closed_loop.h"
#include "sim/model/gains.h"
#include "studies/kinds/study_file.h"

namespace fotune::studies {

// Uniform relative (pct) or absolute (+- range) perturbations of the case; 0 = none. Each
// perturbed quantity gets its own draw.
struct Uncertainty {
  double plant_pct = 0;      // plant parameters times 1 +- p/100: the built-in plant's p0..p3
                             // or an expression plant's named parameters
  double amplitude_pct = 0;  // each disturbance term's amplitude (sinusoid or expression)
  double frequency_pct = 0;  // each sinusoidal term's frequency [rad/s]
  double phase_rad = 0;      // each sinusoidal term's phase +- this [rad]
  double x0_abs = 0;         // each x_i(0) +- this
  bool has_alpha = false;    // alpha drawn from [alpha_lo, alpha_hi] (0 < lo <= hi <= 1)
  double alpha_lo = 0, alpha_hi = 0;
  double reference_amplitude_pct = 0;  // y_d's amplitude times 1 +- p/100
  double reference_frequency_pct = 0;  // and its frequency
};

// Upper bounds on metrics.json keys (in the order of the allowed names); a run passes when it
// did not diverge and meets every bound.
using PassSpec = std::vector<std::pair<std::string, double>>;

// A sampling section ("study.montecarlo", "study.compare"): samples, "uncertainty", "pass",
// "envelope_dt_s" (> 0, default 0.1: the envelopes' time step, rounded to whole solver steps).
struct SamplingSpec {
  int samples = 0;
  Uncertainty uncertainty;
  PassSpec pass;
  double envelope_dt_s = 0.1;
};

// Reads those keys of `section` (others are the caller's; the caller calls Finish). Throws
// std::invalid_argument naming the JSON path, also for an uncertainty entry that cannot apply to
// `base` (it would change nothing: plant_parameters_pct on a plant without parameters or with
// all of them 0, disturbance_frequency_pct / disturbance_phase_rad without a sinusoidal term of
// nonzero amplitude, disturbance_amplitude_pct without a term of nonzero amplitude,
// reference_*_pct with a reference amplitude of 0).
SamplingSpec ReadSamplingSpec(const io::JsonReader& section, int default_samples,
                              const io::CaseSpec& base);

// One draw of the uncertain case from `seed` (std::mt19937_64), and its description in *desc:
// every quantity that the uncertainty may draw, drawn or not:
//   plant_parameters   [p0..p3] (built-in) | {name: value} (expression plant, when it has any)
//   disturbances       {amplitude: [n], frequency_rad_s: [n], phase_rad: [n]} (null where a
//                      term is an expression)
//   reference          {amplitude, frequency_rad_s}
//   x0 [n], alpha
// Draw order (fixed, so that adding an entry does not move the others' draws): per disturbance
// term amplitude, frequency, phase (an expression term: amplitude only); the plant parameters;
// x0; alpha (when drawn); the reference's amplitude and frequency.
io::CaseSpec Perturb(const io::CaseSpec& base, const Uncertainty& u, uint64_t seed,
                     nlohmann::json& desc);

// Simulates one run: {"metrics" (metrics.json without wall time and messages), "pass",
// "failed_checks" (bounds not met, "diverged"), "s1" (S_1 = y - y_d every envelope_dt_s)}.
nlohmann::json RunSample(const io::CaseSpec& spec, const model::GainSet& gains,
                         model::FilterKind filter, const PassSpec& pass, double envelope_dt_s);

// The results of the ok trials, by index.
std::vector<const nlohmann::json*> OkResults(const TrialRecords& trials);

// Of RunSample results: samples, passed, yield and its 95% Wilson interval (when samples > 0),
// spreads (stats.h) of ise, iae, max_abs_s1_tail, rms_s1_tail, max_abs_u over the runs that did
// not diverge, and the S_1 envelope (t, min, q05, median, q95, max) over the runs that reached T.
nlohmann::json SampleSummary(const std::vector<const nlohmann::json*>& samples,
                             double envelope_dt_s);

// "yield 0.9531 (95% CI [0.9199, 0.9730])" of a SampleSummary (which must have a yield).
std::string YieldText(const nlohmann::json& summary);

// Writes a SampleSummary's envelope as CSV (t,min,q05,median,q95,max; %.10g) to `path`,
// atomically.
void WriteEnvelope(const std::filesystem::path& path, const nlohmann::json& summary);

}  // namespace fotune::studies
