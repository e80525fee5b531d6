// Uncertainty of a case and pass criteria of a run: the schema that the montecarlo and compare
// study kinds ("study.montecarlo.uncertainty", ".pass") and robust objectives
// ("objective.robust.uncertainty", ".pass"; robust.h) share, one seeded draw of the case, and
// the pass test of a run's metrics. All functions are pure (no globals) and thread-safe.
//
//   "uncertainty": {"plant_parameters_pct": 10, "disturbance_amplitude_pct": 20,
//                   "disturbance_frequency_pct": 10, "disturbance_phase_rad": 3.14159,
//                   "x0_abs": 0.2, "alpha": [0.95, 1.0],
//                   "reference_amplitude_pct": 0, "reference_frequency_pct": 0}
//   "uncertainty": {"plant_parameters": {"p0": {"pct": 20}, "p1": {"range": [9, 11]},
//                                        "p2": {"normal": {"sd_pct": 5}},
//                                        "p3": {"log_uniform": [10, 20]}}, "x0_abs": 0.2}
//                   per-parameter draws (plant_draws.h) instead of plant_parameters_pct; the
//                   parameters not named stay nominal; giving both keys is an error
//   "pass": {"max_abs_s1_tail": 0.3, "max_abs_u": 150}      upper bounds on metric-table names
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "sim/io/case_file.h"
#include "sim/io/json_reader.h"
#include "tuning/plant_draws.h"

namespace fotune::tuning {

// Uniform relative (pct) or absolute (+- range) perturbations of the case; 0 = none. Each
// perturbed quantity gets its own draw.
struct Uncertainty {
  double plant_pct = 0;  // plant parameters times 1 +- p/100: the built-in plant's p0..p3
                         // or an expression plant's named parameters
  // "plant_parameters": one distribution per named parameter (non-empty when given; then
  // plant_pct is 0 and the parameters not named stay nominal).
  std::vector<ParameterDraw> plant_parameters;
  double amplitude_pct = 0;  // each disturbance term's amplitude (sinusoid or expression)
  double frequency_pct = 0;  // each sinusoidal term's frequency [rad/s]
  double phase_rad = 0;      // each sinusoidal term's phase +- this [rad]
  double x0_abs = 0;         // each x_i(0) +- this
  bool has_alpha = false;    // alpha drawn from [alpha_lo, alpha_hi] (0 < lo <= hi <= 1)
  double alpha_lo = 0, alpha_hi = 0;
  double reference_amplitude_pct = 0;  // y_d's amplitude times 1 +- p/100
  double reference_frequency_pct = 0;  // and its frequency
};

// Upper bounds on metric-table names (sim/model/metrics.h), in the table's order; a run passes
// when it did not diverge and meets every bound.
using PassSpec = std::vector<std::pair<std::string, double>>;

// Reads parent."uncertainty" (absent: no uncertainty; every entry >= 0, alpha [lo, hi] with
// 0 < lo <= hi <= 1, plant_parameters by ReadParameterDraws and not with plant_parameters_pct).
// Throws std::invalid_argument naming the JSON path.
Uncertainty ReadUncertainty(const io::JsonReader& parent);

// Throws std::invalid_argument naming `path`.<entry> for an uncertainty entry that cannot apply
// to `base` (it would change nothing): plant_parameters_pct on a plant without parameters or with
// all of them 0, a plant_parameters name the plant does not have or a draw of it that changes
// nothing (CheckParameterDraws), disturbance_frequency_pct / disturbance_phase_rad without a
// sinusoidal term of nonzero amplitude, disturbance_amplitude_pct without a term of nonzero
// amplitude, reference_*_pct with a reference amplitude of 0, alpha on a multi-order case (one
// order per state: no one alpha to draw). `path` is the uncertainty object's JSON path
// ("study.montecarlo.uncertainty").
void CheckUncertaintyApplies(const Uncertainty& u, const io::CaseSpec& base,
                             const std::string& path);

// Reads parent."pass" (absent: empty; each bound > 0, keys from the metric table). Throws
// std::invalid_argument naming the JSON path (an unknown metric is an unknown key).
PassSpec ReadPass(const io::JsonReader& parent);

// The smallest normalised pass margin min_j (bound_j - value_j) / bound_j of `metrics` (name,
// value pairs that include every bounded name): > 0 strictly inside every bound, -inf when a
// bounded value is not finite, +inf for an empty spec. A run passes when it did not fail and its
// margin is >= 0 (value <= bound).
double PassMargin(const PassSpec& pass, const std::vector<std::pair<std::string, double>>& metrics);

// One draw of the uncertain case from `seed` (std::mt19937_64), and its description in *desc:
// every quantity that the uncertainty may draw, drawn or not:
//   plant_parameters   [p0..p3] (built-in) | {name: value} (expression plant, when it has any)
//   disturbances       {amplitude: [n], frequency_rad_s: [n], phase_rad: [n]} (null where a
//                      term is an expression)
//   reference          {amplitude, frequency_rad_s}
//   x0 [n], alpha (the list of a multi-order case)
// Draw order (fixed, so that adding an entry does not move the others' draws): per disturbance
// term amplitude, frequency, phase (an expression term: amplitude only); the plant parameters
// (one uniform number each, named in plant_parameters or not, mapped by DrawParameter); x0;
// alpha (when drawn); the reference's amplitude and frequency.
io::CaseSpec Perturb(const io::CaseSpec& base, const Uncertainty& u, uint64_t seed,
                     nlohmann::json& desc);

}  // namespace fotune::tuning
