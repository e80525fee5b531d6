// Robust objectives: an objective evaluated over a fixed, seeded set of uncertain scenarios of
// the case and aggregated per metric. An objective file carries it as
//
//   "robust": {"samples": 32,                 drawn scenarios, 1 to 100000 (default 32)
//              "seed": 11,                     integer >= 0 (default 1)
//              "uncertainty": {...},           required: the montecarlo schema (uncertainty.h)
//              "include_nominal": true,        the case itself as scenario 0 (default true)
//              "aggregate": "mean",            "mean" | "worst" | "cvar:BETA" | "yield"
//              "pass": {"max_abs_u": 150},     the montecarlo pass schema; required for "yield"
//              "yield_temperature": 0.05,      yield only: tau of the surrogate, > 0
//              "tie_break": 0.01,              yield only: weight of the mean cost, >= 0
//              "simulation": "single",         "single" | "batch" (default "single")
//              "certificate_beta": 1e-6}       beta of the scenario bound, in (0, 1) (default 1e-6)
//
// Scenarios (drawn once, when the TuningProblem is built: common random numbers across every
// evaluation): scenario 0 is the nominal case when include_nominal, then `samples` draws, draw i
// = Perturb(case, uncertainty, util::SplitMix64Seed(seed, i)): the very case that trial i of a
// montecarlo study with the same seed and uncertainty runs. S = samples + include_nominal.
//
// Aggregates of a metric over the S scenario values v_s (a failed or diverged scenario's value,
// and any non-finite value, is replaced by that scenario's divergence cost
// divergence_penalty * (2 - t_fail / T): finite, and worse than any run that reaches T):
//   mean       (1/S) sum_s v_s
//   worst      max_s v_s
//   cvar:BETA  the mean of the ceil((1 - BETA) S) largest values, 0 < BETA < 1 (conditional value
//              at risk: BETA = 0.9 of 32 scenarios is the mean of the worst 4)
// Evaluation::metrics and ::parts of a robust evaluation are the aggregated metrics (a "yield"
// objective aggregates them by mean); the objective's limits bound aggregated values too, each
// by its own "aggregate" when the limit names one (list form: {"metric": "max_abs_u", "max": 150,
// "aggregate": "worst"}), else by the objective's (mean for "yield").
// Cost:
//   mean, worst, cvar   sum_k weight_k A(metric_k)      (A the aggregate)
//   yield               1 - (1/S) sum_s sigma(m_s / tau) + tie_break * sum_k weight_k
//   mean(metric_k)
// with sigma(z) = 1 / (1 + exp(-z)), m_s = min_j (bound_j - value_j) / bound_j the normalised pass
// margin of scenario s over the pass bounds (the scenario's metrics over the objective's window),
// and sigma(m_s / tau) = 0 for a failed scenario. The first part is a smooth stand-in for the
// fraction failing (it moves while every scenario passes or fails, so local optimisers can move);
// the tie-break ranks gain sets of equal yield by their mean cost.
// Simulation: "single" runs every scenario as its own simulation (model::Simulate); "batch"
// runs scenarios whose solver options are equal but for alpha (T, h, method, history, ...)
// together, kRobustBatchLanes to a pass and at least kRobustBatchMinLanes (model::BatchSimulator,
// sim/model/batch_simulation.h; each lane at its own alpha, so an uncertainty with an "alpha" draw
// is batched too), and the scenarios it cannot batch (an expression plant, a method other than
// pece, a history other than soe) one at a time. A batch lane differs from its one-at-a-time run by
// rounding only (the batch's vector exp, sin and cos; with libm in the lanes it has the same bits,
// tests/tuning/batch_test.cc); its result does not depend on its batch or the thread count;
// "batch" is faster per core (docs/performance.md, "Batched simulation").
// Evaluation::batched_scenarios counts the scenarios that ran in batches.
//
// Exported gain sets (export.h) carry the scenario bound of their point
// (provenance.robust.scenario_bound, tuning/scenario_bound.h): N = samples (the drawn scenarios;
// the nominal one is no random draw), d = the space's coordinates, k = the drawn scenarios the
// point does not pass, and the epsilon exceeded with probability at most certificate_beta.
//
// The evaluation also records the yield (fraction of scenarios that passed: not failed and
// every pass bound met; without pass bounds, not failed) and the number of failed scenarios.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "sim/io/case_file.h"
#include "sim/io/json_reader.h"
#include "tuning/uncertainty.h"

namespace fotune::tuning {

enum class AggregateKind { kMean, kWorst, kCvar, kYield };

enum class RobustSimulation { kSingle, kBatch };
// "single" | "batch".
const char* RobustSimulationName(RobustSimulation simulation);
// Scenarios per batched pass with "simulation": "batch" (docs/performance.md measures 8, 16 and
// 32).
inline constexpr int kRobustBatchLanes = 8;
// Fewer scenarios than this (a group, or the last chunk of a group) run one at a time: a pass
// costs the same for 1 and 8 lanes (its pack is padded), about 3.8 one-at-a-time runs
// (docs/performance.md), so a pass of fewer than 4 lanes would be slower.
inline constexpr int kRobustBatchMinLanes = 4;

struct Aggregate {
  AggregateKind kind = AggregateKind::kMean;
  double beta = 0.0;  // kCvar: in (0, 1)

  // "mean" | "worst" | "cvar:0.9" | "yield"; throws std::invalid_argument naming `path` and the
  // allowed values (also for cvar outside (0, 1)). `allow_yield` false: a limit's aggregate.
  static Aggregate Parse(const std::string& text, const std::string& path, bool allow_yield);
  std::string Name() const;  // as parsed: "cvar:0.9"
  // The aggregate of `values` (already finite; see the top of this file); yield: the mean.
  double Of(std::vector<double> values) const;
};

struct RobustSpec {
  int samples = 32;
  uint64_t seed = 1;
  Uncertainty uncertainty;
  std::string uncertainty_path;  // JSON path of the uncertainty object, for CheckUncertaintyApplies
  bool include_nominal = true;
  Aggregate aggregate;
  PassSpec pass;
  double yield_temperature = 0.05;
  double tie_break = 0.01;
  RobustSimulation simulation = RobustSimulation::kSingle;
  // The scenario bound's beta; `certificate_beta_given` when the file set it (ToJson writes it
  // only then, so that the outputs of objectives without it keep their bytes).
  double certificate_beta = 1e-6;
  bool certificate_beta_given = false;

  // Reads the "robust" object at `r` (its reader); throws std::invalid_argument naming the JSON
  // path: samples outside [1, 100000], a seed that is not an integer >= 0, no uncertainty, an
  // unknown aggregate, cvar outside (0, 1), yield without pass, yield_temperature <= 0,
  // tie_break < 0, yield_temperature or tie_break with another aggregate, a simulation other
  // than "single" or "batch", certificate_beta outside (0, 1), unknown keys.
  static RobustSpec FromJson(const io::JsonReader& r);
  // The spec as read; "simulation" appears only when it is "batch" (so that the outputs of
  // objectives without it keep their bytes).
  nlohmann::json ToJson() const;
  int scenario_count() const { return samples + (include_nominal ? 1 : 0); }
  // The metrics' aggregate: the objective's, the mean for yield.
  Aggregate MetricAggregate() const;
};

// The S scenarios of `spec` over `nominal` (see the top of this file). Throws
// std::invalid_argument naming the uncertainty's path when an entry cannot apply to `nominal`.
std::vector<io::CaseSpec> MakeScenarios(const RobustSpec& spec, const io::CaseSpec& nominal);

// sigma(m / tau) of the yield surrogate (0 for m = -inf).
double YieldSurrogate(double pass_margin, double temperature);

}  // namespace fotune::tuning
