#include "sim/model/reference.h"

#include <cmath>
#include <numbers>

#include "sim/fde/mittag_leffler.h"

namespace fotune::model {

// docs/model.md 4: y_d = A cos(w t + p) + offset.
double Reference::Value(double t) const {
  return amplitude * std::cos(frequency_rad_s * t + phase_rad) + offset;
}

double Reference::FractionalDerivative(double t, double alpha) const {
  const double w = frequency_rad_s;
  if (derivative == ReferenceDerivative::kWeyl) {  // docs/model.md 4, Remark 7
    return amplitude * std::pow(w, alpha) *
           std::cos(w * t + phase_rad + alpha * std::numbers::pi / 2.0);
  }
  // docs/model.md 4, Caputo from 0. The t -> 0+ limit: t^(1-a) -> 0 for a < 1; at a = 1 the
  // ordinary derivative -A w sin(p).
  if (t <= 0.0) return alpha < 1.0 ? 0.0 : -amplitude * w * std::sin(phase_rad);
  const double z = -w * w * t * t;
  const double d_cos = -w * w * std::pow(t, 2.0 - alpha) * fde::MittagLeffler(2.0, 3.0 - alpha, z);
  const double d_sin = w * std::pow(t, 1.0 - alpha) * fde::MittagLeffler(2.0, 2.0 - alpha, z);
  // cos(w t + p) = cos p cos(w t) - sin p sin(w t)
  return amplitude * (std::cos(phase_rad) * d_cos - std::sin(phase_rad) * d_sin);
}

}  // namespace fotune::model
