// Gain files: every controller parameter of docs/model.md section 5, plus omega, Q and the fuzzy
// memberships, as JSON. Shipped example: studies/gains/paper.json.
//
//   {
//     "c": [2, 2, 2], "a": [1, 2, 2], "r": [5, 30, 60],
//     "zeta": [0.0667, 0.0667], "zeta1": [1, 1], "zetab1": [1, 1],
//     "eta": [0.001, 0.001, 0.001], "etab": [1, 1, 1],
//     "b01": 20, "b02": 0.25, "b1": [20, 20, 20], "b2": [...], "b3": [...], "b4": [10, 1, 1],
//     "b15": 3, "b16": 2,
//     "omega": 0.1,                                        optional, default 0.1 (docs/model.md)
//     "Q": "identity" | [[...], ...],                      optional, default identity
//     "fuzzy": {"centres": [-2, -1, 0, 1, 2], "width": 4}, optional, docs/model.md's defaults
//     "provenance": {...}                                  optional, kept but not interpreted
//   }
// The order n is the length of "c"; every other size is checked against it. Unknown keys are
// errors. Errors are std::invalid_argument naming the JSON path, e.g. "gains.r[2]: must be a
// finite number".
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "sim/model/gains.h"

namespace fotune::io {

model::GainSet GainSetFromJson(const nlohmann::json& json, const std::string& path = "gains");
model::GainSet LoadGainFile(const std::string& file);

// The JSON form of a gain set; GainSetFromJson(GainSetToJson(g)) == g bit for bit (numbers are
// written with 17 significant digits by nlohmann::json).
nlohmann::json GainSetToJson(const model::GainSet& gains);

}  // namespace fotune::io
