// Sampling an uncertain case, shared by the montecarlo and compare kinds: the uncertainty and
// pass spec of a study section, one seeded draw of the case, one run and its verdict, and the
// yield / quantile / envelope summary of many runs. All functions are pure (no globals) and safe
// from several threads at once.
#pragma once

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
#include "tuning/uncertainty.h"

namespace fotune::studies {

// The uncertainty schema, the pass spec and the seeded draw live in tuning/uncertainty.h (robust
// objectives use them too): one implementation.
using tuning::PassSpec;
using tuning::Perturb;
using tuning::Uncertainty;

// A sampling section ("study.montecarlo", "study.compare"): samples, "uncertainty", "pass",
// "envelope_dt_s" (> 0, default 0.1: the envelopes' time step, rounded to whole solver steps).
struct SamplingSpec {
  int samples = 0;
  Uncertainty uncertainty;
  PassSpec pass;
  double envelope_dt_s = 0.1;
};

// Reads those keys of `section` (others are the caller's; the caller calls Finish); samples in
// [1, max_samples]. Throws
// std::invalid_argument naming the JSON path, also for an uncertainty entry that cannot apply to
// `base` (tuning::CheckUncertaintyApplies).
SamplingSpec ReadSamplingSpec(const io::JsonReader& section, int default_samples,
                              const io::CaseSpec& base, int max_samples = 10000000);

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
