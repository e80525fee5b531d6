// Per-parameter draws of the plant's parameters: the "plant_parameters" entry of an uncertainty
// object (uncertainty.h), one distribution per named parameter, the others at their nominal value.
//
//   "plant_parameters": {"p0": {"pct": 20},                    nominal * (1 +- 20/100), uniform
//                        "p1": {"range": [9, 11]},             uniform on [9, 11] (absolute)
//                        "p2": {"normal": {"sd_pct": 5}},      normal, sd = 5% of |nominal|,
//                                                              truncated at 3 sd
//                        "p3": {"log_uniform": [10, 20]}}      log-uniform on [10, 20] (absolute)
//
// Names: the built-in plant's coefficients p0..p3, or an expression plant's declared parameters.
// Each parameter takes one uniform number u in [-1, 1) of the case's draw sequence, named or not,
// and maps it through its distribution (normal: the inverse CDF of the truncated normal), so the
// sequence's other draws (x0, alpha, ...) are those of the same seed without the entry.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "sim/model/plant.h"

namespace fotune::tuning {

enum class DrawKind { kPct, kRange, kNormal, kLogUniform };

struct ParameterDraw {
  std::string name;
  DrawKind kind = DrawKind::kPct;
  double a = 0;  // kPct: p [%]; kRange, kLogUniform: lo; kNormal: sd [% of nominal]
  double b = 0;  // kRange, kLogUniform: hi
};

// Reads `value` (the plant_parameters object at JSON path `path`), in key order. Throws
// std::invalid_argument naming the path of the bad entry: not an object, no or two distributions,
// an unknown key, pct < 0, range lo > hi, normal sd_pct <= 0, log_uniform not 0 < lo <= hi, and an
// empty object. The names are checked against a plant by CheckParameterDraws.
std::vector<ParameterDraw> ReadParameterDraws(const nlohmann::json& value, const std::string& path);

// The object ReadParameterDraws reads back to `draws`.
nlohmann::json ParameterDrawsToJson(const std::vector<ParameterDraw>& draws);

// The names a plant_parameters entry may use: p0..p3 for the built-in plant, the declared names
// of an expression plant (in the order of plant.parameters()).
std::vector<std::string> PlantParameterNames(const model::Plant& plant);

// Throws std::invalid_argument naming `path`.<name> (path: the plant_parameters object's) for a
// name the plant does not have (listing the allowed ones) and for a draw that cannot change the
// parameter: pct 0, pct or normal on a nominal value of 0, a range or log_uniform [v, v] at the
// nominal value v.
void CheckParameterDraws(const std::vector<ParameterDraw>& draws, const model::Plant& plant,
                         const std::string& path);

// For each of plant.parameters(), its draw or nullptr (stays nominal). Throws
// std::invalid_argument for a name the plant does not have.
std::vector<const ParameterDraw*> DrawsByParameter(const std::vector<ParameterDraw>& draws,
                                                   const model::Plant& plant,
                                                   const std::string& path);

// The parameter's value for the uniform number u in [-1, 1) and nominal value `nominal`: pct
// nominal * (1 + p/100 u) (the plant_parameters_pct formula); range and log_uniform at quantile
// (u + 1) / 2, clamped into [lo, hi]; normal nominal * (1 + sd_pct/100 z) with
// z = TruncatedNormalQuantile((u + 1) / 2).
double DrawParameter(const ParameterDraw& draw, double nominal, double u);

// The q-quantile (q in [0, 1]) of the standard normal truncated to [-3, 3]: in [-3, 3],
// increasing, odd about q = 1/2.
double TruncatedNormalQuantile(double q);

}  // namespace fotune::tuning
