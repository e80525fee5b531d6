// The Caputo derivative of an expression reference on the solver grid (sim/fde/caputo_quadrature.h,
// sim/model/expression_reference.h) against closed forms, the refusals, and an expression
// reference against the same signal in the cosine form.
#include "sim/fde/caputo_quadrature.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <memory>
#include <numbers>
#include <stdexcept>
#include <string>

#include "sim/fde/mittag_leffler.h"
#include "sim/io/case_file.h"
#include "sim/io/gain_file.h"
#include "sim/model/expression_reference.h"
#include "sim/model/simulation.h"
#include "tests/source_path.h"

namespace fotune {
namespace {

using fotune::test_support::Source;

TEST(GaussJacobi01, IsExactForPolynomialsTimesTheWeight) {
  for (const double beta : {0.0, -0.03, -0.5, -0.97}) {
    const fde::GaussRule rule = fde::GaussJacobi01(12, beta);
    for (int k = 0; k <= 23; ++k) {
      double sum = 0.0;
      for (size_t j = 0; j < rule.nodes.size(); ++j) {
        sum += rule.weights[j] * std::pow(rule.nodes[j], k);
      }
      EXPECT_NEAR(sum, 1.0 / (k + 1 + beta), 1e-14 / (k + 1 + beta)) << beta << " " << k;
    }
  }
  EXPECT_THROW(fde::GaussJacobi01(4, -1.0), std::invalid_argument);
}

// The largest error on the grid of h = 1e-3 over [0, T] relative to the largest |exact|.
double GridError(const std::string& expression, double alpha, double T,
                 const std::function<double(double)>& exact) {
  const model::ExpressionReference ref(expression, "reference.expression");
  const int N = static_cast<int>(std::lround(T / 1e-3));
  const auto table = ref.Table(alpha, 1e-3, N);
  double error = 0.0, scale = 0.0;
  for (int n = 0; n <= N; ++n) {
    const double t = n * 1e-3;
    error = std::max(error, std::abs(table->derivative[static_cast<size_t>(n)] - exact(t)));
    scale = std::max(scale, std::abs(exact(t)));
  }
  ::testing::Test::RecordProperty(fmt::format("{}_a{}", expression, alpha),
                                  fmt::format("{:.3g}", error / scale));
  return error / scale;
}

TEST(ExpressionReference, CaputoDerivativeMatchesClosedFormsTo1e8AtH1e3) {
  for (const double a : {0.5, 0.9, 0.97}) {
    SCOPED_TRACE(a);
    for (int k = 1; k <= 3; ++k) {  // D^a t^k = Gamma(k+1) / Gamma(k+1-a) t^(k-a)
      const double c = std::tgamma(k + 1.0) / std::tgamma(k + 1.0 - a);
      EXPECT_LE(GridError(fmt::format("t^{}", k), a, 5.0,
                          [&](double t) { return c * std::pow(t, k - a); }),
                1e-8)
          << k;
    }
    EXPECT_LE(GridError("sin(t)", a, 20.0,
                        [&](double t) {
                          return std::pow(t, 1 - a) * fde::MittagLeffler(2, 2 - a, -t * t);
                        }),
              1e-8);
    EXPECT_LE(GridError("cos(2*t)", a, 20.0,
                        [&](double t) {
                          return -4 * std::pow(t, 2 - a) * fde::MittagLeffler(2, 3 - a, -4 * t * t);
                        }),
              1e-8);
    EXPECT_LE(GridError("1 - exp(-t/0.5)", a, 20.0,
                        [&](double t) {
                          return 2 * std::pow(t, 1 - a) * fde::MittagLeffler(1, 2 - a, -t / 0.5);
                        }),
              1e-8);
  }
  // alpha = 1: the derivative itself.
  EXPECT_LE(GridError("sin(t)", 1.0, 5.0, [](double t) { return std::cos(t); }), 1e-10);
}

TEST(ExpressionReference, TablesAreSharedAndValuesComeFromTheExpression) {
  const model::ExpressionReference ref("0.5*sin(t) + 0.2*(1 - exp(-t/0.5))", "r");
  const auto a = ref.Table(0.9, 1e-2, 100), b = ref.Table(0.9, 1e-2, 100);
  EXPECT_EQ(a.get(), b.get());
  EXPECT_NE(a.get(), ref.Table(0.8, 1e-2, 100).get());
  EXPECT_DOUBLE_EQ(a->value[50], 0.5 * std::sin(0.5) + 0.2 * (1 - std::exp(-1.0)));
  EXPECT_NEAR(ref.Slope(1.0), 0.5 * std::cos(1.0) + 0.4 * std::exp(-2.0), 1e-10);
}

std::string Refusal(const std::string& expression) {
  try {
    const model::ExpressionReference ref(expression, "case.reference.expression");
    ref.Table(0.9, 1e-3, 2000);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "(accepted)";
}

TEST(ExpressionReference, RefusesUnknownNamesJumpsAndInfiniteDerivativesNamingThePath) {
  EXPECT_NE(Refusal("sinn(t)").find("case.reference.expression: unknown function 'sinn'"),
            std::string::npos)
      << Refusal("sinn(t)");
  EXPECT_NE(Refusal("x1 + t").find("unknown variable 'x1'"), std::string::npos);
  EXPECT_NE(Refusal("t > 1 ? 1 : 0").find("jumps between t = 1"), std::string::npos)
      << Refusal("t > 1 ? 1 : 0");
  EXPECT_NE(Refusal("sqrt(t)").find("derivative of 'sqrt(t)' is not finite at t = 0"),
            std::string::npos)
      << Refusal("sqrt(t)");
  EXPECT_NE(Refusal("1/(t - 1.5)").find("not finite"), std::string::npos);
  EXPECT_EQ(Refusal("0.5*sin(t) + 0.2*(1 - exp(-t/0.5))"), "(accepted)");
}

// The Genesio-Tesi case: y_d = 0.5 sin(t) as an expression and as the cosine form with phase
// -pi/2 and the Caputo derivative (Mittag-Leffler closed form) give the same run.
TEST(ExpressionReference, GivesTheRunOfTheSameSignalInTheCosineForm) {
  io::CaseSpec spec = io::LoadCaseFile(Source("studies/cases/genesio_tesi.json"));
  spec.solver.final_time_s = 10;
  const model::GainSet gains = io::LoadGainFile(Source("studies/gains/paper.json"));
  model::SimulationOptions options;
  options.record_trace = false;
  const model::ClosedLoop expression(spec.plant, gains, spec.reference, spec.alpha,
                                     model::FilterKind::kNonlinear);
  model::Reference cosine;
  cosine.amplitude = 0.5;
  cosine.frequency_rad_s = 1;
  cosine.phase_rad = -std::numbers::pi / 2;
  cosine.derivative = model::ReferenceDerivative::kCaputo;
  const model::ClosedLoop closed_form(spec.plant, gains, cosine, spec.alpha,
                                      model::FilterKind::kNonlinear);
  const model::SimulationResult a = model::Simulate(expression, spec.x0, spec.solver, options);
  const model::SimulationResult b = model::Simulate(closed_form, spec.x0, spec.solver, options);
  ASSERT_TRUE(a.solve.ok()) << a.solve.message;
  ASSERT_TRUE(b.solve.ok()) << b.solve.message;
  EXPECT_NEAR(a.metrics.ise, b.metrics.ise, 1e-6 * b.metrics.ise);
  EXPECT_NEAR(a.metrics.max_abs_u, b.metrics.max_abs_u, 1e-6 * b.metrics.max_abs_u);
  EXPECT_NEAR(a.metrics.tv_u, b.metrics.tv_u, 1e-6 * b.metrics.tv_u);
}

}  // namespace
}  // namespace fotune
