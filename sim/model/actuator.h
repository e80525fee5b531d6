// The actuator between the controller and the plant: the plant receives the applied input
// u_a = clamp(u, lo, hi) of the commanded input u = tau_n (LaneClamp in loop_kernel.h)
// (docs/model.md, "Actuator"). Without a saturation the bounds are -inf and +inf and u_a = u bit
// for bit.
//
// What the controller's own states see is a choice: the paper's design feeds the fuzzy state
// observer (11) and the disturbance observer (28) the commanded u (kCommanded, the default); with
// kApplied they see u_a, as when the actuator's output is measured.
#pragma once

#include <limits>
#include <string>

namespace fotune::model {

enum class ObserverInput { kCommanded, kApplied };
// "commanded" | "applied"; throws std::invalid_argument listing the valid names.
ObserverInput ObserverInputFromName(const std::string& name);
const char* ObserverInputName(ObserverInput input);

struct Actuator {
  double lo = -std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
  ObserverInput observer_input = ObserverInput::kCommanded;

  // Whether a bound is finite (the case file's "actuator" was given).
  bool saturates() const;
  bool operator==(const Actuator&) const = default;
};

}  // namespace fotune::model
