#include "sim/model/reference.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <vector>

#include "sim/fde/mittag_leffler.h"

namespace fotune::model {

void Reference::UseGrid(double alpha, double h, int N) const {
  if (!expression) return;
  table_ = expression->Table(alpha, h, N);
  table_alpha_ = alpha;
}

namespace {

// The grid index of t in `table`, or -1 off the grid or outside it.
long GridIndex(const ReferenceTable& table, double t) {
  const long n = std::lround(t / table.h);
  if (n < 0 || n >= static_cast<long>(table.value.size())) return -1;
  return std::abs(t - n * table.h) <= 1e-9 * table.h ? n : -1;
}

}  // namespace

// docs/model.md 4: y_d = A cos(w t + p) + offset, or the expression.
double Reference::Value(double t) const {
  if (expression) {
    if (table_) {
      if (const long n = GridIndex(*table_, t); n >= 0) {
        return table_->value[static_cast<size_t>(n)];
      }
    }
    return expression->Value(t);
  }
  return amplitude * std::cos(frequency_rad_s * t + phase_rad) + offset;
}

double Reference::FractionalDerivative(double t, double alpha) const {
  if (expression) {
    if (t <= 0.0) return alpha < 1.0 ? 0.0 : expression->Slope(0.0);
    if (!table_ || table_alpha_ != alpha) {
      throw std::logic_error("Reference: an expression reference needs UseGrid before a run");
    }
    const std::vector<double>& d = table_->derivative;
    if (const long n = GridIndex(*table_, t); n >= 0) return d[static_cast<size_t>(n)];
    const double x = std::min(t / table_->h, static_cast<double>(d.size() - 1));
    const size_t i = std::min(static_cast<size_t>(x), d.size() - 2);
    return d[i] + (x - static_cast<double>(i)) * (d[i + 1] - d[i]);
  }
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
