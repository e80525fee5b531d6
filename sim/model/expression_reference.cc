#include "sim/model/expression_reference.h"

#include <fmt/format.h>
#include <muParser.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "sim/fde/caputo_quadrature.h"
#include "sim/model/expression_names.h"

namespace fotune::model {

struct ExpressionReference::Compiled {
  double t = 0.0;
  mu::Parser parser;
};

ExpressionReference::ExpressionReference(std::string text, std::string path)
    : text_(std::move(text)), path_(std::move(path)), compiled_(std::make_unique<Compiled>()) {
  mu::Parser& parser = compiled_->parser;
  CheckFunctionNames(parser, text_, path_);
  try {
    parser.DefineVar("t", &compiled_->t);
    parser.SetExpr(text_);
    for (const auto& [name, ptr] : parser.GetUsedVar()) {
      if (name != "t") {
        throw std::invalid_argument(fmt::format(
            "{}: uses unknown variable '{}' (the variable of a reference is t)", path_, name));
      }
    }
    parser.Eval();
  } catch (const mu::Parser::exception_type& e) {
    throw std::invalid_argument(
        fmt::format("{}: cannot parse '{}': {} (variable: t)", path_, text_, e.GetMsg()));
  }
}

ExpressionReference::~ExpressionReference() = default;

double ExpressionReference::Value(double t) const {
  const std::lock_guard<std::mutex> lock(mutex_);
  compiled_->t = t;
  return compiled_->parser.Eval();
}

double ExpressionReference::Slope(double t) const {
  const double d = 2e-3;
  double f[7];
  bool finite = true;
  for (int k = -3; k <= 3; ++k) {
    f[k + 3] = Value(t + k * d);
    finite = finite && std::isfinite(f[k + 3]);
  }
  if (finite) {
    return (f[6] - 9.0 * f[5] + 45.0 * f[4] - 45.0 * f[2] + 9.0 * f[1] - f[0]) / (60.0 * d);
  }
  // One-sided, fourth order, at two steps: where they disagree the slope is not finite (sqrt(t)
  // at 0) and NaN says so.
  const auto one_sided = [&](double e) {
    double g[5];
    for (int k = 0; k < 5; ++k) g[k] = Value(t + k * e);
    return (-25.0 * g[0] + 48.0 * g[1] - 36.0 * g[2] + 16.0 * g[3] - 3.0 * g[4]) / (12.0 * e);
  };
  const double coarse = one_sided(1e-3), fine = one_sided(2.5e-4);
  return std::abs(coarse - fine) <= 1e-6 * (1.0 + std::abs(fine)) ? fine : NAN;
}

std::shared_ptr<const ReferenceTable> ExpressionReference::Table(double alpha, double h,
                                                                 int N) const {
  const auto key = std::make_tuple(alpha, h, N);
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    if (const auto it = tables_.find(key); it != tables_.end()) return it->second;
  }
  auto table = std::make_shared<ReferenceTable>();
  table->h = h;
  table->value.resize(static_cast<size_t>(N) + 1);
  std::vector<double> slope(static_cast<size_t>(N) + 1);
  double max_slope = 0.0, max_value = 0.0;
  for (int n = 0; n <= N; ++n) {
    const double t = n * h, y = Value(t), dy = Slope(t);
    if (!std::isfinite(y)) {
      throw std::invalid_argument(
          fmt::format("{}: '{}' is not finite at t = {:.6g} s", path_, text_, t));
    }
    if (!std::isfinite(dy)) {
      throw std::invalid_argument(fmt::format(
          "{}: the derivative of '{}' is not finite at t = {:.6g} s (the Caputo derivative of a "
          "reference needs a finite one)",
          path_, text_, t));
    }
    table->value[static_cast<size_t>(n)] = y;
    slope[static_cast<size_t>(n)] = dy;
    max_slope = std::max(max_slope, std::abs(dy));
    max_value = std::max(max_value, std::abs(y));
  }
  const double allowed = 2.0 * h * max_slope + 1e-12 * (1.0 + max_value);
  for (int n = 0; n < N; ++n) {
    const size_t i = static_cast<size_t>(n);
    const double step = table->value[i + 1] - table->value[i];
    if (std::abs(step - h * (slope[i] + slope[i + 1]) / 2) > allowed) {
      throw std::invalid_argument(fmt::format(
          "{}: '{}' jumps between t = {:.6g} and {:.6g} s (by {:.3g}): a reference must be "
          "continuous (smooth a step with a time constant, e.g. 1 - exp(-t/0.1))",
          path_, text_, n * h, (n + 1) * h, step));
    }
  }
  table->derivative = fde::CaputoDerivativeOnGrid(
      [this](double s) {
        const double v = Slope(s);
        if (!std::isfinite(v)) {
          throw std::invalid_argument(fmt::format(
              "{}: the derivative of '{}' is not finite at t = {:.6g} s", path_, text_, s));
        }
        return v;
      },
      alpha, h, N);
  const std::lock_guard<std::mutex> lock(mutex_);
  return tables_.emplace(key, std::move(table)).first->second;
}

}  // namespace fotune::model
