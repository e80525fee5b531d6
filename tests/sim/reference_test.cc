// The reference y_d = A cos(w t + p) + offset and its fractional derivatives (docs/model.md 4),
// against closed forms and an independent quadrature of the Caputo integral.
#include "sim/model/reference.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace fotune::model {
namespace {

Reference PhasedReference(ReferenceDerivative derivative) {
  Reference r;
  r.amplitude = 1.5;
  r.frequency_rad_s = 2.0;
  r.phase_rad = 0.3;
  r.offset = 0.4;  // its derivative is zero, Caputo or Weyl
  r.derivative = derivative;
  return r;
}

// The Caputo derivative from 0 by its definition, (1/Gamma(1-a)) int_0^t (t-s)^-a f'(s) ds with
// f'(s) = -A w sin(w s + p). With u = (t-s)^(1-a) the integral is q int_0^(t^(1-a))
// f'(t - u^q) du, q = 1/(1-a), whose integrand is smooth (a polynomial in u inside the sine for
// the a used here); composite Simpson in long double on 20000 intervals.
double CaputoByQuadrature(const Reference& ref, double t, double alpha) {
  const long double q = 1.0L / (1.0L - alpha);
  const long double top = std::pow(static_cast<long double>(t), 1.0L - alpha);
  const int intervals = 20000;
  const long double du = top / intervals;
  auto integrand = [&](long double u) {
    const long double s = t - std::pow(u, q);
    return -static_cast<long double>(ref.amplitude) * ref.frequency_rad_s *
           std::sin(ref.frequency_rad_s * s + ref.phase_rad);
  };
  long double sum = integrand(0.0L) + integrand(top);
  for (int k = 1; k < intervals; ++k) sum += (k % 2 == 1 ? 4.0L : 2.0L) * integrand(k * du);
  return static_cast<double>(q * sum * du / 3.0L / std::tgamma(1.0L - alpha));
}

TEST(Reference, ValueIsTheShiftedCosine) {
  const Reference r = PhasedReference(ReferenceDerivative::kWeyl);
  for (double t : {0.0, 0.7, 3.1})
    EXPECT_NEAR(r.Value(t), 1.5 * std::cos(2.0 * t + 0.3) + 0.4, 1e-15);
}

// At alpha = 1 both forms are the ordinary derivative -A w sin(w t + p), t = 0 included.
TEST(Reference, BothDerivativesAtAlphaOneAreTheOrdinaryDerivative) {
  for (ReferenceDerivative kind : {ReferenceDerivative::kCaputo, ReferenceDerivative::kWeyl}) {
    const Reference r = PhasedReference(kind);
    for (double t : {0.0, 1e-3, 0.1, 1.0, 5.0, 17.3}) {
      EXPECT_NEAR(r.FractionalDerivative(t, 1.0), -1.5 * 2.0 * std::sin(2.0 * t + 0.3), 1e-12)
          << (kind == ReferenceDerivative::kCaputo ? "caputo" : "weyl") << " at t = " << t;
    }
  }
}

TEST(Reference, WeylIsTheSteadyStateForm) {
  const Reference r = PhasedReference(ReferenceDerivative::kWeyl);
  for (double alpha : {0.5, 0.98}) {
    for (double t : {0.0, 0.4, 2.5}) {
      EXPECT_NEAR(
          r.FractionalDerivative(t, alpha),
          1.5 * std::pow(2.0, alpha) * std::cos(2.0 * t + 0.3 + alpha * std::numbers::pi / 2.0),
          1e-14);
    }
  }
}

TEST(Reference, CaputoMatchesTheDefiningIntegral) {
  const Reference r = PhasedReference(ReferenceDerivative::kCaputo);
  for (double alpha : {0.5, 0.75, 0.9}) {
    EXPECT_EQ(r.FractionalDerivative(0.0, alpha), 0.0) << alpha;
    for (double t : {0.05, 0.3, 1.0, 3.0}) {
      const double expected = CaputoByQuadrature(r, t, alpha);
      EXPECT_NEAR(r.FractionalDerivative(t, alpha), expected, 1e-9 * (1.0 + std::abs(expected)))
          << "alpha = " << alpha << ", t = " << t;
    }
  }
}

// For large t the Caputo derivative approaches the Weyl form. Integrating the missing part
// (1/Gamma(1-a)) int_-inf^0 (t-s)^-a f'(s) ds by parts twice, with f = A cos(w s + p):
//   Caputo = Weyl - A cos(p) t^-a / Gamma(1-a) + R,  |R| <= 2 a A t^(-a-1) / (w Gamma(1-a)).
TEST(Reference, CaputoApproachesWeylForLargeTimes) {
  const Reference caputo = PhasedReference(ReferenceDerivative::kCaputo);
  const Reference weyl = PhasedReference(ReferenceDerivative::kWeyl);
  const double A = 1.5, w = 2.0, p = 0.3;
  for (double alpha : {0.5, 0.98}) {
    const double gamma = std::tgamma(1.0 - alpha);
    for (double t : {20.0, 40.0, 80.0}) {
      const double c = caputo.FractionalDerivative(t, alpha);
      const double s = weyl.FractionalDerivative(t, alpha);
      const double transient = -A * std::cos(p) * std::pow(t, -alpha) / gamma;
      const double bound = 2.0 * alpha * A * std::pow(t, -alpha - 1.0) / (w * gamma);
      EXPECT_LT(std::abs(c - s - transient), bound + 1e-11)
          << "alpha = " << alpha << ", t = " << t << ": Caputo " << c << ", Weyl " << s;
      EXPECT_LT(std::abs(c - s), std::abs(transient) + bound + 1e-11);
    }
  }
}

}  // namespace
}  // namespace fotune::model
