#include "sim/model/actuator.h"

#include <cmath>
#include <stdexcept>

namespace fotune::model {

ObserverInput ObserverInputFromName(const std::string& name) {
  if (name == "commanded") return ObserverInput::kCommanded;
  if (name == "applied") return ObserverInput::kApplied;
  throw std::invalid_argument("observer_input: '" + name +
                              "' is not one of \"commanded\", \"applied\"");
}

const char* ObserverInputName(ObserverInput input) {
  return input == ObserverInput::kApplied ? "applied" : "commanded";
}

bool Actuator::saturates() const { return std::isfinite(lo) || std::isfinite(hi); }

}  // namespace fotune::model
