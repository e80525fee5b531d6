// Case files: the plant, alpha, x(0), disturbances, reference, horizon, step and solver.
// Shipped example: studies/cases/paper_chua.json.
//
//   {
//     "name": "paper_chua",                      optional (default: the file's stem)
//     "description": "...",                      optional
//     "plant": {"kind": "chua-hartley", "parameters": [10/7, 10, 1, 100/7]}   parameters optional
//           | {"kind": "expression", "f": ["a*(x1 - x1^3)", "10*x1 - x2", "-100/7*x2"],
//              "parameters": {"a": 1.4285714285714286}},  parameters optional: named numbers,
//                                     muparser variables of f and d, each used by some expression
//     "alpha": 0.98,                             in (0, 1]
//            | [0.97, 0.95, 0.9],                one order per plant state x_1..x_n (each in
//                                     (0, 1]; plant.orders()); the controller's states and
//                                     D^a y_d take the design order alpha[0] (y = x_1's)
//     "x0": [0.8, -2, 1],                        n entries
//     "disturbances": [{"amplitude": 1, "frequency_rad_s": 1, "phase_rad": 0, "offset": 0}
//                      | "expression of t"                 d_i = that expression
//                      | {"expression": "sin(t)", "amplitude": 2},   d_i = A * expression (A: 1)
//                      , ...],                   n entries: d_i = A sin(w t + p) + offset
//     "reference": {"amplitude": 1, "frequency_rad_s": 2, "phase_rad": 0, "offset": 0,
//                   "derivative": "weyl" | "caputo"},     y_d = A cos(w t + p) + offset
//     "actuator": {"saturation": [-20, 20],               optional: the plant gets clamp(u, lo,
//     hi),
//                  "observer_input": "commanded"},         lo < hi; the observers see u (default)
//                                                          or "applied" (sim/model/actuator.h)
//     "horizon_s": 20, "step_s": 0.001,
//     "solver": {"method": "pece", "history": "soe", "corrector_passes": 1,
//                "divergence_bound": 1e6}                 optional, these defaults
//   }
// Unknown keys are errors; every error names its JSON path ("case.x0[1]: must be a finite
// number").
#pragma once

#include <Eigen/Dense>
#include <nlohmann/json.hpp>
#include <string>

#include "sim/fde/solver.h"
#include "sim/model/plant.h"
#include "sim/model/reference.h"

namespace fotune::io {

struct CaseSpec {
  std::string name;
  std::string description;
  model::Plant plant;
  double alpha = 1.0;  // the design order (alpha[0] for a list; the list is plant.orders())
  Eigen::VectorXd x0;
  model::Reference reference;
  fde::FdeOptions solver;  // alpha, horizon and step included

  int order() const { return plant.order(); }
};

CaseSpec CaseSpecFromJson(const nlohmann::json& json, const std::string& name = "case",
                          const std::string& path = "case");
CaseSpec LoadCaseFile(const std::string& file);

}  // namespace fotune::io
